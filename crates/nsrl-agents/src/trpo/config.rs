//! TRPO's hyperparameters ([`TrpoConfig`]): sb3-contrib's defaults and
//! their range checks.

use serde::{Deserialize, Serialize};

use crate::error::{AgentError, Result};
use crate::policy::NetConfig;
use crate::ppo::PpoConfig;

/// TRPO hyperparameters. TOML/serde with unknown fields rejected; the
/// defaults ([`TrpoConfig::default`], [`TrpoConfig::sb3`]) are sb3-contrib
/// 2.9's `TRPO("MlpPolicy", env)`; see [`TrpoConfig::check`] for the
/// allowed ranges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrpoConfig {
    /// Parallel envs per learner (1..=1024).
    pub n_envs: usize,
    /// Steps per env per rollout (1..=1_000_000).
    pub n_steps: usize,
    /// Minibatch size of the critic's Adam steps (1..=n_envs·n_steps); the
    /// last minibatch of an epoch may be smaller (as SB3).
    pub batch_size: usize,
    /// Adam learning rate of the critic, in (0, 1] (the policy moves by the
    /// natural-gradient step, not by a learning rate).
    pub learning_rate: f64,
    /// Discount γ, in [0, 1].
    pub gamma: f64,
    /// GAE λ, in [0, 1].
    pub gae_lambda: f64,
    /// Conjugate-gradient iterations per update (0..=1000).
    pub cg_max_steps: usize,
    /// Damping λ added to the Fisher matrix, `(F + λI) s = g`, in [0, 1e3].
    pub cg_damping: f64,
    /// Backtracking factor of the line search, in (0, 1).
    pub line_search_shrinking_factor: f64,
    /// Line-search trials before the step is given up (1..=1000).
    pub line_search_max_iter: usize,
    /// Epochs of critic minibatch steps per update (0..=1000).
    pub n_critic_updates: usize,
    /// Normalise advantages over the policy batch (mean 0, unbiased std 1).
    pub normalize_advantage: bool,
    /// The trust region δ: the step is scaled to `KL ≈ δ` and accepted only
    /// when the mean KL is below δ; in (0, 10].
    pub target_kl: f64,
    /// The policy step uses every k-th transition of the shuffled rollout
    /// (1..=1000; 1 = all).
    pub sub_sampling_factor: usize,
    /// Adam ε of the critic, in (0, 1) (SB3's policies use 1e-5).
    pub adam_eps: f64,
    /// Network shape and initialisation (an MLP, or the thesis's conv
    /// encoder in front of it: `net.encoder = "thesis"`).
    pub net: NetConfig,
}

impl Default for TrpoConfig {
    fn default() -> Self {
        Self::sb3()
    }
}

impl TrpoConfig {
    /// sb3-contrib's TRPO defaults: 1 env, 2048 steps, critic minibatch 128,
    /// critic lr 1e-3, γ 0.99, λ 0.95, 15 CG steps, damping 0.1, line
    /// search 0.8 × 10, 10 critic epochs, advantage normalisation,
    /// δ = 0.01, no sub-sampling, Adam ε 1e-5, separate 64-64 tanh actor
    /// and critic with orthogonal init.
    pub fn sb3() -> Self {
        TrpoConfig {
            n_envs: 1,
            n_steps: 2048,
            batch_size: 128,
            learning_rate: 1e-3,
            gamma: 0.99,
            gae_lambda: 0.95,
            cg_max_steps: 15,
            cg_damping: 0.1,
            line_search_shrinking_factor: 0.8,
            line_search_max_iter: 10,
            n_critic_updates: 10,
            normalize_advantage: true,
            target_kl: 0.01,
            sub_sampling_factor: 1,
            adam_eps: 1e-5,
            net: NetConfig::default(),
        }
    }

    /// Checks every field; the error names the field (as `trpo.<field>`)
    /// and its allowed range.
    pub fn check(&self) -> Result<()> {
        fn int(name: &str, v: usize, lo: usize, hi: usize) -> Result<()> {
            if v < lo || v > hi {
                return Err(AgentError::config(
                    &format!("trpo.{name}"),
                    v,
                    &format!("{lo}..={hi}"),
                ));
            }
            Ok(())
        }
        fn real(name: &str, v: f64, ok: bool, allowed: &str) -> Result<()> {
            if !ok || !v.is_finite() {
                return Err(AgentError::config(&format!("trpo.{name}"), v, allowed));
            }
            Ok(())
        }
        int("n_envs", self.n_envs, 1, 1024)?;
        int("n_steps", self.n_steps, 1, 1_000_000)?;
        int("batch_size", self.batch_size, 1, self.n_envs * self.n_steps)?;
        int("cg_max_steps", self.cg_max_steps, 0, 1000)?;
        int("line_search_max_iter", self.line_search_max_iter, 1, 1000)?;
        int("n_critic_updates", self.n_critic_updates, 0, 1000)?;
        int("sub_sampling_factor", self.sub_sampling_factor, 1, 1000)?;
        let lr = self.learning_rate;
        real("learning_rate", lr, lr > 0.0 && lr <= 1.0, "(0, 1]")?;
        let g = self.gamma;
        real("gamma", g, (0.0..=1.0).contains(&g), "[0, 1]")?;
        let lam = self.gae_lambda;
        real("gae_lambda", lam, (0.0..=1.0).contains(&lam), "[0, 1]")?;
        let d = self.cg_damping;
        real("cg_damping", d, (0.0..=1e3).contains(&d), "[0, 1e3]")?;
        let s = self.line_search_shrinking_factor;
        real(
            "line_search_shrinking_factor",
            s,
            s > 0.0 && s < 1.0,
            "(0, 1)",
        )?;
        let k = self.target_kl;
        real("target_kl", k, k > 0.0 && k <= 10.0, "(0, 10]")?;
        let ae = self.adam_eps;
        real("adam_eps", ae, ae > 0.0 && ae < 1.0, "(0, 1)")?;
        self.net.check("trpo.net.")
    }

    /// The PPO config whose rollout collection TRPO reuses (same envs,
    /// steps, discount, GAE and network; the PPO-only fields are unused).
    pub(crate) fn collector(&self) -> PpoConfig {
        PpoConfig {
            n_envs: self.n_envs,
            n_steps: self.n_steps,
            batch_size: self.batch_size,
            learning_rate: self.learning_rate,
            gamma: self.gamma,
            gae_lambda: self.gae_lambda,
            normalize_advantage: self.normalize_advantage,
            adam_eps: self.adam_eps,
            net: self.net.clone(),
            ..PpoConfig::sb3()
        }
    }
}
