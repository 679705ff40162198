//! DARL's policy detector (thesis §3.3.1, Eq. 3.5, 3.9): after each update
//! the weight distance d_c = Π_l (1 + ‖ΔW_l‖₂ / ‖W_l‖₂) over the policy's
//! layers ([`weight_distance`]; W_l the weights before the update, ΔW_l the
//! change the update made). The last S values are kept in a FIFO window; an
//! alarm is raised when the new value lies outside (μ − kσ, μ + kσ) of the
//! S previous values (population σ, the new value excluded; no alarm until
//! the window is full). S per environment (Table 3.6): CartPole 250,
//! LunarLander 300, MiniGrid 1000, ViZDoom 300; k = 3.
//!
//! On an i.i.d. Gaussian stream a 3σ band is left with probability 0.27 %
//! per update, so a long stationary stream does see rare alarms; that is the
//! thesis's rule (findings/darl-cartpole-study.md measures ≈ 50 per CartPole
//! run, d_c being heavy-tailed).
//!
//! ```
//! use nsrl_detect::detectors::policy_distance::PolicyDistanceConfig;
//! let cfg = PolicyDistanceConfig { window: 20, ..Default::default() };
//! let mut det = cfg.build(0).unwrap();
//! let mut alarms = Vec::new();
//! for t in 0..60 {
//!     // A small deterministic wobble, then a jump at t = 40.
//!     let x = 1.01 + 0.001 * ((t * 7 % 5) as f64) + if t >= 40 { 0.05 } else { 0.0 };
//!     det.update(x);
//!     if det.drift_detected() {
//!         alarms.push(t);
//!     }
//! }
//! assert_eq!(alarms, vec![40, 41, 42]);
//! ```

use crate::decision::Decision;
use crate::error::{bad, Result};
use crate::limits::{at_most, Limit};
use crate::stats::sigma::SigmaWindow;
use serde::{Deserialize, Serialize};

/// d_c = Π_l (1 + ‖after_l − before_l‖₂ / ‖before_l‖₂) over layers given as
/// flat weight vectors (a layer with zero weights contributes its change's
/// norm alone, ‖ΔW‖/1).
pub fn weight_distance(before: &[&[f64]], after: &[&[f64]]) -> f64 {
    before
        .iter()
        .zip(after)
        .map(|(b, a)| {
            let nb = b.iter().map(|v| v * v).sum::<f64>().sqrt();
            let nd = b
                .iter()
                .zip(a.iter())
                .map(|(x, y)| (y - x) * (y - x))
                .sum::<f64>()
                .sqrt();
            1.0 + nd / if nb > 0.0 { nb } else { 1.0 }
        })
        .product()
}

/// Configuration of [`PolicyDistance`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicyDistanceConfig {
    /// Window size S (≥ 2); 250 for CartPole.
    pub window: usize,
    /// Band half-width k in σ (> 0).
    pub k: f64,
}

impl Default for PolicyDistanceConfig {
    fn default() -> Self {
        Self {
            window: 250,
            k: 3.0,
        }
    }
}

impl PolicyDistanceConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[("window", self.window, Limit::Window)])?;
        if self.window < 2 {
            return Err(bad("window", self.window, "an integer >= 2"));
        }
        if !(self.k > 0.0 && self.k.is_finite()) {
            return Err(bad("k", self.k, "a finite number > 0"));
        }
        Ok(())
    }

    /// Builds the detector (no randomness).
    pub fn build(&self, _seed: u64) -> Result<PolicyDistance> {
        self.check()?;
        Ok(PolicyDistance {
            window: SigmaWindow::new(self.window, self.k),
            last: Decision::NONE,
        })
    }
}

/// The DARL policy detector over a d_c stream.
#[derive(Debug, Clone)]
pub struct PolicyDistance {
    window: SigmaWindow,
    last: Decision,
}

impl PolicyDistance {
    /// Feeds one d_c value; score = its z-score against the window, extent =
    /// the value itself.
    pub fn update(&mut self, dc: f64) -> Decision {
        let o = self.window.push(dc);
        self.last = Decision {
            changed: o.is_some_and(|o| o.outside),
            p_value: None,
            score: o.map(|o| o.z),
            extent: Some(dc),
        };
        self.last
    }

    /// Forgets everything seen.
    pub fn reset(&mut self) {
        self.window.clear();
        self.last = Decision::NONE;
    }
}

decision_accessors!(PolicyDistance);

per_row_detector!(PolicyDistance, "policy-distance", scalar);
