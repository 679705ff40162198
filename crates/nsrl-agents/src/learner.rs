//! The interface of a policy-gradient learner (PPO, TRPO and BGPG) as
//! the generic gradient-method driver sees it: collect a rollout, update on
//! it through an [`UpdateHook`], read, copy, restore or restart the flat
//! parameters, and evaluate the learner's loss elsewhere
//! ([`MinibatchLoss`]). Also what every such learner reports per update
//! ([`UpdateStats`]) and how it is told the run's length ([`LrHorizon`]).
//!
//! This module imports no learner; each learner implements [`Learner`] in
//! its own module ([`crate::ppo::Ppo`]'s is in `ppo/mod.rs`,
//! [`crate::trpo::Trpo`]'s in `trpo/mod.rs`).
//!
//! ```no_run
//! use nsrl_agents::learner::Learner;
//! use nsrl_agents::{NoHook, Ppo, PpoConfig};
//! use nsrl_envs::{SyncVectorEnv, VectorEnv};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let cfg = PpoConfig::preset("sb3")?;
//! let mut envs = SyncVectorEnv::make("cartpole", cfg.n_envs, 0)?;
//! let (o, a) = (envs.single_observation_space().clone(), envs.single_action_space().clone());
//! let mut learner: Box<dyn Learner> = Box::new(Ppo::new(cfg, &o, &a, 0)?);
//! while learner.env_steps() < 10_000 {
//!     let rollout = learner.collect(&mut envs)?;
//!     learner.update(&rollout, &mut NoHook)?;
//! }
//! # Ok(()) }
//! ```

use nsrl_envs::VectorEnv;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::hook::UpdateHook;
use crate::layout::{policy_change, LayerDelta, ParamLayout};
use crate::loss::MinibatchLoss;
use crate::rollout::Rollout;

/// A policy-gradient learner (PPO, TRPO, BGPG) as the generic
/// gradient-method driver sees it.
pub trait Learner: Send {
    /// Collects one rollout from `envs` (advantages computed).
    fn collect(&mut self, envs: &mut dyn VectorEnv) -> Result<Rollout>;
    /// One update on `rollout`; `hook` sees every minibatch gradient.
    fn update(&mut self, rollout: &Rollout, hook: &mut dyn UpdateHook) -> Result<UpdateStats>;
    /// The current flat parameters.
    fn params(&self) -> &[f32];
    /// Their layout.
    fn layout(&self) -> &ParamLayout;
    /// A copy of the parameters.
    fn snapshot(&self) -> Vec<f32> {
        self.params().to_vec()
    }
    /// Sets the parameters (same layout).
    fn restore(&mut self, params: &[f32]) -> Result<()>;
    /// A fresh network (and optimizer state) from the learner's seed.
    fn reinit(&mut self);
    /// A copy of the optimizer's state (a method that stores a learner to
    /// resume it later keeps this beside [`Learner::snapshot`]).
    fn optimizer_state(&self) -> OptimizerState;
    /// Sets the optimizer's state (one taken from this learner).
    fn set_optimizer_state(&mut self, state: &OptimizerState) -> Result<()>;
    /// The learner's minibatch loss (for adapters evaluating it at other parameters).
    fn loss(&self) -> &dyn MinibatchLoss;
    /// Env steps taken.
    fn env_steps(&self) -> u64;
    /// Updates done.
    fn updates(&self) -> u64;
    /// The run's length, for learning-rate schedules.
    fn set_lr_horizon(&mut self, horizon: LrHorizon);
    /// The behaviour-guided side of a learner that has one (BGPG: its
    /// trajectory embeddings and BADA's repulsion term); `None` (the
    /// default) for the others.
    fn behaviour_guided(&mut self) -> Option<&mut dyn crate::bgpg::BehaviourGuided> {
        None
    }
}

/// An optimizer's state: its step count and its per-parameter moments
/// (Adam: first moments, then second moments).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimizerState {
    /// Steps taken.
    pub step: u64,
    /// The moments, laid out as the optimizer keeps them.
    pub moments: Vec<f32>,
}

/// What one update ([`Learner::update`]) did. The loss fields are PPO's
/// names; a learner without a term reports 0 for it (e.g. a learner with
/// no clipping, a clip fraction of 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Mean clipped-surrogate loss over the minibatches stepped.
    pub policy_loss: f64,
    /// Mean value loss.
    pub value_loss: f64,
    /// Mean entropy.
    pub entropy: f64,
    /// Mean approximate KL.
    pub approx_kl: f64,
    /// Mean clip fraction.
    pub clip_fraction: f64,
    /// Mean gradient norm (after the hook, before clipping).
    pub grad_norm: f64,
    /// Explained variance of the values on the rollout's returns.
    pub explained_variance: f64,
    /// Learning rate used.
    pub learning_rate: f64,
    /// Optimizer steps taken in this update.
    pub minibatch_steps: usize,
    /// Epochs (passes over the rollout) started (for PPO fewer than
    /// `n_epochs` after a KL early stop).
    pub epochs: usize,
    /// Whether the target-KL rule stopped the update early.
    pub early_stopped: bool,
    /// Per-tensor `‖ΔW‖` and `‖W‖` of this update (W before the update).
    pub layer_deltas: Vec<LayerDelta>,
}

impl UpdateStats {
    /// DARL's `d_c = Π_l (1 + ‖ΔW_l‖ / ‖W_l‖)` over the actor's weight
    /// matrices ([`crate::layout::policy_change`]).
    pub fn policy_change(&self) -> f64 {
        policy_change(&self.layer_deltas)
    }
}

/// How far along the run is, for learning-rate annealing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LrHorizon {
    /// The run lasts this many env steps.
    Steps(u64),
    /// The run lasts this many episodes.
    Episodes(u64),
}

/// `1 − Var(returns − values) / Var(returns)` (NaN when the returns are constant).
pub fn explained_variance(values: &[f32], returns: &[f32]) -> f64 {
    let n = returns.len() as f64;
    if returns.is_empty() {
        return f64::NAN;
    }
    let var = |x: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = x.collect();
        let m = v.iter().sum::<f64>() / n;
        v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / n
    };
    let vy = var(&mut returns.iter().map(|&r| r as f64));
    if vy == 0.0 {
        return f64::NAN;
    }
    let vr = var(&mut returns
        .iter()
        .zip(values)
        .map(|(&r, &v)| r as f64 - v as f64));
    1.0 - vr / vy
}
