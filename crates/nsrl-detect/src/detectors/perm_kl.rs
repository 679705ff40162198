//! Permutation-KL (the thesis's "permutation test using KL divergence"
//! baseline, Tables 4.1–4.2): the k-NN estimate of D(recent ‖ reference)
//! ([`crate::stats::knn_kl`]) between the last `window` rows and the
//! `window` before, a permutation p-value, alarm at p < α; tested every
//! `stride` rows; after an alarm the window restarts.
//!
//! The thesis gives no settings; nsrl's defaults (w 50, stride 25, k 1,
//! 200 permutations, α 0.01) keep about one false alarm per 2 500 rows of a
//! stationary stream (α / stride per row).
//!
//! ```
//! use nsrl_detect::detectors::perm_kl::PermKlConfig;
//! let mut det = PermKlConfig::default().build(0).unwrap();
//! let mut alarms = Vec::new();
//! for t in 0..400 {
//!     let u = (t as f64 * 0.618).fract();
//!     det.update(&[if t >= 200 { 2.0 + u } else { u }]).unwrap();
//!     if det.drift_detected() {
//!         alarms.push(t);
//!     }
//! }
//! assert_eq!(alarms, vec![224]);
//! ```

use super::two_window::{check_test_options, TwoWindow};
use crate::decision::Decision;
use crate::error::{bad, Result};
use crate::limits::{at_most, Limit};
use crate::stats::knn_kl::knn_kl_test;
use serde::{Deserialize, Serialize};

/// Configuration of [`PermKl`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PermKlConfig {
    /// Rows per side (> k).
    pub window: usize,
    /// Rows between tests (≥ 1).
    pub stride: usize,
    /// Neighbour k (≥ 1).
    pub k: usize,
    /// Permutations (≥ 1).
    pub permutations: usize,
    /// Significance level α in (0, 1).
    pub alpha: f64,
}

impl Default for PermKlConfig {
    fn default() -> Self {
        Self {
            window: 50,
            stride: 25,
            k: 1,
            permutations: 200,
            alpha: 0.01,
        }
    }
}

impl PermKlConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[
            ("window", self.window, Limit::TestWindow),
            ("k", self.k, Limit::TestWindow),
            ("stride", self.stride, Limit::Window),
            ("permutations", self.permutations, Limit::Permutations),
        ])?;
        if self.k < 1 {
            return Err(bad("k", self.k, "an integer >= 1"));
        }
        if self.window <= self.k {
            return Err(bad("window", self.window, "an integer > k"));
        }
        check_test_options(self.stride, self.permutations, self.alpha)
    }

    /// Builds the detector; `seed` drives the permutations.
    pub fn build(&self, seed: u64) -> Result<PermKl> {
        self.check()?;
        Ok(PermKl {
            cfg: self.clone(),
            win: TwoWindow::new(self.window, self.stride, seed),
            last: Decision::NONE,
        })
    }
}

/// The permutation-KL detector.
#[derive(Debug, Clone)]
pub struct PermKl {
    cfg: PermKlConfig,
    win: TwoWindow,
    last: Decision,
}

impl PermKl {
    /// Feeds one point. Score = D̂(recent ‖ reference).
    pub fn update(&mut self, x: &[f64]) -> Result<Decision> {
        let mut dec = Decision::NONE;
        if let Some((a, b, seed)) = self.win.push("perm-kl", x, self.last.changed)? {
            let t = knn_kl_test(&b, &a, self.cfg.k, self.cfg.permutations, seed, None)?;
            dec = Decision::from_test(&t, self.cfg.alpha);
        }
        self.last = dec;
        Ok(dec)
    }

    /// Forgets everything seen.
    pub fn reset(&mut self) {
        self.win.reset();
        self.last = Decision::NONE;
    }
}

decision_accessors!(PermKl);

per_row_detector!(PermKl, "perm-kl", vector);
