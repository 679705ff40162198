//! PPO's hyperparameters ([`PpoConfig`]), its presets (SB3, CleanRL, the
//! thesis's Table 3.2) and their range checks.

use serde::{Deserialize, Serialize};

use crate::error::{AgentError, Result};
use crate::policy::NetConfig;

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
    /// ([`super::Ppo::set_lr_horizon`]).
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
    /// Rewards are multiplied by this before GAE and the critic's targets
    /// (a fixed reward scale, for environments whose rewards are in the
    /// hundreds, e.g. ViZDoom's; the episode returns reported are the
    /// environment's own). In (0, 1e6]; 1 = as they come.
    #[serde(default = "one")]
    pub reward_scale: f64,
    /// Network shape and initialisation.
    pub net: NetConfig,
}

fn one() -> f64 {
    1.0
}

/// How the PPO loss gradient is computed. Both give the same gradient up to
/// float rounding (tested); runs are deterministic with either, but the two
/// engines' parameters differ in the last bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GradEngine {
    /// The hand-written forward/backward of [`crate::fused`] (fast; the
    /// default). A hook that adds a loss term
    /// ([`crate::hook::UpdateHook::adds_loss`])
    /// switches that update to `candle`.
    Fused,
    /// candle's autodiff on the graph of
    /// [`crate::policy::ActorCritic::evaluate`] (the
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
            reward_scale: 1.0,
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
        let rs = self.reward_scale;
        real("reward_scale", rs, rs > 0.0 && rs <= 1e6, "(0, 1e6]")?;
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
