//! SAC's hyperparameters ([`SacConfig`]) with Stable-Baselines3's defaults,
//! the RL-Zoo's Pendulum settings, and their range checks.

use serde::{Deserialize, Serialize};

use crate::error::{AgentError, Result};
use crate::policy::{Activation, EncoderKind};

/// SAC hyperparameters. TOML/serde with unknown fields rejected; every
/// field has SB3's default (so a TOML table may name only what it changes);
/// see [`SacConfig::check`] for the allowed ranges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SacConfig {
    /// Parallel envs (1..=1024); each vector step adds `n_envs` transitions.
    pub n_envs: usize,
    /// Adam learning rate of the actor, the critics and the temperature
    /// (SB3 uses one rate for all three), in (0, 1]. SB3: 3e-4.
    pub learning_rate: f64,
    /// Replay buffer capacity in transitions (1..=100_000_000). SB3: 1e6.
    pub buffer_size: usize,
    /// Env steps of uniformly random actions before learning starts; the
    /// first gradient step follows the first env step after which more
    /// than `learning_starts` steps were taken (SB3's rule). SB3: 100.
    pub learning_starts: u64,
    /// Transitions per gradient step, sampled uniformly with replacement
    /// (1..=1_000_000). SB3: 256.
    pub batch_size: usize,
    /// Polyak coefficient of the target critics, in [0, 1]. SB3: 0.005.
    pub tau: f64,
    /// Discount γ, in [0, 1]. SB3: 0.99.
    pub gamma: f64,
    /// Vector-env steps between training phases (1..=1_000_000). SB3: 1.
    pub train_freq: u64,
    /// Gradient steps per training phase (1..=10_000). SB3: 1.
    pub gradient_steps: usize,
    /// Learn the entropy temperature α (SB3's `ent_coef = "auto"`): true;
    /// otherwise α stays at [`SacConfig::ent_coef`]. SB3: true.
    pub auto_ent_coef: bool,
    /// The temperature α: its initial value when learned (SB3's `"auto"`
    /// starts at 1.0, `"auto_0.1"` at 0.1), its fixed value otherwise; in
    /// (0, 1e6].
    pub ent_coef: f64,
    /// Target entropy H̄ of the temperature loss; `None`: SB3's
    /// `−dim(A)` for continuous actions and
    /// `target_entropy_scale · log |A|` for discrete ones.
    pub target_entropy: Option<f64>,
    /// Discrete actions only, when `target_entropy` is `None`: the target
    /// entropy as a fraction of the uniform policy's `log |A|`, in (0, 1].
    /// Christodoulou (2019) uses 0.98.
    pub target_entropy_scale: f64,
    /// Gradient steps between Polyak updates of the targets
    /// (1..=1_000_000). SB3: 1.
    pub target_update_interval: u64,
    /// Hidden widths of the actor and of each critic (1 to 8 layers, each
    /// in 1..=4096). SB3: `[256, 256]`.
    pub hidden_sizes: Vec<usize>,
    /// Hidden activation. SB3: ReLU.
    pub activation: Activation,
    /// Adam ε, in (0, 1). SB3 (torch's default): 1e-8.
    pub adam_eps: f64,
    /// Image encoder in front of the MLPs: `none` (flat observations), or
    /// `thesis` ([`crate::conv::ThesisEncoder`], which needs an `H × W × C`
    /// Box observation space). The actor, the critics and the targets each
    /// get their own (SB3's `share_features_extractor = False`).
    pub encoder: EncoderKind,
    /// Width of the encoder's linear head (followed by the activation), in
    /// 1..=4096; unused without an encoder.
    pub encoder_features: usize,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig::sb3()
    }
}

impl SacConfig {
    /// Stable-Baselines3 2.x's SAC defaults (`SAC("MlpPolicy", env)`):
    /// lr 3e-4, buffer 1e6, learning starts 100, batch 256, τ 0.005,
    /// γ 0.99, train freq 1, 1 gradient step, `ent_coef = "auto"` (α₀ = 1),
    /// target entropy −dim(A), target update interval 1, `[256, 256]` ReLU
    /// actor and twin critics, Adam ε 1e-8.
    pub fn sb3() -> Self {
        SacConfig {
            n_envs: 1,
            learning_rate: 3e-4,
            buffer_size: 1_000_000,
            learning_starts: 100,
            batch_size: 256,
            tau: 0.005,
            gamma: 0.99,
            train_freq: 1,
            gradient_steps: 1,
            auto_ent_coef: true,
            ent_coef: 1.0,
            target_entropy: None,
            target_entropy_scale: 0.98,
            target_update_interval: 1,
            hidden_sizes: vec![256, 256],
            activation: Activation::Relu,
            adam_eps: 1e-8,
            encoder: EncoderKind::None,
            encoder_features: 64,
        }
    }

    /// The RL-Zoo's Pendulum-v1 SAC (`hyperparams/sac.yml`: 20 k steps,
    /// `learning_rate: 1e-3`, everything else SB3's default) with a
    /// `[64, 64]` network instead of `[256, 256]` (16× fewer
    /// multiply-adds per step; it still solves Pendulum, see
    /// `tests/sac_pendulum.rs`).
    pub fn pendulum() -> Self {
        SacConfig {
            learning_rate: 1e-3,
            hidden_sizes: vec![64, 64],
            ..SacConfig::sb3()
        }
    }

    /// Checks every field; the error names `sac.<field>` and its range.
    pub fn check(&self) -> Result<()> {
        fn int(name: &str, v: u64, lo: u64, hi: u64) -> Result<()> {
            if v < lo || v > hi {
                return Err(AgentError::config(
                    &format!("sac.{name}"),
                    v,
                    &format!("{lo}..={hi}"),
                ));
            }
            Ok(())
        }
        fn real(name: &str, v: f64, ok: bool, allowed: &str) -> Result<()> {
            if !ok || !v.is_finite() {
                return Err(AgentError::config(&format!("sac.{name}"), v, allowed));
            }
            Ok(())
        }
        int("n_envs", self.n_envs as u64, 1, 1024)?;
        let lr = self.learning_rate;
        real("learning_rate", lr, lr > 0.0 && lr <= 1.0, "(0, 1]")?;
        int("buffer_size", self.buffer_size as u64, 1, 100_000_000)?;
        int("learning_starts", self.learning_starts, 0, u64::MAX / 2)?;
        int("batch_size", self.batch_size as u64, 1, 1_000_000)?;
        real("tau", self.tau, (0.0..=1.0).contains(&self.tau), "[0, 1]")?;
        let g = self.gamma;
        real("gamma", g, (0.0..=1.0).contains(&g), "[0, 1]")?;
        int("train_freq", self.train_freq, 1, 1_000_000)?;
        int("gradient_steps", self.gradient_steps as u64, 1, 10_000)?;
        let a = self.ent_coef;
        real("ent_coef", a, a > 0.0 && a <= 1e6, "(0, 1e6]")?;
        if let Some(h) = self.target_entropy {
            real("target_entropy", h, h.abs() <= 1e6, "[-1e6, 1e6]")?;
        }
        let s = self.target_entropy_scale;
        real("target_entropy_scale", s, s > 0.0 && s <= 1.0, "(0, 1]")?;
        int(
            "target_update_interval",
            self.target_update_interval,
            1,
            1_000_000,
        )?;
        if self.hidden_sizes.is_empty()
            || self.hidden_sizes.len() > 8
            || self.hidden_sizes.iter().any(|&w| w == 0 || w > 4096)
        {
            return Err(AgentError::config(
                "sac.hidden_sizes",
                format!("{:?}", self.hidden_sizes),
                "1 to 8 layers, each of width 1..=4096",
            ));
        }
        let e = self.adam_eps;
        real("adam_eps", e, e > 0.0 && e < 1.0, "(0, 1)")?;
        int("encoder_features", self.encoder_features as u64, 1, 4096)?;
        Ok(())
    }
}
