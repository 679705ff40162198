//! `gem`: GEM's gradient projection (Lopez-Paz & Ranzato 2017) at the true
//! change points, as the thesis runs it (always oracle).
//!
//! At each change up to `memory_size` transitions of the last rollout
//! before the change are stored (with their log-probabilities and
//! advantages at the time); every later minibatch gradient is projected
//! against the learner's loss gradient on each stored memory
//! ([`nsrl_agents::adapters::gem::gem_project`], margin = GEM's
//! `memory_strength`).
//!
//! When the dual QP cannot be solved (the solver stops at its iteration
//! limit, or reports the problem infeasible), the minibatch keeps its own
//! gradient, as DARL's adapter does; such minibatches are counted
//! (`fallback` in `run.json`) and the first is logged as a warning. Before
//! this a single unsolved QP ended the whole experiment.

use std::collections::BTreeMap;

use nsrl_agents::adapters::gem::{gem_project, GEM_RIDGE};
use nsrl_agents::adapters::AdapterError;
use nsrl_agents::learner::Learner;
use serde::{Deserialize, Serialize};

use crate::config::{int_in, real};
use crate::error::Result;
use crate::gradient::{Adapter, GradientMethodDef, MethodOptions};
use crate::method::{OracleMode, RunContext};
use crate::methods::memory::StageMemory;
use crate::methods::surgery::{Surgery, SurgeryAdapter, SurgeryRule};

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

/// What a GEM step did with one minibatch gradient.
#[derive(Debug, Clone, PartialEq)]
pub enum GemStep {
    /// Every constraint held: the gradient is kept.
    Kept,
    /// Projected: the new gradient.
    Projected(Vec<f32>),
    /// The QP was not solved: the gradient is kept (the solver's message).
    Fallback(String),
}

/// GEM's projection of `g` against the stored gradients, falling back to
/// `g` when the QP solver fails; other errors (lengths, non-finite `g`) are
/// errors.
pub fn gem_step(g: &[f32], memories: &[&[f32]], margin: f64) -> Result<GemStep, AdapterError> {
    match gem_project(g, memories, margin, GEM_RIDGE) {
        Ok(p) if p.projected => Ok(GemStep::Projected(p.grad)),
        Ok(_) => Ok(GemStep::Kept),
        Err(AdapterError::Solver(m)) => Ok(GemStep::Fallback(m)),
        Err(e) => Err(e),
    }
}

/// GEM's rule: project when a constraint is violated (`projected` counts
/// the minibatches projected).
pub struct GemRule {
    margin: f64,
    projected: u64,
}

impl SurgeryRule for GemRule {
    const NAME: &'static str = "gem";
    fn apply(&mut self, g: &[f32], memories: &[&[f32]]) -> Result<Surgery, AdapterError> {
        Ok(match gem_step(g, memories, self.margin)? {
            GemStep::Kept => Surgery::Kept,
            GemStep::Projected(g) => {
                self.projected += 1;
                Surgery::Replaced(g)
            }
            GemStep::Fallback(why) => Surgery::Fallback(why),
        })
    }
    fn counters(&self, out: &mut BTreeMap<String, u64>) {
        out.insert("projected".to_string(), self.projected);
    }
}

/// GEM's adapter.
pub type GemAdapter = SurgeryAdapter<GemRule>;

impl GemAdapter {
    /// An adapter with no memory yet.
    pub fn new(o: &GemOptions, seed: u64) -> Self {
        SurgeryAdapter::with_rule(
            StageMemory::new(o.memory_size, seed, 78),
            GemRule {
                margin: o.margin,
                projected: 0,
            },
        )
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defect6_an_unsolved_gem_qp_keeps_the_gradient_instead_of_ending_the_run() {
        // Issue 16, defect 6: `GEM dual QP: MaxIterations` ended a whole
        // experiment. A memory gradient that makes the QP unsolvable (a NaN
        // entry: the solver cannot converge on it) now keeps g.
        let g = [1.0f32, -1.0];
        let bad = [f32::NAN, 1.0];
        match gem_step(&g, &[&bad], 0.5).unwrap() {
            GemStep::Fallback(m) => assert!(m.contains("GEM"), "{m}"),
            other => panic!("{other:?}"),
        }
        // A solvable one still projects, and a satisfied one keeps g.
        let m = [-1.0f32, 0.0];
        assert!(matches!(
            gem_step(&g, &[&m], 0.0).unwrap(),
            GemStep::Projected(_)
        ));
        let ok = [1.0f32, 0.0];
        assert_eq!(gem_step(&g, &[&ok], 0.0).unwrap(), GemStep::Kept);
        // Bad input is still an error.
        assert!(gem_step(&[f32::NAN, 0.0], &[&ok], 0.0).is_err());
    }
}
