//! `nsrl._nsrl.Detector`: any detector of `nsrl detect --list`, built by
//! id from a dict of options through nsrl-detect's registry (the same
//! parsing and messages as `nsrl detect --set`), fed one update at a time
//! (river-style) or a whole array at once (as `nsrl detect --input`).

use std::sync::Mutex;

use numpy::prelude::*;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyInt};
use serde_json::{Map, Value};

use nsrl_detect::registry::{build_detector, list_detectors};
use nsrl_detect::{run_rows, Decision, Detector, Structure};

use crate::array::{check_finite, rows};
use crate::convert::{dict_to_map, value_error};

/// One alarm of a batch run: row index, episode label (episode-structured
/// detectors), p-value, score, extent.
type AlarmTuple = (usize, Option<i64>, Option<f64>, Option<f64>, Option<f64>);

/// A change detector (any id of `nsrl detect --list`).
///
/// Per-row detectors take one number (or one 1-D row) per `update`;
/// per-episode detectors take one episode's rows (a 2-D array without the
/// episode column). `run` feeds a whole array as `nsrl detect` reads a CSV
/// file (with the episode column first for per-episode detectors) and
/// returns the alarms. State carries over between calls.
#[pyclass(name = "Detector", module = "nsrl._nsrl", subclass)]
pub struct PyDetector {
    det: Mutex<Box<dyn Detector>>,
    id: &'static str,
    structure: Structure,
    /// Data columns per row (episode column excluded): the detector's, or
    /// fixed by the first update.
    width: Option<usize>,
    options: Map<String, Value>,
    seed: u64,
    updates: u64,
    last_episode: Option<i64>,
    /// Reused one-row buffer of scalar updates.
    row: Vec<Vec<f64>>,
}

impl PyDetector {
    fn det(&mut self) -> &mut Box<dyn Detector> {
        // Never locked: `&mut self` is exclusive already (the Mutex only
        // makes the class `Sync`, as PyO3 requires).
        self.det.get_mut().unwrap_or_else(|e| e.into_inner())
    }

    fn check_width(&mut self, cols: usize) -> PyResult<()> {
        match self.width {
            Some(w) if w != cols => Err(PyValueError::new_err(format!(
                "bad input: rows have {cols} columns; detector `{}` expects {w}",
                self.id
            ))),
            Some(_) => Ok(()),
            None => {
                self.width = Some(cols);
                Ok(())
            }
        }
    }

    fn decide(&mut self, d: Decision) -> bool {
        self.updates += 1;
        d.changed
    }

    fn update_scalar(&mut self, x: f64) -> PyResult<bool> {
        if self.structure == Structure::PerEpisode {
            return self.update_episode(vec![vec![x]], None);
        }
        if !x.is_finite() {
            return Err(PyValueError::new_err(format!(
                "bad input: row t={}, column 1: not a finite number",
                self.updates
            )));
        }
        self.check_width(1)?;
        self.row[0].clear();
        self.row[0].push(x);
        let row = std::mem::take(&mut self.row);
        let r = self.det().update_rows(&row);
        self.row = row;
        let d = r.map_err(value_error)?;
        Ok(self.decide(d))
    }

    fn update_episode(&mut self, rows: Vec<Vec<f64>>, episode: Option<i64>) -> PyResult<bool> {
        if rows.is_empty() {
            return Err(PyValueError::new_err(format!(
                "bad input: detector `{}` needs at least one row per episode",
                self.id
            )));
        }
        let ep = episode.unwrap_or_else(|| self.last_episode.map_or(0, |p| p + 1));
        if let Some(p) = self.last_episode.filter(|&p| ep <= p) {
            return Err(PyValueError::new_err(format!(
                "bad input: episode index {ep} after episode {p}; episodes must come in increasing order"
            )));
        }
        if ep < 0 {
            return Err(PyValueError::new_err(format!(
                "bad input: episode index {ep} is not an integer in 0..=9e15"
            )));
        }
        self.check_width(rows[0].len())?;
        for r in &rows {
            self.check_width(r.len())?;
        }
        check_finite("episode", &rows)?;
        let d = self
            .det()
            .update_episode_rows(ep, &rows)
            .map_err(value_error)?;
        self.last_episode = Some(ep);
        Ok(self.decide(d))
    }

    /// `run_rows` for a per-row detector without building a `Vec` per row:
    /// the same checks and messages (every row is checked before the first
    /// update), then one update per row through a reused buffer.
    fn run_per_row(&mut self, x: &Bound<'_, PyAny>) -> PyResult<Vec<AlarmTuple>> {
        let v = crate::array::view("x", x, 2)?;
        let a = v.as_array();
        let (n, cols) = match a.shape() {
            [n] => (*n, 1),
            [n, c] => (*n, *c),
            _ => unreachable!("view checks the dimensions"),
        };
        if n == 0 {
            return Err(value_error("bad input: empty input: no rows"));
        }
        if cols == 0 {
            return Err(value_error(format!(
                "bad input: row 0 has 0 columns; detector `{}` needs an episode column and at least one data column",
                self.id
            )));
        }
        if let Some(w) = self.width.filter(|&w| w != cols) {
            return Err(value_error(format!(
                "bad input: rows have {cols} columns; detector `{}` expects {w}",
                self.id
            )));
        }
        // Zero-copy for a C-contiguous float64 array.
        let owned: Vec<f64>;
        let flat: &[f64] = match a.as_slice() {
            Some(s) => s,
            None => {
                owned = a.iter().copied().collect();
                &owned
            }
        };
        if let Some(i) = flat.iter().position(|v| !v.is_finite()) {
            return Err(value_error(format!(
                "bad input: row t={}, column {}: not a finite number",
                i / cols,
                i % cols + 1
            )));
        }
        self.width = Some(cols);
        let mut row = vec![Vec::with_capacity(cols)];
        let mut alarms = Vec::new();
        for (t, r) in flat.chunks_exact(cols).enumerate() {
            row[0].clear();
            row[0].extend_from_slice(r);
            let d = self.det().update_rows(&row).map_err(value_error)?;
            self.updates += 1;
            if d.changed {
                alarms.push((t, None, d.p_value, d.score, d.extent));
            }
        }
        Ok(alarms)
    }

    fn run_inner(&mut self, x: &Bound<'_, PyAny>) -> PyResult<Vec<AlarmTuple>> {
        if self.structure == Structure::PerRow {
            return self.run_per_row(x);
        }
        let extra = usize::from(self.structure == Structure::PerEpisode);
        let data = rows("x", x, false)?;
        if data.is_empty() {
            return Err(value_error("bad input: empty input: no rows"));
        }
        let cols = data[0].len();
        if cols > extra {
            if let Some(w) = self.width.filter(|&w| w != cols - extra) {
                return Err(PyValueError::new_err(format!(
                    "bad input: rows have {cols} columns; detector `{}` expects {}{}",
                    self.id,
                    w + extra,
                    if extra == 1 {
                        " (episode column included)"
                    } else {
                        ""
                    }
                )));
            }
        }
        if let (Some(p), true) = (self.last_episode, extra == 1) {
            let e = data[0][0];
            if e.is_finite() && e <= p as f64 {
                return Err(PyValueError::new_err(format!(
                    "bad input: row t=0, column 1: episode index {e} after episode {p}; the episodes of an input must be in increasing order, each one contiguous"
                )));
            }
        }
        let alarms = run_rows(self.det().as_mut(), &data).map_err(value_error)?;
        if cols > extra {
            self.width = Some(cols - extra);
        }
        if extra == 1 {
            let mut n = 0;
            let mut prev = None;
            for r in &data {
                if prev != Some(r[0]) {
                    n += 1;
                    prev = Some(r[0]);
                }
            }
            self.updates += n;
            self.last_episode = prev.map(|e| e as i64);
        } else {
            self.updates += data.len() as u64;
        }
        Ok(alarms
            .iter()
            .map(|a| {
                let d = a.decision;
                (a.t, a.episode, d.p_value, d.score, d.extent)
            })
            .collect())
    }
}

#[pymethods]
impl PyDetector {
    /// Builds detector `id` with `options` (a dict; missing ones take their
    /// defaults) and `seed`. Unknown ids and options, wrong types and
    /// out-of-range values raise `ValueError` with `nsrl detect`'s message.
    #[new]
    #[pyo3(signature = (id, options=None, seed=0))]
    fn new(id: &str, options: Option<&Bound<'_, PyDict>>, seed: u64) -> PyResult<Self> {
        let options = match options {
            Some(d) => dict_to_map(id, d)?,
            None => Map::new(),
        };
        let det = build_detector(id, &options, seed).map_err(value_error)?;
        Ok(PyDetector {
            id: det.id(),
            structure: det.structure(),
            width: det.width(),
            det: Mutex::new(det),
            options,
            seed,
            updates: 0,
            last_episode: None,
            row: vec![Vec::with_capacity(1)],
        })
    }

    /// Feeds one update; returns whether a change is declared at it.
    ///
    /// Per-row detectors: a number or a 1-D row. Per-episode detectors: one
    /// episode's rows (2-D, without the episode column; 1-D is one column),
    /// labelled `episode` (default: the previous label + 1, from 0).
    #[pyo3(signature = (x, episode=None))]
    fn update(&mut self, x: &Bound<'_, PyAny>, episode: Option<i64>) -> PyResult<bool> {
        if let Ok(f) = x.cast::<PyFloat>() {
            if episode.is_none() {
                return self.update_scalar(f.value());
            }
        }
        if x.is_instance_of::<PyInt>() && episode.is_none() {
            return self.update_scalar(x.extract::<f64>()?);
        }
        // NumPy scalars (np.float32(1.0), np.int64(3)) and 0-d arrays.
        let arr = crate::array::float_array("x", x)?;
        if arr.ndim() == 0 && episode.is_none() {
            let v = arr
                .try_readonly()
                .map_err(value_error)?
                .as_array()
                .iter()
                .copied()
                .next()
                .unwrap_or(f64::NAN);
            return self.update_scalar(v);
        }
        let x = arr.as_any();
        match self.structure {
            Structure::PerRow => {
                if episode.is_some() {
                    return Err(PyValueError::new_err(format!(
                        "detector `{}` takes one row per update: `episode` is for per-episode detectors",
                        self.id
                    )));
                }
                let r = rows("x", x, false)?;
                let is_row = crate::array::view("x", x, 2)?.as_array().ndim() == 1;
                if !is_row && r.len() != 1 {
                    return Err(PyValueError::new_err(format!(
                        "bad input: detector `{}` takes one row per update, got {}",
                        self.id,
                        r.len()
                    )));
                }
                let row: Vec<f64> = if is_row {
                    r.into_iter().flatten().collect()
                } else {
                    r.into_iter().next().unwrap_or_default()
                };
                if let Some(j) = row.iter().position(|v| !v.is_finite()) {
                    return Err(PyValueError::new_err(format!(
                        "bad input: row t={}, column {}: not a finite number",
                        self.updates,
                        j + 1
                    )));
                }
                self.check_width(row.len())?;
                let d = self
                    .det()
                    .update_rows(std::slice::from_ref(&row))
                    .map_err(value_error)?;
                Ok(self.decide(d))
            }
            Structure::PerEpisode => {
                let r = rows("episode", x, false)?;
                self.update_episode(r, episode)
            }
        }
    }

    /// Runs the detector over `x` as `nsrl detect` runs it over a CSV file
    /// (per-row detectors: 1-D, or 2-D with one row per update; per-episode
    /// detectors: 2-D with the episode index in column 0) and returns the
    /// alarms as tuples `(t, episode, p_value, score, extent)`.
    fn run_alarms(&mut self, x: &Bound<'_, PyAny>) -> PyResult<Vec<AlarmTuple>> {
        self.run_inner(x)
    }

    /// Like `run_alarms`, returning only the alarm times as an int64 array:
    /// row indices for per-row detectors, episode labels for per-episode
    /// ones (`nsrl detect`'s `alarm_times`).
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let a = self.run_inner(x)?;
        let times: Vec<i64> = a.iter().map(|(t, e, ..)| e.unwrap_or(*t as i64)).collect();
        Ok(PyArray1::from_vec(py, times))
    }

    /// Whether the last update declared a change.
    #[getter]
    fn drift_detected(&self) -> bool {
        self.det.lock().map(|d| d.drift_detected()).unwrap_or(false)
    }

    /// The p-value of the last update's test (None when it has none).
    #[getter]
    fn p_value(&self) -> Option<f64> {
        self.last().p_value
    }

    /// The detector's score (statistic) at the last update.
    #[getter]
    fn score(&self) -> Option<f64> {
        self.last().score
    }

    /// How big the last change looks (detector-specific).
    #[getter]
    fn extent(&self) -> Option<f64> {
        self.last().extent
    }

    /// The command-line id.
    #[getter]
    fn id(&self) -> &'static str {
        self.id
    }

    /// `"per-row"` or `"per-episode"`: what one update is.
    #[getter]
    fn structure(&self) -> &'static str {
        match self.structure {
            Structure::PerRow => "per-row",
            Structure::PerEpisode => "per-episode",
        }
    }

    /// Data columns per row (None until the first update where any width is
    /// accepted).
    #[getter]
    fn width(&self) -> Option<usize> {
        self.width
    }

    /// Updates seen so far (rows, or episodes).
    #[getter]
    fn n_updates(&self) -> u64 {
        self.updates
    }

    /// The seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// The options given (not the defaults), as JSON text.
    #[getter]
    fn options_json(&self) -> String {
        Value::Object(self.options.clone()).to_string()
    }

    /// Forgets everything seen (keeps the options).
    fn reset(&mut self) {
        self.det().reset();
        self.updates = 0;
        self.last_episode = None;
        if self.det().width().is_none() {
            self.width = None;
        }
    }
}

impl PyDetector {
    fn last(&self) -> Decision {
        self.det
            .lock()
            .map(|d| d.last_decision())
            .unwrap_or_default()
    }
}

/// Every detector as JSON text: a list of `{id, summary, rows, structure,
/// defaults}` (`nsrl detect --list`).
#[pyfunction]
fn list_detectors_json() -> String {
    serde_json::to_string(&list_detectors()).unwrap_or_else(|_| "[]".into())
}

/// Adds this module's items to `m`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDetector>()?;
    m.add_function(wrap_pyfunction!(list_detectors_json, m)?)?;
    Ok(())
}
