//! `planet`: plain PlaNet ([`nsrl_agents::planet`]: the RSSM world model
//! learned from pixels, CEM planning), no detection, no adaptation — the
//! thesis's Chapter 6 baseline (§6.4, Table 6.2) on which LLCD is built.
//!
//! Its hyperparameters are its own options table, `[method.planet]`: every
//! field of [`PlanetConfig`], each defaulting to PlaNet's (see
//! [`PlanetConfig::planet`]; [`PlanetConfig::quick`] lists the sizes of
//! the quick presets). The experiment's `[ppo]` section does not apply.
//!
//! PlaNet learns per episode: each runner step is one episode of
//! [`Planet::train_episode_vec`] (its model updates, then one planned,
//! exploring episode; uniformly random actions for the seed episodes),
//! logged as one `updates.csv` row with the mean losses of its updates
//! ([`METRICS`]). It needs image observations (64×64 or 32×32, e.g. the
//! `dmc-cartpole-*` ids) and a continuous action box.

use nsrl_agents::planet::{ModelLosses, Planet, PlanetConfig};
use nsrl_agents::AgentError;
use nsrl_envs::vector::VectorEnv;

use crate::config::{parse_options, ExperimentConfig};
use crate::error::{ExperimentError, Result};
use crate::gradient::{learner_err, options_err};
use crate::method::{Method, MethodDef, OracleMode, RunContext, StepReport};

/// The per-episode metrics of a PlaNet run: the mean losses of the
/// episode's model updates (NaN in the seed episodes).
pub const METRICS: [&str; 4] = [
    "losses/observation",
    "losses/reward",
    "losses/kl",
    "losses/grad_norm",
];

/// `METRICS` values of one episode's losses.
pub fn metric_values(l: Option<ModelLosses>) -> Vec<f64> {
    vec![
        l.map_or(f64::NAN, |l| l.observation),
        l.map_or(f64::NAN, |l| l.reward),
        l.map_or(f64::NAN, |l| l.kl),
        l.map_or(f64::NAN, |l| l.grad_norm),
    ]
}

/// A PlaNet config error (`planet.<field>`) as `method.<key>.<field>`.
pub fn config_err(key: &str, e: AgentError) -> ExperimentError {
    options_err(key, "planet", e)
}

/// Checks, before any run starts, that a native env of `config` has the
/// spaces PlaNet needs (a bridged env is checked when its run starts).
pub fn check_env(config: &ExperimentConfig) -> Result<()> {
    if !nsrl_envs::registry::NATIVE_IDS
        .iter()
        .any(|(id, _)| *id == config.env)
    {
        return Ok(());
    }
    let env = nsrl_envs::make_with(&config.env, 0, &config.env_overrides)?;
    Planet::check_spaces(env.observation_space(), env.action_space())
        .map(|_| ())
        .map_err(learner_err)
}

/// The `planet` method.
pub struct PlanetMethod;

impl PlanetMethod {
    fn options(t: &toml::Table) -> Result<PlanetConfig> {
        let o: PlanetConfig = parse_options("planet", t)?;
        o.check().map_err(|e| config_err("planet", e))?;
        Ok(o)
    }
}

impl MethodDef for PlanetMethod {
    fn name(&self) -> &'static str {
        "planet"
    }
    fn summary(&self) -> &'static str {
        "plain PlaNet (RSSM world model from pixels + CEM planning), no detection, no adaptation"
    }
    fn oracle_mode(&self) -> OracleMode {
        OracleMode::Never
    }
    fn check(&self, config: &ExperimentConfig, t: &toml::Table) -> Result<()> {
        Self::options(t)?;
        check_env(config)
    }
    fn resolved(&self, _: &ExperimentConfig, t: &toml::Table) -> Result<toml::Value> {
        toml::Value::try_from(Self::options(t)?)
            .map_err(|e| ExperimentError::Invalid(e.to_string()))
    }
    fn num_envs(&self, _: &ExperimentConfig, _: &toml::Table) -> Result<usize> {
        Ok(1)
    }
    fn build(&self, ctx: &RunContext<'_>) -> Result<Box<dyn Method>> {
        let cfg = Self::options(ctx.options)?;
        Ok(Box::new(PlanetRun::new(cfg, ctx)?))
    }
    fn est_run_s(&self) -> f64 {
        // Not a CartPole method: a quick-preset episode (1000 env steps,
        // 100 updates of 16 × 32 frames at 32×32) takes about 40 s here,
        // scaled to the 1500 episodes this counts.
        60_000.0
    }
}

/// One PlaNet run: the agent and the next episode's first observation.
pub struct PlanetRun {
    /// The agent.
    pub agent: Planet,
    obs: Option<Vec<f32>>,
    seed: u64,
}

impl PlanetRun {
    /// A fresh agent for the run's spaces and seed.
    pub fn new(cfg: PlanetConfig, ctx: &RunContext<'_>) -> Result<Self> {
        let agent =
            Planet::new(cfg, ctx.obs_space, ctx.act_space, ctx.seed).map_err(learner_err)?;
        Ok(PlanetRun {
            agent,
            obs: None,
            seed: ctx.seed,
        })
    }

    /// One episode of [`Planet::train_episode_vec`], resetting `envs` with
    /// the run's seed first; returns the episode's statistics.
    pub fn episode(
        &mut self,
        envs: &mut dyn VectorEnv,
    ) -> Result<nsrl_agents::planet::EpisodeStats> {
        let obs = match self.obs.take() {
            Some(o) => o,
            None => envs.reset(Some(self.seed))?.remove(0),
        };
        let (st, next) = self
            .agent
            .train_episode_vec(envs, obs)
            .map_err(learner_err)?;
        self.obs = Some(next);
        Ok(st)
    }
}

impl Method for PlanetRun {
    fn step(&mut self, envs: &mut dyn VectorEnv) -> Result<StepReport> {
        let st = self.episode(envs)?;
        Ok(StepReport {
            updates: self.agent.episodes(),
            metrics: Some(metric_values(st.losses)),
            detection: None,
        })
    }
    fn metric_names(&self) -> Vec<String> {
        METRICS.iter().map(|m| m.to_string()).collect()
    }
}
