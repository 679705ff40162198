//! The run-length detector over BOCPD (LLCD, thesis Alg. 6, Eq. 6.7–6.10;
//! SPEC §3), fed one vector per step (LLCD: the world model's latent state
//! posterior means).
//!
//! Two decision rules on the MAP run length r_t of [`Bocpd`]:
//!
//! * `map-drop` (default): alarm when r_t < r_{t−1} − `min_drop`, i.e. the
//!   posterior moves its mode to a change at least `min_drop` steps more
//!   recent than it believed before: the classical BOCPD reading
//!   (Adams & MacKay 2007), which is what works on an i.i.d. standardised
//!   stream. Defaults λ = 1000, `min_drop` = 20: on N(0, 1) noise (20 seeds
//!   × 500 steps, dimension 1/2/5) 2/5/1 false alarms in all, and a 1.5σ
//!   mean shift caught in every run within 2–8 steps on average (λ = 250
//!   gave 11/11/5 false alarms).
//! * `window-max` (Alg. 6 as SPEC states it): the stream is cut into
//!   detection windows of `window` steps, BOCPD restarting at each window's
//!   start (Alg. 6 line 1); at a window's end, alarm when its maximum MAP run
//!   length exceeds mean + 3·std (population) of the previous windows'
//!   maxima, with at least 3 previous windows. This rule reacts to *growth*
//!   of the run length (LLCD's observation that latent states after a change
//!   look random and i.i.d.); on an i.i.d. stream the maxima all equal
//!   `window` and it never fires. Nor did it fire on any synthetic stream
//!   tried (periodic outliers of +20 or +1000, a staircase, an AR(1) drifting
//!   mean with tight noise, each followed by i.i.d. N(0, 1)): with one
//!   Normal–Gamma run the MAP returns to the long run within a few steps,
//!   so every window's maximum stays at `window`. It is kept as the
//!   faithful LLCD rule; its use is on world-model latents.
//!
//! The predictive distribution p(x_{t+1} | x_{1:t}) (for the LLCD adapter)
//! is [`BocpdDetector::predictive_moments`] (moment-matched Gaussian) and
//! [`BocpdDetector::model`] (the full mixture).
//!
//! ```
//! use nsrl_detect::detectors::bocpd::BocpdConfig;
//! let mut det = BocpdConfig::default().build(0).unwrap();
//! let mut alarms = Vec::new();
//! for t in 0..200 {
//!     let x = ((t as f64) * 0.618).fract() - 0.5 + if t >= 100 { 3.0 } else { 0.0 };
//!     det.update(&[x]).unwrap();
//!     if det.drift_detected() {
//!         alarms.push(t);
//!     }
//! }
//! assert_eq!(alarms, vec![100]);
//! ```

use crate::decision::Decision;
use crate::error::{bad, DetectError, Result};
use crate::limits::{at_most, Limit};
use crate::stats::bocpd::{Bocpd, NormalGamma};
use serde::{Deserialize, Serialize};

/// The decision rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BocpdRule {
    /// Alarm when the MAP run length drops by more than `min_drop`.
    MapDrop,
    /// Alg. 6: window maximum above mean + 3·std of previous maxima.
    WindowMax,
}

/// Configuration of [`BocpdDetector`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BocpdConfig {
    /// Expected run length λ > 1 (hazard 1/λ; β of Eq. 6.7).
    pub lambda: f64,
    /// Prior mean μ₀.
    pub prior_mu: f64,
    /// Prior κ₀ > 0.
    pub prior_kappa: f64,
    /// Prior α₀ > 0.
    pub prior_alpha: f64,
    /// Prior β₀ > 0.
    pub prior_beta: f64,
    /// Run lengths kept (0 = all).
    pub max_run_length: usize,
    /// `map-drop` or `window-max`.
    pub rule: BocpdRule,
    /// `map-drop`: the drop of the MAP run length that alarms (≥ 1).
    pub min_drop: usize,
    /// `window-max`: steps per detection window (≥ 2).
    pub window: usize,
}

impl Default for BocpdConfig {
    fn default() -> Self {
        Self {
            lambda: 1000.0,
            prior_mu: 0.0,
            prior_kappa: 1.0,
            prior_alpha: 1.0,
            prior_beta: 1.0,
            max_run_length: 1000,
            rule: BocpdRule::MapDrop,
            min_drop: 20,
            window: 50,
        }
    }
}

impl BocpdConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[
            ("max_run_length", self.max_run_length, Limit::Window),
            ("min_drop", self.min_drop, Limit::Window),
            ("window", self.window, Limit::Window),
        ])?;
        if !(self.lambda > 1.0 && self.lambda.is_finite()) {
            return Err(bad("lambda", self.lambda, "a finite number > 1"));
        }
        if !self.prior_mu.is_finite() {
            return Err(bad("prior_mu", self.prior_mu, "a finite number"));
        }
        for (f, v) in [
            ("prior_kappa", self.prior_kappa),
            ("prior_alpha", self.prior_alpha),
            ("prior_beta", self.prior_beta),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(bad(f, v, "a finite number > 0"));
            }
        }
        if self.min_drop < 1 {
            return Err(bad("min_drop", self.min_drop, "an integer >= 1"));
        }
        if self.window < 2 {
            return Err(bad("window", self.window, "an integer >= 2"));
        }
        Ok(())
    }

    /// Builds the detector (no randomness). The dimension is fixed by the
    /// first point.
    pub fn build(&self, _seed: u64) -> Result<BocpdDetector> {
        self.check()?;
        Ok(BocpdDetector {
            cfg: self.clone(),
            model: None,
            prev_map: 0,
            in_window: 0,
            window_max: 0,
            maxima: Vec::new(),
            last: Decision::NONE,
        })
    }

    fn prior(&self) -> NormalGamma {
        NormalGamma {
            mu: self.prior_mu,
            kappa: self.prior_kappa,
            alpha: self.prior_alpha,
            beta: self.prior_beta,
        }
    }
}

/// The BOCPD run-length detector.
#[derive(Debug, Clone)]
pub struct BocpdDetector {
    cfg: BocpdConfig,
    model: Option<Bocpd>,
    prev_map: usize,
    in_window: usize,
    window_max: usize,
    maxima: Vec<f64>,
    last: Decision,
}

impl BocpdDetector {
    /// Feeds one point. Score = MAP run length (`map-drop`) or the window's
    /// maximum (`window-max`, at window ends); extent = the drop or the
    /// excess over the threshold.
    pub fn update(&mut self, x: &[f64]) -> Result<Decision> {
        if x.is_empty() || x.iter().any(|v| !v.is_finite()) {
            return Err(DetectError::Input(
                "bocpd: a point must have finite values".into(),
            ));
        }
        let cfg = &self.cfg;
        let model = self.model.get_or_insert_with(|| {
            Bocpd::new(x.len(), cfg.prior(), cfg.lambda, cfg.max_run_length)
        });
        if model.dim() != x.len() {
            return Err(DetectError::Input(format!(
                "bocpd: a point of dimension {} after dimension {}",
                x.len(),
                model.dim()
            )));
        }
        let mut dec = Decision::NONE;
        match self.cfg.rule {
            BocpdRule::MapDrop => {
                model.update(x);
                let r = model.map_run_length();
                dec.score = Some(r as f64);
                if r + self.cfg.min_drop < self.prev_map {
                    dec.changed = true;
                    dec.extent = Some((self.prev_map - r) as f64);
                }
                self.prev_map = r;
            }
            BocpdRule::WindowMax => {
                if self.in_window == 0 {
                    model.reset();
                    self.window_max = 0;
                }
                model.update(x);
                self.window_max = self.window_max.max(model.map_run_length());
                self.in_window += 1;
                if self.in_window == self.cfg.window {
                    self.in_window = 0;
                    let m = self.window_max as f64;
                    dec.score = Some(m);
                    if self.maxima.len() >= 3 {
                        let mu = crate::util::mean(&self.maxima);
                        let sd = crate::util::pop_var(&self.maxima).sqrt();
                        let thr = mu + 3.0 * sd;
                        if m > thr {
                            dec.changed = true;
                            dec.extent = Some(m - thr);
                        }
                    }
                    self.maxima.push(m);
                }
            }
        }
        self.last = dec;
        Ok(dec)
    }

    /// The underlying BOCPD model (run-length posterior, predictive), once a
    /// point was seen.
    pub fn model(&self) -> Option<&Bocpd> {
        self.model.as_ref()
    }

    /// Moment-matched Gaussian of p(x_{t+1} | x_{1:t}) (mean, variance per
    /// dimension), once a point was seen.
    pub fn predictive_moments(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        self.model.as_ref().map(|m| m.predictive_moments())
    }

    /// Forgets everything seen.
    pub fn reset(&mut self) {
        self.model = None;
        self.prev_map = 0;
        self.in_window = 0;
        self.window_max = 0;
        self.maxima.clear();
        self.last = Decision::NONE;
    }
}

decision_accessors!(BocpdDetector);

per_row_detector!(BocpdDetector, "bocpd", vector);
