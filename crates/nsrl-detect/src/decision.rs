//! The streaming interface shared by every detector: the [`Decision`] each
//! update returns and the uniform, row-based [`Detector`] trait (used by
//! `nsrl detect` and by anything that wants detectors behind `dyn`).
//!
//! Every detector also has a typed `update` (a scalar, a vector, one
//! episode's states, one episode's transitions, ...) documented on its own
//! type; the row-based interface is a thin adapter over it.

use crate::error::{DetectError, Result};
use serde::Serialize;

/// What a detector decided after one update, river-style.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Decision {
    /// Whether a change is declared at this update.
    pub changed: bool,
    /// The p-value of this update's test, for detectors that test.
    pub p_value: Option<f64>,
    /// The detector's score (statistic) at this update.
    pub score: Option<f64>,
    /// How big the change looks (adapters use it; e.g. BADA's δ = W₁).
    pub extent: Option<f64>,
}

impl Decision {
    /// A decision with no change and nothing measured.
    pub const NONE: Decision = Decision {
        changed: false,
        p_value: None,
        score: None,
        extent: None,
    };

    /// The decision of a two-sample permutation test at level `alpha`:
    /// changed when p < α (p = 1 without permutations), score = the
    /// statistic, extent = the statistic floored at 0.
    pub(crate) fn from_test(t: &crate::stats::permutation::TestResult, alpha: f64) -> Self {
        let p = t.p_value.unwrap_or(1.0);
        Decision {
            changed: p < alpha,
            p_value: Some(p),
            score: Some(t.statistic),
            extent: Some(t.statistic.max(0.0)),
        }
    }
}

/// How a detector's rows are grouped into updates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Structure {
    /// One update per row (a scalar or vector stream).
    PerRow,
    /// One update per episode: the first column of each row is the episode
    /// index; consecutive rows with the same index form one episode.
    PerEpisode,
}

/// The uniform interface of every detector, fed rows of `f64`.
///
/// For [`Structure::PerRow`] detectors each call to [`Detector::update_rows`]
/// gets exactly one row; for [`Structure::PerEpisode`] detectors it gets all
/// rows of one episode with the episode column removed. [`run_rows`] does that
/// grouping.
pub trait Detector: Send + std::fmt::Debug {
    /// The command-line id of the detector.
    fn id(&self) -> &'static str;
    /// How rows are grouped into updates.
    fn structure(&self) -> Structure;
    /// The number of data columns each row must have (the episode column of
    /// episode-structured detectors not counted), or `None` when any width is
    /// accepted (it is then fixed by the first row).
    fn width(&self) -> Option<usize>;
    /// Feeds one update (one row, or one episode's rows).
    fn update_rows(&mut self, rows: &[Vec<f64>]) -> Result<Decision>;
    /// Feeds one episode's rows together with its index (the label of the
    /// episode column), for episode-structured detectors that count in
    /// episode numbers (`dynamics-residual`'s refractory period); by default
    /// the index is ignored and the rows go to [`Detector::update_rows`].
    /// [`run_rows`] calls this for [`Structure::PerEpisode`] detectors.
    fn update_episode_rows(&mut self, episode: i64, rows: &[Vec<f64>]) -> Result<Decision> {
        let _ = episode;
        self.update_rows(rows)
    }
    /// Whether the last update declared a change.
    fn drift_detected(&self) -> bool {
        self.last_decision().changed
    }
    /// The decision of the last update.
    fn last_decision(&self) -> Decision;
    /// Forgets everything seen (keeps the configuration).
    fn reset(&mut self);
}

/// One alarm raised while running a detector over rows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Alarm {
    /// Row index (from 0) of the row whose update raised the alarm: for
    /// episode-structured detectors the last row of the episode.
    pub t: usize,
    /// For episode-structured detectors, the episode index (the label in the
    /// first column) of the episode that raised the alarm.
    pub episode: Option<i64>,
    /// The decision.
    pub decision: Decision,
}

/// Feeds `rows` in order to `det` (grouping them by episode where the
/// detector is episode-structured) and returns every alarm.
///
/// Checks that every row has the same width (and the width the detector
/// expects), that episode labels are integers and that the input is not
/// empty; errors name the offending row (counted from 0).
pub fn run_rows(det: &mut dyn Detector, rows: &[Vec<f64>]) -> Result<Vec<Alarm>> {
    if rows.is_empty() {
        return Err(DetectError::Input("empty input: no rows".into()));
    }
    let extra = usize::from(det.structure() == Structure::PerEpisode);
    let width = rows[0].len();
    if width < extra + 1 {
        return Err(DetectError::Input(format!(
            "row 0 has {width} columns; detector `{}` needs an episode column and at least one data column",
            det.id()
        )));
    }
    if let Some(w) = det.width() {
        if width != w + extra {
            return Err(DetectError::Input(format!(
                "rows have {width} columns; detector `{}` expects {}{}",
                det.id(),
                w + extra,
                if extra == 1 {
                    " (episode column included)"
                } else {
                    ""
                }
            )));
        }
    }
    for (i, r) in rows.iter().enumerate() {
        if r.len() != width {
            return Err(DetectError::Input(format!(
                "row t={i} has {} columns, row t=0 has {width}",
                r.len()
            )));
        }
        if let Some(j) = r.iter().position(|v| !v.is_finite()) {
            return Err(DetectError::Input(format!(
                "row t={i}, column {}: not a finite number",
                j + 1
            )));
        }
    }
    let mut alarms = Vec::new();
    match det.structure() {
        Structure::PerRow => {
            for (t, r) in rows.iter().enumerate() {
                let d = det.update_rows(std::slice::from_ref(r))?;
                if d.changed {
                    alarms.push(Alarm {
                        t,
                        episode: None,
                        decision: d,
                    });
                }
            }
        }
        Structure::PerEpisode => {
            let label = |i: usize| -> Result<i64> {
                let e = rows[i][0];
                if e.fract() != 0.0 || !(0.0..=9.0e15).contains(&e) {
                    return Err(DetectError::Input(format!(
                        "row t={i}, column 1: episode index {e} is not an integer in 0..=9e15"
                    )));
                }
                Ok(e as i64)
            };
            let mut start = 0;
            let mut previous: Option<i64> = None;
            while start < rows.len() {
                let ep = label(start)?;
                if let Some(p) = previous.filter(|&p| ep <= p) {
                    return Err(DetectError::Input(format!(
                        "row t={start}, column 1: episode index {ep} after episode {p}; the episodes of an input must be in increasing order, each one contiguous"
                    )));
                }
                previous = Some(ep);
                let mut end = start + 1;
                while end < rows.len() && label(end)? == ep {
                    end += 1;
                }
                let block: Vec<Vec<f64>> =
                    rows[start..end].iter().map(|r| r[1..].to_vec()).collect();
                let d = det.update_episode_rows(ep, &block)?;
                if d.changed {
                    alarms.push(Alarm {
                        t: end - 1,
                        episode: Some(ep),
                        decision: d,
                    });
                }
                start = end;
            }
        }
    }
    Ok(alarms)
}

/// Checks that a PerRow detector got exactly one row and returns it.
pub(crate) fn one_row<'a>(id: &str, rows: &'a [Vec<f64>]) -> Result<&'a [f64]> {
    match rows {
        [r] => Ok(r),
        _ => Err(DetectError::Input(format!(
            "detector `{id}` takes one row per update, got {}",
            rows.len()
        ))),
    }
}

/// Checks that a row-vector has exactly one column and returns it.
pub(crate) fn scalar(id: &str, rows: &[Vec<f64>]) -> Result<f64> {
    let r = one_row(id, rows)?;
    match r {
        [x] => Ok(*x),
        _ => Err(DetectError::Input(format!(
            "detector `{id}` takes one column per row, got {}",
            r.len()
        ))),
    }
}
