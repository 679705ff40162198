//! `bada-plus`: nsrl's BADA — BADA's learner and adaptation (BGPG with the
//! repulsion δ·W(P_θ, P_pre), [`crate::methods::bada`]) behind darl-plus's
//! detector (nsrl-detect's `dynamics-residual`: an environment change is a
//! change of P(s′ | s, a), which the policy's own drift is not;
//! findings/dynamics-residual-study.md), in place of the W₁ permutation
//! test whose p-values cannot tell the two apart
//! (findings/bada-fda-cartpole-study.md).
//!
//! This version works on state-vector observations (CartPole,
//! LunarLander, …). On pixels (ViZDoom) the residual model needs a feature
//! space that does not drift with the policy (a fixed random or separately
//! trained encoder); that is not built yet, and an observation of more
//! than [`MAX_STATE_DIM`] values is refused with a clear error.

use nsrl_agents::bgpg::BgpgConfig;
use nsrl_agents::learner::Learner;
use nsrl_detect::detectors::dynamics_residual::DynamicsResidualConfig;
use serde::{Deserialize, Serialize};

use crate::error::{ExperimentError, Result};
use crate::gradient::{Adapter, ChangeDetector, GradientMethodDef, MethodOptions};
use crate::method::RunContext;
use crate::methods::bada::adapter::BadaAdapter;
use crate::methods::bada::check_repulsion;
use crate::methods::bgpg::bgpg_learner;
use crate::methods::darl_plus::{DarlPlusDetector, DarlPlusOptions};

/// The largest observation the residual detector takes here (CartPole 4,
/// LunarLander 8; a 64 × 80 ViZDoom frame has 5 120).
pub const MAX_STATE_DIM: usize = 256;

/// bada-plus's options (`[method.bada-plus]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BadaPlusOptions {
    /// Consecutive anomalous episodes needed to declare a change. 1..=100.
    pub confirm: usize,
    /// An anomalous episode's log₁₀ q must exceed the empirical null by
    /// this much. 0..=10.
    pub null_margin: f64,
    /// Episodes after a declared change before a new one may be declared.
    pub refractory_episodes: u64,
    /// A fixed δ ≥ 0 instead of the measured W(P_{c−1}, P_c).
    pub delta: Option<f64>,
    /// The BGPG learner.
    pub bgpg: BgpgConfig,
    /// The residual test's other options (as darl-plus's `detector`).
    pub detector: DynamicsResidualConfig,
}

impl Default for BadaPlusOptions {
    fn default() -> Self {
        // darl-plus's detector settings, chosen on its dev schedules.
        let d = DarlPlusOptions::default();
        Self {
            confirm: d.confirm,
            null_margin: d.null_margin,
            refractory_episodes: d.refractory_episodes,
            delta: None,
            bgpg: BgpgConfig::default(),
            detector: d.detector,
        }
    }
}

impl BadaPlusOptions {
    /// The same detector settings as darl-plus options (no world memory).
    fn detector_options(&self) -> DarlPlusOptions {
        DarlPlusOptions {
            confirm: self.confirm,
            null_margin: self.null_margin,
            refractory_episodes: self.refractory_episodes,
            adapter: crate::methods::darl_plus::AdapterKind::Constraints,
            detector: self.detector.clone(),
            ..DarlPlusOptions::default()
        }
    }
}

impl MethodOptions for BadaPlusOptions {
    fn check(&self, key: &str) -> Result<()> {
        self.detector_options().check(key)?;
        check_repulsion(key, self.delta, &self.bgpg)
    }
}

/// The `bada-plus` method (and `bada-plus-oracle`).
pub struct BadaPlus;

impl GradientMethodDef for BadaPlus {
    type Options = BadaPlusOptions;
    fn name(&self) -> &'static str {
        "bada-plus"
    }
    fn summary(&self) -> &'static str {
        "nsrl: dynamics-residual detector + BGPG with BADA's repulsion (state-vector envs)"
    }
    fn detector(
        &self,
        o: &BadaPlusOptions,
        ctx: &RunContext<'_>,
    ) -> Result<Box<dyn ChangeDetector>> {
        let d = ctx.obs_space.flat_dim();
        if d > MAX_STATE_DIM {
            return Err(ExperimentError::Invalid(format!(
                "bada-plus works on state vectors of at most {MAX_STATE_DIM} values; this environment's observations have {d} (pixels need an encoder, not built yet); allowed: envs with state observations (nsrl env list)"
            )));
        }
        Ok(Box::new(DarlPlusDetector::new(
            &o.detector_options(),
            ctx.obs_space,
            ctx.act_space,
            ctx.seed,
            None,
        )?))
    }
    fn learner(&self, o: &BadaPlusOptions, ctx: &RunContext<'_>) -> Result<Box<dyn Learner>> {
        bgpg_learner(&o.bgpg, ctx)
    }
    fn adapter(
        &self,
        o: &BadaPlusOptions,
        _: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        Ok(Box::new(BadaAdapter::new(o.delta)))
    }
    fn est_run_s(&self) -> f64 {
        30.0
    }
}
