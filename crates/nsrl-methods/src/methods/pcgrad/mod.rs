//! `pcgrad`: PCGrad's gradient surgery (Yu et al. 2020) at the true change
//! points, an adaptation baseline of the thesis's Fig. 3.10 (always oracle,
//! as `gem` is).
//!
//! At each change up to `memory_size` transitions of the last rollout
//! before the change are stored ([`super::memory::StageMemory`], GEM's
//! memory). Every later minibatch gradient `g` is projected off the
//! learner's loss gradient on each stored memory it conflicts with
//! (`⟨g, g_k⟩ < 0`), the memories visited in a random order drawn afresh
//! for each minibatch from the run's seed, as in the paper
//! ([`nsrl_agents::adapters::pcgrad::pcgrad_project`]; only the current
//! gradient is the update, the memories act as GEM's do).
//!
//! PCGrad solves nothing, so it cannot fail as GEM's QP can; a memory
//! gradient with a non-finite entry (a stored loss that overflowed) makes
//! the minibatch keep its own gradient instead, counted as `fallback` in
//! `run.json` (the first is logged as a warning). The other counters:
//! `changes`, `projected` (minibatches whose gradient was changed) and
//! `projections` (single projections made, at most one per memory and
//! minibatch).

use std::collections::BTreeMap;

use nsrl_agents::adapters::pcgrad::pcgrad_project;
use nsrl_agents::adapters::AdapterError;
use nsrl_agents::learner::Learner;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::memory::StageMemory;
use super::surgery::{Surgery, SurgeryAdapter, SurgeryRule};
use crate::config::int_in;
use crate::error::Result;
use crate::gradient::{Adapter, GradientMethodDef, MethodOptions};
use crate::method::{OracleMode, RunContext};

/// PCGrad's options (`[method.pcgrad]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PcgradOptions {
    /// Transitions stored per stage as the episodic memory (GEM's default).
    /// 1..=100_000.
    pub memory_size: usize,
}

impl Default for PcgradOptions {
    fn default() -> Self {
        Self { memory_size: 256 }
    }
}

impl MethodOptions for PcgradOptions {
    fn check(&self, key: &str) -> Result<()> {
        int_in(
            &format!("method.{key}.memory_size"),
            self.memory_size,
            1,
            100_000,
        )
    }
}

/// What a PCGrad step did with one minibatch gradient.
#[derive(Debug, Clone, PartialEq)]
pub enum PcgradStep {
    /// No stored gradient conflicted: the gradient is kept.
    Kept,
    /// Projected (the new gradient, and how many projections were made).
    Projected(Vec<f32>, usize),
    /// A stored gradient was not finite: the gradient is kept (why).
    Fallback(String),
}

/// PCGrad's projection of `g` off the stored gradients in `order`, falling
/// back to `g` when a stored gradient is not finite; other errors (lengths,
/// a non-finite `g`, a bad `order`) are errors.
pub fn pcgrad_step(
    g: &[f32],
    memories: &[&[f32]],
    order: &[usize],
) -> Result<PcgradStep, AdapterError> {
    match pcgrad_project(g, memories, order) {
        Ok(p) if p.projections > 0 => Ok(PcgradStep::Projected(p.grad, p.projections)),
        Ok(_) => Ok(PcgradStep::Kept),
        Err(AdapterError::NonFinite(what)) if what != "g" => {
            Ok(PcgradStep::Fallback(format!("{what} is not finite")))
        }
        Err(e) => Err(e),
    }
}

/// PCGrad's rule: project off the conflicting memories, visited in a
/// random order (`projected` counts the minibatches projected,
/// `projections` the projections made).
pub struct PcgradRule {
    /// Draws the order in which the memories are visited.
    rng: ChaCha8Rng,
    projected: u64,
    projections: u64,
}

impl SurgeryRule for PcgradRule {
    const NAME: &'static str = "pcgrad";
    fn apply(&mut self, g: &[f32], memories: &[&[f32]]) -> Result<Surgery, AdapterError> {
        let mut order: Vec<usize> = (0..memories.len()).collect();
        order.shuffle(&mut self.rng);
        Ok(match pcgrad_step(g, memories, &order)? {
            PcgradStep::Kept => Surgery::Kept,
            PcgradStep::Projected(g, n) => {
                self.projected += 1;
                self.projections += n as u64;
                Surgery::Replaced(g)
            }
            PcgradStep::Fallback(why) => Surgery::Fallback(why),
        })
    }
    fn counters(&self, out: &mut BTreeMap<String, u64>) {
        out.insert("projected".to_string(), self.projected);
        out.insert("projections".to_string(), self.projections);
    }
}

/// PCGrad's adapter.
pub type PcgradAdapter = SurgeryAdapter<PcgradRule>;

impl PcgradAdapter {
    /// An adapter with no memory yet.
    pub fn new(o: &PcgradOptions, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(80);
        SurgeryAdapter::with_rule(
            StageMemory::new(o.memory_size, seed, 79),
            PcgradRule {
                rng,
                projected: 0,
                projections: 0,
            },
        )
    }
}

/// The `pcgrad` method.
pub struct Pcgrad;

impl GradientMethodDef for Pcgrad {
    type Options = PcgradOptions;
    fn name(&self) -> &'static str {
        "pcgrad"
    }
    fn summary(&self) -> &'static str {
        "PCGrad projection off conflicting stored gradients at the true change points (Fig. 3.10)"
    }
    fn oracle_mode(&self) -> OracleMode {
        OracleMode::Always
    }
    fn adapter(
        &self,
        o: &PcgradOptions,
        ctx: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        Ok(Box::new(PcgradAdapter::new(o, ctx.seed)))
    }
    fn est_run_s(&self) -> f64 {
        35.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_non_finite_memory_keeps_the_gradient() {
        // g = (1, 0), memory (−1, 1): projected to (0.5, 0.5) (hand-solved
        // in nsrl-agents' pcgrad tests); a memory with a NaN entry falls
        // back to g; a non-finite g is still an error.
        let g = [1.0f32, 0.0];
        let m = [-1.0f32, 1.0];
        assert_eq!(
            pcgrad_step(&g, &[&m], &[0]).unwrap(),
            PcgradStep::Projected(vec![0.5, 0.5], 1)
        );
        let ok = [1.0f32, 0.0];
        assert_eq!(pcgrad_step(&g, &[&ok], &[0]).unwrap(), PcgradStep::Kept);
        let bad = [f32::NAN, 1.0];
        match pcgrad_step(&g, &[&m, &bad], &[0, 1]).unwrap() {
            PcgradStep::Fallback(w) => assert!(w.contains("memory gradient 1"), "{w}"),
            other => panic!("{other:?}"),
        }
        assert!(pcgrad_step(&[f32::NAN, 0.0], &[&m], &[0]).is_err());
    }

    #[test]
    fn options_are_checked() {
        assert!(PcgradOptions::default().check("pcgrad").is_ok());
        let o = PcgradOptions { memory_size: 0 };
        assert!(o.check("pcgrad").is_err());
    }
}
