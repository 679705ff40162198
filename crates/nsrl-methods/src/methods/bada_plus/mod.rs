//! `bada-plus`: nsrl's BADA — BADA's learner and adaptation (BGPG with the
//! repulsion δ·W(P_θ, P_pre), [`crate::methods::bada`]) behind darl-plus's
//! detector (nsrl-detect's `dynamics-residual`: an environment change is a
//! change of P(s′ | s, a), which the policy's own drift is not;
//! findings/dynamics-residual-study.md), in place of the W₁ permutation
//! test whose p-values cannot tell the two apart
//! (findings/bada-fda-cartpole-study.md).
//!
//! On state vectors (CartPole, LunarLander, …) the detector reads the
//! states. On images (ViZDoom: an observation box of shape h × w × c) it
//! reads `encoder_features` features per frame from a fixed random conv
//! encoder ([`nsrl_agents::policy::FixedEncoder`]: the thesis's conv
//! architecture with seeded weights that never train), so the feature
//! space does not drift with the policy, and tests groups of
//! `image.pool_episodes` episodes with [`ImageRule`]'s settings
//! ([`crate::methods::darl_plus::EncodedDetector`]). Discrete observations (MiniGrid's grid of
//! symbols: [`crate::methods::darl_plus::discrete_observations`]) go to
//! darl-plus's transition table. Any other observation of more than
//! [`MAX_STATE_DIM`] values is refused with a clear error.

use nsrl_agents::bgpg::BgpgConfig;
use nsrl_agents::learner::Learner;
use nsrl_detect::detectors::dynamics_residual::DynamicsResidualConfig;
use serde::{Deserialize, Serialize};

use crate::config::ExperimentConfig;
use crate::error::Result;
use crate::gradient::{Adapter, ChangeDetector, GradientMethodDef, MethodOptions};
use crate::method::RunContext;
use crate::method::Thesis;
use crate::methods::bada::adapter::BadaAdapter;
use crate::methods::bada::check_repulsion;
use crate::methods::bgpg::bgpg_learner;
pub use crate::methods::darl_plus::ImageRule;
use crate::methods::darl_plus::{detector_for, DarlPlusOptions};

pub use crate::methods::darl_plus::MAX_STATE_DIM;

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
    /// Features per frame of the fixed encoder on image observations.
    /// 1 … 256.
    pub encoder_features: usize,
    /// The rule on image observations (replaces `confirm`, `null_margin`
    /// and `detector.min_q` there).
    pub image: ImageRule,
    /// Write the transitions fed to the detector (encoded frames on
    /// images) to the run's `transitions.csv` (rows `episode, s…, a…, s′…`),
    /// for `nsrl detect --detector dynamics-residual`.
    pub log_transitions: bool,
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
            encoder_features: 16,
            image: ImageRule::default(),
            log_transitions: false,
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
            encoder_features: self.encoder_features,
            image: self.image.clone(),
            log_transitions: self.log_transitions,
            ..DarlPlusOptions::default()
        }
    }
}

impl MethodOptions for BadaPlusOptions {
    fn check(&self, key: &str) -> Result<()> {
        check_residual(self, key)?;
        check_repulsion(key, self.delta, &self.bgpg)
    }
}

/// Checks the detector's fields of `o` in `[method.<key>]` (`bada-plus`'s,
/// and `fda-plus`'s, which has the same detector).
pub fn check_residual(o: &BadaPlusOptions, key: &str) -> Result<()> {
    o.detector_options().check(key)
}

/// bada-plus's detector for a run (`fda-plus` uses it too): darl-plus's
/// ([`crate::methods::darl_plus::detector_for`]) with bada-plus's settings.
pub fn residual_detector(
    o: &BadaPlusOptions,
    ctx: &RunContext<'_>,
) -> Result<Box<dyn ChangeDetector>> {
    detector_for(&o.detector_options(), ctx)
}

/// The `bada-plus` method (and `bada-plus-oracle`).
pub struct BadaPlus;

impl GradientMethodDef for BadaPlus {
    type Options = BadaPlusOptions;
    fn name(&self) -> &'static str {
        "bada-plus"
    }
    fn summary(&self) -> &'static str {
        "nsrl: dynamics-residual detector + BGPG with BADA's repulsion (state vectors, discrete observations, images)"
    }
    fn detector(
        &self,
        o: &BadaPlusOptions,
        ctx: &RunContext<'_>,
    ) -> Result<Box<dyn ChangeDetector>> {
        residual_detector(o, ctx)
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
    fn thesis(&self, config: &ExperimentConfig, _: &BadaPlusOptions, label: &str) -> Thesis {
        crate::methods::bada::bada_thesis(config, label)
    }
    fn est_run_s(&self) -> f64 {
        30.0
    }
}
