//! The policy-gradient family: a method = learner + change detector +
//! adapter, driven by one loop ([`GradientMethod`]) written once for all of
//! them (SPEC.md §0, §3, §4).
//!
//! One step of a run, in order: collect a rollout → [`Adapter::before_update`]
//! → the learner's update with the adapter as its gradient hook
//! ([`nsrl_agents::hook::UpdateHook`]) → the rollout is cut into finished
//! episodes → the detector sees the update's [`Evidence`] → on a declared
//! change, [`Adapter::on_change`] (with the recent states and the previous
//! rollout) → [`Adapter::after_step`] (the step's episodes, the change and
//! its onset, the world a detector that tells worlds apart sees).
//!
//! A method of this family implements [`GradientMethodDef`] (its options
//! type, its detector, its adapter) and is registered as
//! `Gradient(MyMethod)`; [`Gradient`] turns it into a
//! [`crate::method::MethodDef`]. Any method with a detector also runs in
//! oracle mode (`-oracle`): the detector is replaced by [`OracleDetector`].

use std::collections::{BTreeMap, VecDeque};

use nsrl_agents::hook::UpdateHook;
use nsrl_agents::learner::{Learner, UpdateStats};
use nsrl_agents::ppo::{LrHorizon, Ppo};
use nsrl_agents::rollout::Rollout;
use nsrl_envs::registry::schedule_of;
use nsrl_envs::schedule::Schedule;
use nsrl_envs::vector::VectorEnv;
use serde::{de::DeserializeOwned, Serialize};

use crate::config::{parse_options, ExperimentConfig};
use crate::episodes::{EpisodeRecord, EpisodeSplitter};
use crate::error::{ExperimentError, Result};
use crate::method::{Declared, Method, MethodDef, OracleMode, RunContext, StepReport, Thesis};
use crate::presets::Preset;

/// What the detector sees after one update.
pub struct Evidence<'a> {
    /// Updates done so far (this one included).
    pub update: u64,
    /// Episodes finished so far (at most the budget).
    pub episodes_done: u64,
    /// Env steps so far.
    pub env_step: u64,
    /// d_c of this update (Eq. 3.5).
    pub d_c: f64,
    /// Episodes that finished in this update's rollout (within the budget).
    pub new_episodes: &'a [EpisodeRecord],
    /// The learner's flat parameters after this update (FDA's surprise
    /// reads the policy itself).
    pub params: &'a [f32],
}

/// The detector half of a method.
pub trait ChangeDetector: Send {
    /// Sees one update's evidence; `Some` declares a change.
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>>;
    /// The episode at which the change declared by the last
    /// [`ChangeDetector::observe`] began, where the detector knows it
    /// (default: it does not).
    fn onset(&self) -> Option<u64> {
        None
    }
    /// The world in force after the last [`ChangeDetector::observe`], for a
    /// detector that tells worlds apart (default: `None`, it does not).
    fn world(&self) -> Option<WorldView> {
        None
    }
}

/// What a detector that tells worlds apart says after one update.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WorldView {
    /// The number of the world in force (numbers are the detector's own).
    pub live: usize,
    /// Set when this update's episodes recognised a return to this world
    /// seen before.
    pub recognised: Option<usize>,
}

/// The end of one step, as [`Adapter::after_step`] sees it.
pub struct StepEnd<'a> {
    /// Episodes finished so far (at most the budget).
    pub episodes_done: u64,
    /// Episodes that finished in this step's rollout (within the budget).
    pub new_episodes: &'a [EpisodeRecord],
    /// The change declared at this step, if any.
    pub declared: Option<&'a Declared>,
    /// That change's onset episode, where the detector knows it.
    pub onset: Option<u64>,
    /// The world in force, for a detector that tells worlds apart.
    pub world: Option<WorldView>,
}

/// What an adapter learns at a declared change.
pub struct ChangeContext<'a> {
    /// States of the recent episodes (most recent last), as many as
    /// [`Adapter::recent_states`] asked for (DARL's M_k).
    pub recent_states: &'a [Vec<f64>],
    /// The rollout before the current one (GEM's memory), if any.
    pub previous_rollout: Option<&'a Rollout>,
    /// What the detector declared (its p-value, score and extent).
    pub declared: &'a Declared,
}

/// The adapter half of a method; it is also the learner's gradient hook.
pub trait Adapter: UpdateHook + Send {
    /// Called after collecting, before the update (e.g. DARL's d_m on the
    /// rollout's states).
    fn before_update(&mut self, learner: &dyn Learner, rollout: &Rollout) -> Result<()> {
        let _ = (learner, rollout);
        Ok(())
    }
    /// Called when a change is declared.
    fn on_change(&mut self, learner: &mut dyn Learner, ctx: &ChangeContext<'_>) -> Result<()>;
    /// Called at the end of every step, after any [`Adapter::on_change`]
    /// (default: nothing).
    fn after_step(&mut self, learner: &mut dyn Learner, end: &StepEnd<'_>) -> Result<()> {
        let _ = (learner, end);
        Ok(())
    }
    /// The counters so far (for `run.json`).
    fn counters(&self) -> BTreeMap<String, u64>;
    /// How many of the most recent states [`ChangeContext::recent_states`]
    /// should hold (default: none are kept).
    fn recent_states(&self) -> usize {
        0
    }
}

/// The adapter of plain PPO.
pub struct NoAdapter;

impl UpdateHook for NoAdapter {}

impl Adapter for NoAdapter {
    fn on_change(&mut self, _: &mut dyn Learner, _: &ChangeContext<'_>) -> Result<()> {
        Ok(())
    }
    fn counters(&self) -> BTreeMap<String, u64> {
        BTreeMap::new()
    }
}

/// Never declares a change.
pub struct NoDetector;

impl ChangeDetector for NoDetector {
    fn observe(&mut self, _: &Evidence<'_>) -> Result<Option<Declared>> {
        Ok(None)
    }
}

/// Declares the true change points (oracle mode): at the first update after
/// which episode c has started (c episodes finished), for every true change
/// point c; several inside one update are declared one per update. Its
/// onset is c, and it tells worlds apart by the true stage: the world in
/// force is the stage of the latest finished episode from the last change
/// point on (stages with the same parameters are one world, numbered by
/// their first stage), recognised as a return when that world was seen
/// before.
pub struct OracleDetector {
    pending: Vec<u64>,
    /// Stage → its world (the first stage with the same parameters).
    worlds: Vec<usize>,
    onset: Option<u64>,
    seen: Vec<usize>,
    live: usize,
    /// The last declared change's first episode is yet to finish.
    awaiting: bool,
    recognised: Option<usize>,
}

impl OracleDetector {
    /// An oracle for the given change points (episodes), every stage its own
    /// world.
    pub fn new(change_points: &[u64]) -> Self {
        Self::with_schedule(change_points, None)
    }

    /// An oracle for the given change points that tells worlds apart by
    /// the schedule's stage parameters.
    pub fn with_schedule(change_points: &[u64], schedule: Option<&Schedule>) -> Self {
        let mut pending = change_points.to_vec();
        pending.sort_unstable();
        pending.reverse();
        let worlds = schedule.map_or_else(Vec::new, |s| {
            (0..s.stages.len())
                .map(|k| (0..=k).find(|&j| s.stages[j] == s.stages[k]).unwrap_or(k))
                .collect()
        });
        Self {
            pending,
            worlds,
            onset: None,
            seen: Vec::new(),
            live: 0,
            awaiting: false,
            recognised: None,
        }
    }
}

impl ChangeDetector for OracleDetector {
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>> {
        self.recognised = None;
        let world = |stage: usize| self.worlds.get(stage).copied().unwrap_or(stage);
        if let Some(e) = ev.new_episodes.first() {
            if self.seen.is_empty() {
                self.seen.push(world(e.stage));
                self.live = world(e.stage);
            }
        }
        let declared = match self.pending.last() {
            Some(&c) if ev.episodes_done >= c => {
                self.pending.pop();
                self.onset = Some(c);
                self.awaiting = true;
                Some(Declared::default())
            }
            _ => None,
        };
        let c = self.onset.unwrap_or(0);
        if let Some(e) = ev
            .new_episodes
            .iter()
            .find(|e| self.awaiting && e.index >= c)
        {
            let w = world(e.stage);
            self.awaiting = false;
            self.live = w;
            if self.seen.contains(&w) {
                self.recognised = Some(w);
            } else {
                self.seen.push(w);
            }
        }
        Ok(declared)
    }
    fn onset(&self) -> Option<u64> {
        self.onset
    }
    fn world(&self) -> Option<WorldView> {
        Some(WorldView {
            live: self.live,
            recognised: self.recognised,
        })
    }
}

/// A detector error as an experiment error.
pub fn det_err(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Invalid(format!("detector: {e}"))
}

/// A learner error as an experiment error.
pub fn learner_err(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Invalid(format!("learner: {e}"))
}

/// A learner config error (field `<prefix>.<name>`, e.g. `trpo.cg_damping`)
/// as the experiment's, its field under `method.<key>` (any other error as
/// [`learner_err`]).
pub fn options_err(key: &str, prefix: &str, e: nsrl_agents::AgentError) -> ExperimentError {
    match e {
        nsrl_agents::AgentError::Config {
            field,
            value,
            allowed,
        } => ExperimentError::Config {
            field: format!(
                "method.{key}.{}",
                field
                    .strip_prefix(prefix)
                    .and_then(|f| f.strip_prefix('.'))
                    .unwrap_or(&field)
            ),
            value,
            allowed,
        },
        other => learner_err(other),
    }
}

/// The per-update metrics of a gradient method (`updates.csv` columns).
pub const METRICS: [&str; 9] = [
    "losses/policy_loss",
    "losses/value_loss",
    "losses/entropy",
    "losses/approx_kl",
    "losses/clipfrac",
    "losses/explained_variance",
    "losses/grad_norm",
    "charts/learning_rate",
    "charts/policy_change",
];

/// One update's [`METRICS`], in their order.
pub fn metric_values(s: &UpdateStats) -> Vec<f64> {
    vec![
        s.policy_loss,
        s.value_loss,
        s.entropy,
        s.approx_kl,
        s.clip_fraction,
        s.explained_variance,
        s.grad_norm,
        s.learning_rate,
        s.policy_change(),
    ]
}

/// The generic driver: one learner, one detector, one adapter.
pub struct GradientMethod {
    learner: Box<dyn Learner>,
    detector: Box<dyn ChangeDetector>,
    adapter: Box<dyn Adapter>,
    budget: u64,
    splitter: EpisodeSplitter,
    recent: VecDeque<Vec<f64>>,
    previous: Option<Rollout>,
}

impl GradientMethod {
    /// A driver for a run of `budget` episodes.
    pub fn new(
        learner: Box<dyn Learner>,
        detector: Box<dyn ChangeDetector>,
        adapter: Box<dyn Adapter>,
        budget: u64,
    ) -> Self {
        Self {
            learner,
            detector,
            adapter,
            budget,
            splitter: EpisodeSplitter::default(),
            recent: VecDeque::new(),
            previous: None,
        }
    }
}

impl Method for GradientMethod {
    fn step(&mut self, envs: &mut dyn VectorEnv) -> Result<StepReport> {
        let rollout = self.learner.collect(envs).map_err(learner_err)?;
        self.adapter
            .before_update(self.learner.as_ref(), &rollout)?;
        let stats = self
            .learner
            .update(&rollout, self.adapter.as_mut())
            .map_err(learner_err)?;
        let update = self.learner.updates();
        let mut eps = self.splitter.split(&rollout);
        eps.retain(|e| e.index < self.budget);
        let cap = self.adapter.recent_states();
        if cap > 0 {
            for e in &eps {
                self.recent.extend(e.states.iter().cloned());
            }
            while self.recent.len() > cap {
                self.recent.pop_front();
            }
        }
        let d_c = stats.policy_change();
        let episodes_done = self.splitter.episodes().min(self.budget);
        let ev = Evidence {
            update,
            episodes_done,
            env_step: self.learner.env_steps(),
            d_c,
            new_episodes: &eps,
            params: self.learner.params(),
        };
        let detection = self.detector.observe(&ev)?;
        if let Some(declared) = &detection {
            let states: Vec<Vec<f64>> = self.recent.iter().cloned().collect();
            let ctx = ChangeContext {
                recent_states: &states,
                previous_rollout: self.previous.as_ref(),
                declared,
            };
            self.adapter.on_change(self.learner.as_mut(), &ctx)?;
        }
        let end = StepEnd {
            episodes_done,
            new_episodes: &eps,
            declared: detection.as_ref(),
            onset: detection.and(self.detector.onset()),
            world: self.detector.world(),
        };
        self.adapter.after_step(self.learner.as_mut(), &end)?;
        self.previous = Some(rollout);
        Ok(StepReport {
            updates: update,
            metrics: Some(metric_values(&stats)),
            detection,
        })
    }

    fn metric_names(&self) -> Vec<String> {
        METRICS.iter().map(|m| m.to_string()).collect()
    }

    fn counters(&self) -> BTreeMap<String, u64> {
        self.adapter.counters()
    }
}

/// A method's own options: a serde table with defaults and a range check.
pub trait MethodOptions: Serialize + DeserializeOwned + Default {
    /// Checks every field; `key` is the options table's key, so errors name
    /// `method.<key>.<field>`.
    fn check(&self, key: &str) -> Result<()>;
}

/// No options (`ppo`, `restart`): an empty table.
#[derive(Debug, Clone, Default, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoOptions {}

impl MethodOptions for NoOptions {
    fn check(&self, _: &str) -> Result<()> {
        Ok(())
    }
}

/// A method of the policy-gradient family: its options, detector and
/// adapter. Register it as `Gradient(MyMethod)`.
pub trait GradientMethodDef: Send + Sync {
    /// Its options (`[method.<options_key>]`).
    type Options: MethodOptions;
    /// The name in experiment files.
    fn name(&self) -> &'static str;
    /// One line for `nsrl run --list`.
    fn summary(&self) -> &'static str;
    /// The key of its options table (default: its name).
    fn options_key(&self) -> &'static str {
        self.name()
    }
    /// How it takes the `-oracle` suffix.
    fn oracle_mode(&self) -> OracleMode {
        OracleMode::Suffix
    }
    /// Its detector for one run (not called in oracle mode). Default: none
    /// (a method without a detector of its own: `ppo`, or one that only
    /// runs with the true change points).
    fn detector(&self, o: &Self::Options, ctx: &RunContext<'_>) -> Result<Box<dyn ChangeDetector>> {
        let _ = (o, ctx);
        Ok(Box::new(NoDetector))
    }
    /// Its learner for one run. Default: PPO with the experiment's `[ppo]`
    /// section, its learning rate annealed over the run's episodes (a
    /// method on another learner, `trpo`, overrides this and
    /// [`GradientMethodDef::num_envs`]).
    fn learner(&self, o: &Self::Options, ctx: &RunContext<'_>) -> Result<Box<dyn Learner>> {
        let _ = o;
        let mut ppo = Ppo::new(
            ctx.config.ppo.resolve()?,
            ctx.obs_space,
            ctx.act_space,
            ctx.seed,
        )
        .map_err(learner_err)?;
        ppo.set_lr_horizon(LrHorizon::Episodes(ctx.config.episodes));
        Ok(Box::new(ppo))
    }
    /// Whether its learner is configured by the experiment's `[ppo]`
    /// section (default: yes; `trpo` takes its own options instead, so its
    /// resolved configuration records no `ppo` table).
    fn uses_ppo_section(&self) -> bool {
        true
    }
    /// How many envs its learner steps at once. Default: the `[ppo]`
    /// section's `n_envs`.
    fn num_envs(&self, o: &Self::Options, config: &ExperimentConfig) -> Result<usize> {
        let _ = o;
        Ok(config.ppo.resolve()?.n_envs)
    }
    /// Checks its options against the experiment (e.g. against a native
    /// environment's spaces) before any run starts. Default: nothing more.
    fn check_config(&self, o: &Self::Options, config: &ExperimentConfig) -> Result<()> {
        let _ = (o, config);
        Ok(())
    }
    /// Its adapter for one run, for `learner`.
    fn adapter(
        &self,
        o: &Self::Options,
        ctx: &RunContext<'_>,
        learner: &dyn Learner,
    ) -> Result<Box<dyn Adapter>>;
    /// See [`MethodDef::thesis`].
    fn thesis(&self, config: &ExperimentConfig, o: &Self::Options, label: &str) -> Thesis {
        let _ = (config, o, label);
        Thesis::default()
    }
    /// See [`MethodDef::notes`].
    fn notes(&self, config: &ExperimentConfig, o: &Self::Options) -> Vec<String> {
        let _ = (config, o);
        Vec::new()
    }
    /// See [`MethodDef::presets`].
    fn presets(&self) -> Vec<Preset> {
        Vec::new()
    }
    /// See [`MethodDef::est_run_s`].
    fn est_run_s(&self) -> f64 {
        60.0
    }
}

/// Makes a [`GradientMethodDef`] a [`MethodDef`]: options parsed and
/// checked from the method's table, the learner built by
/// [`GradientMethodDef::learner`] (PPO from the experiment's `[ppo]` section
/// unless the method says otherwise), the oracle substituted for the
/// detector in oracle mode.
pub struct Gradient<T>(pub T);

impl<T: GradientMethodDef> Gradient<T> {
    fn options(&self, options: &toml::Table) -> Result<T::Options> {
        let key = self.0.options_key();
        let o: T::Options = parse_options(key, options)?;
        o.check(key)?;
        Ok(o)
    }
}

impl<T: GradientMethodDef> MethodDef for Gradient<T> {
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn summary(&self) -> &'static str {
        self.0.summary()
    }
    fn options_key(&self) -> &'static str {
        self.0.options_key()
    }
    fn oracle_mode(&self) -> OracleMode {
        self.0.oracle_mode()
    }
    fn check(&self, config: &ExperimentConfig, options: &toml::Table) -> Result<()> {
        self.0.check_config(&self.options(options)?, config)
    }
    fn resolved(&self, config: &ExperimentConfig, options: &toml::Table) -> Result<toml::Value> {
        let o = self.options(options)?;
        let mut t = toml::Table::new();
        let v = |e: toml::ser::Error| ExperimentError::Invalid(e.to_string());
        if self.0.uses_ppo_section() {
            t.insert(
                "ppo".into(),
                toml::Value::try_from(config.ppo.resolve()?).map_err(v)?,
            );
        }
        t.insert("options".into(), toml::Value::try_from(&o).map_err(v)?);
        Ok(toml::Value::Table(t))
    }
    fn num_envs(&self, config: &ExperimentConfig, options: &toml::Table) -> Result<usize> {
        self.0.num_envs(&self.options(options)?, config)
    }
    fn build(&self, ctx: &RunContext<'_>) -> Result<Box<dyn Method>> {
        let o = self.options(ctx.options)?;
        let learner = self.0.learner(&o, ctx)?;
        let detector: Box<dyn ChangeDetector> = if ctx.oracle {
            let schedule = schedule_of(&ctx.config.env, &ctx.config.env_overrides)
                .ok()
                .flatten();
            Box::new(OracleDetector::with_schedule(
                ctx.change_points,
                schedule.as_ref(),
            ))
        } else {
            self.0.detector(&o, ctx)?
        };
        let adapter = self.0.adapter(&o, ctx, &*learner)?;
        Ok(Box::new(GradientMethod::new(
            learner,
            detector,
            adapter,
            ctx.config.episodes,
        )))
    }
    fn thesis(&self, config: &ExperimentConfig, label: &str) -> Thesis {
        match self.options(&config.options(self.0.options_key())) {
            Ok(o) => self.0.thesis(config, &o, label),
            Err(_) => Thesis::default(),
        }
    }
    fn notes(&self, config: &ExperimentConfig) -> Vec<String> {
        match self.options(&config.options(self.0.options_key())) {
            Ok(o) => self.0.notes(config, &o),
            Err(_) => Vec::new(),
        }
    }
    fn presets(&self) -> Vec<Preset> {
        self.0.presets()
    }
    fn est_run_s(&self) -> f64 {
        self.0.est_run_s()
    }
}

#[cfg(test)]
mod tests;
