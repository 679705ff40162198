//! PlaNet's hyperparameters ([`PlanetConfig`]) with the defaults of PlaNet's
//! code (SOURCES.md "PlaNet": google-research/planet and Kaixhin/PlaNet),
//! a quick CPU preset, and their range checks.

use serde::{Deserialize, Serialize};

use crate::error::{AgentError, Result};

/// PlaNet hyperparameters. TOML/serde with unknown fields rejected; every
/// field has PlaNet's default, so a table names only what it changes.
///
/// Where the thesis's Table 6.1 and PlaNet's code disagree (SOURCES.md:
/// batch 50 vs 64, chunk 50 vs 60, a 3-layer vs a 1-layer transition),
/// these follow the code: batch 50, chunk 50, one dense layer into the GRU.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanetConfig {
    /// Deterministic (GRU) state size, 1..=4096. PlaNet: 200.
    pub belief_size: usize,
    /// Stochastic state size, 1..=1024. PlaNet: 30.
    pub state_size: usize,
    /// Width of the RSSM's hidden dense layers, 1..=4096. PlaNet: 200.
    pub hidden_size: usize,
    /// Smallest standard deviation of the state distributions (added to
    /// softplus of the network's output), in (0, 10]. PlaNet: 0.1.
    pub min_std: f64,
    /// Channel multiplier of the conv encoder and decoder, 1..=128
    /// (PlaNet: 32, i.e. 32-64-128-256).
    pub cnn_depth: usize,
    /// Hidden layers of the reward model, 1..=8. PlaNet's code: 3.
    pub reward_layers: usize,
    /// Their width, 1..=4096. PlaNet's code: 300.
    pub reward_units: usize,
    /// Free nats per time step (the KL term is max(KL, free nats)), in
    /// [0, 1e3]. PlaNet: 3.
    pub free_nats: f64,
    /// Scale of the KL term, in [0, 1e3]. PlaNet: 1.
    pub kl_scale: f64,
    /// Scale of the reward loss, in [0, 1e3]. PlaNet's code: 10
    /// (Kaixhin/PlaNet: 1).
    pub reward_scale: f64,
    /// Adam learning rate, in (0, 1]. PlaNet: 1e-3.
    pub learning_rate: f64,
    /// Adam ε, in (0, 1). PlaNet: 1e-4.
    pub adam_eps: f64,
    /// Global gradient-norm clip, in (0, 1e9]. PlaNet: 1000.
    pub grad_clip: f64,
    /// Sequences per update, 1..=10_000. PlaNet: 50.
    pub batch_size: usize,
    /// Steps per sequence, 2..=10_000. PlaNet: 50.
    pub chunk_size: usize,
    /// Episodes of uniformly random actions before the first update,
    /// 1..=10_000. PlaNet: 5.
    pub seed_episodes: usize,
    /// Model updates after each collected episode, 0..=100_000. PlaNet: 100.
    pub updates_per_episode: usize,
    /// Std of the Gaussian exploration noise added to the planner's
    /// action, in [0, 10]. PlaNet: 0.3.
    pub explore_noise: f64,
    /// Env steps per agent action (rewards summed), 1..=1000; per task in
    /// PlaNet: cartpole 8, reacher 4, cheetah 4, finger 2, walker 2.
    pub action_repeat: usize,
    /// Planning horizon of the CEM planner, 1..=1000. PlaNet: 12.
    pub planning_horizon: usize,
    /// CEM iterations, 1..=1000. PlaNet: 10.
    pub optimisation_iters: usize,
    /// Candidate action sequences per iteration, 1..=100_000. PlaNet: 1000.
    pub candidates: usize,
    /// Best candidates refitted, 1..=`candidates`. PlaNet: 100.
    pub top_candidates: usize,
    /// Bits kept per colour channel of an observation, 1..=8. PlaNet: 5.
    pub bit_depth: u32,
    /// Replay capacity in agent steps, 1..=100_000_000. PlaNet: 1e6.
    pub buffer_size: usize,
}

impl Default for PlanetConfig {
    fn default() -> Self {
        PlanetConfig::planet()
    }
}

impl PlanetConfig {
    /// PlaNet's defaults (SOURCES.md "PlaNet"), action repeat 8 (cartpole).
    pub fn planet() -> Self {
        PlanetConfig {
            belief_size: 200,
            state_size: 30,
            hidden_size: 200,
            min_std: 0.1,
            cnn_depth: 32,
            reward_layers: 3,
            reward_units: 300,
            free_nats: 3.0,
            kl_scale: 1.0,
            reward_scale: 10.0,
            learning_rate: 1e-3,
            adam_eps: 1e-4,
            grad_clip: 1000.0,
            batch_size: 50,
            chunk_size: 50,
            seed_episodes: 5,
            updates_per_episode: 100,
            explore_noise: 0.3,
            action_repeat: 8,
            planning_horizon: 12,
            optimisation_iters: 10,
            candidates: 1000,
            top_candidates: 100,
            bit_depth: 5,
            buffer_size: 1_000_000,
        }
    }

    /// A budget that runs on two CPU cores: PlaNet's architecture at a
    /// quarter of its widths (belief 64, state 16, hidden 64, cnn depth 8,
    /// reward 2 × 100), batch 16 × chunk 32, 30 updates per episode, CEM
    /// with 200 candidates, top 20, 5 iterations, horizon 12.
    pub fn quick() -> Self {
        PlanetConfig {
            belief_size: 64,
            state_size: 16,
            hidden_size: 64,
            cnn_depth: 8,
            reward_layers: 2,
            reward_units: 100,
            batch_size: 16,
            chunk_size: 32,
            updates_per_episode: 30,
            optimisation_iters: 5,
            candidates: 200,
            top_candidates: 20,
            ..PlanetConfig::planet()
        }
    }

    /// A named preset: `planet` or `quick`.
    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "planet" => Ok(Self::planet()),
            "quick" => Ok(Self::quick()),
            _ => Err(AgentError::UnknownPreset {
                name: name.to_string(),
                allowed: "planet, quick".to_string(),
            }),
        }
    }

    /// Checks every field; the error names `planet.<field>` and its range.
    pub fn check(&self) -> Result<()> {
        fn int(name: &str, v: u64, lo: u64, hi: u64) -> Result<()> {
            if v < lo || v > hi {
                return Err(AgentError::config(
                    &format!("planet.{name}"),
                    v,
                    &format!("{lo}..={hi}"),
                ));
            }
            Ok(())
        }
        fn real(name: &str, v: f64, lo: f64, hi: f64, open_lo: bool) -> Result<()> {
            let ok = v.is_finite() && v <= hi && if open_lo { v > lo } else { v >= lo };
            if !ok {
                let l = if open_lo { "(" } else { "[" };
                return Err(AgentError::config(
                    &format!("planet.{name}"),
                    v,
                    &format!("{l}{lo}, {hi}]"),
                ));
            }
            Ok(())
        }
        int("belief_size", self.belief_size as u64, 1, 4096)?;
        int("state_size", self.state_size as u64, 1, 1024)?;
        int("hidden_size", self.hidden_size as u64, 1, 4096)?;
        real("min_std", self.min_std, 0.0, 10.0, true)?;
        int("cnn_depth", self.cnn_depth as u64, 1, 128)?;
        int("reward_layers", self.reward_layers as u64, 1, 8)?;
        int("reward_units", self.reward_units as u64, 1, 4096)?;
        real("free_nats", self.free_nats, 0.0, 1e3, false)?;
        real("kl_scale", self.kl_scale, 0.0, 1e3, false)?;
        real("reward_scale", self.reward_scale, 0.0, 1e3, false)?;
        real("learning_rate", self.learning_rate, 0.0, 1.0, true)?;
        if !(self.adam_eps > 0.0 && self.adam_eps < 1.0) {
            return Err(AgentError::config(
                "planet.adam_eps",
                self.adam_eps,
                "(0, 1)",
            ));
        }
        real("grad_clip", self.grad_clip, 0.0, 1e9, true)?;
        int("batch_size", self.batch_size as u64, 1, 10_000)?;
        int("chunk_size", self.chunk_size as u64, 2, 10_000)?;
        int("seed_episodes", self.seed_episodes as u64, 1, 10_000)?;
        int(
            "updates_per_episode",
            self.updates_per_episode as u64,
            0,
            100_000,
        )?;
        real("explore_noise", self.explore_noise, 0.0, 10.0, false)?;
        int("action_repeat", self.action_repeat as u64, 1, 1000)?;
        int("planning_horizon", self.planning_horizon as u64, 1, 1000)?;
        int(
            "optimisation_iters",
            self.optimisation_iters as u64,
            1,
            1000,
        )?;
        int("candidates", self.candidates as u64, 1, 100_000)?;
        int(
            "top_candidates",
            self.top_candidates as u64,
            1,
            self.candidates as u64,
        )?;
        int("bit_depth", self.bit_depth as u64, 1, 8)?;
        int("buffer_size", self.buffer_size as u64, 1, 100_000_000)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_pass_their_checks_and_bad_fields_name_their_range() {
        PlanetConfig::planet().check().unwrap();
        PlanetConfig::quick().check().unwrap();
        let bad = PlanetConfig {
            top_candidates: 2000,
            ..PlanetConfig::planet()
        };
        let e = bad.check().unwrap_err().to_string();
        assert!(
            e.contains("planet.top_candidates") && e.contains("1..=1000"),
            "{e}"
        );
        let e = PlanetConfig::preset("dreamer").unwrap_err().to_string();
        assert!(e.contains("planet, quick"), "{e}");
        let e = toml::from_str::<PlanetConfig>("free_nat = 3.0")
            .unwrap_err()
            .to_string();
        assert!(e.contains("free_nat"), "{e}");
    }
}
