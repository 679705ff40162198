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
//! [`crate::checkpoint`]).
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

use candle_core::Tensor;
use nsrl_envs::{Space, VectorEnv};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::adam::Adam;
use crate::error::{AgentError, Result};
use crate::hook::{GradContext, LossContext, UpdateHook};
use crate::layout::{l2, layer_deltas, policy_change, LayerDelta, ParamLayout};
use crate::policy::{ActorCritic, NetConfig};
use crate::rollout::{FinishedEpisode, Minibatch, Rollout};

/// The preset names [`PpoConfig::preset`] knows.
pub const PRESETS: [&str; 3] = ["sb3", "cleanrl", "thesis"];

/// PPO hyperparameters. TOML/serde with unknown fields rejected; see
/// [`PpoConfig::check`] for the allowed ranges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoConfig {
    /// Parallel envs per learner (1..=1024).
    pub n_envs: usize,
    /// Steps per env per rollout (1..=1_000_000).
    pub n_steps: usize,
    /// Minibatch size (1..=n_envs·n_steps); the last minibatch of an epoch
    /// may be smaller (as SB3).
    pub batch_size: usize,
    /// Passes over the rollout per update (1..=1000).
    pub n_epochs: usize,
    /// Adam learning rate, in (0, 1].
    pub learning_rate: f64,
    /// Anneal the learning rate linearly to 0 over the run's budget
    /// ([`Ppo::set_lr_horizon`]).
    pub anneal_lr: bool,
    /// Discount γ, in [0, 1].
    pub gamma: f64,
    /// GAE λ, in [0, 1].
    pub gae_lambda: f64,
    /// Surrogate clip range ε, in (0, 10].
    pub clip_range: f64,
    /// Value clip range ε_v; 0 turns value clipping off. In [0, 1e6].
    pub clip_range_vf: f64,
    /// Normalise advantages per minibatch (mean 0, unbiased std 1).
    pub normalize_advantage: bool,
    /// Entropy bonus coefficient, in [0, 10].
    pub ent_coef: f64,
    /// Value-loss coefficient on the mean squared error, in [0, 100].
    pub vf_coef: f64,
    /// Global gradient-norm clip; 0 turns clipping off. In [0, 1e6].
    pub max_grad_norm: f64,
    /// Early-stop an update's epochs when the approximate KL of a minibatch
    /// exceeds `1.5 · target_kl` (SB3's rule); 0 turns it off. In [0, 10].
    pub target_kl: f64,
    /// Adam ε, in (0, 1).
    pub adam_eps: f64,
    /// How minibatch gradients are computed (`fused` or `candle`).
    pub grad_engine: GradEngine,
    /// Network shape and initialisation.
    pub net: NetConfig,
}

/// How the PPO loss gradient is computed. Both give the same gradient up to
/// float rounding (tested); runs are deterministic with either, but the two
/// engines' parameters differ in the last bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GradEngine {
    /// The hand-written forward/backward of [`crate::fused`] (fast; the
    /// default). A hook that adds a loss term ([`UpdateHook::adds_loss`])
    /// switches that update to `candle`.
    Fused,
    /// candle's autodiff on the graph of [`ActorCritic::evaluate`] (the
    /// reference, and the only engine that takes extra loss terms).
    Candle,
}

impl PpoConfig {
    /// Stable-Baselines3's PPO defaults (`PPO("MlpPolicy", env)`): 1 env,
    /// 2048 steps, minibatch 64, 10 epochs, lr 3e-4, γ 0.99, λ 0.95,
    /// clip 0.2, no value clipping, vf_coef 0.5, ent_coef 0, grad clip 0.5,
    /// Adam ε 1e-5, separate 64-64 tanh actor and critic, orthogonal init.
    pub fn sb3() -> Self {
        PpoConfig {
            n_envs: 1,
            n_steps: 2048,
            batch_size: 64,
            n_epochs: 10,
            learning_rate: 3e-4,
            anneal_lr: false,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_range: 0.2,
            clip_range_vf: 0.0,
            normalize_advantage: true,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            target_kl: 0.0,
            adam_eps: 1e-5,
            grad_engine: GradEngine::Fused,
            net: NetConfig::default(),
        }
    }

    /// CleanRL's `ppo.py` defaults: 4 envs × 128 steps, 4 minibatches
    /// (of 128), 4 epochs, lr 2.5e-4 annealed, value clipping 0.2,
    /// ent_coef 0.01. CleanRL's value loss is `0.5 · mean(...)` with
    /// vf_coef 0.5, which is vf_coef 0.25 in this crate's convention.
    pub fn cleanrl() -> Self {
        PpoConfig {
            n_envs: 4,
            n_steps: 128,
            batch_size: 128,
            n_epochs: 4,
            learning_rate: 2.5e-4,
            anneal_lr: true,
            clip_range_vf: 0.2,
            ent_coef: 0.01,
            vf_coef: 0.25,
            ..Self::sb3()
        }
    }

    /// The thesis's Table 3.2 (CartPole/LunarLander): two hidden layers of
    /// 64, lr 1e-3, batch 128 — read as one update per 128 steps of one env;
    /// the thesis does not give epochs or minibatches, so 4 epochs of 32 are
    /// used (the prototype in `findings/darl-cartpole-study.md`).
    pub fn thesis() -> Self {
        PpoConfig {
            n_envs: 1,
            n_steps: 128,
            batch_size: 32,
            n_epochs: 4,
            learning_rate: 1e-3,
            ..Self::sb3()
        }
    }

    /// A preset by name (`sb3`, `cleanrl`, `thesis`).
    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "sb3" => Ok(Self::sb3()),
            "cleanrl" => Ok(Self::cleanrl()),
            "thesis" => Ok(Self::thesis()),
            _ => Err(AgentError::UnknownPreset {
                name: name.to_string(),
                allowed: PRESETS.join(", "),
            }),
        }
    }

    /// Checks every field; the error names the field (as `ppo.<field>`) and
    /// its allowed range.
    pub fn check(&self) -> Result<()> {
        fn int(name: &str, v: usize, lo: usize, hi: usize) -> Result<()> {
            if v < lo || v > hi {
                return Err(AgentError::config(
                    &format!("ppo.{name}"),
                    v,
                    &format!("{lo}..={hi}"),
                ));
            }
            Ok(())
        }
        fn real(name: &str, v: f64, ok: bool, allowed: &str) -> Result<()> {
            if !ok || !v.is_finite() {
                return Err(AgentError::config(&format!("ppo.{name}"), v, allowed));
            }
            Ok(())
        }
        int("n_envs", self.n_envs, 1, 1024)?;
        int("n_steps", self.n_steps, 1, 1_000_000)?;
        int("batch_size", self.batch_size, 1, self.n_envs * self.n_steps)?;
        int("n_epochs", self.n_epochs, 1, 1000)?;
        let lr = self.learning_rate;
        real("learning_rate", lr, lr > 0.0 && lr <= 1.0, "(0, 1]")?;
        real(
            "gamma",
            self.gamma,
            (0.0..=1.0).contains(&self.gamma),
            "[0, 1]",
        )?;
        let lam = self.gae_lambda;
        real("gae_lambda", lam, (0.0..=1.0).contains(&lam), "[0, 1]")?;
        let c = self.clip_range;
        real("clip_range", c, c > 0.0 && c <= 10.0, "(0, 10]")?;
        let cv = self.clip_range_vf;
        real(
            "clip_range_vf",
            cv,
            (0.0..=1e6).contains(&cv),
            "[0, 1e6] (0 = off)",
        )?;
        let e = self.ent_coef;
        real("ent_coef", e, (0.0..=10.0).contains(&e), "[0, 10]")?;
        let v = self.vf_coef;
        real("vf_coef", v, (0.0..=100.0).contains(&v), "[0, 100]")?;
        let g = self.max_grad_norm;
        real(
            "max_grad_norm",
            g,
            (0.0..=1e6).contains(&g),
            "[0, 1e6] (0 = off)",
        )?;
        let k = self.target_kl;
        real(
            "target_kl",
            k,
            (0.0..=10.0).contains(&k),
            "[0, 10] (0 = off)",
        )?;
        let ae = self.adam_eps;
        real("adam_eps", ae, ae > 0.0 && ae < 1.0, "(0, 1)")?;
        self.net.check("ppo.net.")
    }
}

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

/// The PPO loss of a network (everything [`GradContext::loss_grad_with`]
/// needs to evaluate it with another parameter set).
#[derive(Debug, Clone)]
pub struct PpoLoss {
    net: ActorCritic,
    engine: GradEngine,
    clip_range: f64,
    clip_range_vf: f64,
    vf_coef: f64,
    ent_coef: f64,
    normalize_advantage: bool,
}

impl PpoLoss {
    /// The network.
    pub fn net(&self) -> &ActorCritic {
        &self.net
    }

    /// The loss and its flat gradient with parameters `theta` on `mb`,
    /// including a hook's extra term when `hook` is given.
    pub fn loss_and_grad(
        &self,
        theta: &[f32],
        mb: &Minibatch,
        hook: Option<&mut dyn UpdateHook>,
    ) -> Result<LossGrad> {
        let n = self.net.layout().len();
        if theta.len() != n {
            return Err(AgentError::Length {
                what: "parameter vector".into(),
                expected: n,
                got: theta.len(),
            });
        }
        let b = mb.len();
        if b == 0 {
            return Err(AgentError::Length {
                what: "minibatch".into(),
                expected: 1,
                got: 0,
            });
        }
        let adds = hook.as_ref().is_some_and(|h| h.adds_loss());
        if self.engine == GradEngine::Fused && !adds && !self.net.has_encoder() {
            return Ok(self.fused(theta, mb));
        }
        let dev = self.net.device();
        let vars = self.net.vars(theta)?;
        let obs = self.net.obs_tensor(&mb.obs, b)?;
        let acts = self.net.actions_tensor(&mb.actions, b)?;
        let ev = self.net.evaluate(&vars, &obs, &acts)?;

        let adv = normalised(&mb.advantages, self.normalize_advantage);
        let adv_t = Tensor::from_vec(adv, b, dev)?;
        let old_lp = Tensor::from_slice(&mb.old_log_probs, b, dev)?;
        let ratio = (&ev.log_prob - &old_lp)?.exp()?;
        let c = self.clip_range;
        let surr1 = (&ratio * &adv_t)?;
        let surr2 = (ratio.clamp(1.0 - c, 1.0 + c)? * &adv_t)?;
        let policy_loss = surr1.minimum(&surr2)?.mean_all()?.neg()?;
        let ret = Tensor::from_slice(&mb.returns, b, dev)?;
        let value_loss = if self.clip_range_vf > 0.0 {
            let old_v = Tensor::from_slice(&mb.old_values, b, dev)?;
            let cv = self.clip_range_vf;
            let v_clip = (&old_v + (&ev.value - &old_v)?.clamp(-cv, cv)?)?;
            let a = (&ev.value - &ret)?.sqr()?;
            let bb = (v_clip - &ret)?.sqr()?;
            a.maximum(&bb)?.mean_all()?
        } else {
            (&ev.value - &ret)?.sqr()?.mean_all()?
        };
        let entropy = ev.entropy.mean_all()?;
        let mut loss =
            ((&policy_loss + (&value_loss * self.vf_coef)?)? - (&entropy * self.ent_coef)?)?;
        if let Some(h) = hook {
            let ctx = LossContext {
                net: &self.net,
                vars: &vars,
                obs: &obs,
                minibatch: mb,
            };
            if let Some(extra) = h.extra_loss(&ctx)? {
                loss = (loss + extra)?;
            }
        }
        let grads = loss.backward()?;
        let grad = self.net.flat_grad(&vars, &grads)?;
        let (approx_kl, clip_fraction) = ratio_stats(&ratio.to_vec1::<f32>()?, c);
        Ok(LossGrad {
            loss: loss.to_scalar::<f32>()? as f64,
            policy_loss: policy_loss.to_scalar::<f32>()? as f64,
            value_loss: value_loss.to_scalar::<f32>()? as f64,
            entropy: entropy.to_scalar::<f32>()? as f64,
            approx_kl,
            clip_fraction,
            grad,
        })
    }

    fn fused(&self, theta: &[f32], mb: &Minibatch) -> LossGrad {
        let adv = normalised(&mb.advantages, self.normalize_advantage);
        let coefs = crate::fused::Coefs {
            clip_range: self.clip_range,
            clip_range_vf: self.clip_range_vf,
            vf_coef: self.vf_coef,
            ent_coef: self.ent_coef,
        };
        let o = crate::fused::loss_and_grad(&self.net, theta, mb, &adv, &coefs);
        let (approx_kl, clip_fraction) = ratio_stats(&o.ratios, self.clip_range);
        LossGrad {
            loss: o.loss,
            policy_loss: o.policy_loss,
            value_loss: o.value_loss,
            entropy: o.entropy,
            approx_kl,
            clip_fraction,
            grad: o.grad,
        }
    }
}

/// `(approx KL = mean((r − 1) − log r), fraction with |r − 1| > clip)`.
fn ratio_stats(r: &[f32], clip: f64) -> (f64, f64) {
    let (mut kl, mut clipped) = (0f64, 0usize);
    for &x in r {
        let x = x as f64;
        kl += (x - 1.0) - x.ln();
        if (x - 1.0).abs() > clip {
            clipped += 1;
        }
    }
    let n = r.len().max(1) as f64;
    (kl / n, clipped as f64 / n)
}

/// Advantages normalised to mean 0 and unbiased standard deviation 1
/// (`(a − mean) / (std + 1e-8)`, as SB3); unchanged for a single sample or
/// when `on` is false.
fn normalised(a: &[f32], on: bool) -> Vec<f32> {
    if !on || a.len() < 2 {
        return a.to_vec();
    }
    let n = a.len() as f64;
    let mean = a.iter().map(|&x| x as f64).sum::<f64>() / n;
    let var = a.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let sd = var.sqrt() + 1e-8;
    a.iter().map(|&x| ((x as f64 - mean) / sd) as f32).collect()
}

/// What one [`Ppo::update`] did.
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
    /// Epochs started (fewer than `n_epochs` after a KL early stop).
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
        let loss = PpoLoss {
            net,
            engine: cfg.grad_engine,
            clip_range: cfg.clip_range,
            clip_range_vf: cfg.clip_range_vf,
            vf_coef: cfg.vf_coef,
            ent_coef: cfg.ent_coef,
            normalize_advantage: cfg.normalize_advantage,
        };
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

    /// The current observations of the vector env `[N · obs_dim]` (None
    /// before the first [`Ppo::collect`]).
    pub fn current_obs(&self) -> Option<&[f32]> {
        self.obs.as_deref()
    }

    /// Forgets the current observations, so the next [`Ppo::collect`]
    /// resets the envs (with [`Ppo::env_seed`]).
    pub fn forget_envs(&mut self) {
        self.obs = None;
        self.ep_states.clear();
    }

    /// Collects `n_steps` steps in each of the vector env's `n_envs` envs
    /// with the current policy and computes GAE. The first call resets the
    /// envs with [`Ppo::env_seed`]; later calls continue where the previous
    /// one stopped (episodes span rollouts).
    pub fn collect(&mut self, envs: &mut dyn VectorEnv) -> Result<Rollout> {
        let n = envs.num_envs();
        if n != self.cfg.n_envs {
            return Err(AgentError::config(
                "ppo.n_envs",
                self.cfg.n_envs,
                &format!("the vector env's number of envs ({n})"),
            ));
        }
        if envs.single_observation_space() != &self.obs_space
            || envs.single_action_space() != &self.act_space
        {
            return Err(AgentError::UnsupportedSpace(format!(
                "the vector env has spaces {} / {}, the learner was built for {} / {}",
                envs.single_observation_space().describe(),
                envs.single_action_space().describe(),
                self.obs_space.describe(),
                self.act_space.describe()
            )));
        }
        let od = self.net().obs_dim();
        let ad = self.net().action_kind().stored_dim();
        if self.obs.is_none() {
            let first = envs.reset(Some(self.env_seed()))?;
            self.obs = Some(flatten(first, od)?);
            self.ep_states = vec![Vec::new(); n];
        }
        let t_max = self.cfg.n_steps;
        let total = t_max * n;
        let mut r = Rollout {
            n_envs: n,
            n_steps: t_max,
            obs_dim: od,
            act_dim: ad,
            obs: Vec::with_capacity(total * od),
            actions: Vec::with_capacity(total * ad),
            rewards: Vec::with_capacity(total),
            terminated: Vec::with_capacity(total),
            truncated: Vec::with_capacity(total),
            values: Vec::with_capacity(total),
            log_probs: Vec::with_capacity(total),
            final_values: Vec::with_capacity(total),
            last_values: Vec::with_capacity(n),
            stages: Vec::with_capacity(total),
            ..Rollout::default()
        };
        let mut env_actions = Vec::with_capacity(n);
        for _ in 0..t_max {
            let cur = self.obs.take().expect("observations are set above");
            env_actions.clear();
            let net = self.loss.net();
            let out = net.act_batch(&self.theta, &cur, n, false, &mut self.rng)?;
            for (e, a) in out.actions.iter().enumerate() {
                env_actions.push(net.action_kind().to_env_action(a));
                r.actions.extend_from_slice(a);
                if self.record_states {
                    self.ep_states[e].extend_from_slice(&cur[e * od..(e + 1) * od]);
                }
            }
            r.log_probs.extend_from_slice(&out.log_probs);
            r.values.extend_from_slice(&out.values);
            r.obs.extend_from_slice(&cur);
            let step = envs.step(&env_actions)?;
            self.env_steps += n as u64;
            for e in 0..n {
                r.rewards.push(step.reward[e] as f32);
                r.terminated.push(step.terminated[e]);
                r.truncated.push(step.truncated[e]);
                r.stages.push(step.info[e].stage);
                let fv = match (&step.final_obs[e], step.truncated[e] && !step.terminated[e]) {
                    (Some(fo), true) => {
                        check_len(fo, od)?;
                        self.loss.net().value_batch(&self.theta, fo, 1)?[0]
                    }
                    _ => 0.0,
                };
                r.final_values.push(fv);
                if let Some(ep) = step.episode[e] {
                    self.episodes += 1;
                    let states = if self.record_states {
                        std::mem::take(&mut self.ep_states[e])
                    } else {
                        Vec::new()
                    };
                    r.episodes.push(FinishedEpisode {
                        env: e,
                        ret: ep.ret,
                        length: ep.length,
                        stage: ep.stage,
                        env_step: self.env_steps,
                        states,
                    });
                }
            }
            self.obs = Some(flatten(step.obs, od)?);
        }
        let last = self.obs.as_deref().expect("set in the loop");
        for e in 0..n {
            r.last_values.push(
                self.loss
                    .net()
                    .value(&self.theta, &last[e * od..(e + 1) * od]),
            );
        }
        r.compute_advantages(self.cfg.gamma, self.cfg.gae_lambda);
        Ok(r)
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
            idx.shuffle(&mut self.rng);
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

fn check_len(o: &[f32], od: usize) -> Result<()> {
    if o.len() != od {
        return Err(AgentError::Length {
            what: "observation".into(),
            expected: od,
            got: o.len(),
        });
    }
    Ok(())
}

fn flatten(obs: Vec<Vec<f32>>, od: usize) -> Result<Vec<f32>> {
    let mut out = Vec::with_capacity(obs.len() * od);
    for o in obs {
        check_len(&o, od)?;
        out.extend_from_slice(&o);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn learner(cfg: PpoConfig) -> Ppo {
        let obs = Space::box1(vec![-1.0; 4], vec![1.0; 4]);
        Ppo::new(cfg, &obs, &Space::discrete(2), 0).unwrap()
    }

    #[test]
    fn learning_rate_anneals_linearly_over_the_horizon() {
        let mut p = learner(PpoConfig::cleanrl());
        assert_eq!(p.current_lr(), 2.5e-4); // no horizon: constant
        p.set_lr_horizon(LrHorizon::Steps(1000));
        p.env_steps = 250;
        assert!((p.current_lr() - 2.5e-4 * 0.75).abs() < 1e-15); // hand value
        p.env_steps = 2000;
        assert_eq!(p.current_lr(), 0.0);
        let mut q = learner(PpoConfig::sb3()); // anneal_lr = false
        q.set_lr_horizon(LrHorizon::Steps(1000));
        q.env_steps = 500;
        assert_eq!(q.current_lr(), 3e-4);
    }

    #[test]
    fn presets_pass_their_checks_and_bad_values_name_the_field() {
        for name in PRESETS {
            PpoConfig::preset(name).unwrap().check().unwrap();
        }
        let e = PpoConfig {
            batch_size: 4096,
            ..PpoConfig::sb3()
        }
        .check()
        .unwrap_err();
        assert!(
            e.to_string().contains("ppo.batch_size") && e.to_string().contains("1..=2048"),
            "{e}"
        );
        let e = PpoConfig {
            gae_lambda: f64::NAN,
            ..PpoConfig::sb3()
        }
        .check()
        .unwrap_err();
        assert!(e.to_string().contains("ppo.gae_lambda"), "{e}");
        assert!(PpoConfig::preset("sb4")
            .unwrap_err()
            .to_string()
            .contains("sb3, cleanrl, thesis"));
    }

    #[test]
    fn target_kl_stops_the_update_early() {
        // A tiny target KL: the first minibatch has ratio 1 (KL 0) and steps;
        // after a large step the next minibatch's KL exceeds 1.5 · 1e-9.
        let cfg = PpoConfig {
            n_steps: 256,
            learning_rate: 0.05,
            target_kl: 1e-9,
            ..PpoConfig::sb3()
        };
        let mut p = learner(cfg);
        let n = 256;
        let mut r = Rollout {
            n_envs: 1,
            n_steps: n,
            obs_dim: 4,
            act_dim: 1,
            obs: (0..n * 4).map(|i| ((i % 7) as f32 - 3.0) / 3.0).collect(),
            actions: (0..n).map(|i| (i % 2) as f32).collect(),
            rewards: vec![1.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            values: vec![0.0; n],
            final_values: vec![0.0; n],
            last_values: vec![0.0],
            stages: vec![0; n],
            ..Rollout::default()
        };
        let theta = p.snapshot();
        r.log_probs = (0..n)
            .map(|i| {
                let o = &r.obs[i * 4..(i + 1) * 4];
                let z = p.net().actor_output(&theta, o);
                let lse = (z[0].exp() + z[1].exp()).ln();
                z[i % 2] - lse
            })
            .collect();
        r.advantages = (0..n)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        r.returns = vec![1.0; n];
        let s = p.update(&r, &mut crate::NoHook).unwrap();
        assert!(s.early_stopped);
        assert!(
            s.minibatch_steps >= 1 && s.minibatch_steps < 40,
            "{}",
            s.minibatch_steps
        );
        assert_eq!(s.epochs, 1);
    }
}
