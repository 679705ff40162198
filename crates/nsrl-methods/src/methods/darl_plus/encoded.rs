//! darl-plus's detector on images, and the choice of detector for a run's
//! observation space ([`detector_for`]): the linear residual model on state
//! vectors, the transition table on discrete observations, and on images
//! ([`EncodedDetector`]) the residual model on the features of a fixed
//! random conv encoder ([`nsrl_agents::policy::FixedEncoder`]: the thesis's
//! conv architecture with seeded weights that never train, so the feature
//! space does not drift with the policy), `image.pool_episodes` episodes
//! tested as one group. bada-plus and fda-plus use the same detector.

use nsrl_agents::policy::FixedEncoder;
use nsrl_detect::detectors::dynamics_residual::Transition;
use nsrl_envs::Space;
use serde::{Deserialize, Serialize};

use super::{transitions, transitions_header, DarlPlusDetector, DarlPlusOptions, ObsModel};
use crate::config::{int_in, real};
use crate::error::{ExperimentError, Result};
use crate::gradient::{learner_err, ChangeDetector, Evidence, WorldView};
use crate::method::{Declared, RunContext};
use crate::run::folder::ReplayLog;

/// The residual rule on encoded frames (`[method.darl-plus.image]`,
/// `[method.bada-plus.image]`).
///
/// Chosen on ViZDoom `basic` dev seeds 0–2 (`vizdoom-basic-ns`, logged
/// encoded transitions replayed through `nsrl detect`): there a change
/// raises the residual variance of the encoded frames 1.6–3× (on
/// CartPole's states, 10⁴×), below darl-plus's minimum effect of 10, and a
/// `basic` episode has 5–25 transitions, too few for the per-episode
/// F-test. Pooling episodes into groups and a smaller minimum effect
/// detect both changes there.
///
/// A darker screen, though, makes the encoded frames *easier* to predict
/// under the old world's model (their residuals shrink with them), so the
/// residual rule cannot see it (ViZDoom seeds 10–12: the light change
/// missed on two of three). The first frame of an episode is the
/// environment's alone, so `reset_test` also compares the group's first
/// frames with the reference's (chosen on the same dev seeds 0–2, logged
/// runs replayed: the first group after each change p < 1e-80, the
/// stationary groups' smallest p 0.008 against a level of 5e-5).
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
    /// Also test the encoded first frames of the group's episodes against
    /// the reference's (`dynamics-residual`'s `reset_test`).
    pub reset_test: bool,
}

impl Default for ImageRule {
    fn default() -> Self {
        Self {
            pool_episodes: 8,
            confirm: 2,
            null_margin: 0.0,
            min_q: 2.0,
            reset_test: true,
        }
    }
}

impl ImageRule {
    /// Checks the fields, named under `[method.<key>.image]`.
    pub fn check(&self, key: &str) -> Result<()> {
        int_in(
            &format!("method.{key}.image.pool_episodes"),
            self.pool_episodes,
            1,
            100,
        )?;
        int_in(&format!("method.{key}.image.confirm"), self.confirm, 1, 100)?;
        let (m, q) = (self.null_margin, self.min_q);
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
        )
    }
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

/// Refuses `model = "image"` on observations that are not images.
fn image_space(obs: &Space) -> Result<()> {
    match obs {
        Space::Box { shape, .. } if shape.len() == 3 => Ok(()),
        _ => Err(ExperimentError::Invalid(format!(
            "darl-plus: model = \"image\" needs image observations (a box of shape h x w x c); this environment's are {} values (shape {:?}); allowed models: auto, linear, table, image",
            obs.flat_dim(),
            match obs {
                Space::Box { shape, .. } => shape.clone(),
                _ => vec![obs.flat_dim()],
            }
        ))),
    }
}

/// Checks `o.model` against a native environment's observations before
/// any run (a bridged one is checked when its run starts).
pub(super) fn check_model(
    o: &DarlPlusOptions,
    config: &crate::config::ExperimentConfig,
) -> Result<()> {
    if o.model != ObsModel::Image
        || !nsrl_envs::registry::NATIVE_IDS
            .iter()
            .any(|(id, _)| *id == config.env)
    {
        return Ok(());
    }
    let env = nsrl_envs::make_with(&config.env, 0, &config.env_overrides)?;
    image_space(env.observation_space())
}

/// The detector of a darl-plus (or bada-plus, fda-plus) run: by
/// `o.model` and the spaces, the linear residual model, the cell model,
/// the transition table, or [`EncodedDetector`] on images; with
/// `o.log_transitions` the transitions fed (encoded frames on images) are
/// written to the run's `transitions.csv`.
pub fn detector_for(o: &DarlPlusOptions, ctx: &RunContext<'_>) -> Result<Box<dyn ChangeDetector>> {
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
    if o.model.resolve(ctx.obs_space, ctx.act_space) != ObsModel::Image {
        return Ok(Box::new(DarlPlusDetector::new(
            o,
            ctx.obs_space,
            ctx.act_space,
            ctx.seed,
            log(ctx.obs_space.flat_dim())?,
        )?));
    }
    image_space(ctx.obs_space)?;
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
    let mut img = o.clone();
    img.model = ObsModel::Linear;
    img.null_margin = o.image.null_margin;
    img.confirm = o.image.confirm;
    img.detector.min_q = o.image.min_q;
    img.detector.reset_test = o.image.reset_test;
    let inner = DarlPlusDetector::new(&img, &z, ctx.act_space, ctx.seed, log(o.encoder_features)?)?;
    Ok(Box::new(EncodedDetector {
        enc,
        inner,
        pool: o.image.pool_episodes,
        group: Vec::new(),
        first: None,
        pooled: 0,
    }))
}
