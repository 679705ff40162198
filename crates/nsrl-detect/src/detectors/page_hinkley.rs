//! Page-Hinkley test with river's semantics (`river.drift.PageHinkley`,
//! river 0.27): running mean x̄; cumulative sums
//! U ← αU + (x − x̄ − δ), L ← αL + (x − x̄ + δ); drift when
//! U − min U > λ (increase) or max L − L > λ (decrease) once
//! `min_instances` values were seen; the detector resets itself at the next
//! update after a drift.
//!
//! [`PageHinkleyConfig::river`] gives river's defaults (min_instances 30,
//! δ 0.005, λ 50, α 1 − 1e-4, mode both), with which the alarm indices
//! agree with river 0.27 on committed streams
//! (`tests/data/river_streams.json`). Those defaults are not quiet on a
//! standardised stream: on N(0, 1) noise river's detector alarms after
//! about 900 values (the `gauss-shift` stream there alarms at 924 of a
//! stationary stretch of 1500), because with δ ≪ σ the sums wander like a
//! random walk. nsrl's defaults are for a standardised stream: δ 0.5 (half
//! a 1σ shift, Page's classical allowance) and λ 10.
//!
//! ```
//! use nsrl_detect::detectors::page_hinkley::PageHinkleyConfig;
//! let mut ph = PageHinkleyConfig::default().build(0).unwrap();
//! let mut alarms = Vec::new();
//! for t in 0..300 {
//!     ph.update(if t < 150 { 0.0 } else { 4.0 });
//!     if ph.drift_detected() {
//!         alarms.push(t);
//!     }
//! }
//! assert_eq!(alarms, vec![152]); // 3 steps of deviation ≈ 4 − δ reach λ = 10
//! ```

use crate::decision::Decision;
use crate::error::{bad, Result};
use crate::limits::{at_most, Limit};
use serde::{Deserialize, Serialize};

/// Which direction of change to detect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Increases of the mean.
    Up,
    /// Decreases of the mean.
    Down,
    /// Both.
    Both,
}

/// Configuration of [`PageHinkley`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PageHinkleyConfig {
    /// Values needed before any decision (≥ 1).
    pub min_instances: usize,
    /// Magnitude of changes tolerated, δ ≥ 0.
    pub delta: f64,
    /// Detection threshold λ > 0.
    pub threshold: f64,
    /// Forgetting factor α in (0, 1].
    pub alpha: f64,
    /// `up`, `down` or `both`.
    pub mode: Mode,
}

impl Default for PageHinkleyConfig {
    fn default() -> Self {
        Self {
            min_instances: 30,
            delta: 0.5,
            threshold: 10.0,
            alpha: 1.0 - 0.0001,
            mode: Mode::Both,
        }
    }
}

impl PageHinkleyConfig {
    /// river's defaults: min_instances 30, δ 0.005, λ 50, α 1 − 1e-4, both.
    pub fn river() -> Self {
        Self {
            delta: 0.005,
            threshold: 50.0,
            ..Self::default()
        }
    }

    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[("min_instances", self.min_instances, Limit::Window)])?;
        if self.min_instances < 1 {
            return Err(bad("min_instances", self.min_instances, "an integer >= 1"));
        }
        if !(self.delta >= 0.0 && self.delta.is_finite()) {
            return Err(bad("delta", self.delta, "a finite number >= 0"));
        }
        if !(self.threshold > 0.0 && self.threshold.is_finite()) {
            return Err(bad("threshold", self.threshold, "a finite number > 0"));
        }
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(bad("alpha", self.alpha, "a number in (0, 1]"));
        }
        Ok(())
    }

    /// Builds the detector (the seed is unused: no randomness).
    pub fn build(&self, _seed: u64) -> Result<PageHinkley> {
        self.check()?;
        let mut d = PageHinkley {
            cfg: self.clone(),
            n: 0,
            mean: 0.0,
            sum_inc: 0.0,
            sum_dec: 0.0,
            min_inc: f64::INFINITY,
            max_dec: f64::NEG_INFINITY,
            last: Decision::NONE,
        };
        d.reset();
        Ok(d)
    }
}

/// The Page-Hinkley detector.
#[derive(Debug, Clone)]
pub struct PageHinkley {
    cfg: PageHinkleyConfig,
    n: usize,
    mean: f64,
    sum_inc: f64,
    sum_dec: f64,
    min_inc: f64,
    max_dec: f64,
    last: Decision,
}

impl PageHinkley {
    /// Feeds one value. The score is the larger of the two test statistics.
    pub fn update(&mut self, x: f64) -> Decision {
        if self.last.changed {
            self.reset();
        }
        self.n += 1;
        self.mean += (x - self.mean) / self.n as f64;
        let dev = x - self.mean;
        let a = self.cfg.alpha;
        self.sum_inc = a * self.sum_inc + dev - self.cfg.delta;
        self.sum_dec = a * self.sum_dec + dev + self.cfg.delta;
        self.min_inc = self.min_inc.min(self.sum_inc);
        self.max_dec = self.max_dec.max(self.sum_dec);
        let mut d = Decision::NONE;
        if self.n >= self.cfg.min_instances {
            let inc = self.sum_inc - self.min_inc;
            let dec = self.max_dec - self.sum_dec;
            let (ti, td) = (inc > self.cfg.threshold, dec > self.cfg.threshold);
            d.changed = match self.cfg.mode {
                Mode::Up => ti,
                Mode::Down => td,
                Mode::Both => ti || td,
            };
            d.score = Some(match self.cfg.mode {
                Mode::Up => inc,
                Mode::Down => dec,
                Mode::Both => inc.max(dec),
            });
        }
        self.last = d;
        d
    }

    /// Forgets everything seen.
    pub fn reset(&mut self) {
        self.n = 0;
        self.mean = 0.0;
        self.sum_inc = 0.0;
        self.sum_dec = 0.0;
        self.min_inc = f64::INFINITY;
        self.max_dec = f64::NEG_INFINITY;
        self.last = Decision::NONE;
    }
}

decision_accessors!(PageHinkley);

per_row_detector!(PageHinkley, "page-hinkley", scalar);
