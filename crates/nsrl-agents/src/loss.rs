//! A minibatch loss as the learner-independent parts of the crate see it.
//!
//! [`MinibatchLoss`] is what a hook ([`crate::hook::GradContext::loss`]) and
//! the generic gradient-method driver ([`crate::learner::Learner::loss`])
//! use to evaluate "the learner's loss" at a parameter vector other than the
//! current one (DARL's `g_k`, GEM's stored-minibatch gradients), without
//! knowing which learner it is. [`LossGrad`] is what such an evaluation
//! returns. PPO's implementation is [`crate::ppo::PpoLoss`].
//!
//! This module depends only on [`crate::rollout`] and [`crate::error`], so
//! `hook`, `learner` and the learners can all import it without a cycle.
//!
//! ```no_run
//! use nsrl_agents::loss::MinibatchLoss;
//! use nsrl_agents::rollout::Minibatch;
//! # fn demo(loss: &dyn MinibatchLoss, old: &[f32], mb: &Minibatch) -> nsrl_agents::Result<()> {
//! let g_k = loss.loss_and_grad(old, mb)?.grad; // the gradient at stored parameters
//! # let _ = g_k; Ok(()) }
//! ```

use crate::error::Result;
use crate::rollout::Minibatch;

/// The loss of one minibatch and its flat gradient.
#[derive(Debug, Clone, PartialEq)]
pub struct LossGrad {
    /// Total loss (including any hook term).
    pub loss: f64,
    /// Clipped-surrogate policy loss.
    pub policy_loss: f64,
    /// Value loss (mean squared error, clipped if configured).
    pub value_loss: f64,
    /// Mean entropy.
    pub entropy: f64,
    /// Approximate KL(π_old ‖ π): `mean((r − 1) − log r)`.
    pub approx_kl: f64,
    /// Fraction of samples with `|r − 1| > ε`.
    pub clip_fraction: f64,
    /// Flat gradient of `loss` (layout order).
    pub grad: Vec<f32>,
}

/// A minibatch loss that can be evaluated at any parameter vector of its layout.
pub trait MinibatchLoss: Send + Sync {
    /// The loss and its flat gradient with `params` on `mb` (no hook terms).
    fn loss_and_grad(&self, params: &[f32], mb: &Minibatch) -> Result<LossGrad>;
}
