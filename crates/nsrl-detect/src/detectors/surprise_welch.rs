//! The statistical part of FDA's surprise detector (thesis Eq. 5.10–5.11,
//! SPEC §3): Welch's t-test between the surprise samples S_t of this update
//! and S_{t−1} of the previous one; alarm at p < α; extent
//! δ = |1 / (S̄_t − S̄_{t−1})|. (The surprise itself, from DNN2GP, is computed
//! by the learner.)
//!
//! Rows: `update, S` (one surprise sample per row; all rows with the same
//! first column form one update). Several value columns are pooled.
//!
//! ```
//! use nsrl_detect::detectors::surprise_welch::SurpriseWelchConfig;
//! let mut det = SurpriseWelchConfig::default().build(0).unwrap();
//! let mut alarms = Vec::new();
//! for u in 0..8 {
//!     let level = if u >= 5 { 1.0 } else { 0.0 };
//!     let s: Vec<f64> = (0..32).map(|i| level + ((u * 32 + i) as f64 * 0.618).fract()).collect();
//!     det.update(&s).unwrap();
//!     if det.drift_detected() {
//!         alarms.push(u);
//!     }
//! }
//! assert_eq!(alarms, vec![5]);
//! ```

use crate::decision::Decision;
use crate::error::{bad, Result};
use crate::stats::welch::welch;
use serde::{Deserialize, Serialize};

/// Configuration of [`SurpriseWelch`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SurpriseWelchConfig {
    /// Significance level α in (0, 1).
    pub alpha: f64,
}

impl Default for SurpriseWelchConfig {
    fn default() -> Self {
        Self { alpha: 0.05 }
    }
}

impl SurpriseWelchConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(bad("alpha", self.alpha, "a number in (0, 1)"));
        }
        Ok(())
    }

    /// Builds the detector (no randomness).
    pub fn build(&self, _seed: u64) -> Result<SurpriseWelch> {
        self.check()?;
        Ok(SurpriseWelch {
            cfg: self.clone(),
            prev: None,
            last: Decision::NONE,
        })
    }
}

/// The FDA surprise detector (Welch part).
#[derive(Debug, Clone)]
pub struct SurpriseWelch {
    cfg: SurpriseWelchConfig,
    prev: Option<Vec<f64>>,
    last: Decision,
}

impl SurpriseWelch {
    /// Feeds one update's surprise samples (≥ 2 values). Score = Welch's t.
    pub fn update(&mut self, surprise: &[f64]) -> Result<Decision> {
        let mut dec = Decision::NONE;
        if let Some(prev) = &self.prev {
            let r = welch(surprise, prev)?;
            let diff = crate::util::mean(surprise) - crate::util::mean(prev);
            dec = Decision {
                changed: r.p_value < self.cfg.alpha,
                p_value: Some(r.p_value),
                score: Some(r.statistic),
                extent: Some(if diff == 0.0 {
                    f64::INFINITY
                } else {
                    (1.0 / diff).abs()
                }),
            };
        } else if surprise.len() < 2 {
            return Err(crate::error::DetectError::Input(
                "surprise-welch: an update needs at least 2 surprise samples".into(),
            ));
        }
        self.prev = Some(surprise.to_vec());
        self.last = dec;
        Ok(dec)
    }

    /// Forgets everything seen.
    pub fn reset(&mut self) {
        self.prev = None;
        self.last = Decision::NONE;
    }
}

decision_accessors!(SurpriseWelch);

per_episode_detector!(SurpriseWelch, "surprise-welch", |this, rows| {
    let v: Vec<f64> = rows.iter().flatten().copied().collect();
    this.update(&v)
});
