//! A weighted quadratic penalty on the parameters, added to the loss through
//! [`UpdateHook::extra_loss`] so candle's autodiff differentiates it together
//! with the learner's loss:
//!
//! ```text
//! P(θ) = (λ / 2) · Σ_i w_i (θ_i − a_i)²,      ∇P = λ · w ⊙ (θ − a)
//! ```
//!
//! With `w = 1` it is an L2 anchor (pull towards the parameters `a` of an
//! earlier stage; [`QuadraticPenalty::l2`]); with `w` a diagonal Fisher and
//! `λ = 2 λ_EWC` it is EWC's penalty `λ_EWC Σ_i F_i (θ_i − θ*_i)²` as a loss
//! term (where [`super::ewc::Ewc`] adds the same gradient to the flat gradient
//! instead). It is the first user of the `extra_loss` path; FDA's functional
//! regulariser will use the same one.
//!
//! A hook that adds a loss makes the learner build the candle graph (PPO's
//! fused engine takes no extra terms), so updates are slower than with
//! [`crate::hook::NoHook`].
//!
//! ```
//! use nsrl_agents::adapters::quadratic::QuadraticPenalty;
//! let p = QuadraticPenalty::l2(vec![0.0, 1.0], 2.0).unwrap();
//! assert_eq!(p.penalty(&[1.0, 1.0]), 1.0); // (2 / 2) · 1²
//! assert_eq!(p.gradient(&[1.0, 1.0]), vec![2.0, 0.0]);
//! ```

use candle_core::Tensor;

use super::AdapterError;
use crate::error::AgentError;
use crate::hook::{LossContext, UpdateHook};

/// The hook adding `(λ/2) Σ_i w_i (θ_i − a_i)²` to every minibatch's loss
/// (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct QuadraticPenalty {
    anchor: Vec<f32>,
    weights: Vec<f32>,
    lambda: f64,
}

impl QuadraticPenalty {
    /// A penalty towards `anchor` with per-parameter weights `weights ≥ 0`
    /// (same length, finite) and strength `lambda ≥ 0`.
    pub fn new(anchor: Vec<f32>, weights: Vec<f32>, lambda: f64) -> Result<Self, AdapterError> {
        if !(lambda >= 0.0 && lambda.is_finite()) {
            return Err(AdapterError::OutOfRange {
                field: "lambda".into(),
                value: lambda,
                allowed: "[0, inf)".into(),
            });
        }
        if weights.len() != anchor.len() {
            return Err(AdapterError::LengthMismatch {
                what: "weights".into(),
                expected: anchor.len(),
                got: weights.len(),
            });
        }
        if anchor.iter().any(|x| !x.is_finite()) {
            return Err(AdapterError::NonFinite("anchor".into()));
        }
        if let Some(&w) = weights.iter().find(|&&w| !(w >= 0.0 && w.is_finite())) {
            return Err(AdapterError::OutOfRange {
                field: "weights".into(),
                value: w as f64,
                allowed: "[0, inf) for every entry".into(),
            });
        }
        Ok(Self {
            anchor,
            weights,
            lambda,
        })
    }

    /// An unweighted L2 anchor (`w = 1`): `(λ/2) ‖θ − a‖²`.
    pub fn l2(anchor: Vec<f32>, lambda: f64) -> Result<Self, AdapterError> {
        let weights = vec![1.0; anchor.len()];
        Self::new(anchor, weights, lambda)
    }

    /// The anchor `a`.
    pub fn anchor(&self) -> &[f32] {
        &self.anchor
    }

    /// The weights `w`.
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }

    /// The strength `λ`.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// The penalty at `theta`, in `f64` (for logs and checks; the loss term
    /// itself is built in `f32` by [`UpdateHook::extra_loss`]). Extra entries
    /// of the longer vector are ignored.
    pub fn penalty(&self, theta: &[f32]) -> f64 {
        let s: f64 = theta
            .iter()
            .zip(&self.anchor)
            .zip(&self.weights)
            .map(|((&t, &a), &w)| w as f64 * (t as f64 - a as f64).powi(2))
            .sum();
        0.5 * self.lambda * s
    }

    /// The penalty's gradient `λ · w ⊙ (θ − a)` at `theta`.
    pub fn gradient(&self, theta: &[f32]) -> Vec<f32> {
        theta
            .iter()
            .zip(&self.anchor)
            .zip(&self.weights)
            .map(|((&t, &a), &w)| (self.lambda * w as f64 * (t as f64 - a as f64)) as f32)
            .collect()
    }
}

impl UpdateHook for QuadraticPenalty {
    fn adds_loss(&self) -> bool {
        true
    }

    /// `(λ/2) Σ_i w_i (θ_i − a_i)²` over the context's variables (entries
    /// whose weights are all 0 are skipped); an error when the anchor does
    /// not have the network's layout.
    fn extra_loss(&mut self, ctx: &LossContext<'_>) -> crate::Result<Option<Tensor>> {
        let layout = ctx.net.layout();
        if self.anchor.len() != layout.len() {
            return Err(AgentError::Length {
                what: "quadratic-penalty anchor".into(),
                expected: layout.len(),
                got: self.anchor.len(),
            });
        }
        if ctx.vars.len() != layout.entries.len() {
            return Err(AgentError::Length {
                what: "candle variables of the layout".into(),
                expected: layout.entries.len(),
                got: ctx.vars.len(),
            });
        }
        let mut total: Option<Tensor> = None;
        for (e, var) in layout.entries.iter().zip(ctx.vars) {
            let w = e.slice(&self.weights);
            if w.iter().all(|&x| x == 0.0) {
                continue;
            }
            let theta = var.as_tensor();
            let shape = e.shape.as_slice();
            let a = Tensor::from_slice(e.slice(&self.anchor), shape, theta.device())?;
            let w = Tensor::from_slice(w, shape, theta.device())?;
            let term = ((theta - a)?.sqr()? * w)?.sum_all()?;
            total = Some(match total {
                None => term,
                Some(t) => (t + term)?,
            });
        }
        Ok(match total {
            None => None,
            Some(t) => Some((t * (0.5 * self.lambda))?),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_inputs_are_errors() {
        assert!(QuadraticPenalty::l2(vec![0.0], -1.0).is_err());
        assert!(QuadraticPenalty::l2(vec![0.0], f64::NAN).is_err());
        assert!(QuadraticPenalty::new(vec![0.0; 2], vec![1.0], 1.0).is_err());
        assert!(QuadraticPenalty::new(vec![0.0], vec![-1.0], 1.0).is_err());
        assert!(QuadraticPenalty::l2(vec![f32::INFINITY], 1.0).is_err());
    }

    #[test]
    fn penalty_and_gradient_match_the_hand_values() {
        // (3/2) · (2 · 1² + 0.5 · 2²) = 6; gradient 3 · (2 · 1, 0.5 · −2).
        let p = QuadraticPenalty::new(vec![0.0, 1.0], vec![2.0, 0.5], 3.0).unwrap();
        assert_eq!(p.penalty(&[1.0, -1.0]), 6.0);
        assert_eq!(p.gradient(&[1.0, -1.0]), vec![6.0, -3.0]);
    }
}
