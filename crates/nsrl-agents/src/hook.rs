//! Hooks into a learner's update: how adapters (DARL, GEM, EWC, …) reshape
//! the gradient or add a loss term without re-implementing the learner.
//!
//! For every minibatch, a learner's update ([`crate::learner::Learner::update`];
//! PPO's is [`crate::ppo::Ppo::update`]) does, in order:
//!
//! 1. builds its loss on the minibatch and, if [`UpdateHook::adds_loss`]
//!    says so, calls [`UpdateHook::extra_loss`] — a term returned there is
//!    added to the loss before candle's autodiff (FDA/BADA-style
//!    regularisers; [`crate::adapters::quadratic::QuadraticPenalty`] is one);
//! 2. computes the flat gradient of the total loss (layout:
//!    [`crate::layout::ParamLayout`]) and calls [`UpdateHook::on_gradient`]
//!    with it, **mutable**: whatever vector the hook leaves there is used
//!    (DARL/GEM projections, EWC penalties added as gradients). The hook can
//!    read the current parameters and evaluate the same loss's gradient with
//!    any other parameter set on the current minibatch
//!    ([`GradContext::loss_grad_with`], DARL's `g_k`), or on any other
//!    minibatch through [`GradContext::loss`] (GEM's stored memories);
//! 3. clips the (possibly modified) gradient to `max_grad_norm` and takes
//!    the Adam step.
//!
//! [`NoHook`] is the plain learner.
//!
//! This module imports no learner: the loss is seen through
//! [`MinibatchLoss`] ([`crate::loss`]) and the network through
//! [`ActorCritic`] ([`crate::policy`]).

use candle_core::{Tensor, Var};

use crate::error::Result;
use crate::layout::ParamLayout;
use crate::loss::{LossGrad, MinibatchLoss};
use crate::policy::ActorCritic;
use crate::rollout::Minibatch;

/// What a hook sees of the current minibatch when the gradient is ready.
pub struct GradContext<'a> {
    /// The flat gradient of the loss (modify in place).
    pub grad: &'a mut [f32],
    /// The current parameters (flat, same layout).
    pub params: &'a [f32],
    /// The layout of `params` and `grad`.
    pub layout: &'a ParamLayout,
    /// The current minibatch.
    pub minibatch: &'a Minibatch,
    /// Epoch within this update (from 0).
    pub epoch: usize,
    /// Minibatch within this epoch (from 0).
    pub index: usize,
    /// Optimizer steps taken so far by the learner (before this one).
    pub step: u64,
    /// The learner's loss (without hook terms), to evaluate at other
    /// parameters or on other minibatches (e.g. GEM's stored ones).
    pub loss: &'a dyn MinibatchLoss,
}

impl GradContext<'_> {
    /// The learner's loss and its flat gradient evaluated with `params`
    /// (another parameter set of the same layout, e.g. a stored old policy)
    /// on the current minibatch. No hook terms are included.
    pub fn loss_grad_with(&self, params: &[f32]) -> Result<LossGrad> {
        self.loss.loss_and_grad(params, self.minibatch)
    }
}

/// What a hook sees when it may add a loss term.
pub struct LossContext<'a> {
    /// The network (its forward functions build candle graphs).
    pub net: &'a ActorCritic,
    /// The candle variables of the current parameters (layout order, each
    /// shaped as its layout entry); a term built from them is
    /// differentiated with the learner's loss.
    pub vars: &'a [Var],
    /// The minibatch observations as a `[B, obs_dim]` tensor.
    pub obs: &'a Tensor,
    /// The current minibatch.
    pub minibatch: &'a Minibatch,
}

/// Called during a learner's update ([`crate::learner::Learner::update`]);
/// every method defaults to doing nothing.
pub trait UpdateHook {
    /// Whether [`UpdateHook::extra_loss`] may return a term. When false (the
    /// default) the learner may compute its gradient with a fused
    /// engine and never call `extra_loss`; when true it builds the candle
    /// graph so the term can be differentiated with the loss.
    fn adds_loss(&self) -> bool {
        false
    }

    /// A scalar term to add to this minibatch's loss (default: none).
    fn extra_loss(&mut self, ctx: &LossContext<'_>) -> Result<Option<Tensor>> {
        let _ = ctx;
        Ok(None)
    }

    /// Inspects or rewrites the flat gradient before clipping and the
    /// optimizer step (default: leaves it unchanged).
    fn on_gradient(&mut self, ctx: &mut GradContext<'_>) -> Result<()> {
        let _ = ctx;
        Ok(())
    }
}

/// The hook of the plain learner: changes nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoHook;

impl UpdateHook for NoHook {}
