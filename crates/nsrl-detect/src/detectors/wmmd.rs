//! WMMD, the weighted-MMD two-sample test baseline (thesis Tables 4.1, 5.1,
//! ref. \[220\]), over a vector stream: weighted MMD² ([`crate::stats::wmmd`])
//! between the last `window` rows (weights decaying with age by `decay` per
//! row, so the newest rows count most) and the `window` rows before them
//! (uniform weights), a permutation p-value (values permuted, weights kept
//! in place), alarm at p < α; tested every `stride` rows; after an alarm
//! the window restarts. Median-heuristic bandwidth.
//!
//! The definition of the weights in \[220\] could not be checked (the paper
//! was not available); this recency weighting is nsrl's choice. Defaults
//! (w 50, stride 25, decay 0.97, 200 permutations, α 0.01) keep about one
//! false alarm per 2 500 rows of a stationary stream.
//!
//! ```
//! use nsrl_detect::detectors::wmmd::WmmdConfig;
//! let mut det = WmmdConfig::default().build(0).unwrap();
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
use crate::stats::mmd::Bandwidth;
use crate::stats::wmmd::wmmd_test;
use serde::{Deserialize, Serialize};

/// Configuration of [`Wmmd`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WmmdConfig {
    /// Rows per side (≥ 2).
    pub window: usize,
    /// Rows between tests (≥ 1).
    pub stride: usize,
    /// Weight decay per row of age in the recent window, in (0, 1].
    pub decay: f64,
    /// Permutations (≥ 1).
    pub permutations: usize,
    /// Significance level α in (0, 1).
    pub alpha: f64,
}

impl Default for WmmdConfig {
    fn default() -> Self {
        Self {
            window: 50,
            stride: 25,
            decay: 0.97,
            permutations: 200,
            alpha: 0.01,
        }
    }
}

impl WmmdConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[
            ("window", self.window, Limit::TestWindow),
            ("stride", self.stride, Limit::Window),
            ("permutations", self.permutations, Limit::Permutations),
        ])?;
        if !(self.decay > 0.0 && self.decay <= 1.0) {
            return Err(bad("decay", self.decay, "a number in (0, 1]"));
        }
        if self.window < 2 {
            return Err(bad("window", self.window, "an integer >= 2"));
        }
        check_test_options(self.stride, self.permutations, self.alpha)
    }

    /// Builds the detector; `seed` drives the permutations.
    pub fn build(&self, seed: u64) -> Result<Wmmd> {
        self.check()?;
        Ok(Wmmd {
            cfg: self.clone(),
            win: TwoWindow::new(self.window, self.stride, seed),
            last: Decision::NONE,
        })
    }
}

/// The weighted-MMD detector.
#[derive(Debug, Clone)]
pub struct Wmmd {
    cfg: WmmdConfig,
    win: TwoWindow,
    last: Decision,
}

impl Wmmd {
    /// Feeds one point. Score = WMMD².
    pub fn update(&mut self, x: &[f64]) -> Result<Decision> {
        let mut dec = Decision::NONE;
        if let Some((a, b, seed)) = self.win.push("wmmd", x, self.last.changed)? {
            let n = b.len();
            let wb: Vec<f64> = (0..n)
                .map(|i| self.cfg.decay.powi((n - 1 - i) as i32))
                .collect();
            let wa = vec![1.0; a.len()];
            let (t, _) = wmmd_test(
                &a,
                &wa,
                &b,
                &wb,
                Bandwidth::Median,
                self.cfg.permutations,
                seed,
            )?;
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

decision_accessors!(Wmmd);

per_row_detector!(Wmmd, "wmmd", vector);
