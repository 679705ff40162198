//! `gem`: GEM's gradient projection (Lopez-Paz & Ranzato 2017) at the true
//! change points, as the thesis runs it (always oracle).
//!
//! At each change up to `memory_size` transitions of the last rollout
//! before the change are stored (with their log-probabilities and
//! advantages at the time); every later minibatch gradient is projected
//! against the learner's loss gradient on each stored memory
//! ([`nsrl_agents::adapters::gem::gem_project`], margin = GEM's
//! `memory_strength`).

use std::collections::BTreeMap;

use nsrl_agents::adapters::gem::{gem_project, GEM_RIDGE};
use nsrl_agents::hook::{GradContext, UpdateHook};
use nsrl_agents::learner::Learner;
use nsrl_agents::rollout::Minibatch;
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::{int_in, real};
use crate::error::Result;
use crate::gradient::{Adapter, ChangeContext, GradientMethodDef, MethodOptions};
use crate::method::{OracleMode, RunContext};

/// GEM's options (`[method.gem]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GemOptions {
    /// The margin (GEM's `memory_strength`, 0.5 in the authors' code). ≥ 0.
    pub margin: f64,
    /// Transitions stored per stage as GEM's episodic memory. 1..=100_000.
    pub memory_size: usize,
}

impl Default for GemOptions {
    fn default() -> Self {
        Self {
            margin: 0.5,
            memory_size: 256,
        }
    }
}

impl MethodOptions for GemOptions {
    fn check(&self, key: &str) -> Result<()> {
        let m = self.margin;
        real(
            &format!("method.{key}.margin"),
            m,
            m >= 0.0 && m.is_finite(),
            "a finite number >= 0",
        )?;
        int_in(
            &format!("method.{key}.memory_size"),
            self.memory_size,
            1,
            100_000,
        )
    }
}

/// GEM's adapter.
pub struct GemAdapter {
    memories: Vec<Minibatch>,
    margin: f64,
    memory_size: usize,
    rng: ChaCha8Rng,
    projected: u64,
    changes: u64,
}

impl GemAdapter {
    /// An adapter with no memory yet.
    pub fn new(o: &GemOptions, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(78);
        Self {
            memories: Vec::new(),
            margin: o.margin,
            memory_size: o.memory_size,
            rng,
            projected: 0,
            changes: 0,
        }
    }
}

impl UpdateHook for GemAdapter {
    fn on_gradient(&mut self, ctx: &mut GradContext<'_>) -> nsrl_agents::Result<()> {
        if self.memories.is_empty() {
            return Ok(());
        }
        let mut grads = Vec::with_capacity(self.memories.len());
        for m in &self.memories {
            grads.push(ctx.loss.loss_and_grad(ctx.params, m)?.grad);
        }
        let refs: Vec<&[f32]> = grads.iter().map(|g| g.as_slice()).collect();
        let p = gem_project(ctx.grad, &refs, self.margin, GEM_RIDGE)
            .map_err(|e| nsrl_agents::AgentError::Hook(e.to_string()))?;
        if p.projected {
            self.projected += 1;
            ctx.grad.copy_from_slice(&p.grad);
        }
        Ok(())
    }
}

impl Adapter for GemAdapter {
    fn on_change(&mut self, _: &mut dyn Learner, ctx: &ChangeContext<'_>) -> Result<()> {
        if let Some(r) = ctx.previous_rollout {
            let n = r.len();
            if n > 0 {
                let k = self.memory_size.min(n);
                let mut idx = sample(&mut self.rng, n, k).into_vec();
                idx.sort_unstable();
                self.memories.push(r.minibatch(&idx));
            }
        }
        self.changes += 1;
        Ok(())
    }

    fn counters(&self) -> BTreeMap<String, u64> {
        BTreeMap::from([
            ("changes".to_string(), self.changes),
            ("projected".to_string(), self.projected),
        ])
    }
}

/// The `gem` method.
pub struct Gem;

impl GradientMethodDef for Gem {
    type Options = GemOptions;
    fn name(&self) -> &'static str {
        "gem"
    }
    fn summary(&self) -> &'static str {
        "GEM projection at the true change points (as the thesis runs it)"
    }
    fn oracle_mode(&self) -> OracleMode {
        OracleMode::Always
    }
    fn adapter(
        &self,
        o: &GemOptions,
        ctx: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        Ok(Box::new(GemAdapter::new(o, ctx.seed)))
    }
    fn est_run_s(&self) -> f64 {
        35.0
    }
}
