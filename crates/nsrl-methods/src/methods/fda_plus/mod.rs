//! `fda-plus`: nsrl's FDA — FDA's adaptation (the functional regulariser
//! on a representative memory, on BGPG; [`crate::methods::fda`]) behind
//! bada-plus's detector (darl-plus's dynamics residuals; on images, of a
//! fixed random conv encoder's features: [`crate::methods::bada_plus`]),
//! in place of the surprise test.
//!
//! Why: the faithful surprise test compares the GP of the policy after
//! each update with a fixed GP₀ and tests adjacent updates with Welch's
//! t-test on correlated, different state batches; the CartPole study
//! (findings/bada-fda-cartpole-study.md) found it at F1 ≤ 0.09, firing on
//! 9–37 % of stationary updates, because the surprise measures the
//! policy's own learning. The other candidate, the dynamics
//! principle in function space, is what the residual detector already
//! tests where it holds (P(s′ | s, a) changes, the policy's drift does
//! not). The detector gives no surprise, so δ is the fixed `delta`.

use nsrl_agents::bgpg::BgpgConfig;
use nsrl_agents::learner::Learner;
use nsrl_detect::detectors::dynamics_residual::DynamicsResidualConfig;
use serde::{Deserialize, Serialize};

use crate::config::{real, ExperimentConfig};
use crate::error::Result;
use crate::gradient::{Adapter, ChangeDetector, GradientMethodDef, MethodOptions};
use crate::method::{RunContext, Thesis};
use crate::methods::bada_plus::{check_residual, residual_detector, BadaPlusOptions, ImageRule};
use crate::methods::bgpg::bgpg_learner;
use crate::methods::fda::adapter::{Adaptation, FdaAdapter};
use crate::methods::fda::memory::Selection;
use crate::methods::fda::{check_regulariser, memory_of, policy_net, FdaOptions};
use crate::thesis::table5_f1;

/// fda-plus's options (`[method.fda-plus]`): bada-plus's detector fields,
/// FDA's memory and regulariser fields, and the learner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FdaPlusOptions {
    /// As bada-plus's `confirm`.
    pub confirm: usize,
    /// As bada-plus's `null_margin`.
    pub null_margin: f64,
    /// As bada-plus's `refractory_episodes`.
    pub refractory_episodes: u64,
    /// As bada-plus's `encoder_features`.
    pub encoder_features: usize,
    /// As bada-plus's `image`.
    pub image: ImageRule,
    /// As bada-plus's `log_transitions`.
    pub log_transitions: bool,
    /// As bada-plus's `detector`.
    pub detector: DynamicsResidualConfig,
    /// States in the representative memory. 1 … 10 000.
    pub memory: usize,
    /// How the memory is chosen.
    pub selection: Selection,
    /// The regulariser's weight δ. 0 … 1000.
    pub delta: f64,
    /// Prior precision of the pre-change posterior. 1e-8 … 1e8.
    pub prior_precision: f64,
    /// Kernel jitter. (0, 1].
    pub jitter: f64,
    /// The BGPG learner.
    pub bgpg: BgpgConfig,
}

impl Default for FdaPlusOptions {
    fn default() -> Self {
        let b = BadaPlusOptions::default();
        let f = FdaOptions::default();
        Self {
            confirm: b.confirm,
            null_margin: b.null_margin,
            refractory_episodes: b.refractory_episodes,
            encoder_features: b.encoder_features,
            image: b.image,
            log_transitions: b.log_transitions,
            detector: b.detector,
            memory: f.memory,
            selection: f.selection,
            delta: 1.0,
            prior_precision: f.prior_precision,
            jitter: f.jitter,
            bgpg: f.bgpg,
        }
    }
}

impl FdaPlusOptions {
    /// The detector's settings as bada-plus options.
    fn residual(&self) -> BadaPlusOptions {
        BadaPlusOptions {
            confirm: self.confirm,
            null_margin: self.null_margin,
            refractory_episodes: self.refractory_episodes,
            delta: None,
            encoder_features: self.encoder_features,
            image: self.image.clone(),
            log_transitions: self.log_transitions,
            bgpg: self.bgpg.clone(),
            detector: self.detector.clone(),
        }
    }

    /// The adaptation's settings as FDA options (δ fixed).
    fn fda(&self) -> FdaOptions {
        FdaOptions {
            memory: self.memory,
            selection: self.selection,
            delta: Some(self.delta),
            prior_precision: self.prior_precision,
            jitter: self.jitter,
            bgpg: self.bgpg.clone(),
            ..FdaOptions::default()
        }
    }
}

impl MethodOptions for FdaPlusOptions {
    fn check(&self, key: &str) -> Result<()> {
        check_residual(&self.residual(), key)?;
        let d = self.delta;
        real(
            &format!("method.{key}.delta"),
            d,
            (0.0..=1000.0).contains(&d),
            "0 … 1000",
        )?;
        check_regulariser(key, &self.fda())
    }
}

/// The `fda-plus` method (and `fda-plus-oracle`).
pub struct FdaPlus;

impl GradientMethodDef for FdaPlus {
    type Options = FdaPlusOptions;
    fn name(&self) -> &'static str {
        "fda-plus"
    }
    fn summary(&self) -> &'static str {
        "nsrl: dynamics-residual detector + FDA's functional regulariser on BGPG"
    }
    fn detector(
        &self,
        o: &FdaPlusOptions,
        ctx: &RunContext<'_>,
    ) -> Result<Box<dyn ChangeDetector>> {
        residual_detector(&o.residual(), ctx)
    }
    fn learner(&self, o: &FdaPlusOptions, ctx: &RunContext<'_>) -> Result<Box<dyn Learner>> {
        bgpg_learner(&o.bgpg, ctx)
    }
    fn adapter(
        &self,
        o: &FdaPlusOptions,
        ctx: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        let f = o.fda();
        Ok(Box::new(FdaAdapter::new(
            &f.regulariser(Adaptation::Functional),
            policy_net(ctx)?,
            memory_of(&f, ctx)?,
        )?))
    }
    fn thesis(&self, config: &ExperimentConfig, _: &FdaPlusOptions, label: &str) -> Thesis {
        Thesis {
            f1: table5_f1(config, label),
            detected: None,
        }
    }
    fn est_run_s(&self) -> f64 {
        40.0
    }
}
