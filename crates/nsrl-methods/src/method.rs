//! What a method is to the runner: a [`MethodDef`] (the registry's entry:
//! name, options, presets, the thesis's numbers) builds one [`Method`] per
//! run, and the runner calls [`Method::step`] until the episode budget is
//! spent.
//!
//! The runner owns the environments: it hands the method a vector env that
//! records every finished episode, so episode logs, budgets, resume and
//! scoring never depend on what a method reports about itself. A method
//! reports its updates (one row of `updates.csv` each, with the metric
//! names it declared) and the changes it declares (one row of
//! `detections.csv` each).
//!
//! Policy-gradient methods are a learner + detector + adapter and need not
//! implement this trait by hand: [`crate::gradient`] does it for them.
//! Off-policy and model-based methods (SAC, PlaNet + CEM) implement
//! [`Method`] directly; `tests/external_method.rs` shows one that is defined
//! outside this crate.

use std::collections::BTreeMap;

use nsrl_envs::vector::VectorEnv;
use nsrl_envs::Space;
use serde::Serialize;

use crate::config::ExperimentConfig;
use crate::error::Result;
use crate::presets::Preset;

/// A change a method declared.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Declared {
    /// The detector's p-value, if it tests.
    pub p_value: Option<f64>,
    /// Its score (statistic).
    pub score: Option<f64>,
    /// Its extent.
    pub extent: Option<f64>,
}

/// What one [`Method::step`] did, besides stepping the environments.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StepReport {
    /// Updates the method has done so far (this step's included).
    pub updates: u64,
    /// One row of metrics if the step ended with an update, in the order of
    /// [`Method::metric_names`].
    pub metrics: Option<Vec<f64>>,
    /// A change declared in this step.
    pub detection: Option<Declared>,
}

/// One run of a method: built by [`MethodDef::build`], driven by the runner.
pub trait Method: Send {
    /// Advances the run: steps `envs` at least once (usually one rollout
    /// and one update). `envs` has the experiment's environment with the
    /// number of sub-environments [`MethodDef::num_envs`] asked for; the
    /// first call must reset it.
    fn step(&mut self, envs: &mut dyn VectorEnv) -> Result<StepReport>;

    /// Names of the per-update metrics, CleanRL-style namespaced
    /// (`losses/approx_kl`, `charts/learning_rate`, ...); the columns of
    /// `updates.csv` after `update,env_step,episodes`.
    fn metric_names(&self) -> Vec<String>;

    /// Counters for the run's `run.json` (solver outcomes, projections,
    /// changes acted on, ...). Default: none.
    fn counters(&self) -> BTreeMap<String, u64> {
        BTreeMap::new()
    }
}

/// Everything a method is built from, for one run.
pub struct RunContext<'a> {
    /// The experiment.
    pub config: &'a ExperimentConfig,
    /// This method's own `[method.<key>]` table (empty when absent).
    pub options: &'a toml::Table,
    /// The method's name as written (`darl`, `darl-oracle`).
    pub label: &'a str,
    /// Oracle mode: declare a change at every true change point, detector
    /// bypassed.
    pub oracle: bool,
    /// The run's seed.
    pub seed: u64,
    /// The true change points, in episodes: for oracle mode only (a method
    /// that detects must not read them).
    pub change_points: &'a [u64],
    /// One sub-environment's observation space.
    pub obs_space: &'a Space,
    /// One sub-environment's action space.
    pub act_space: &'a Space,
    /// The run's folder, for a method's own files (a log, a replay
    /// buffer). Write them as the runner writes its logs: appended rows
    /// checked on a rerun ([`crate::run::folder::ReplayLog`]) or whole files
    /// replaced atomically, so a resumed run ends with the same files.
    pub dir: &'a std::path::Path,
}

/// How a method relates to the `-oracle` suffix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OracleMode {
    /// No detector: `-oracle` is not accepted (`ppo`).
    Never,
    /// Runs as written or, with `-oracle`, with the true change points.
    Suffix,
    /// Always runs with the true change points, and is written without the
    /// suffix (`gem`, as the thesis runs it).
    Always,
    /// Only with the suffix (`restart-oracle`).
    Only,
}

/// The thesis's numbers for a method on an experiment, where it reports them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Thesis {
    /// F1 (Tables 3.3, 3.4, 3.6).
    pub f1: Option<f64>,
    /// Detected points (Table 3.5), as written there.
    pub detected: Option<String>,
}

/// A method as the registry knows it: one per folder of [`crate::methods`]
/// (a family such as DARL's ablations may have several, sharing an options
/// table).
pub trait MethodDef: Send + Sync {
    /// The name in experiment files (`darl-plus`).
    fn name(&self) -> &'static str;
    /// One line for `nsrl run --list`.
    fn summary(&self) -> &'static str;
    /// The key of its options table `[method.<key>]` (default: its name).
    fn options_key(&self) -> &'static str {
        self.name()
    }
    /// How it takes the `-oracle` suffix.
    fn oracle_mode(&self) -> OracleMode {
        OracleMode::Suffix
    }
    /// Checks its options table against the experiment; the error names
    /// the field (`method.<key>.<field>`) and its allowed range.
    fn check(&self, config: &ExperimentConfig, options: &toml::Table) -> Result<()>;
    /// Its resolved settings (every option with its default filled in, and
    /// the learner's hyperparameters), written to each run's `config.toml`.
    fn resolved(&self, config: &ExperimentConfig, options: &toml::Table) -> Result<toml::Value>;
    /// How many sub-environments a run's vector env has.
    fn num_envs(&self, config: &ExperimentConfig, options: &toml::Table) -> Result<usize>;
    /// Builds one run.
    fn build(&self, ctx: &RunContext<'_>) -> Result<Box<dyn Method>>;
    /// The thesis's numbers for it on `config` (`label` as written).
    fn thesis(&self, config: &ExperimentConfig, label: &str) -> Thesis {
        let _ = (config, label);
        Thesis::default()
    }
    /// Lines for the report about how it was configured.
    fn notes(&self, config: &ExperimentConfig) -> Vec<String> {
        let _ = config;
        Vec::new()
    }
    /// Built-in experiments that belong to this method alone.
    fn presets(&self) -> Vec<Preset> {
        Vec::new()
    }
    /// Seconds one 1500-episode CartPole run takes on the 2-core
    /// development machine with two runs side by side, with a margin (the
    /// command line's time estimate only).
    fn est_run_s(&self) -> f64 {
        60.0
    }
}
