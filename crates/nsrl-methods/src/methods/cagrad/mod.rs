//! `cagrad`: CAGrad's conflict-averse direction (Liu et al. 2021) at the
//! true change points, an adaptation baseline of the thesis's Fig. 3.10
//! (always oracle, as `gem` is).
//!
//! At each change up to `memory_size` transitions of the last rollout
//! before the change are stored ([`super::memory::StageMemory`], GEM's
//! memory). Every later minibatch gradient `g` is replaced by CAGrad's
//! direction for `{g, g_1, …, g_K}`, the `g_k` being the learner's loss
//! gradient on each stored memory: the update in the ball of radius
//! `c‖ḡ‖` around their average `ḡ` that improves the worst of them most
//! ([`nsrl_agents::adapters::cagrad::cagrad_direction`], `c = 0.5` as in its
//! paper). As in the paper, it is applied to every minibatch once a memory
//! exists, whether or not the gradients conflict; `rescale` (default on)
//! divides the direction by `1 + c²` as the authors' code does.
//!
//! When the dual's cone program cannot be solved, or a memory gradient is
//! not finite, the minibatch keeps its own gradient, as GEM's adapter does;
//! such minibatches are counted (`fallback` in `run.json`) and the first is
//! logged as a warning. The other counters: `changes`, `adapted`
//! (minibatches whose gradient was replaced) and `conflicting` (those of
//! them where some pair of the gradients conflicted, `⟨g_i, g_j⟩ < 0`).

use std::collections::BTreeMap;

use nsrl_agents::adapters::cagrad::{cagrad_direction, CAGRAD_C};
use nsrl_agents::adapters::AdapterError;
use nsrl_agents::learner::Learner;
use serde::{Deserialize, Serialize};

use super::memory::StageMemory;
use super::surgery::{Surgery, SurgeryAdapter, SurgeryRule};
use crate::config::{int_in, real};
use crate::error::Result;
use crate::gradient::{Adapter, GradientMethodDef, MethodOptions};
use crate::method::{OracleMode, RunContext};

/// CAGrad's options (`[method.cagrad]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CagradOptions {
    /// The radius `c` of the ball around the average gradient (0.5 in the
    /// paper). In [0, 1), the paper's condition for convergence to a
    /// minimum of the average loss; 0 is the plain average.
    pub c: f64,
    /// Divide the direction by `1 + c²`, as the authors' code does.
    pub rescale: bool,
    /// Transitions stored per stage as the episodic memory (GEM's default).
    /// 1..=100_000.
    pub memory_size: usize,
}

impl Default for CagradOptions {
    fn default() -> Self {
        Self {
            c: CAGRAD_C,
            rescale: true,
            memory_size: 256,
        }
    }
}

impl MethodOptions for CagradOptions {
    fn check(&self, key: &str) -> Result<()> {
        let c = self.c;
        real(
            &format!("method.{key}.c"),
            c,
            (0.0..1.0).contains(&c),
            "a number in [0, 1)",
        )?;
        int_in(
            &format!("method.{key}.memory_size"),
            self.memory_size,
            1,
            100_000,
        )
    }
}

/// What a CAGrad step did with one minibatch gradient.
#[derive(Debug, Clone, PartialEq)]
pub enum CagradStep {
    /// Replaced by CAGrad's direction (it, and whether the gradients
    /// conflicted).
    Adapted(Vec<f32>, bool),
    /// Not solved, or a stored gradient was not finite: the gradient is
    /// kept (why).
    Fallback(String),
}

/// CAGrad's direction for `g` and the stored gradients, falling back to `g`
/// when the solver fails or a stored gradient is not finite; other errors
/// (lengths, a non-finite `g`, a bad `c`) are errors.
pub fn cagrad_step(
    g: &[f32],
    memories: &[&[f32]],
    c: f64,
    rescale: bool,
) -> Result<CagradStep, AdapterError> {
    match cagrad_direction(g, memories, c, rescale) {
        Ok(s) => Ok(CagradStep::Adapted(s.grad, s.conflicting)),
        Err(AdapterError::Solver(m)) => Ok(CagradStep::Fallback(m)),
        Err(AdapterError::NonFinite(what)) if what != "g" => {
            Ok(CagradStep::Fallback(format!("{what} is not finite")))
        }
        Err(e) => Err(e),
    }
}

/// CAGrad's rule: replace every minibatch gradient by CAGrad's direction
/// (`adapted` counts them, `conflicting` those where some pair of the
/// gradients conflicted).
pub struct CagradRule {
    c: f64,
    rescale: bool,
    adapted: u64,
    conflicting: u64,
}

impl SurgeryRule for CagradRule {
    const NAME: &'static str = "cagrad";
    fn apply(&mut self, g: &[f32], memories: &[&[f32]]) -> Result<Surgery, AdapterError> {
        Ok(match cagrad_step(g, memories, self.c, self.rescale)? {
            CagradStep::Adapted(g, conflict) => {
                self.adapted += 1;
                self.conflicting += conflict as u64;
                Surgery::Replaced(g)
            }
            CagradStep::Fallback(why) => Surgery::Fallback(why),
        })
    }
    fn counters(&self, out: &mut BTreeMap<String, u64>) {
        out.insert("adapted".to_string(), self.adapted);
        out.insert("conflicting".to_string(), self.conflicting);
    }
}

/// CAGrad's adapter.
pub type CagradAdapter = SurgeryAdapter<CagradRule>;

impl CagradAdapter {
    /// An adapter with no memory yet.
    pub fn new(o: &CagradOptions, seed: u64) -> Self {
        SurgeryAdapter::with_rule(
            StageMemory::new(o.memory_size, seed, 81),
            CagradRule {
                c: o.c,
                rescale: o.rescale,
                adapted: 0,
                conflicting: 0,
            },
        )
    }
}

/// The `cagrad` method.
pub struct Cagrad;

impl GradientMethodDef for Cagrad {
    type Options = CagradOptions;
    fn name(&self) -> &'static str {
        "cagrad"
    }
    fn summary(&self) -> &'static str {
        "CAGrad conflict-averse direction with stored gradients at the true change points (Fig. 3.10)"
    }
    fn oracle_mode(&self) -> OracleMode {
        OracleMode::Always
    }
    fn adapter(
        &self,
        o: &CagradOptions,
        ctx: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        Ok(Box::new(CagradAdapter::new(o, ctx.seed)))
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
        // g = (1, 0), memory (−1, 1): CAGrad's direction (0.25, 0.5), /1.25
        // rescaled (hand-solved in nsrl-agents' cagrad tests); a memory with
        // a NaN entry falls back to g; a non-finite g is still an error.
        let g = [1.0f32, 0.0];
        let m = [-1.0f32, 1.0];
        match cagrad_step(&g, &[&m], 0.5, true).unwrap() {
            CagradStep::Adapted(d, conflict) => {
                assert!(conflict);
                assert!(
                    (d[0] - 0.2).abs() < 1e-5 && (d[1] - 0.4).abs() < 1e-5,
                    "{d:?}"
                );
            }
            other => panic!("{other:?}"),
        }
        let bad = [f32::NAN, 1.0];
        match cagrad_step(&g, &[&m, &bad], 0.5, true).unwrap() {
            CagradStep::Fallback(w) => assert!(w.contains("memory gradient 1"), "{w}"),
            other => panic!("{other:?}"),
        }
        assert!(cagrad_step(&[f32::NAN, 0.0], &[&m], 0.5, true).is_err());
    }

    #[test]
    fn options_are_checked() {
        assert!(CagradOptions::default().check("cagrad").is_ok());
        for c in [-0.1, 1.0, f64::NAN] {
            let o = CagradOptions {
                c,
                ..Default::default()
            };
            let e = o.check("cagrad").unwrap_err().to_string();
            assert!(e.contains("method.cagrad.c"), "{e}");
        }
        let o: CagradOptions = toml::from_str("c = 0.2\nrescale = false").unwrap();
        assert_eq!((o.c, o.rescale, o.memory_size), (0.2, false, 256));
        assert!(toml::from_str::<CagradOptions>("alpha = 0.5").is_err());
    }
}
