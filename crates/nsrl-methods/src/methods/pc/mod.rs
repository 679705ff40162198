//! `pc`: Policy Consolidation (Kaplanis, Shanahan & Clopath 2019, "Policy
//! Consolidation for Continual Reinforcement Learning"), the thesis's
//! Chapter 3 continual-learning baseline. A cascade of `depth` policies:
//! the visible one (`π1`, PPO's actor) acts and learns from rewards; each
//! hidden one is pulled by KL terms towards its neighbours, with ever
//! larger weights and smaller learning rates down the cascade, and `π1` is
//! pulled towards `π2`. It never sees change points: it has no detector
//! and no oracle mode (`pc-oracle` is refused).
//!
//! The loss (SOURCES.md, "Policy Consolidation"; the authors'
//! `ChristosKap/policy_consolidation`), `π^old` being the policies at the
//! start of the update:
//!
//! ```text
//! L = L_PPO(π1, V) + β_1 KL(π1 ‖ π1^old) + ω12 KL(π1 ‖ π2^old)
//!   + Σ_{k≥2} [β_k KL(π_k ‖ π_k^old) + ω KL(π_k ‖ π_{k−1}^old) + 1{k<N} KL(π_k ‖ π_{k+1}^old)]
//! β_k = β ω^{k−1},  lr_k = lr / ω^{k−1}
//! ```
//!
//! The machinery is [`nsrl_agents::adapters::consolidation`] (its module
//! docs give the design): the hidden policies live in this method's adapter
//! with their own Adam each; for every minibatch the adapter adds the
//! gradient of `π1`'s KL terms to PPO's gradient and steps each hidden
//! policy on the same minibatch. The value network is PPO's critic, shared
//! (the hidden policies have none). All policies start equal to PPO's
//! initial actor (the authors' `var_init = 'equal'`).
//!
//! # Which PPO
//!
//! `pc` runs on the experiment's `[ppo]` section, the same PPO as every
//! other method (clipped surrogate, its rollout length, epochs, minibatch
//! size, learning rate, gradient clip, entropy coefficient); the hidden
//! policies take the learner's learning rate (annealed as the learner's
//! when `anneal_lr` is set), gradient clip and Adam ε. The authors instead
//! ran PPO's KL-penalty variant (unclipped surrogate, the `β_1` term as its
//! trust region) with lr 3e-5, 2048 steps, 10 epochs, 32 minibatches and
//! entropy 0. Here `β_1 KL(π1 ‖ π1^old)` is kept beside PPO's clip by
//! default (`visible_kl = false` drops it).
//!
//! # Options (`[method.pc]`)
//!
//! `depth` (N, 8), `omega` (ω, 4), `omega12` (ω12, 1), `beta` (β, 0.5),
//! `visible_kl` (true). With `omega12 = 0` and `visible_kl = false` the
//! cascade trains but never acts on `π1`: the run is `ppo`'s, bit for bit.
//!
//! # Counters (`run.json`)
//!
//! `hidden_steps` (minibatches on which the hidden policies stepped),
//! `visible_steps` (those on which `π1`'s KL gradient was added), and KLs
//! in millionths of a nat, measured on each rollout's states at the start
//! of its update: `kl_1_2_micro` (mean over updates of `KL(π1 ‖ π2)`),
//! `kl_neighbours_micro` (mean over updates and neighbour pairs of
//! `KL(π_k ‖ π_{k+1})`), `drift_visible_micro` and `drift_deepest_micro`
//! (`KL(π1 ‖ π1 at the start)` and `KL(πN ‖ πN at the start)` at the last
//! update: how far the visible and the deepest policy have moved).

#[cfg(test)]
mod tests;

use std::collections::BTreeMap;

use nsrl_agents::adapters::consolidation::{CascadeConfig, PolicyCascade};
use nsrl_agents::hook::{GradContext, UpdateHook};
use nsrl_agents::learner::Learner;
use nsrl_agents::policy::ActorCritic;
use nsrl_agents::ppo::PpoConfig;
use nsrl_agents::rollout::Rollout;
use serde::{Deserialize, Serialize};

use crate::config::{int_in, real, ExperimentConfig};
use crate::error::{ExperimentError, Result};
use crate::gradient::{learner_err, Adapter, ChangeContext, GradientMethodDef, MethodOptions};
use crate::method::{OracleMode, RunContext};

/// Policy Consolidation's options (`[method.pc]`); defaults are the
/// authors' (`run_single.py`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PcOptions {
    /// Number of policies N, the visible one included (authors: 8). 1..=64.
    pub depth: usize,
    /// ω: weight of `KL(π_k ‖ π_{k−1}^old)`, and the ratio of consecutive
    /// `β_k` and learning rates (authors' `mesh_factor`: 4). In (0, 1000].
    pub omega: f64,
    /// ω12: weight of `KL(π1 ‖ π2^old)` (authors' `flow_factor`: 1). ≥ 0.
    pub omega12: f64,
    /// β: `β_k = β ω^{k−1}` weighs `KL(π_k ‖ π_k^old)` (authors' `kl_beta`:
    /// 0.5). ≥ 0.
    pub beta: f64,
    /// Whether `π1` also gets `β_1 KL(π1 ‖ π1^old)` (the authors' PPO-KL
    /// trust region) beside PPO's clip.
    pub visible_kl: bool,
}

impl Default for PcOptions {
    fn default() -> Self {
        let c = CascadeConfig::paper();
        Self {
            depth: c.depth,
            omega: c.omega,
            omega12: c.omega12,
            beta: c.beta,
            visible_kl: c.visible_kl,
        }
    }
}

impl MethodOptions for PcOptions {
    fn check(&self, key: &str) -> Result<()> {
        int_in(&format!("method.{key}.depth"), self.depth, 1, 64)?;
        let w = self.omega;
        real(
            &format!("method.{key}.omega"),
            w,
            w > 0.0 && w <= 1e3,
            "(0, 1000]",
        )?;
        for (name, v) in [("omega12", self.omega12), ("beta", self.beta)] {
            real(
                &format!("method.{key}.{name}"),
                v,
                v >= 0.0 && v.is_finite(),
                "a finite number >= 0",
            )?;
        }
        Ok(())
    }
}

impl PcOptions {
    /// The cascade's settings with the learner's gradient clip and Adam ε.
    pub fn cascade(&self, ppo: &PpoConfig) -> CascadeConfig {
        CascadeConfig {
            depth: self.depth,
            omega: self.omega,
            omega12: self.omega12,
            beta: self.beta,
            visible_kl: self.visible_kl,
            max_grad_norm: ppo.max_grad_norm,
            adam_eps: ppo.adam_eps,
        }
    }
}

/// Policy Consolidation's adapter: the hidden policies (a
/// [`PolicyCascade`]) and the learner's learning-rate schedule, which the
/// hidden policies follow.
pub struct PcAdapter {
    cascade: PolicyCascade,
    learning_rate: f64,
    anneal: bool,
    budget: u64,
    episodes: u64,
}

impl PcAdapter {
    /// An adapter for a PPO learner with config `ppo` whose network is
    /// `net` and parameters `visible` now, in a run of `budget` episodes.
    pub fn new(
        o: &PcOptions,
        ppo: &PpoConfig,
        net: &ActorCritic,
        visible: &[f32],
        budget: u64,
    ) -> Result<Self> {
        let cascade = PolicyCascade::new(net, visible, o.cascade(ppo)).map_err(learner_err)?;
        Ok(Self {
            cascade,
            learning_rate: ppo.learning_rate,
            anneal: ppo.anneal_lr,
            budget,
            episodes: 0,
        })
    }

    /// The cascade (hidden policies, counters, distances).
    pub fn cascade(&self) -> &PolicyCascade {
        &self.cascade
    }

    /// The learner's learning rate for the coming update, as
    /// [`nsrl_agents::ppo::Ppo::current_lr`] computes it with the run's
    /// episode horizon (the episodes finished so far, this rollout's
    /// included).
    fn current_lr(&self) -> f64 {
        if !self.anneal {
            return self.learning_rate;
        }
        let frac = self.episodes as f64 / self.budget.max(1) as f64;
        self.learning_rate * (1.0 - frac).max(0.0)
    }
}

impl UpdateHook for PcAdapter {
    fn on_gradient(&mut self, ctx: &mut GradContext<'_>) -> nsrl_agents::Result<()> {
        self.cascade.on_gradient(ctx)
    }
}

/// A KL in nats as a counter: millionths, rounded.
fn micro(kl: f64) -> u64 {
    (kl.max(0.0) * 1e6).round() as u64
}

impl Adapter for PcAdapter {
    fn before_update(&mut self, learner: &dyn Learner, rollout: &Rollout) -> Result<()> {
        self.episodes += rollout.episodes.len() as u64;
        let lr = self.current_lr();
        self.cascade
            .begin_update(learner.params(), &rollout.obs, rollout.len(), lr)
            .map_err(learner_err)
    }

    fn on_change(&mut self, _: &mut dyn Learner, _: &ChangeContext<'_>) -> Result<()> {
        Ok(())
    }

    fn counters(&self) -> BTreeMap<String, u64> {
        let s = self.cascade.stats();
        let mut c = BTreeMap::from([
            ("hidden_steps".to_string(), s.hidden_steps),
            ("visible_steps".to_string(), s.visible_steps),
        ]);
        if let (Some(&first), Some(&last)) = (s.drift.first(), s.drift.last()) {
            c.insert("drift_visible_micro".into(), micro(first));
            c.insert("drift_deepest_micro".into(), micro(last));
        }
        let u = s.updates.max(1) as f64;
        if let Some(&k12) = s.neighbour_kl_sum.first() {
            c.insert("kl_1_2_micro".into(), micro(k12 / u));
            let all: f64 = s.neighbour_kl_sum.iter().sum();
            let pairs = s.neighbour_kl_sum.len() as f64;
            c.insert("kl_neighbours_micro".into(), micro(all / u / pairs));
        }
        c
    }
}

/// The `pc` method.
pub struct Pc;

impl GradientMethodDef for Pc {
    type Options = PcOptions;
    fn name(&self) -> &'static str {
        "pc"
    }
    fn summary(&self) -> &'static str {
        "Policy Consolidation: a cascade of hidden policies tied by KL (continual learning, no detector)"
    }
    fn oracle_mode(&self) -> OracleMode {
        OracleMode::Never
    }
    fn adapter(
        &self,
        o: &PcOptions,
        ctx: &RunContext<'_>,
        learner: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        let ppo = ctx.config.ppo.resolve()?;
        // The learner's network, rebuilt from the same config and spaces
        // (the learner interface exposes parameters, not networks).
        let net = ActorCritic::new(&ppo.net, ctx.obs_space, ctx.act_space).map_err(learner_err)?;
        if net.layout().len() != learner.params().len() {
            return Err(ExperimentError::Invalid(format!(
                "pc: the learner has {} parameters, its network's layout {}",
                learner.params().len(),
                net.layout().len()
            )));
        }
        Ok(Box::new(PcAdapter::new(
            o,
            &ppo,
            &net,
            learner.params(),
            ctx.config.episodes,
        )?))
    }
    fn notes(&self, _: &ExperimentConfig, o: &PcOptions) -> Vec<String> {
        vec![format!(
            "pc: N = {}, ω = {}, ω12 = {}, β = {}{} on the experiment's PPO (the authors ran \
             PPO's KL-penalty variant with lr 3e-5, 2048 steps, 10 epochs, 32 minibatches)",
            o.depth,
            o.omega,
            o.omega12,
            o.beta,
            if o.visible_kl {
                ", β₁ KL(π1‖π1^old) beside PPO's clip"
            } else {
                ""
            }
        )]
    }
    fn est_run_s(&self) -> f64 {
        60.0
    }
}
