//! DARL's adapter (Eq. 3.11–3.12, SPEC.md §4): at a declared change the
//! outgoing policy's parameters θ_k and a sample M_k of its most recent
//! states are stored; before each later update d_k^(c) (Eq. 3.5 against
//! θ_k) and d_k^(m) (−MMD²(M_k, rollout states), scaled by the largest seen)
//! are computed, and every minibatch gradient is replaced by the solution
//! of [`nsrl_agents::adapters::darl::darl_gradient`] with g_k = the loss's
//! gradient at θ_k on the same minibatch. Shared by `darl` (with the norm
//! constraint of Eq. 3.12) and `darl-plus` (without it, by default).

use std::collections::BTreeMap;

use nsrl_agents::adapters::darl::{darl_gradient, DarlOutcome, DarlRef};
use nsrl_agents::hook::{GradContext, UpdateHook};
use nsrl_agents::layout::{layer_deltas, policy_change};
use nsrl_agents::learner::Learner;
use nsrl_agents::rollout::Rollout;
use nsrl_detect::stats::mmd::{median_heuristic, mmd2_unbiased};
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::Result;
use crate::gradient::{Adapter, ChangeContext};

/// One stored policy.
struct Memory {
    theta: Vec<f32>,
    states: Vec<Vec<f64>>,
    d_c: f64,
    d_m: f64,
}

/// DARL's adapter.
pub struct DarlAdapter {
    memories: Vec<Memory>,
    max_memories: usize,
    memory_states: usize,
    rng: ChaCha8Rng,
    mmd_max: f64,
    norm_constraint: bool,
    changes: u64,
    full: u64,
    norm_dropped: u64,
    fallback: u64,
}

impl DarlAdapter {
    /// An adapter with no stored policy yet, storing `memory_states` states
    /// per old policy and at most `max_memories` policies (the oldest is
    /// dropped); `norm_constraint` switches Eq. 3.12 on (DARL as written)
    /// or off (direction constraints only).
    pub fn new(
        memory_states: usize,
        max_memories: usize,
        norm_constraint: bool,
        seed: u64,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(77);
        Self {
            memories: Vec::new(),
            max_memories,
            memory_states,
            rng,
            mmd_max: 0.0,
            norm_constraint,
            changes: 0,
            full: 0,
            norm_dropped: 0,
            fallback: 0,
        }
    }

    fn subsample(&mut self, xs: &[Vec<f64>], n: usize) -> Vec<Vec<f64>> {
        if xs.len() <= n {
            return xs.to_vec();
        }
        let mut idx = sample(&mut self.rng, xs.len(), n).into_vec();
        idx.sort_unstable();
        idx.into_iter().map(|i| xs[i].clone()).collect()
    }
}

impl DarlAdapter {
    /// [`DarlAdapter::new`] boxed as a method's adapter.
    pub fn boxed(
        memory_states: usize,
        max_memories: usize,
        norm_constraint: bool,
        seed: u64,
    ) -> Result<Box<dyn Adapter>> {
        Ok(Box::new(Self::new(
            memory_states,
            max_memories,
            norm_constraint,
            seed,
        )))
    }
}

impl UpdateHook for DarlAdapter {
    fn on_gradient(&mut self, ctx: &mut GradContext<'_>) -> nsrl_agents::Result<()> {
        if self.memories.is_empty() {
            return Ok(());
        }
        let mut grads = Vec::with_capacity(self.memories.len());
        for m in &self.memories {
            grads.push(ctx.loss_grad_with(&m.theta)?.grad);
        }
        let refs: Vec<DarlRef<'_>> = self
            .memories
            .iter()
            .zip(&grads)
            .map(|(m, g)| DarlRef {
                grad: g,
                d_m: m.d_m,
                d_c: self.norm_constraint.then_some(m.d_c),
            })
            .collect();
        let sol = darl_gradient(ctx.grad, &refs)
            .map_err(|e| nsrl_agents::AgentError::Hook(e.to_string()))?;
        match sol.outcome {
            DarlOutcome::Full => self.full += 1,
            DarlOutcome::NormDropped => self.norm_dropped += 1,
            DarlOutcome::FallbackToG => self.fallback += 1,
            DarlOutcome::Unconstrained => {}
        }
        ctx.grad.copy_from_slice(&sol.grad);
        Ok(())
    }
}

impl Adapter for DarlAdapter {
    fn before_update(&mut self, learner: &dyn Learner, rollout: &Rollout) -> Result<()> {
        if self.memories.is_empty() {
            return Ok(());
        }
        let od = rollout.obs_dim.max(1);
        let current: Vec<Vec<f64>> = rollout
            .obs
            .chunks(od)
            .map(|r| r.iter().map(|x| *x as f64).collect())
            .collect();
        let n = self.memory_states;
        let current = self.subsample(&current, n);
        let layout = learner.layout();
        for m in &mut self.memories {
            m.d_c = policy_change(&layer_deltas(layout, &m.theta, learner.params())).max(1.0);
            let pooled: Vec<&[f64]> = m
                .states
                .iter()
                .chain(&current)
                .map(|r| r.as_slice())
                .collect();
            let sigma = median_heuristic(&pooled);
            let d = mmd2_unbiased(&m.states, &current, sigma).max(0.0);
            self.mmd_max = self.mmd_max.max(d);
            m.d_m = if self.mmd_max > 0.0 {
                (-d / self.mmd_max).clamp(-1.0, 0.0)
            } else {
                0.0
            };
        }
        Ok(())
    }

    fn on_change(&mut self, learner: &mut dyn Learner, ctx: &ChangeContext<'_>) -> Result<()> {
        let n = self.memory_states;
        let states = self.subsample(ctx.recent_states, n);
        if self.memories.len() == self.max_memories {
            self.memories.remove(0);
        }
        self.memories.push(Memory {
            theta: learner.snapshot(),
            states,
            d_c: 1.0,
            d_m: 0.0,
        });
        self.changes += 1;
        Ok(())
    }

    fn counters(&self) -> BTreeMap<String, u64> {
        [
            ("changes", self.changes),
            ("full", self.full),
            ("norm_dropped", self.norm_dropped),
            ("fallback", self.fallback),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }

    fn recent_states(&self) -> usize {
        // The runner kept the last 4 × M_k states before this crate
        // existed; the sample M_k is drawn from them.
        self.memory_states * 4
    }
}
