//! FDA's adaptation (thesis Eq. 5.13–5.16, Alg. 4; SPEC.md §4) and the
//! baselines on the same detector: restart (`fda-r`) and the weight-space
//! regulariser (`wda`).
//!
//! Every update the representative memory is refilled ([`super::memory`]);
//! the parameters before the update are kept as θ_{t−1}. At a change
//! declared after update c:
//! * `functional`: the prior is π_{c−1} = θ_{c−1} on the memory's states
//!   ([`FunctionalPrior`]: its means and kernels K_{c−1,d}, its Laplace
//!   posterior from the same states), weight δ; then the memory is emptied,
//!   to represent the new environment from then on;
//! * `restart`: a fresh network;
//! * `weight` (WDA): δ · ½ ‖w − w_{c−1}‖² on the actor's parameters — the
//!   squared 2-Wasserstein distance between the diagonal Laplace posteriors
//!   N(w, Σ) and N(w_{c−1}, Σ_{c−1}) with its covariance part held fixed, as
//!   FDA holds k_t(w) fixed (§5.3.2.1, approximation 2).
//!
//! δ: a fixed `delta`, else the detector's extent |1/(S̄_c − S̄_{c−1})|
//! (1 where a detector gives none, e.g. in oracle mode), at most
//! `max_delta`. A regulariser stays until the next change replaces it.

use std::collections::BTreeMap;

use nsrl_agents::adapters::functional::FunctionalPrior;
use nsrl_agents::adapters::quadratic::QuadraticPenalty;
use nsrl_agents::dnn2gp::Dnn2Gp;
use nsrl_agents::error::Result as AgentResult;
use nsrl_agents::hook::{LossContext, UpdateHook};
use nsrl_agents::layout::NetPart;
use nsrl_agents::learner::Learner;
use nsrl_agents::policy::ActorCritic;
use nsrl_agents::rollout::Rollout;
use serde::{Deserialize, Serialize};

use super::memory::Memory;
use crate::error::Result;
use crate::gradient::{learner_err, Adapter, ChangeContext};

/// What FDA's adapter does at a change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Adaptation {
    /// The functional regulariser (FDA, Eq. 5.14).
    Functional,
    /// A fresh network (FDA-R).
    Restart,
    /// The weight-space regulariser (WDA).
    Weight,
}

/// How δ and the prior are set (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct RegulariserSettings {
    /// What to do at a change.
    pub mode: Adaptation,
    /// A fixed δ, else the detector's extent.
    pub delta: Option<f64>,
    /// The largest δ used.
    pub max_delta: f64,
    /// Prior precision δ₀ of the pre-change posterior.
    pub prior_precision: f64,
    /// Kernel jitter ε.
    pub jitter: f64,
}

/// FDA's adapter.
pub struct FdaAdapter {
    s: RegulariserSettings,
    net: ActorCritic,
    gp: Dnn2Gp,
    memory: Memory,
    prev: Option<Vec<f32>>,
    functional: Option<FunctionalPrior>,
    weight: Option<QuadraticPenalty>,
    changes: u64,
    no_memory: u64,
    last_delta_micro: u64,
}

impl FdaAdapter {
    /// For the learner's network `net`, its memory `memory`.
    pub fn new(s: &RegulariserSettings, net: ActorCritic, memory: Memory) -> Result<Self> {
        let gp = Dnn2Gp::new(&net).map_err(learner_err)?;
        Ok(Self {
            s: s.clone(),
            net,
            gp,
            memory,
            prev: None,
            functional: None,
            weight: None,
            changes: 0,
            no_memory: 0,
            last_delta_micro: 0,
        })
    }
}

impl UpdateHook for FdaAdapter {
    fn adds_loss(&self) -> bool {
        self.functional.is_some() || self.weight.is_some()
    }

    fn extra_loss(&mut self, ctx: &LossContext<'_>) -> AgentResult<Option<candle_core::Tensor>> {
        if let Some(f) = &mut self.functional {
            return f.extra_loss(ctx);
        }
        if let Some(w) = &mut self.weight {
            return w.extra_loss(ctx);
        }
        Ok(None)
    }
}

impl Adapter for FdaAdapter {
    fn before_update(&mut self, learner: &dyn Learner, rollout: &Rollout) -> Result<()> {
        self.prev = Some(learner.snapshot());
        if self.s.mode == Adaptation::Functional {
            self.memory.refresh(&self.net, learner.params(), rollout)?;
        }
        Ok(())
    }

    fn on_change(&mut self, learner: &mut dyn Learner, ctx: &ChangeContext<'_>) -> Result<()> {
        self.changes += 1;
        let delta = self
            .s
            .delta
            .or(ctx.declared.extent.filter(|e| e.is_finite()))
            .unwrap_or(1.0)
            .min(self.s.max_delta);
        self.last_delta_micro = (delta * 1e6).round().max(0.0) as u64;
        let prev = self.prev.clone().unwrap_or_else(|| learner.snapshot());
        match self.s.mode {
            Adaptation::Restart => learner.reinit(),
            Adaptation::Functional => {
                if self.memory.is_empty() {
                    self.no_memory += 1;
                    return Ok(());
                }
                let obs = self.memory.obs();
                self.functional = Some(
                    FunctionalPrior::new(
                        &self.gp,
                        &prev,
                        &obs,
                        self.memory.len(),
                        self.s.prior_precision,
                        self.s.jitter,
                        delta,
                    )
                    .map_err(learner_err)?,
                );
                self.memory.clear();
            }
            Adaptation::Weight => {
                let layout = learner.layout();
                let actor = layout.part_range(NetPart::Actor);
                let weights = (0..layout.len())
                    .map(|i| if actor.contains(&i) { 1.0 } else { 0.0 })
                    .collect();
                self.weight =
                    Some(QuadraticPenalty::new(prev, weights, delta).map_err(learner_err)?);
            }
        }
        Ok(())
    }

    fn counters(&self) -> BTreeMap<String, u64> {
        BTreeMap::from([
            ("changes".to_string(), self.changes),
            ("last_delta_micro".to_string(), self.last_delta_micro),
            ("changes_without_memory".to_string(), self.no_memory),
        ])
    }
}
