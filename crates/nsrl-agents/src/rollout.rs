//! On-policy rollout buffers, GAE(λ) and minibatches.
//!
//! A [`Rollout`] holds `n_steps × n_envs` transitions, **step-major**: the
//! transition of env `e` at step `t` is at index `t · n_envs + e`.
//!
//! Bootstrapping ([`compute_gae`]): at a step that *terminated* the episode
//! the next value is 0; at a step that was *truncated* (time limit) it is the
//! critic's value of the true last observation (`final_obs` from the vector
//! env, stored as [`Rollout::final_values`]); in both cases the advantage
//! recursion does not cross into the next episode. This is the correct
//! treatment (Pardo et al. 2018) and equals SB3's
//! `reward += γ·V(terminal_observation)` trick.

use serde::{Deserialize, Serialize};

/// An episode that finished during a rollout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FinishedEpisode {
    /// Index of the env (within the vector env) that ran it.
    pub env: usize,
    /// Undiscounted return.
    pub ret: f64,
    /// Length in steps.
    pub length: u64,
    /// Hidden stage it ran in (ground truth, for logs and scoring only).
    pub stage: usize,
    /// Total env steps of the learner (all envs) when it finished.
    pub env_step: u64,
    /// Its observations `[length, obs_dim]` (flat), first to last, when state
    /// recording is on ([`crate::ppo::Ppo::set_record_states`]); empty otherwise.
    pub states: Vec<f32>,
}

/// Transitions collected by one policy for one update.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Rollout {
    /// Number of parallel envs.
    pub n_envs: usize,
    /// Steps per env.
    pub n_steps: usize,
    /// Observation dimension.
    pub obs_dim: usize,
    /// Floats per stored action (1 for discrete: the index).
    pub act_dim: usize,
    /// Observations `[T·N, obs_dim]` at which actions were taken.
    pub obs: Vec<f32>,
    /// Stored actions `[T·N, act_dim]` (discrete: index from 0; continuous:
    /// the unclipped Gaussian sample).
    pub actions: Vec<f32>,
    /// Rewards `[T·N]`.
    pub rewards: Vec<f32>,
    /// The step ended the episode in a terminal state.
    pub terminated: Vec<bool>,
    /// The step ended the episode by truncation (time limit).
    pub truncated: Vec<bool>,
    /// Critic values `V(obs)` at collection time.
    pub values: Vec<f32>,
    /// Log-probabilities of the actions at collection time.
    pub log_probs: Vec<f32>,
    /// `V(final_obs)` for truncated steps, 0 elsewhere.
    pub final_values: Vec<f32>,
    /// `V` of each env's observation after the last step `[N]`.
    pub last_values: Vec<f32>,
    /// Hidden stage of each step (ground truth; never used for learning).
    pub stages: Vec<usize>,
    /// GAE advantages (filled by [`Rollout::compute_advantages`]).
    pub advantages: Vec<f32>,
    /// Returns = advantages + values (the critic's targets).
    pub returns: Vec<f32>,
    /// Episodes that finished during this rollout, in order.
    pub episodes: Vec<FinishedEpisode>,
}

impl Rollout {
    /// Number of transitions (`n_steps · n_envs`).
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether the rollout is empty.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Fills `advantages` and `returns` with GAE(λ).
    pub fn compute_advantages(&mut self, gamma: f64, lambda: f64) {
        let (a, r) = compute_gae(
            &self.rewards,
            &self.values,
            &self.terminated,
            &self.truncated,
            &self.final_values,
            &self.last_values,
            self.n_envs,
            gamma,
            lambda,
        );
        self.advantages = a;
        self.returns = r;
    }

    /// The minibatch with the given transition indices.
    pub fn minibatch(&self, idx: &[usize]) -> Minibatch {
        let mut mb = Minibatch {
            indices: idx.to_vec(),
            obs: Vec::with_capacity(idx.len() * self.obs_dim),
            actions: Vec::with_capacity(idx.len() * self.act_dim),
            old_log_probs: Vec::with_capacity(idx.len()),
            old_values: Vec::with_capacity(idx.len()),
            advantages: Vec::with_capacity(idx.len()),
            returns: Vec::with_capacity(idx.len()),
        };
        for &i in idx {
            mb.obs
                .extend_from_slice(&self.obs[i * self.obs_dim..(i + 1) * self.obs_dim]);
            mb.actions
                .extend_from_slice(&self.actions[i * self.act_dim..(i + 1) * self.act_dim]);
            mb.old_log_probs.push(self.log_probs[i]);
            mb.old_values.push(self.values[i]);
            mb.advantages.push(self.advantages[i]);
            mb.returns.push(self.returns[i]);
        }
        mb
    }
}

/// A minibatch of transitions (copied out of a [`Rollout`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Minibatch {
    /// Indices into the rollout.
    pub indices: Vec<usize>,
    /// Observations `[B, obs_dim]`.
    pub obs: Vec<f32>,
    /// Stored actions `[B, act_dim]`.
    pub actions: Vec<f32>,
    /// Log-probabilities at collection time.
    pub old_log_probs: Vec<f32>,
    /// Values at collection time (for value clipping).
    pub old_values: Vec<f32>,
    /// Advantages (not yet normalised).
    pub advantages: Vec<f32>,
    /// Value targets.
    pub returns: Vec<f32>,
}

impl Minibatch {
    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.old_log_probs.len()
    }

    /// Whether it is empty.
    pub fn is_empty(&self) -> bool {
        self.old_log_probs.is_empty()
    }
}

/// GAE(λ) advantages and returns for step-major arrays of `n_envs` envs.
///
/// Arguments are per transition (`[T·N]`) except `last_values` (`[N]`).
/// Returns `(advantages, returns)`, accumulated in `f64` and stored as `f32`.
#[allow(clippy::too_many_arguments)]
pub fn compute_gae(
    rewards: &[f32],
    values: &[f32],
    terminated: &[bool],
    truncated: &[bool],
    final_values: &[f32],
    last_values: &[f32],
    n_envs: usize,
    gamma: f64,
    lambda: f64,
) -> (Vec<f32>, Vec<f32>) {
    let n = rewards.len();
    let t_max = n / n_envs;
    let mut adv = vec![0f32; n];
    let mut ret = vec![0f32; n];
    for (e, &last_value) in last_values.iter().enumerate().take(n_envs) {
        let mut next_adv = 0f64;
        for t in (0..t_max).rev() {
            let i = t * n_envs + e;
            let (next_v, cont) = if terminated[i] {
                (0.0, 0.0)
            } else if truncated[i] {
                (final_values[i] as f64, 0.0)
            } else if t + 1 == t_max {
                (last_value as f64, 1.0)
            } else {
                (values[i + n_envs] as f64, 1.0)
            };
            let delta = rewards[i] as f64 + gamma * next_v - values[i] as f64;
            next_adv = delta + gamma * lambda * cont * next_adv;
            adv[i] = next_adv as f32;
            ret[i] = (next_adv + values[i] as f64) as f32;
        }
    }
    (adv, ret)
}
