//! Two-sided self-starting CUSUM (Page 1954; Hawkins 1987): after `warmup`
//! values since the last (re)start, each value is standardised by the mean
//! and sample sd of all values before it since the restart,
//! z = (x − μ̂)/σ̂, then joins them (Welford); g⁺ ← max(0, g⁺ + z − k),
//! g⁻ ← max(0, g⁻ − z − k); alarm when g⁺ > h or g⁻ > h; then the detector
//! starts afresh (a new warm-up). Defaults k = 0.5 (tuned to a 1σ shift),
//! h = 8, warm-up 30. (Freezing μ̂, σ̂ after the warm-up gave two false
//! alarms in 500 stationary values on a test stream: a 30-value estimate is
//! too rough for h = 8.)
//!
//! ```
//! use nsrl_detect::detectors::cusum::CusumConfig;
//! let mut c = CusumConfig::default().build(0).unwrap();
//! let mut alarms = Vec::new();
//! for t in 0..200 {
//!     // ±1 alternating (mean 0, sd 1), then +2 on top from t = 100.
//!     let x = if t % 2 == 0 { 1.0 } else { -1.0 } + if t >= 100 { 2.0 } else { 0.0 };
//!     c.update(x);
//!     if c.drift_detected() {
//!         alarms.push(t);
//!     }
//! }
//! assert_eq!(alarms, vec![105]);
//! ```

use crate::decision::Decision;
use crate::error::{bad, Result};
use crate::limits::{at_most, Limit};
use serde::{Deserialize, Serialize};

/// Configuration of [`Cusum`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CusumConfig {
    /// Values used to estimate the reference mean and sd (≥ 2).
    pub warmup: usize,
    /// Allowance k ≥ 0, in reference sd units.
    pub k: f64,
    /// Decision threshold h > 0, in reference sd units.
    pub h: f64,
}

impl Default for CusumConfig {
    fn default() -> Self {
        Self {
            warmup: 30,
            k: 0.5,
            h: 8.0,
        }
    }
}

impl CusumConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[("warmup", self.warmup, Limit::Window)])?;
        if self.warmup < 2 {
            return Err(bad("warmup", self.warmup, "an integer >= 2"));
        }
        if !(self.k >= 0.0 && self.k.is_finite()) {
            return Err(bad("k", self.k, "a finite number >= 0"));
        }
        if !(self.h > 0.0 && self.h.is_finite()) {
            return Err(bad("h", self.h, "a finite number > 0"));
        }
        Ok(())
    }

    /// Builds the detector (no randomness).
    pub fn build(&self, _seed: u64) -> Result<Cusum> {
        self.check()?;
        Ok(Cusum {
            cfg: self.clone(),
            n: 0,
            mu: 0.0,
            m2: 0.0,
            gp: 0.0,
            gm: 0.0,
            last: Decision::NONE,
        })
    }
}

/// The CUSUM detector.
#[derive(Debug, Clone)]
pub struct Cusum {
    cfg: CusumConfig,
    n: usize,
    mu: f64,
    m2: f64,
    gp: f64,
    gm: f64,
    last: Decision,
}

impl Cusum {
    /// Feeds one value; score = max(g⁺, g⁻).
    pub fn update(&mut self, x: f64) -> Decision {
        if self.last.changed {
            self.reset();
        }
        let mut d = Decision::NONE;
        if self.n >= self.cfg.warmup {
            let sd = (self.m2 / (self.n as f64 - 1.0)).sqrt();
            let z = (x - self.mu) / if sd > 0.0 { sd } else { 1.0 };
            self.gp = (self.gp + z - self.cfg.k).max(0.0);
            self.gm = (self.gm - z - self.cfg.k).max(0.0);
            let s = self.gp.max(self.gm);
            d.score = Some(s);
            d.changed = s > self.cfg.h;
            if d.changed {
                d.extent = Some((self.gp - self.gm).signum() * s);
            }
        }
        self.n += 1;
        let delta = x - self.mu;
        self.mu += delta / self.n as f64;
        self.m2 += delta * (x - self.mu);
        self.last = d;
        d
    }

    /// Forgets everything seen (a new warm-up follows).
    pub fn reset(&mut self) {
        self.n = 0;
        self.mu = 0.0;
        self.m2 = 0.0;
        self.gp = 0.0;
        self.gm = 0.0;
        self.last = Decision::NONE;
    }
}

decision_accessors!(Cusum);

per_row_detector!(Cusum, "cusum", scalar);
