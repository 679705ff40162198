//! Elastic weight consolidation (Kirkpatrick et al. 2017) with a diagonal
//! Fisher, as CRL-Unsup uses it (SOURCES.md: vlomonaco/crlmaze).
//!
//! The Fisher is estimated as the running mean of squared loss gradients
//! ([`Ewc::accumulate`]), each entry clamped to `[0, clamp]` as in the
//! authors' code. At a detected change [`Ewc::consolidate`] stores the current
//! parameters θ* with that Fisher (several consolidations add up, one anchor
//! per change). From then on the penalty `λ Σ_i F_i (θ_i − θ*_i)²` is added
//! to the loss; [`Ewc::add_penalty_grad`] adds its gradient
//! `2 λ F_i (θ_i − θ*_i)` to the flat loss gradient before the optimizer step.

use super::AdapterError;

/// One consolidated anchor.
#[derive(Debug, Clone)]
struct Anchor {
    theta: Vec<f32>,
    fisher: Vec<f32>,
}

/// Diagonal-Fisher EWC state on flat parameter/gradient vectors.
#[derive(Debug, Clone)]
pub struct Ewc {
    lambda: f64,
    clamp: f64,
    sum_sq: Vec<f64>,
    count: u64,
    anchors: Vec<Anchor>,
}

impl Ewc {
    /// A new EWC with penalty weight `lambda ≥ 0` and Fisher clamp
    /// `clamp > 0` for `n` parameters.
    pub fn new(n: usize, lambda: f64, clamp: f64) -> Result<Self, AdapterError> {
        if !(lambda >= 0.0 && lambda.is_finite()) {
            return Err(AdapterError::OutOfRange {
                field: "lambda".into(),
                value: lambda,
                allowed: "[0, inf)".into(),
            });
        }
        if clamp.is_nan() || clamp <= 0.0 {
            return Err(AdapterError::OutOfRange {
                field: "fisher_clamp".into(),
                value: clamp,
                allowed: "(0, inf]".into(),
            });
        }
        Ok(Self {
            lambda,
            clamp,
            sum_sq: vec![0.0; n],
            count: 0,
            anchors: Vec::new(),
        })
    }

    /// Adds one gradient sample to the Fisher estimate.
    pub fn accumulate(&mut self, grad: &[f32]) -> Result<(), AdapterError> {
        self.check_len("gradient", grad.len())?;
        for (s, g) in self.sum_sq.iter_mut().zip(grad) {
            *s += (*g as f64) * (*g as f64);
        }
        self.count += 1;
        Ok(())
    }

    /// The current diagonal Fisher estimate (clamped), zeros before any
    /// sample.
    pub fn fisher(&self) -> Vec<f32> {
        let c = self.count.max(1) as f64;
        self.sum_sq
            .iter()
            .map(|s| (s / c).clamp(0.0, self.clamp) as f32)
            .collect()
    }

    /// Stores `theta` as an anchor with the current Fisher, then restarts the
    /// Fisher estimate for the next stage.
    pub fn consolidate(&mut self, theta: &[f32]) -> Result<(), AdapterError> {
        self.check_len("parameters", theta.len())?;
        let fisher = self.fisher();
        self.anchors.push(Anchor {
            theta: theta.to_vec(),
            fisher,
        });
        self.sum_sq.iter_mut().for_each(|s| *s = 0.0);
        self.count = 0;
        Ok(())
    }

    /// Number of anchors stored.
    pub fn anchors(&self) -> usize {
        self.anchors.len()
    }

    /// The penalty `λ Σ_anchors Σ_i F_i (θ_i − θ*_i)²` at `theta`.
    pub fn penalty(&self, theta: &[f32]) -> f64 {
        self.anchors
            .iter()
            .map(|a| {
                a.theta
                    .iter()
                    .zip(&a.fisher)
                    .zip(theta)
                    .map(|((s, f), t)| *f as f64 * (*t as f64 - *s as f64).powi(2))
                    .sum::<f64>()
            })
            .sum::<f64>()
            * self.lambda
    }

    /// Adds the penalty's gradient at `theta` to `grad` (both flat).
    pub fn add_penalty_grad(&self, theta: &[f32], grad: &mut [f32]) -> Result<(), AdapterError> {
        self.check_len("parameters", theta.len())?;
        self.check_len("gradient", grad.len())?;
        for a in &self.anchors {
            for (((g, t), s), f) in grad.iter_mut().zip(theta).zip(&a.theta).zip(&a.fisher) {
                *g += (2.0 * self.lambda * *f as f64 * (*t as f64 - *s as f64)) as f32;
            }
        }
        Ok(())
    }

    fn check_len(&self, what: &str, got: usize) -> Result<(), AdapterError> {
        if got != self.sum_sq.len() {
            return Err(AdapterError::LengthMismatch {
                what: what.into(),
                expected: self.sum_sq.len(),
                got,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn penalty_gradient_matches_finite_differences() {
        let mut e = Ewc::new(3, 0.7, 10.0).unwrap();
        e.accumulate(&[1.0, 0.5, -2.0]).unwrap();
        e.accumulate(&[0.0, 1.5, 2.0]).unwrap();
        // Fisher = mean of squares = (0.5, 1.25, 4.0) (hand calculation).
        let f = e.fisher();
        assert!(
            (f[0] - 0.5).abs() < 1e-6 && (f[1] - 1.25).abs() < 1e-6 && (f[2] - 4.0).abs() < 1e-6
        );
        e.consolidate(&[0.1, 0.2, 0.3]).unwrap();
        let theta = [0.4f32, -0.1, 0.5];
        let mut grad = vec![0.0f32; 3];
        e.add_penalty_grad(&theta, &mut grad).unwrap();
        for i in 0..3 {
            let h = 1e-3f32;
            let mut tp = theta;
            let mut tm = theta;
            tp[i] += h;
            tm[i] -= h;
            let fd = (e.penalty(&tp) - e.penalty(&tm)) / (2.0 * h as f64);
            assert!(
                (fd - grad[i] as f64).abs() < 1e-3,
                "{i}: {fd} vs {}",
                grad[i]
            );
        }
    }

    #[test]
    fn fisher_is_clamped_and_lengths_checked() {
        let mut e = Ewc::new(2, 1.0, 1e-6).unwrap();
        e.accumulate(&[1.0, 0.0]).unwrap();
        assert_eq!(e.fisher(), vec![1e-6f32, 0.0]);
        assert!(e.accumulate(&[1.0]).is_err());
        assert!(Ewc::new(2, -1.0, 1.0)
            .unwrap_err()
            .to_string()
            .contains("lambda"));
    }
}
