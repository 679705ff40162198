//! CRL-Unsup's change trigger (Lomonaco et al., `vlomonaco/crlmaze`;
//! SOURCES.md): moving averages of the per-update reward over the last
//! `short` (6) and `long` (50) values; a change when short − long <
//! `threshold` (the authors' code uses this difference; the thesis's Ch. 3
//! calls it a ratio). No decision until `long` values were seen; after a
//! trigger both averages restart.
//!
//! The authors' thresholds are in raw reward units (−80 light, −50 texture,
//! −100 all); nsrl's default −1.5 is for a standardised stream (the
//! difference has sd ≈ 0.38 there, so −1.5 is ≈ 4 sd).
//!
//! ```
//! use nsrl_detect::detectors::crl_unsup::CrlUnsupConfig;
//! let mut d = CrlUnsupConfig::default().build(0).unwrap();
//! let mut alarms = Vec::new();
//! for t in 0..200 {
//!     let x = if t % 2 == 0 { 0.5 } else { -0.5 } - if t >= 100 { 2.0 } else { 0.0 };
//!     d.update(x);
//!     if d.drift_detected() {
//!         alarms.push(t);
//!     }
//! }
//! assert_eq!(alarms, vec![105]);
//! ```

use crate::decision::Decision;
use crate::error::{bad, Result};
use crate::limits::{at_most, Limit};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Configuration of [`CrlUnsup`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CrlUnsupConfig {
    /// Short moving-average length (≥ 1, < long).
    pub short: usize,
    /// Long moving-average length.
    pub long: usize,
    /// Trigger when short − long is below this (a finite number).
    pub threshold: f64,
}

impl Default for CrlUnsupConfig {
    fn default() -> Self {
        Self {
            short: 6,
            long: 50,
            threshold: -1.5,
        }
    }
}

impl CrlUnsupConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[
            ("short", self.short, Limit::Window),
            ("long", self.long, Limit::Window),
        ])?;
        if self.short < 1 {
            return Err(bad("short", self.short, "an integer >= 1 and < long"));
        }
        if self.long <= self.short {
            return Err(bad("long", self.long, "an integer > short"));
        }
        if !self.threshold.is_finite() {
            return Err(bad("threshold", self.threshold, "a finite number"));
        }
        Ok(())
    }

    /// Builds the detector (no randomness).
    pub fn build(&self, _seed: u64) -> Result<CrlUnsup> {
        self.check()?;
        Ok(CrlUnsup {
            cfg: self.clone(),
            values: VecDeque::new(),
            last: Decision::NONE,
        })
    }
}

/// The CRL-Unsup detector.
#[derive(Debug, Clone)]
pub struct CrlUnsup {
    cfg: CrlUnsupConfig,
    values: VecDeque<f64>,
    last: Decision,
}

impl CrlUnsup {
    /// Feeds one reward; score = short − long.
    pub fn update(&mut self, reward: f64) -> Decision {
        if self.last.changed {
            self.values.clear();
        }
        self.values.push_back(reward);
        if self.values.len() > self.cfg.long {
            self.values.pop_front();
        }
        let mut d = Decision::NONE;
        if self.values.len() == self.cfg.long {
            let long = self.values.iter().sum::<f64>() / self.cfg.long as f64;
            let short =
                self.values.iter().rev().take(self.cfg.short).sum::<f64>() / self.cfg.short as f64;
            let diff = short - long;
            d.score = Some(diff);
            d.changed = diff < self.cfg.threshold;
            d.extent = Some(diff.abs());
        }
        self.last = d;
        d
    }

    /// Forgets everything seen.
    pub fn reset(&mut self) {
        self.values.clear();
        self.last = Decision::NONE;
    }
}

decision_accessors!(CrlUnsup);

per_row_detector!(CrlUnsup, "crl-unsup", scalar);
