//! DARL (thesis §3.3), faithful, and its Table 3.4 ablations: `darl`
//! (joint rule), `darl-policy-only`, `darl-episodic-only`; all read the
//! options table `[method.darl]`.
//!
//! **Detection** ([`detector`]). Policy detection: after every update d_c
//! (Eq. 3.5, the actor's weight matrices) enters nsrl-detect's
//! `policy-distance` detector (FIFO window of S = `policy_window` updates,
//! alarm outside μ ± 3σ). Episodic detection: every finished episode's
//! states enter the `mmd` detector (unbiased MMD², RBF kernel with median
//! heuristic, the last w episodes against the w before, permutation
//! p-value, alarm at p < α). The joint rule (Fig. 3.8) declares a change
//! when both alarms fired within `joint_within_updates` updates of each
//! other, then waits `refractory_episodes` episodes. Choices where the
//! thesis is silent: w = 5 episodes per side, 200 states per side, 200
//! permutations that move whole episodes (nsrl-detect's default:
//! single-state permutations reject on 58 % of stationary episodes,
//! findings/darl-cartpole-study.md), both alarms consumed by a declaration.
//!
//! **Adaptation** ([`adapter`], Eq. 3.11–3.12, SPEC.md §4): stored policies
//! and the constrained gradient.
//!
//! **What it reaches.** The thesis reports F1 1.0 on CartPole; on a
//! standard PPO neither signal separates an environment change from the
//! policy's own learning (d_c is heavy-tailed and does not spike at the
//! first change, and the episodic MMD also rejects whenever the policy
//! moves; findings/darl-cartpole-study.md), so the faithful rule falls far
//! short: the report of `nsrl run --preset chapter3-cartpole` gives the
//! measured F1 beside the thesis's. With the true change points
//! (`darl-oracle`) the adapter works as specified.

pub mod adapter;
pub mod detector;

use nsrl_agents::learner::Learner;
use serde::{Deserialize, Serialize};

use crate::config::{int_in, real, ExperimentConfig};
use crate::error::Result;
use crate::gradient::{Adapter, ChangeDetector, GradientMethodDef, MethodOptions};
use crate::method::{RunContext, Thesis};
use crate::presets::{base, window_sweep, Preset};
use crate::thesis::{table3_row, Table3Row};
pub use adapter::DarlAdapter;
pub use detector::{DarlDetector, Mode};

/// DARL's options (`[method.darl]`): policy detection (Eq. 3.5, kσ window
/// of S updates) joined with episodic detection (MMD on states) within a few
/// updates; the adapter's memory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DarlOptions {
    /// S, the d_c window in updates (Table 3.6: CartPole 250). 2..=100_000.
    pub policy_window: usize,
    /// The band's half-width in σ (3). (0, 100].
    pub policy_k: f64,
    /// w, episodes per side of the episodic MMD test. 1..=1000.
    pub mmd_episodes: usize,
    /// Significance level of the MMD test. (0, 1).
    pub mmd_alpha: f64,
    /// Permutations of the MMD test. 10..=100_000.
    pub mmd_permutations: usize,
    /// States per side the MMD test subsamples to. 10..=10_000.
    pub mmd_max_states: usize,
    /// Both alarms must fire within this many updates (Fig. 3.8: 3). 0..=1000.
    pub joint_within_updates: u64,
    /// Episodes after a declared change in which no new change is declared
    /// (SPEC: w). 0..=100_000.
    pub refractory_episodes: u64,
    /// States stored per old policy (M_k). 1..=100_000.
    pub memory_states: usize,
    /// At most this many stored policies (the oldest is dropped). 1..=64.
    pub max_memories: usize,
    /// Use the norm constraint of Eq. 3.12 (true: DARL as written).
    pub norm_constraint: bool,
}

impl Default for DarlOptions {
    fn default() -> Self {
        Self {
            policy_window: 250,
            policy_k: 3.0,
            mmd_episodes: 5,
            mmd_alpha: 0.05,
            mmd_permutations: 200,
            mmd_max_states: 200,
            joint_within_updates: 3,
            refractory_episodes: 5,
            memory_states: 256,
            max_memories: 8,
            norm_constraint: true,
        }
    }
}

/// Checks the adapter's memory options (shared with darl-plus).
pub fn check_memory(key: &str, memory_states: usize, max_memories: usize) -> Result<()> {
    int_in(
        &format!("method.{key}.memory_states"),
        memory_states,
        1,
        100_000,
    )?;
    int_in(&format!("method.{key}.max_memories"), max_memories, 1, 64)
}

impl MethodOptions for DarlOptions {
    fn check(&self, key: &str) -> Result<()> {
        let f = |n: &str| format!("method.{key}.{n}");
        int_in(&f("policy_window"), self.policy_window, 2, 100_000)?;
        let k = self.policy_k;
        real(&f("policy_k"), k, k > 0.0 && k <= 100.0, "(0, 100]")?;
        int_in(&f("mmd_episodes"), self.mmd_episodes, 1, 1000)?;
        let a = self.mmd_alpha;
        real(&f("mmd_alpha"), a, a > 0.0 && a < 1.0, "(0, 1)")?;
        int_in(&f("mmd_permutations"), self.mmd_permutations, 10, 100_000)?;
        int_in(&f("mmd_max_states"), self.mmd_max_states, 10, 10_000)?;
        int_in(
            &f("joint_within_updates"),
            self.joint_within_updates,
            0,
            1000,
        )?;
        int_in(
            &f("refractory_episodes"),
            self.refractory_episodes,
            0,
            100_000,
        )?;
        check_memory(key, self.memory_states, self.max_memories)
    }
}

/// `darl`, `darl-policy-only` or `darl-episodic-only`.
pub struct Darl(pub Mode);

impl GradientMethodDef for Darl {
    type Options = DarlOptions;
    fn name(&self) -> &'static str {
        match self.0 {
            Mode::Joint => "darl",
            Mode::PolicyOnly => "darl-policy-only",
            Mode::EpisodicOnly => "darl-episodic-only",
        }
    }
    fn summary(&self) -> &'static str {
        match self.0 {
            Mode::Joint => {
                "DARL: policy d_c (3-sigma window) joined with episodic MMD, DARL adapter"
            }
            Mode::PolicyOnly => "DARL with policy detection alone (Table 3.4)",
            Mode::EpisodicOnly => "DARL with episodic MMD detection alone (Table 3.4)",
        }
    }
    fn options_key(&self) -> &'static str {
        "darl"
    }
    fn detector(&self, o: &DarlOptions, ctx: &RunContext<'_>) -> Result<Box<dyn ChangeDetector>> {
        Ok(Box::new(DarlDetector::new(o, self.0, ctx.seed)?))
    }
    fn adapter(
        &self,
        o: &DarlOptions,
        ctx: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        DarlAdapter::boxed(o.memory_states, o.max_memories, o.norm_constraint, ctx.seed)
    }
    fn thesis(&self, config: &ExperimentConfig, o: &DarlOptions, label: &str) -> Thesis {
        let (f1, detected) = match (table3_row(config), label) {
            // Table 3.6 gives DARL's F1 per window S (CartPole); S = 250 is
            // Table 3.3's setting, with Table 3.5's detected points.
            (Some(Table3Row::CartPole), "darl") => match o.policy_window {
                250 => (Some(1.0), Some("{508, 1021}".to_string())),
                100 => (Some(0.67), None),
                150 => (Some(0.5), None),
                200 => (Some(0.8), None),
                300 | 350 => (Some(1.0), None),
                _ => (None, None),
            },
            (Some(Table3Row::CartPole), "darl-policy-only") => (Some(0.36), None),
            (Some(Table3Row::CartPole), "darl-episodic-only") => (Some(0.57), None),
            // LunarLander: Tables 3.3 and 3.5 at its window S = 300
            // (Table 3.7), Table 3.4's ablation.
            (Some(Table3Row::LunarLander), "darl") if o.policy_window == 300 => {
                (Some(0.8), Some("{515, 1022}".to_string()))
            }
            (Some(Table3Row::LunarLander), "darl-policy-only") => (Some(0.46), None),
            (Some(Table3Row::LunarLander), "darl-episodic-only") => (Some(0.4), None),
            // MiniGrid: Table 3.3 at S = 1000, Table 3.6's other windows,
            // Table 3.4's ablation.
            (Some(Table3Row::MiniGrid), "darl") => match o.policy_window {
                1000 => (Some(1.0), None),
                200 => (Some(0.0), None),
                400 | 600 => (Some(0.5), None),
                800 => (Some(0.8), None),
                _ => (None, None),
            },
            (Some(Table3Row::MiniGrid), "darl-policy-only") => (Some(0.4), None),
            (Some(Table3Row::MiniGrid), "darl-episodic-only") => (Some(0.57), None),
            // ViZDoom: Table 3.3 at S = 300; Table 3.6's ViZDoom column is
            // garbled in the text between (six F1 values for five
            // windows), so only its ends are taken.
            (Some(Table3Row::ViZDoom), "darl") => match o.policy_window {
                300 => (Some(1.0), None),
                60 => (Some(0.57), None),
                120 => (Some(0.67), None),
                _ => (None, None),
            },
            (Some(Table3Row::ViZDoom), "darl-policy-only") => (Some(0.67), None),
            (Some(Table3Row::ViZDoom), "darl-episodic-only") => (Some(0.57), None),
            _ => (None, None),
        };
        Thesis { f1, detected }
    }
    fn notes(&self, _: &ExperimentConfig, o: &DarlOptions) -> Vec<String> {
        vec![format!("DARL window S = {} updates.", o.policy_window)]
    }
    fn presets(&self) -> Vec<Preset> {
        if self.0 != Mode::Joint {
            return Vec::new();
        }
        vec![Preset {
            name: "chapter3-window",
            description: "Table 3.6/3.7: DARL with windows S = 100..350",
            experiments: window_sweep(
                "chapter3-window",
                &[100, 150, 200, 250, 300, 350],
                |name, methods| base(name, "cartpole-ns", methods),
            ),
        }]
    }
    fn est_run_s(&self) -> f64 {
        // An MMD test per episode and K extra gradients per minibatch.
        90.0
    }
}

#[cfg(test)]
mod tests;
