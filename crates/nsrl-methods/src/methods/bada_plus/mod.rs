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
//! ([`EncodedDetector`]). Any other
//! observation of more than [`MAX_STATE_DIM`] values is refused with a
//! clear error.

use nsrl_agents::bgpg::BgpgConfig;
use nsrl_agents::learner::Learner;
use nsrl_agents::policy::FixedEncoder;
use nsrl_detect::detectors::dynamics_residual::{DynamicsResidualConfig, Transition};
use nsrl_envs::Space;
use serde::{Deserialize, Serialize};

use crate::config::{int_in, real, ExperimentConfig};
use crate::error::{ExperimentError, Result};
use crate::gradient::{
    learner_err, Adapter, ChangeDetector, Evidence, GradientMethodDef, MethodOptions, WorldView,
};
use crate::method::RunContext;
use crate::method::{Declared, Thesis};
use crate::methods::bada::adapter::BadaAdapter;
use crate::methods::bada::check_repulsion;
use crate::methods::bgpg::bgpg_learner;
use crate::methods::darl_plus::{
    transitions, transitions_header, DarlPlusDetector, DarlPlusOptions,
};
use crate::run::folder::ReplayLog;

/// The largest observation the residual detector takes here (CartPole 4,
/// LunarLander 8; a 64 × 80 ViZDoom frame has 5 120).
pub const MAX_STATE_DIM: usize = 256;

/// The residual rule on encoded frames (`[method.bada-plus.image]`).
///
/// Chosen on ViZDoom `basic` dev seeds 0–2 (`vizdoom-basic-ns`, logged
/// encoded transitions replayed through `nsrl detect`): there a change
/// raises the residual variance of the encoded frames 1.6–3× (on
/// CartPole's states, 10⁴×), below darl-plus's minimum effect of 10, and a
/// `basic` episode has 5–25 transitions, too few for the per-episode
/// F-test. Pooling episodes into groups and a smaller minimum effect
/// detect both changes there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImageRule {
    /// Consecutive episodes tested as one group. 1 … 100.
    pub pool_episodes: usize,
    /// Consecutive anomalous groups that declare a change. 1 … 100.
    pub confirm: usize,
    /// The margin over the empirical null (log₁₀ q). 0 … 10.
    pub null_margin: f64,
    /// The minimum effect q. ≥ 1.
    pub min_q: f64,
}

impl Default for ImageRule {
    fn default() -> Self {
        Self {
            pool_episodes: 8,
            confirm: 2,
            null_margin: 0.0,
            min_q: 2.0,
        }
    }
}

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
    o.detector_options().check(key)?;
    int_in(
        &format!("method.{key}.image.pool_episodes"),
        o.image.pool_episodes,
        1,
        100,
    )?;
    int_in(
        &format!("method.{key}.image.confirm"),
        o.image.confirm,
        1,
        100,
    )?;
    let (m, q) = (o.image.null_margin, o.image.min_q);
    real(
        &format!("method.{key}.image.null_margin"),
        m,
        (0.0..=10.0).contains(&m),
        "0 … 10",
    )?;
    real(
        &format!("method.{key}.image.min_q"),
        q,
        q.is_finite() && (1.0..=1e12).contains(&q),
        "1 … 1e12",
    )?;
    int_in(
        &format!("method.{key}.encoder_features"),
        o.encoder_features,
        1,
        MAX_STATE_DIM,
    )
}

/// darl-plus's detector on the fixed encoder's features of each frame,
/// `pool` consecutive episodes tested as one group (numbered by its first
/// episode; `transitions.csv` rows carry that number, so `nsrl detect`
/// replays the same groups).
pub struct EncodedDetector {
    enc: FixedEncoder,
    inner: DarlPlusDetector,
    pool: usize,
    group: Vec<Transition>,
    first: Option<u64>,
    pooled: usize,
}

impl ChangeDetector for EncodedDetector {
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>> {
        let mut out = None;
        self.inner.start_update();
        for e in ev.new_episodes {
            if e.states.len() < 2 {
                continue;
            }
            let z = self.enc.encode(&e.states).map_err(learner_err)?;
            self.group.extend(transitions(&z, &e.actions));
            self.first.get_or_insert(e.index);
            self.pooled += 1;
            if self.pooled >= self.pool {
                let first = self.first.take().unwrap_or(e.index);
                let group = std::mem::take(&mut self.group);
                self.pooled = 0;
                let d = self.inner.observe_transitions(first, &group)?;
                if out.is_none() {
                    out = d;
                }
            }
        }
        Ok(out)
    }
    fn onset(&self) -> Option<u64> {
        self.inner.onset()
    }
    fn world(&self) -> Option<WorldView> {
        self.inner.world()
    }
}

/// bada-plus's detector for a run (`fda-plus` uses it too): darl-plus's
/// on state vectors, [`EncodedDetector`] on images.
pub fn residual_detector(
    o: &BadaPlusOptions,
    ctx: &RunContext<'_>,
) -> Result<Box<dyn ChangeDetector>> {
    let opts = o.detector_options();
    let log = |sd: usize| -> Result<Option<ReplayLog>> {
        if !o.log_transitions {
            return Ok(None);
        }
        let header = transitions_header(sd, ctx.act_space.flat_dim().max(1));
        Ok(Some(ReplayLog::open(
            &ctx.dir.join("transitions.csv"),
            &header,
        )?))
    };
    if let Space::Box { shape, .. } = ctx.obs_space {
        if shape.len() == 3 {
            let enc = FixedEncoder::new(
                ctx.obs_space,
                ctx.act_space,
                o.encoder_features,
                ctx.seed ^ 0x5eed_f00d,
            )
            .map_err(learner_err)?;
            let z = Space::Box {
                low: vec![-1.0; o.encoder_features],
                high: vec![1.0; o.encoder_features],
                shape: vec![o.encoder_features],
            };
            let mut img = opts.clone();
            img.null_margin = o.image.null_margin;
            img.confirm = o.image.confirm;
            img.detector.min_q = o.image.min_q;
            let inner =
                DarlPlusDetector::new(&img, &z, ctx.act_space, ctx.seed, log(o.encoder_features)?)?;
            return Ok(Box::new(EncodedDetector {
                enc,
                inner,
                pool: o.image.pool_episodes,
                group: Vec::new(),
                first: None,
                pooled: 0,
            }));
        }
    }
    let d = ctx.obs_space.flat_dim();
    if d > MAX_STATE_DIM {
        return Err(ExperimentError::Invalid(format!(
            "bada-plus reads state vectors of at most {MAX_STATE_DIM} values or images (h x w x c); this environment's observations are {d} flat values; allowed: state or image observations (nsrl env list)"
        )));
    }
    Ok(Box::new(DarlPlusDetector::new(
        &opts,
        ctx.obs_space,
        ctx.act_space,
        ctx.seed,
        log(d)?,
    )?))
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
