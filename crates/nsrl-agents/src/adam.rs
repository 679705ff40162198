//! Adam (Kingma & Ba 2015) on a flat parameter vector, as `torch.optim.Adam`
//! (no weight decay; PyTorch's formula `p −= lr/bc1 · m / (√v/√bc2 + eps)`).
//!
//! Hand-written rather than candle-nn's `AdamW` because that one keeps its
//! moment estimates private (they could not be checkpointed, so a resumed run
//! would diverge) and costs about ten tensor ops per parameter tensor per
//! step; here the whole step is one loop over the flat vector.

use serde::{Deserialize, Serialize};

/// Adam's state: first and second moments and the step count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    /// β₁.
    pub beta1: f64,
    /// β₂.
    pub beta2: f64,
    /// ε.
    pub eps: f64,
    /// Steps taken.
    pub t: u64,
    /// First-moment estimate.
    pub m: Vec<f32>,
    /// Second-moment estimate.
    pub v: Vec<f32>,
}

impl Adam {
    /// Fresh state for `n` parameters (β = (0.9, 0.999)).
    pub fn new(n: usize, eps: f64) -> Self {
        Adam {
            beta1: 0.9,
            beta2: 0.999,
            eps,
            t: 0,
            m: vec![0.0; n],
            v: vec![0.0; n],
        }
    }

    /// One step: updates `params` in place with gradient `grad`.
    pub fn step(&mut self, params: &mut [f32], grad: &[f32], lr: f64) {
        debug_assert_eq!(params.len(), grad.len());
        self.t += 1;
        let b1 = self.beta1 as f32;
        let b2 = self.beta2 as f32;
        let bc1 = 1.0 - self.beta1.powi(self.t as i32);
        let bc2 = 1.0 - self.beta2.powi(self.t as i32);
        let step_size = (lr / bc1) as f32;
        let sqrt_bc2 = bc2.sqrt() as f32;
        let eps = self.eps as f32;
        for (((p, &g), m), v) in params
            .iter_mut()
            .zip(grad)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= step_size * *m / (v.sqrt() / sqrt_bc2 + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_each_parameter_by_lr() {
        // Hand calculation: after one step m̂ = g, v̂ = g², so
        // Δp = −lr · g / (|g| + eps) ≈ −lr · sign(g).
        let mut a = Adam::new(2, 1e-8);
        let mut p = [1.0f32, -2.0];
        a.step(&mut p, &[0.5, -3.0], 0.1);
        assert!((p[0] - 0.9).abs() < 1e-6);
        assert!((p[1] + 1.9).abs() < 1e-6);
        assert_eq!(a.t, 1);
    }
}
