//! `bgpg`: Behaviour-Guided Policy Gradient ([`nsrl_agents::bgpg`]) with no
//! detection and no adaptation — the BGPG baseline of the thesis's
//! Chapter 4 and the base learner of `bada`.
//!
//! Its base update is PPO's with the experiment's `[ppo]` section; its own
//! options are [`BgpgConfig`]'s fields in `[method.bgpg]` (β, the order of
//! W, Φ's features and MLP):
//!
//! ```toml
//! [method.bgpg]
//! beta = 0.5
//! order = 1
//! [method.bgpg.embedding]
//! features = ["mean_state", "actions", "return", "length"]
//! hidden = 32
//! output = 8
//! ```

use nsrl_agents::bgpg::{Bgpg as BgpgLearner, BgpgConfig};
use nsrl_agents::learner::Learner;
use nsrl_agents::ppo::LrHorizon;
use nsrl_agents::AgentError;

use crate::error::{ExperimentError, Result};
use crate::gradient::{learner_err, Adapter, GradientMethodDef, MethodOptions, NoAdapter};
use crate::method::{OracleMode, RunContext};

/// The `bgpg` method.
pub struct Bgpg;

/// An agent config error as the experiment's, its field under `method.<key>`.
pub fn option_err(e: AgentError) -> ExperimentError {
    match e {
        AgentError::Config {
            field,
            value,
            allowed,
        } => ExperimentError::Config {
            field,
            value,
            allowed,
        },
        other => learner_err(other),
    }
}

/// Checks a BGPG config held in the table `prefix` (`method.bgpg`).
pub fn check_bgpg(cfg: &BgpgConfig, prefix: &str) -> Result<()> {
    cfg.check(prefix).map_err(option_err)
}

/// A BGPG learner with the experiment's `[ppo]` section, its learning rate
/// annealed over the run's episodes as the PPO methods'.
pub fn bgpg_learner(cfg: &BgpgConfig, ctx: &RunContext<'_>) -> Result<Box<dyn Learner>> {
    let mut l = BgpgLearner::new(
        ctx.config.ppo.resolve()?,
        cfg.clone(),
        ctx.obs_space,
        ctx.act_space,
        ctx.seed,
    )
    .map_err(learner_err)?;
    l.set_lr_horizon(LrHorizon::Episodes(ctx.config.episodes));
    Ok(Box::new(l))
}

impl MethodOptions for BgpgConfig {
    fn check(&self, key: &str) -> Result<()> {
        check_bgpg(self, &format!("method.{key}"))
    }
}

impl GradientMethodDef for Bgpg {
    type Options = BgpgConfig;
    fn name(&self) -> &'static str {
        "bgpg"
    }
    fn summary(&self) -> &'static str {
        "BGPG: PPO's update with a Wasserstein trust region on behaviour embeddings, no detection"
    }
    fn oracle_mode(&self) -> OracleMode {
        OracleMode::Never
    }
    fn learner(&self, o: &BgpgConfig, ctx: &RunContext<'_>) -> Result<Box<dyn Learner>> {
        bgpg_learner(o, ctx)
    }
    fn adapter(
        &self,
        _: &BgpgConfig,
        _: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        Ok(Box::new(NoAdapter))
    }
    fn est_run_s(&self) -> f64 {
        20.0
    }
}
