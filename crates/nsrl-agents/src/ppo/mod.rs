//! Proximal Policy Optimization (Schulman et al. 2017; thesis Eq. 3.7–3.8),
//! as practitioners know it from Stable-Baselines3 and CleanRL.
//!
//! One update = [`Ppo::collect`] (`n_steps` steps in each of `n_envs`
//! envs, GAE(λ) with truncation-aware bootstrapping) then [`Ppo::update`]
//! (`n_epochs` passes over shuffled minibatches of `batch_size`: advantage
//! normalisation per minibatch, clipped surrogate, optional value clipping,
//! entropy bonus, global gradient-norm clipping, Adam, optional linear
//! learning-rate annealing, early stop when the approximate KL exceeds
//! `1.5 · target_kl`, as SB3).
//!
//! Loss per minibatch (SB3's convention):
//! `L = −mean(min(r·Â, clip(r, 1−ε, 1+ε)·Â)) + vf_coef · mean((V − R)²) −
//! ent_coef · mean(H)`, with `r = exp(log π − log π_old)`; with value
//! clipping the squared error is `max((V − R)², (V_old + clip(V − V_old,
//! −ε_v, ε_v) − R)²)` (CleanRL's form).
//!
//! # The stepwise API (what methods build on)
//!
//! ```no_run
//! use nsrl_agents::{hook::NoHook, ppo::{Ppo, PpoConfig}};
//! use nsrl_envs::vector::{SyncVectorEnv, VectorEnv};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! nsrl_agents::single_threaded();
//! let cfg = PpoConfig::preset("sb3")?;
//! let mut envs = SyncVectorEnv::make("cartpole", cfg.n_envs, 0)?;
//! let (obs_space, act_space) =
//!     (envs.single_observation_space().clone(), envs.single_action_space().clone());
//! let mut ppo = Ppo::new(cfg, &obs_space, &act_space, 0)?;
//! while ppo.env_steps() < 100_000 {
//!     let rollout = ppo.collect(&mut envs)?;          // episodes in rollout.episodes
//!     let stats = ppo.update(&rollout, &mut NoHook)?; // losses, KL, layer deltas
//!     let _d_c = stats.policy_change();               // DARL's Eq. 3.5
//! }
//! # Ok(()) }
//! ```
//!
//! Gradient plumbing: every gradient is a flat `Vec<f32>` laid out by
//! [`Ppo::layout`]; an [`UpdateHook`] sees and may rewrite it before the
//! step, and can call [`GradContext::loss_grad_with`] for another parameter
//! set. [`Ppo::snapshot`] / [`Ppo::restore`] copy the parameters,
//! [`Ppo::reinit`] restarts with a fresh network and optimizer, and
//! [`Ppo::save`] / [`Ppo::load`] checkpoint everything (see
//! [`crate::checkpoint`]). [`Ppo`] implements [`Learner`], the interface
//! the generic gradient-method driver runs, which gives the same numbers as
//! the inherent methods (tested).
//!
//! # Engines, encoders, speed
//!
//! Minibatch gradients come from the hand-written fused MLP gradient
//! ([`crate::fused`], the default `grad_engine = "fused"`) or from candle's
//! autodiff (`"candle"`, the reference; used automatically for networks with
//! an image encoder, `net.encoder = "thesis"`, and for hooks that add loss
//! terms). Measured with `nsrl bench ppo` on this 2-core machine (one
//! thread, other jobs running): the `sb3` preset trains CartPole at about
//! 20–24 k steps/s with the fused engine and 7 k with candle's (≈ 0.23 ms
//! versus 0.8 ms per 64-sample minibatch update: candle spends its time in
//! per-op dispatch and allocation of ≈ 60 graph ops, and, before
//! [`crate::fast_tanh`], a third of it in libm's `tanhf`).
//!
//! # Threads
//!
//! A learner runs on the calling thread. candle's CPU matmul asks for
//! `RAYON_NUM_THREADS` threads (default: all cores) on every call; on these
//! small networks one thread is faster and makes a run independent of the
//! machine, so call [`crate::single_threaded`] once at program start (the
//! `nsrl` binary does). Results are bit-identical either way for a given
//! thread count.
//!
//! # Files
//!
//! `config.rs` (hyperparameters and presets), `loss.rs` (the minibatch loss
//! and its gradient), `collect.rs` (rollouts), this file (the learner: state,
//! update, [`Learner`] implementation). [`UpdateStats`] and [`LrHorizon`]
//! live in [`crate::learner`] and are re-exported here.

mod collect;
mod config;
mod loss;
#[cfg(test)]
mod tests;

pub use crate::learner::{explained_variance, LrHorizon, UpdateStats};
pub use crate::loss::LossGrad;
pub use config::{GradEngine, PpoConfig, PRESETS};
pub use loss::PpoLoss;

use nsrl_envs::{Space, VectorEnv};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::adam::Adam;
use crate::error::{AgentError, Result};
use crate::hook::{GradContext, UpdateHook};
use crate::layout::{l2, layer_deltas, ParamLayout};
use crate::learner::{Learner, OptimizerState};
use crate::loss::MinibatchLoss;
use crate::policy::ActorCritic;
use crate::rollout::{Minibatch, Rollout};
use collect::check_len;

/// A PPO learner: network parameters, Adam state, RNG and the env-facing
/// state between rollouts (current observations, counters).
#[derive(Debug, Clone)]
pub struct Ppo {
    pub(crate) cfg: PpoConfig,
    pub(crate) loss: PpoLoss,
    pub(crate) theta: Vec<f32>,
    pub(crate) adam: Adam,
    pub(crate) rng: ChaCha8Rng,
    pub(crate) seed: u64,
    pub(crate) reinits: u64,
    pub(crate) horizon: Option<LrHorizon>,
    pub(crate) obs: Option<Vec<f32>>,
    pub(crate) record_states: bool,
    pub(crate) ep_states: Vec<Vec<f32>>,
    pub(crate) env_steps: u64,
    pub(crate) episodes: u64,
    pub(crate) updates: u64,
    pub(crate) opt_steps: u64,
    pub(crate) obs_space: Space,
    pub(crate) act_space: Space,
}

impl Ppo {
    /// A learner for the given spaces, seeded by `seed` (the network's
    /// initialisation, action sampling, minibatch shuffling and the envs'
    /// first reset all derive from it).
    pub fn new(cfg: PpoConfig, obs_space: &Space, act_space: &Space, seed: u64) -> Result<Self> {
        cfg.check()?;
        let net = ActorCritic::new(&cfg.net, obs_space, act_space)?;
        let theta = net.init_params(&mut init_rng(seed, 0));
        let adam = Adam::new(theta.len(), cfg.adam_eps);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(0);
        let loss = PpoLoss::new(net, &cfg);
        Ok(Ppo {
            cfg,
            loss,
            theta,
            adam,
            rng,
            seed,
            reinits: 0,
            horizon: None,
            obs: None,
            record_states: false,
            ep_states: Vec::new(),
            env_steps: 0,
            episodes: 0,
            updates: 0,
            opt_steps: 0,
            obs_space: obs_space.clone(),
            act_space: act_space.clone(),
        })
    }

    /// The resolved config.
    pub fn config(&self) -> &PpoConfig {
        &self.cfg
    }

    /// The network.
    pub fn net(&self) -> &ActorCritic {
        self.loss.net()
    }

    /// The loss (for evaluating gradients outside an update).
    pub fn loss(&self) -> &PpoLoss {
        &self.loss
    }

    /// The parameter layout (names, shapes, offsets).
    pub fn layout(&self) -> &ParamLayout {
        self.loss.net().layout()
    }

    /// The current parameters (flat).
    pub fn params(&self) -> &[f32] {
        &self.theta
    }

    /// A copy of the current parameters.
    pub fn snapshot(&self) -> Vec<f32> {
        self.theta.clone()
    }

    /// Sets the parameters (Adam state is kept).
    pub fn restore(&mut self, params: &[f32]) -> Result<()> {
        if params.len() != self.theta.len() {
            return Err(AgentError::Length {
                what: "parameter snapshot".into(),
                expected: self.theta.len(),
                got: params.len(),
            });
        }
        self.theta.copy_from_slice(params);
        Ok(())
    }

    /// The policy's tensors as `(name, values, ‖values‖₂)`.
    pub fn layer_weights(&self) -> Vec<(String, &[f32], f64)> {
        self.layout()
            .entries
            .iter()
            .map(|e| {
                (
                    e.name.clone(),
                    e.slice(&self.theta),
                    l2(e.slice(&self.theta)),
                )
            })
            .collect()
    }

    /// Restarts learning: a fresh network (a new initialisation, derived from
    /// the seed and the number of restarts) and a fresh Adam state. The envs
    /// and counters continue.
    pub fn reinit(&mut self) {
        self.reinits += 1;
        self.theta = self
            .net()
            .init_params(&mut init_rng(self.seed, self.reinits));
        self.adam = Adam::new(self.theta.len(), self.cfg.adam_eps);
    }

    /// Sets the run's length for learning-rate annealing (`anneal_lr`).
    /// Without a horizon the learning rate stays constant.
    pub fn set_lr_horizon(&mut self, horizon: LrHorizon) {
        self.horizon = Some(horizon);
    }

    /// Turns recording of each episode's observations on or off
    /// ([`crate::rollout::FinishedEpisode::states`]).
    pub fn set_record_states(&mut self, on: bool) {
        self.record_states = on;
    }

    /// Env steps taken so far (all envs).
    pub fn env_steps(&self) -> u64 {
        self.env_steps
    }

    /// Episodes finished so far.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// Updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Optimizer steps taken so far.
    pub fn optimizer_steps(&self) -> u64 {
        self.opt_steps
    }

    /// The seed the learner gives the vector env's first reset (sub-env `i`
    /// gets `env_seed() + i`).
    pub fn env_seed(&self) -> u64 {
        self.seed
    }

    /// The learning rate the next update will use.
    pub fn current_lr(&self) -> f64 {
        let lr = self.cfg.learning_rate;
        if !self.cfg.anneal_lr {
            return lr;
        }
        let frac = match self.horizon {
            None => 0.0,
            Some(LrHorizon::Steps(n)) => self.env_steps as f64 / n.max(1) as f64,
            Some(LrHorizon::Episodes(n)) => self.episodes as f64 / n.max(1) as f64,
        };
        lr * (1.0 - frac).max(0.0)
    }

    /// The action for one observation: sampled, or the mode when
    /// `deterministic`. Uses (and advances) the learner's RNG when sampling.
    pub fn act(&mut self, obs: &[f32], deterministic: bool) -> Result<nsrl_envs::Action> {
        let net = self.loss.net();
        check_len(obs, net.obs_dim())?;
        let out = net.act_batch(&self.theta, obs, 1, deterministic, &mut self.rng)?;
        Ok(net.action_kind().to_env_action(&out.actions[0]))
    }

    /// The loss and flat gradient of the current parameters on `mb`
    /// (no optimizer step).
    pub fn loss_grad(&self, mb: &Minibatch) -> Result<LossGrad> {
        self.loss.loss_and_grad(&self.theta, mb, None)
    }

    /// The loss and flat gradient evaluated with `params` (another parameter
    /// set of this layout) on `mb` — DARL's `g_k`.
    pub fn loss_grad_with(&self, params: &[f32], mb: &Minibatch) -> Result<LossGrad> {
        self.loss.loss_and_grad(params, mb, None)
    }

    /// Clips `grad` to `max_grad_norm` and takes one Adam step with it at
    /// learning rate `lr`. Returns the norm before clipping.
    pub fn apply_gradient(&mut self, grad: &mut [f32], lr: f64) -> Result<f64> {
        if grad.len() != self.theta.len() {
            return Err(AgentError::Length {
                what: "flat gradient".into(),
                expected: self.theta.len(),
                got: grad.len(),
            });
        }
        let norm = l2(grad);
        if !norm.is_finite() {
            return Err(AgentError::NonFinite("gradient".into()));
        }
        let max = self.cfg.max_grad_norm;
        if max > 0.0 && norm > max {
            // torch.nn.utils.clip_grad_norm_: scale by max / (norm + 1e-6).
            let s = (max / (norm + 1e-6)) as f32;
            grad.iter_mut().for_each(|g| *g *= s);
        }
        self.adam.step(&mut self.theta, grad, lr);
        self.opt_steps += 1;
        Ok(norm)
    }

    /// One PPO update on `rollout` (advantages must be computed: rollouts
    /// from [`Ppo::collect`] are). `hook` sees every minibatch gradient.
    pub fn update(&mut self, rollout: &Rollout, hook: &mut dyn UpdateHook) -> Result<UpdateStats> {
        self.update_with(rollout, hook, None)
    }

    /// [`Ppo::update`] with the minibatch order given: epoch `e` visits the
    /// rollout's transitions in the order `orders[e]` (a permutation of
    /// `0..rollout.len()`), cut into minibatches of `batch_size`, instead of
    /// a shuffle drawn from the learner's RNG (which is left untouched). For
    /// replaying another library's update step for step (SB3's, in
    /// `tests/sb3_update.rs`).
    pub fn update_in_order(
        &mut self,
        rollout: &Rollout,
        hook: &mut dyn UpdateHook,
        orders: &[Vec<usize>],
    ) -> Result<UpdateStats> {
        let n = rollout.len();
        if orders.len() != self.cfg.n_epochs {
            return Err(AgentError::Length {
                what: "minibatch orders (one per epoch)".into(),
                expected: self.cfg.n_epochs,
                got: orders.len(),
            });
        }
        for o in orders {
            let mut seen = vec![false; n];
            if o.len() != n
                || !o
                    .iter()
                    .all(|&i| i < n && !std::mem::replace(&mut seen[i], true))
            {
                return Err(AgentError::Length {
                    what: "minibatch order (a permutation of the rollout's transitions)".into(),
                    expected: n,
                    got: o.len(),
                });
            }
        }
        self.update_with(rollout, hook, Some(orders))
    }

    fn update_with(
        &mut self,
        rollout: &Rollout,
        hook: &mut dyn UpdateHook,
        orders: Option<&[Vec<usize>]>,
    ) -> Result<UpdateStats> {
        let n = rollout.len();
        if n == 0 || rollout.advantages.len() != n {
            return Err(AgentError::Length {
                what: "rollout advantages (call compute_advantages)".into(),
                expected: n,
                got: rollout.advantages.len(),
            });
        }
        let lr = self.current_lr();
        let before = self.theta.clone();
        let mut idx: Vec<usize> = (0..n).collect();
        let (mut pl, mut vl, mut ent, mut kl, mut cf, mut gn) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let mut steps = 0usize;
        let mut epochs = 0usize;
        let mut early = false;
        'epochs: for epoch in 0..self.cfg.n_epochs {
            epochs += 1;
            match orders {
                Some(o) => idx.clone_from(&o[epoch]),
                None => idx.shuffle(&mut self.rng),
            }
            for (index, chunk) in idx.chunks(self.cfg.batch_size).enumerate() {
                let mb = rollout.minibatch(chunk);
                let mut lg = self
                    .loss
                    .loss_and_grad(&self.theta, &mb, Some(&mut *hook))?;
                if self.cfg.target_kl > 0.0 && lg.approx_kl > 1.5 * self.cfg.target_kl {
                    early = true;
                    break 'epochs;
                }
                let mut ctx = GradContext {
                    grad: &mut lg.grad,
                    params: &self.theta,
                    layout: self.loss.net().layout(),
                    minibatch: &mb,
                    epoch,
                    index,
                    step: self.opt_steps,
                    loss: &self.loss,
                };
                hook.on_gradient(&mut ctx)?;
                gn += self.apply_gradient(&mut lg.grad, lr)?;
                pl += lg.policy_loss;
                vl += lg.value_loss;
                ent += lg.entropy;
                kl += lg.approx_kl;
                cf += lg.clip_fraction;
                steps += 1;
            }
        }
        self.updates += 1;
        let k = steps.max(1) as f64;
        Ok(UpdateStats {
            policy_loss: pl / k,
            value_loss: vl / k,
            entropy: ent / k,
            approx_kl: kl / k,
            clip_fraction: cf / k,
            grad_norm: gn / k,
            explained_variance: explained_variance(&rollout.values, &rollout.returns),
            learning_rate: lr,
            minibatch_steps: steps,
            epochs,
            early_stopped: early,
            layer_deltas: layer_deltas(self.layout(), &before, &self.theta),
        })
    }
}

/// The RNG for network initialisation number `k` (0 = the first).
fn init_rng(seed: u64, k: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(1 + k);
    r
}

impl Learner for Ppo {
    fn collect(&mut self, envs: &mut dyn VectorEnv) -> Result<Rollout> {
        Ppo::collect(self, envs)
    }

    fn update(&mut self, rollout: &Rollout, hook: &mut dyn UpdateHook) -> Result<UpdateStats> {
        Ppo::update(self, rollout, hook)
    }

    fn params(&self) -> &[f32] {
        Ppo::params(self)
    }

    fn layout(&self) -> &ParamLayout {
        Ppo::layout(self)
    }

    fn snapshot(&self) -> Vec<f32> {
        Ppo::snapshot(self)
    }

    fn restore(&mut self, params: &[f32]) -> Result<()> {
        Ppo::restore(self, params)
    }

    fn reinit(&mut self) {
        Ppo::reinit(self)
    }

    fn optimizer_state(&self) -> OptimizerState {
        let mut moments = self.adam.m.clone();
        moments.extend_from_slice(&self.adam.v);
        OptimizerState {
            step: self.adam.t,
            moments,
        }
    }

    fn set_optimizer_state(&mut self, state: &OptimizerState) -> Result<()> {
        let n = self.adam.m.len();
        if state.moments.len() != 2 * n {
            return Err(AgentError::Length {
                what: "optimizer state".into(),
                expected: 2 * n,
                got: state.moments.len(),
            });
        }
        self.adam.t = state.step;
        self.adam.m.copy_from_slice(&state.moments[..n]);
        self.adam.v.copy_from_slice(&state.moments[n..]);
        Ok(())
    }

    fn loss(&self) -> &dyn MinibatchLoss {
        &self.loss
    }

    fn env_steps(&self) -> u64 {
        Ppo::env_steps(self)
    }

    fn updates(&self) -> u64 {
        Ppo::updates(self)
    }

    fn set_lr_horizon(&mut self, horizon: LrHorizon) {
        Ppo::set_lr_horizon(self, horizon)
    }
}
