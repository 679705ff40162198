//! Trust Region Policy Optimization (Schulman et al. 2015) as
//! sb3-contrib 2.9 implements it (`sb3_contrib/trpo/trpo.py`): the
//! baseline of the thesis's Chapter 4 (BADA) and the base learner of
//! SPEC.md §2 ("natural-gradient step with a KL trust region").
//!
//! One update = [`Trpo::collect`] (PPO's rollout collection and GAE(λ),
//! reused: `n_steps` steps in each of `n_envs` envs) then [`Trpo::update`]:
//!
//! 1. the policy batch: the rollout in a random order (every
//!    `sub_sampling_factor`-th transition), advantages normalised over it;
//! 2. the gradient `g` of the policy loss `−mean(Â · π_θ/π_old)` at
//!    `θ_old`, shown to the [`UpdateHook`] (below);
//! 3. conjugate gradient ([`conjugate_gradient`], `cg_max_steps`
//!    iterations from `x0 = 1e-4 · N(0, 1)`) on `(F + λI) s = −g`, `F` the
//!    Hessian of the mean `KL(π_θ ‖ π_old)` at `θ_old` (the Fisher matrix;
//!    computed analytically, `natural.rs` says why), `λ = cg_damping`;
//! 4. step length `β = √(2δ / sᵀ(F + λI)s)`, δ = `target_kl`;
//! 5. backtracking line search: `θ = θ_old + 0.8^k β s` for
//!    `k = 0 … line_search_max_iter − 1`, accepted at the first `k` where
//!    the mean KL is `< δ` **and** the surrogate improved (both strict, as
//!    sb3-contrib); if none is accepted the policy stays at `θ_old`;
//! 6. the critic: `n_critic_updates` epochs over shuffled minibatches of
//!    `batch_size`, Adam (lr `learning_rate`, ε `adam_eps`) on
//!    `mean((V − R)²)`, the critic's parameters only.
//!
//! ```no_run
//! use nsrl_agents::{hook::NoHook, trpo::{Trpo, TrpoConfig}};
//! use nsrl_envs::vector::{SyncVectorEnv, VectorEnv};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! nsrl_agents::single_threaded();
//! let cfg = TrpoConfig::sb3();
//! let mut envs = SyncVectorEnv::make("cartpole", cfg.n_envs, 0)?;
//! let (o, a) = (envs.single_observation_space().clone(), envs.single_action_space().clone());
//! let mut trpo = Trpo::new(cfg, &o, &a, 0)?;
//! while trpo.env_steps() < 100_000 {
//!     let rollout = trpo.collect(&mut envs)?;
//!     let stats = trpo.update(&rollout, &mut NoHook)?;
//!     let step = trpo.last_policy_step().unwrap(); // line search, CG, KL
//!     let _ = (stats.policy_change(), step.line_search_steps);
//! }
//! # Ok(()) }
//! ```
//!
//! # Hooks
//!
//! An [`UpdateHook`] is called once per update, on the whole policy batch
//! (`GradContext::epoch` and `index` are 0, `minibatch` is the policy
//! batch): [`UpdateHook::extra_loss`] (when `adds_loss`) is added to the
//! policy loss and differentiated by candle; then
//! [`UpdateHook::on_gradient`] gets the flat gradient of the policy loss
//! (the loss is `−surrogate`, so the same sign as PPO's gradients; the
//! critic's entries are 0). Whatever it leaves in the actor's entries is
//! the right-hand side of conjugate gradient, so a DARL/GEM projection of
//! the gradient becomes a projection of the natural gradient's input; its
//! critic entries are ignored. The line search still tests the plain
//! surrogate and KL. [`crate::hook::GradContext::loss`] is
//! [`TrpoLoss`]. The critic's Adam steps are not shown to hooks.
//!
//! # What [`UpdateStats`] holds for TRPO
//!
//! `policy_loss` = `−surrogate` after the step (before it, if rejected);
//! `value_loss` = mean critic loss over its minibatch steps; `entropy` of
//! the old policy on the batch; `approx_kl` = the accepted step's mean KL
//! (0 if rejected, as sb3-contrib logs); `grad_norm` = ‖g‖ after the hook;
//! `minibatch_steps` = critic Adam steps; `epochs` = `n_critic_updates`;
//! `learning_rate` = the critic's. TRPO has no clipping and no KL early
//! stop: `clip_fraction` is 0 and `early_stopped` false (a rejected line
//! search shows in [`PolicyStep::accepted`]). The step's details (CG
//! iterations, `sᵀFs`, line-search trials, the direction) are in
//! [`Trpo::last_policy_step`].
//!
//! # Networks, checks, speed
//!
//! The actor and critic are [`ActorCritic`]'s (categorical or diagonal
//! Gaussian MLP, optionally behind the thesis's conv encoder, which is then
//! part of the policy and moved by the natural-gradient step only). The
//! update is checked against sb3-contrib's step for step
//! (`tests/trpo_sb3.rs`: same policy gradient, Fisher-vector product,
//! search direction, step size, line-search trials and critic steps up to
//! float32 rounding), the Fisher-vector product against candle's Jacobian
//! (unit tests), and learning on CartPole (`tests/trpo_cartpole.rs`).
//!
//! # Determinism
//!
//! The network's initialisation, action sampling, the policy batch's
//! order, CG's start and the critic's minibatch orders all come from the
//! seed; every sum runs in a fixed order. Same seed → bit-identical
//! parameters (tested).
//!
//! # Files
//!
//! `config.rs` ([`TrpoConfig`]), `cg.rs` ([`conjugate_gradient`]),
//! `natural.rs` (surrogate, KL, Fisher-vector product, critic gradient),
//! `encoder.rs` (the same through the thesis's conv encoder),
//! `loss.rs` ([`TrpoLoss`]), `update.rs` (the update), this file (the
//! learner and its [`Learner`] implementation).

mod cg;
mod config;
mod encoder;
mod loss;
mod natural;
#[cfg(test)]
mod tests;
mod update;

pub use cg::{conjugate_gradient, CgSolution};
pub use config::TrpoConfig;
pub use loss::TrpoLoss;
pub use update::{PolicyStep, TrpoReplay, CG_INIT_SCALE, CG_RESIDUAL_TOL};

use std::ops::Range;

use nsrl_envs::{Space, VectorEnv};

use crate::adam::Adam;
use crate::error::{AgentError, Result};
use crate::hook::UpdateHook;
use crate::layout::{NetPart, ParamLayout};
use crate::learner::{Learner, LrHorizon, OptimizerState, UpdateStats};
use crate::loss::MinibatchLoss;
use crate::policy::ActorCritic;
use crate::ppo::Ppo;
use crate::rollout::{Minibatch, Rollout};

/// A TRPO learner: the parameters, the env-facing state and rollout
/// collection (held in a [`Ppo`] used only to collect: TRPO's rollouts are
/// PPO's), the critic's Adam state, counters.
#[derive(Debug, Clone)]
pub struct Trpo {
    cfg: TrpoConfig,
    /// Holds `theta`, the RNG, the envs' current observations and the step
    /// and episode counters; its own update and optimizer are never used.
    inner: Ppo,
    loss: TrpoLoss,
    critic_adam: Adam,
    critic: Range<usize>,
    updates: u64,
    opt_steps: u64,
    last_step: Option<PolicyStep>,
}

impl Trpo {
    /// A learner for the given spaces, seeded by `seed` (initialisation,
    /// action sampling, the update's shuffles and CG's start, and the envs'
    /// first reset all derive from it). The network's initialisation is
    /// PPO's for the same seed and net config.
    pub fn new(cfg: TrpoConfig, obs_space: &Space, act_space: &Space, seed: u64) -> Result<Self> {
        cfg.check()?;
        let inner = Ppo::new(cfg.collector(), obs_space, act_space, seed)?;
        let image = natural::image_shape(inner.net(), obs_space);
        let loss = TrpoLoss::new(inner.net().clone(), cfg.normalize_advantage, image);
        let critic = inner.layout().part_range(NetPart::Critic);
        let critic_adam = Adam::new(critic.len(), cfg.adam_eps);
        Ok(Trpo {
            cfg,
            inner,
            loss,
            critic_adam,
            critic,
            updates: 0,
            opt_steps: 0,
            last_step: None,
        })
    }

    /// The config.
    pub fn config(&self) -> &TrpoConfig {
        &self.cfg
    }

    /// The network.
    pub fn net(&self) -> &ActorCritic {
        self.inner.net()
    }

    /// The parameter layout (actor first, then the critic).
    pub fn layout(&self) -> &ParamLayout {
        self.inner.layout()
    }

    /// The current parameters (flat).
    pub fn params(&self) -> &[f32] {
        self.inner.params()
    }

    /// Sets the parameters (the critic's Adam state is kept).
    pub fn restore(&mut self, params: &[f32]) -> Result<()> {
        self.inner.restore(params)
    }

    /// Restarts learning: a fresh network (as [`Ppo::reinit`]) and a fresh
    /// critic Adam state; envs and counters continue.
    pub fn reinit(&mut self) {
        self.inner.reinit();
        self.critic_adam = Adam::new(self.critic.len(), self.cfg.adam_eps);
    }

    /// What the last update's policy step did (None before the first).
    pub fn last_policy_step(&self) -> Option<&PolicyStep> {
        self.last_step.as_ref()
    }

    /// `(F + λI) v` at the current parameters on the batch `mb`: `F` the
    /// Fisher matrix of the policy (the Hessian of the mean
    /// `KL(π_θ ‖ π_current)` at the current θ), `λ` = `cg_damping`, `v` a
    /// vector over the actor's entries (the first
    /// `layout().part_range(NetPart::Actor).end` of the flat vector). The
    /// product conjugate gradient uses in [`Trpo::update`]; public for
    /// checks and for adapters that want natural-gradient directions.
    pub fn fisher_vector_product(&self, mb: &Minibatch, v: &[f32]) -> Result<Vec<f32>> {
        let net = self.inner.net();
        let image = natural::image_shape(net, &self.inner.obs_space);
        let pb = natural::PolicyBatch::new(net, mb, self.cfg.normalize_advantage, image);
        if v.len() != pb.n_actor || mb.is_empty() {
            return Err(AgentError::Length {
                what: "Fisher-vector product's vector (the actor's entries)".into(),
                expected: pb.n_actor,
                got: v.len(),
            });
        }
        let d = pb.dists(self.params())?;
        let lambda = self.cfg.cg_damping as f32;
        let mut f = pb.fisher_vector(self.params(), &d, v)?;
        f.iter_mut().zip(v).for_each(|(fi, vi)| *fi += lambda * vi);
        Ok(f)
    }

    /// Turns recording of each episode's observations on or off.
    pub fn set_record_states(&mut self, on: bool) {
        self.inner.set_record_states(on)
    }

    /// Forgets the envs' current observations (the next collect resets).
    pub fn forget_envs(&mut self) {
        self.inner.forget_envs()
    }

    /// Env steps taken so far (all envs).
    pub fn env_steps(&self) -> u64 {
        self.inner.env_steps()
    }

    /// Episodes finished so far.
    pub fn episodes(&self) -> u64 {
        self.inner.episodes()
    }

    /// Updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Parameter steps taken so far (one policy step per update, whether
    /// or not the line search accepted it, plus every critic Adam step).
    pub fn optimizer_steps(&self) -> u64 {
        self.opt_steps
    }

    /// The action for one observation: sampled (advancing the RNG), or the
    /// mode when `deterministic`.
    pub fn act(&mut self, obs: &[f32], deterministic: bool) -> Result<nsrl_envs::Action> {
        self.inner.act(obs, deterministic)
    }

    /// Collects `n_steps` steps in each of the vector env's `n_envs` envs
    /// and computes GAE ([`Ppo::collect`]'s rules: the first call resets the
    /// envs with the seed, episodes span rollouts, truncation-aware
    /// bootstrap). An env count other than `n_envs` is refused (the error
    /// names `ppo.n_envs`, the collector's field: it is `trpo.n_envs`).
    pub fn collect(&mut self, envs: &mut dyn VectorEnv) -> Result<Rollout> {
        self.inner.collect(envs)
    }
}

impl Learner for Trpo {
    fn collect(&mut self, envs: &mut dyn VectorEnv) -> Result<Rollout> {
        Trpo::collect(self, envs)
    }

    fn update(&mut self, rollout: &Rollout, hook: &mut dyn UpdateHook) -> Result<UpdateStats> {
        Trpo::update(self, rollout, hook)
    }

    fn params(&self) -> &[f32] {
        Trpo::params(self)
    }

    fn layout(&self) -> &ParamLayout {
        Trpo::layout(self)
    }

    fn restore(&mut self, params: &[f32]) -> Result<()> {
        Trpo::restore(self, params)
    }

    fn reinit(&mut self) {
        Trpo::reinit(self)
    }

    /// The critic's Adam state (moments over the critic's entries only).
    fn optimizer_state(&self) -> OptimizerState {
        let mut moments = self.critic_adam.m.clone();
        moments.extend_from_slice(&self.critic_adam.v);
        OptimizerState {
            step: self.critic_adam.t,
            moments,
        }
    }

    fn set_optimizer_state(&mut self, state: &OptimizerState) -> Result<()> {
        let n = self.critic_adam.m.len();
        if state.moments.len() != 2 * n {
            return Err(AgentError::Length {
                what: "optimizer state (the critic's Adam)".into(),
                expected: 2 * n,
                got: state.moments.len(),
            });
        }
        self.critic_adam.t = state.step;
        self.critic_adam.m.copy_from_slice(&state.moments[..n]);
        self.critic_adam.v.copy_from_slice(&state.moments[n..]);
        Ok(())
    }

    fn loss(&self) -> &dyn MinibatchLoss {
        &self.loss
    }

    fn env_steps(&self) -> u64 {
        Trpo::env_steps(self)
    }

    fn updates(&self) -> u64 {
        Trpo::updates(self)
    }

    /// Ignored: TRPO's critic learning rate is constant (sb3-contrib's
    /// default schedule) and the policy step has no learning rate.
    fn set_lr_horizon(&mut self, horizon: LrHorizon) {
        let _ = horizon;
    }
}
