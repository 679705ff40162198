//! Behaviour-Guided Policy Gradient (Pacchiano et al., ICML 2020; thesis
//! Eq. 4.8, SPEC.md §2): a policy gradient whose trust region is the
//! Wasserstein distance between the behaviour-embedding distributions of
//! the current and the previous policy,
//!
//! F(θ) = E_τ~π_θ[R(τ)] − β · W(P_θ^Φ, P_{t−1}^Φ) (+ δ · W(P_θ^Φ, P_pre^Φ) for BADA),
//!
//! where P^Φ is the distribution of trajectory embeddings Φ(τ)
//! ([`embedding`]).
//!
//! # The gradient of W: exact dual potentials, as trajectory-level shaping
//!
//! W(P_θ, Q) is estimated between the current batch's trajectory
//! embeddings (sources, weights 1/n) and the reference set's (sinks) by
//! exact optimal transport ([`nsrl_detect::stats::ot::wasserstein_potentials`],
//! cost ‖·‖ for W₁ — the thesis's Kantorovich–Rubinstein dual, Eq. 4.5 —
//! or ‖·‖² for W₂²), which also returns optimal dual potentials u_i. By the
//! envelope theorem the derivative of W in the probability of trajectory i
//! is u_i, so the score-function gradient is
//! ∇_θ W = E[u(Φ(τ)) ∇_θ log π_θ(τ)]: each trajectory's score gains its
//! potential. nsrl adds, to the GAE advantage of every step of trajectory
//! i, the shaping
//!
//! s_i = σ_A · (−β · (u_i − ū) + δ · (u_i^pre − ū^pre)),
//!
//! centred (ū: the batch mean, a baseline that changes no expectation) and
//! scaled by σ_A, the standard deviation of the rollout's advantages, so
//! that β is dimensionless: one unit of potential weighs one advantage
//! standard deviation (PPO normalises advantages per minibatch after
//! this). The potentials are computed once per update at θ_t, the
//! parameters the batch was sampled with, and held fixed through the
//! update's epochs.
//!
//! Choices where the paper is silent or nsrl differs, and why:
//! * exact potentials instead of BGPG's random-feature entropic dual
//!   (SOURCES.md: D = 1000, σ = 1, γ = 1, 100 dual steps): a batch holds
//!   tens of trajectories, where the exact solve is cheap (≈ ms),
//!   deterministic and needs no dual step size; it is tested to be an
//!   optimal dual pair of POT's `ot.emd2` (`nsrl-detect`'s reference test);
//! * the base update is PPO's ([`Ppo::update`], with the experiment's
//!   `[ppo]` section): Pacchiano et al. ascend Σ Â·π_θ/π_old − β·W over
//!   several steps; PPO's clipping of that ratio is kept by default
//!   (`ppo.clip_range` up to 10 gives the unclipped surrogate). With β = 0
//!   and no repulsion the update **is** PPO's, bit for bit (tested);
//! * a "trajectory" is an episode's stretch inside one rollout: the
//!   score-function term can only move the log-probabilities of the steps
//!   this update trains on. Its return is the stretch's reward sum.
//!
//! # Files
//!
//! `embedding.rs` (Φ), `shaping.rs` (segments and the shaping), this file
//! (the learner and its [`Learner`] implementation).

pub mod embedding;
mod shaping;

pub use embedding::{BehaviourEmbedding, EmbeddingConfig, Feature};
pub use shaping::segments;

use nsrl_detect::stats::ot::{wasserstein_potentials, Potentials};
use nsrl_envs::{Space, VectorEnv};
use serde::{Deserialize, Serialize};

use crate::error::{AgentError, Result};
use crate::hook::UpdateHook;
use crate::layout::ParamLayout;
use crate::learner::{Learner, LrHorizon, OptimizerState, UpdateStats};
use crate::loss::MinibatchLoss;
use crate::ppo::{Ppo, PpoConfig};
use crate::rollout::Rollout;

/// BGPG's own settings (the base update's are the [`PpoConfig`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BgpgConfig {
    /// β, the weight of the trust region W(P_θ, P_{t−1}) (0 = PPO's update).
    pub beta: f64,
    /// 1: W₁ (Euclidean cost, the thesis's); 2: W₂² (squared cost,
    /// Pacchiano et al.'s demo).
    pub order: u32,
    /// Φ.
    pub embedding: EmbeddingConfig,
}

impl Default for BgpgConfig {
    fn default() -> Self {
        Self {
            beta: 0.5,
            order: 1,
            embedding: EmbeddingConfig::default(),
        }
    }
}

impl BgpgConfig {
    /// Checks every field; errors name `<prefix>.<field>`.
    pub fn check(&self, prefix: &str) -> Result<()> {
        if !(self.beta.is_finite() && (0.0..=100.0).contains(&self.beta)) {
            return Err(AgentError::config(
                &format!("{prefix}.beta"),
                self.beta,
                "0 … 100",
            ));
        }
        if self.order != 1 && self.order != 2 {
            return Err(AgentError::config(
                &format!("{prefix}.order"),
                self.order,
                "1 (W₁) or 2 (W₂²)",
            ));
        }
        self.embedding.check(&format!("{prefix}.embedding"))
    }
}

/// The seed of Φ's random MLP for a learner seeded `seed` (BADA's detector
/// builds the same Φ from it).
pub fn embedding_seed(seed: u64) -> u64 {
    seed ^ 0x9e37_79b9_7f4a_7c15
}

/// BADA's repulsion from the behaviour before a change (Eq. 4.9):
/// + δ · W(P_θ, P_pre).
#[derive(Debug, Clone, PartialEq)]
pub struct Repulsion {
    /// P_pre: raw trajectory features ([`BehaviourEmbedding::features`]).
    pub features: Vec<Vec<f64>>,
    /// δ ≥ 0.
    pub delta: f64,
}

/// What a behaviour-guided learner offers an adapter (BADA).
pub trait BehaviourGuided {
    /// Raw features of the latest update's trajectories (P_t), if any.
    fn current_batch(&self) -> Option<&[Vec<f64>]>;
    /// Raw features of the update's before that (P_{t−1}), if any.
    fn previous_batch(&self) -> Option<&[Vec<f64>]>;
    /// W between two sets of raw features, both embedded by the current Φ.
    fn distance(&self, a: &[Vec<f64>], b: &[Vec<f64>]) -> Result<f64>;
    /// Sets (or with `None` ends) the repulsion term.
    fn set_repulsion(&mut self, repulsion: Option<Repulsion>);
    /// The repulsion in force.
    fn repulsion(&self) -> Option<&Repulsion>;
}

/// A BGPG learner: PPO's rollouts and update, its advantages shaped by the
/// W potentials (module docs).
#[derive(Debug, Clone)]
pub struct Bgpg {
    ppo: Ppo,
    cfg: BgpgConfig,
    phi: BehaviourEmbedding,
    previous: Option<Vec<Vec<f64>>>,
    current: Option<Vec<Vec<f64>>>,
    repulsion: Option<Repulsion>,
    last_distance: Option<f64>,
}

impl Bgpg {
    /// A learner for these spaces; `seed` seeds PPO as [`Ppo::new`] and Φ's
    /// random MLP.
    pub fn new(
        ppo: PpoConfig,
        cfg: BgpgConfig,
        obs_space: &Space,
        act_space: &Space,
        seed: u64,
    ) -> Result<Self> {
        cfg.check("bgpg")?;
        let phi = BehaviourEmbedding::new(
            cfg.embedding.clone(),
            obs_space,
            act_space,
            embedding_seed(seed),
        )?;
        Ok(Self {
            ppo: Ppo::new(ppo, obs_space, act_space, seed)?,
            cfg,
            phi,
            previous: None,
            current: None,
            repulsion: None,
            last_distance: None,
        })
    }

    /// The base learner.
    pub fn ppo(&self) -> &Ppo {
        &self.ppo
    }

    /// The base learner, mutably (e.g. to record states).
    pub fn ppo_mut(&mut self) -> &mut Ppo {
        &mut self.ppo
    }

    /// W(P_t, P_{t−1}) of the last update (None before the second).
    pub fn last_distance(&self) -> Option<f64> {
        self.last_distance
    }

    /// The exact transport from the embeddings `emb` to the raw features
    /// `other` embedded by the current Φ, with its dual potentials.
    fn potentials(&self, emb: &[Vec<f64>], other: &[Vec<f64>]) -> Result<Potentials> {
        wasserstein_potentials(emb, &self.phi.embed(other), self.cfg.order)
            .map_err(|e| AgentError::config("bgpg.embedding", e, "finite embeddings"))
    }

    /// The rollout with its advantages shaped (module docs), or `None`
    /// when nothing shapes them (β = 0 or no previous batch, and no
    /// repulsion); records the batch's features either way.
    fn shaped(&mut self, rollout: &Rollout) -> Result<Option<Rollout>> {
        let segs = segments(rollout);
        let feats = shaping::features(&self.phi, rollout, &segs);
        self.phi.observe(&feats);
        let emb = self.phi.embed(&feats);
        self.previous = self.current.replace(feats);
        let mut score = vec![0.0; segs.len()];
        self.last_distance = None;
        let mut any = false;
        if let Some(prev) = self.previous.as_deref() {
            let p = self.potentials(&emb, prev)?;
            self.last_distance = Some(p.cost);
            if self.cfg.beta > 0.0 {
                shaping::add_centred(&mut score, &p.u, -self.cfg.beta);
                any = true;
            }
        }
        if let Some(r) = &self.repulsion {
            let p = self.potentials(&emb, &r.features)?;
            shaping::add_centred(&mut score, &p.u, r.delta);
            any = true;
        }
        if !any {
            return Ok(None);
        }
        let mut out = rollout.clone();
        shaping::apply(&mut out.advantages, &segs, &score);
        Ok(Some(out))
    }
}

impl BehaviourGuided for Bgpg {
    fn current_batch(&self) -> Option<&[Vec<f64>]> {
        self.current.as_deref()
    }
    fn previous_batch(&self) -> Option<&[Vec<f64>]> {
        self.previous.as_deref()
    }
    fn distance(&self, a: &[Vec<f64>], b: &[Vec<f64>]) -> Result<f64> {
        Ok(self.potentials(&self.phi.embed(a), b)?.cost)
    }
    fn set_repulsion(&mut self, repulsion: Option<Repulsion>) {
        self.repulsion = repulsion;
    }
    fn repulsion(&self) -> Option<&Repulsion> {
        self.repulsion.as_ref()
    }
}

impl Learner for Bgpg {
    fn collect(&mut self, envs: &mut dyn VectorEnv) -> Result<Rollout> {
        self.ppo.collect(envs)
    }
    fn update(&mut self, rollout: &Rollout, hook: &mut dyn UpdateHook) -> Result<UpdateStats> {
        match self.shaped(rollout)? {
            Some(r) => self.ppo.update(&r, hook),
            None => self.ppo.update(rollout, hook),
        }
    }
    fn params(&self) -> &[f32] {
        self.ppo.params()
    }
    fn layout(&self) -> &ParamLayout {
        self.ppo.layout()
    }
    fn restore(&mut self, params: &[f32]) -> Result<()> {
        self.ppo.restore(params)
    }
    fn reinit(&mut self) {
        self.ppo.reinit()
    }
    fn optimizer_state(&self) -> OptimizerState {
        Learner::optimizer_state(&self.ppo)
    }
    fn set_optimizer_state(&mut self, state: &OptimizerState) -> Result<()> {
        Learner::set_optimizer_state(&mut self.ppo, state)
    }
    fn loss(&self) -> &dyn MinibatchLoss {
        Learner::loss(&self.ppo)
    }
    fn env_steps(&self) -> u64 {
        self.ppo.env_steps()
    }
    fn updates(&self) -> u64 {
        self.ppo.updates()
    }
    fn set_lr_horizon(&mut self, horizon: LrHorizon) {
        self.ppo.set_lr_horizon(horizon)
    }
    fn behaviour_guided(&mut self) -> Option<&mut dyn BehaviourGuided> {
        Some(self)
    }
}

#[cfg(test)]
mod tests;
