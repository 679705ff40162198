//! ODCP, the online parametric Dirichlet change-point baseline
//! (Prabuchandran et al.; Padakandla et al. 2020; SOURCES.md): each row is
//! mapped to a composition by the inverse additive-log-ratio transform, the
//! Dirichlet likelihood-ratio statistic Z* is maximised over the split point
//! of the current window ([`crate::stats::dirichlet`]), and its p-value comes
//! from `permutations` random orderings of the window; change at p < α.
//! The window grows from `min_window` (L0 = 30) by `step` (9) rows per test,
//! up to `max_window` (then it slides); after a change the window restarts
//! empty (keeping the rows after the estimated split re-tests pre-change
//! rows when the split estimate is a few rows early, which raised a second,
//! false alarm on the doc example's stream).
//!
//! The third-party implementation uses 1000 permutations and α = 0.05; the
//! defaults here are 199 permutations, to bound the cost per test (the
//! smallest p-value is 1/200, below α), and
//! α = 0.01, because the window is tested every 9 rows (α 0.05 gave 4 false
//! alarms on a stationary stream of 600 rows, `tests/streams.rs`) (≈ splits × permutations Dirichlet
//! fits). `jitter` > 0 adds seeded N(0, jitter²) noise to each value before
//! the transform (TCPDBench uses 0.1 against ties); the default 0 keeps the
//! data as given.
//!
//! ```
//! use nsrl_detect::detectors::odcp::OdcpConfig;
//! let mut det = OdcpConfig::default().build(0).unwrap();
//! let mut alarms = Vec::new();
//! for t in 0..200 {
//!     let u = (t as f64 * 0.618).fract();
//!     let v = (t as f64 * 0.414).fract();
//!     let shift = if t >= 100 { 2.0 } else { 0.0 };
//!     det.update(&[u + shift, v]).unwrap();
//!     if det.drift_detected() {
//!         alarms.push(t);
//!     }
//! }
//! assert_eq!(alarms, vec![101]);
//! ```

use crate::decision::Decision;
use crate::error::{bad, DetectError, Result};
use crate::limits::{at_most, Limit};
use crate::stats::dirichlet::{change_statistic, inverse_alr};
use crate::util::rng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Configuration of [`Odcp`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdcpConfig {
    /// First window length L0 (≥ 2·min_seg).
    pub min_window: usize,
    /// Rows added between tests (≥ 1).
    pub step: usize,
    /// Largest window (≥ min_window); then the window slides.
    pub max_window: usize,
    /// Smallest segment on each side of a split (≥ 2).
    pub min_seg: usize,
    /// Permutations (≥ 1).
    pub permutations: usize,
    /// Significance level α in (0, 1).
    pub alpha: f64,
    /// Standard deviation of the seeded jitter (≥ 0).
    pub jitter: f64,
}

impl Default for OdcpConfig {
    fn default() -> Self {
        Self {
            min_window: 30,
            step: 9,
            max_window: 120,
            min_seg: 5,
            permutations: 199,
            alpha: 0.01,
            jitter: 0.0,
        }
    }
}

impl OdcpConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[
            ("min_seg", self.min_seg, Limit::TestWindow),
            ("min_window", self.min_window, Limit::TestWindow),
            ("step", self.step, Limit::Window),
            ("max_window", self.max_window, Limit::TestWindow),
            ("permutations", self.permutations, Limit::Permutations),
        ])?;
        if self.min_seg < 2 {
            return Err(bad("min_seg", self.min_seg, "an integer >= 2"));
        }
        if self.min_window < 2 * self.min_seg {
            return Err(bad(
                "min_window",
                self.min_window,
                "an integer >= 2·min_seg",
            ));
        }
        if self.step < 1 {
            return Err(bad("step", self.step, "an integer >= 1"));
        }
        if self.max_window < self.min_window {
            return Err(bad(
                "max_window",
                self.max_window,
                "an integer >= min_window",
            ));
        }
        if self.permutations < 1 {
            return Err(bad("permutations", self.permutations, "an integer >= 1"));
        }
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(bad("alpha", self.alpha, "a number in (0, 1)"));
        }
        if !(self.jitter >= 0.0 && self.jitter.is_finite()) {
            return Err(bad("jitter", self.jitter, "a finite number >= 0"));
        }
        Ok(())
    }

    /// Builds the detector; `seed` drives the permutations and jitter.
    pub fn build(&self, seed: u64) -> Result<Odcp> {
        self.check()?;
        Ok(Odcp {
            cfg: self.clone(),
            rng: rng(seed),
            seed,
            window: Vec::new(),
            since: 0,
            dim: None,
            last: Decision::NONE,
        })
    }
}

/// The ODCP detector.
#[derive(Debug, Clone)]
pub struct Odcp {
    cfg: OdcpConfig,
    rng: ChaCha8Rng,
    seed: u64,
    window: Vec<Vec<f64>>,
    since: usize,
    dim: Option<usize>,
    last: Decision,
}

impl Odcp {
    /// Feeds one point (a row of R^d). Score = Z*; extent = the number of
    /// rows since the estimated split (on a change).
    pub fn update(&mut self, x: &[f64]) -> Result<Decision> {
        let d = *self.dim.get_or_insert(x.len());
        if x.len() != d || d == 0 || x.iter().any(|v| !v.is_finite()) {
            return Err(DetectError::Input(format!(
                "odcp: a point of {d} finite values was expected"
            )));
        }
        let mut v = x.to_vec();
        if self.cfg.jitter > 0.0 {
            let n =
                Normal::new(0.0, self.cfg.jitter).map_err(|e| DetectError::Input(e.to_string()))?;
            for a in v.iter_mut() {
                *a += n.sample(&mut self.rng);
            }
        }
        self.window.push(inverse_alr(&v));
        self.since += 1;
        if self.window.len() > self.cfg.max_window {
            self.window.remove(0);
        }
        let n = self.window.len();
        let due =
            n >= self.cfg.min_window && (n == self.cfg.min_window || self.since >= self.cfg.step);
        let mut dec = Decision::NONE;
        if due {
            self.since = 0;
            let order: Vec<usize> = (0..n).collect();
            let (z, split) = change_statistic(&self.window, &order, self.cfg.min_seg);
            let mut perm = order.clone();
            let mut exceed = 0;
            for _ in 0..self.cfg.permutations {
                perm.shuffle(&mut self.rng);
                let (zb, _) = change_statistic(&self.window, &perm, self.cfg.min_seg);
                if zb >= z - 1e-12 * z.abs() {
                    exceed += 1;
                }
            }
            let p = (1 + exceed) as f64 / (1 + self.cfg.permutations) as f64;
            dec = Decision {
                changed: p < self.cfg.alpha,
                p_value: Some(p),
                score: Some(z),
                extent: None,
            };
            if dec.changed {
                dec.extent = Some((n - split) as f64);
                self.window.clear();
            }
        }
        self.last = dec;
        Ok(dec)
    }

    /// Forgets everything seen (the random stream restarts from the seed).
    pub fn reset(&mut self) {
        self.window.clear();
        self.since = 0;
        self.dim = None;
        self.rng = rng(self.seed);
        self.last = Decision::NONE;
    }
}

decision_accessors!(Odcp);

per_row_detector!(Odcp, "odcp", vector);
