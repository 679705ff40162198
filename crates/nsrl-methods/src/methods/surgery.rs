//! The adapter of the gradient-surgery baselines (`gem`, `pcgrad`,
//! `cagrad`), written once: at each change it stores a sample of the last
//! rollout ([`StageMemory`]); for every later minibatch it computes the
//! learner's loss gradient on each stored sample and lets the method's rule
//! ([`SurgeryRule`]) replace the minibatch's gradient, keep it, or fall
//! back to it when the rule cannot be applied (a solver that fails, a
//! memory gradient that is not finite). Fallbacks are counted (`fallback`
//! in `run.json`) and the first is logged as a warning; changes are
//! counted (`changes`); each rule adds counters of its own.

use std::collections::BTreeMap;

use nsrl_agents::adapters::AdapterError;
use nsrl_agents::hook::{GradContext, UpdateHook};
use nsrl_agents::learner::Learner;

use super::memory::StageMemory;
use crate::error::Result;
use crate::gradient::{Adapter, ChangeContext};

/// What a rule did with one minibatch gradient.
#[derive(Debug, Clone, PartialEq)]
pub enum Surgery {
    /// The gradient is kept (nothing to change).
    Kept,
    /// The gradient is replaced by this one.
    Replaced(Vec<f32>),
    /// The rule could not be applied: the gradient is kept (why).
    Fallback(String),
}

/// A method's rule: what becomes of the current gradient given the stored
/// stages' gradients.
pub trait SurgeryRule: Send {
    /// The method's name (in the fallback warning).
    const NAME: &'static str;
    /// The rule on `g` against `memories` (at least one); it counts what it
    /// did in its own counters. An error ends the run.
    fn apply(&mut self, g: &[f32], memories: &[&[f32]]) -> Result<Surgery, AdapterError>;
    /// Its own counters, added to `out`.
    fn counters(&self, out: &mut BTreeMap<String, u64>);
}

/// The stage memory and the counting around a [`SurgeryRule`].
pub struct SurgeryAdapter<R> {
    memory: StageMemory,
    rule: R,
    fallback: u64,
    changes: u64,
}

impl<R> SurgeryAdapter<R> {
    /// An adapter with an empty `memory` and `rule`.
    pub fn with_rule(memory: StageMemory, rule: R) -> Self {
        Self {
            memory,
            rule,
            fallback: 0,
            changes: 0,
        }
    }
}

impl<R: SurgeryRule> UpdateHook for SurgeryAdapter<R> {
    fn on_gradient(&mut self, ctx: &mut GradContext<'_>) -> nsrl_agents::Result<()> {
        if self.memory.is_empty() {
            return Ok(());
        }
        let grads = self.memory.gradients(ctx)?;
        let refs: Vec<&[f32]> = grads.iter().map(|g| g.as_slice()).collect();
        match self
            .rule
            .apply(ctx.grad, &refs)
            .map_err(|e| nsrl_agents::AgentError::Hook(e.to_string()))?
        {
            Surgery::Kept => {}
            Surgery::Replaced(g) => ctx.grad.copy_from_slice(&g),
            Surgery::Fallback(why) => {
                if self.fallback == 0 {
                    tracing::warn!(
                        "{}: {why} at optimizer step {}; this minibatch keeps its own gradient (counted as `fallback`)",
                        R::NAME,
                        ctx.step
                    );
                }
                self.fallback += 1;
            }
        }
        Ok(())
    }
}

impl<R: SurgeryRule> Adapter for SurgeryAdapter<R> {
    fn on_change(&mut self, _: &mut dyn Learner, ctx: &ChangeContext<'_>) -> Result<()> {
        self.memory.store(ctx);
        self.changes += 1;
        Ok(())
    }

    fn counters(&self) -> BTreeMap<String, u64> {
        let mut out = BTreeMap::from([
            ("changes".to_string(), self.changes),
            ("fallback".to_string(), self.fallback),
        ]);
        self.rule.counters(&mut out);
        out
    }
}
