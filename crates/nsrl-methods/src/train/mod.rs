//! A whole training run of one learner with its run folder: the engine of
//! `nsrl train`.
//!
//! The folder has the format of [`crate::run::folder`], as `nsrl run`'s
//! runs do:
//!
//! * `config.toml` — the resolved [`TrainSpec`] (every field);
//! * `episodes.csv` and `updates.csv` — one row per finished episode and
//!   per update, appended (and flushed) after every update; a budget in
//!   episodes is checked per rollout, so the last rollout may add a few
//!   episodes beyond it;
//! * `detections.csv` — empty (a plain learner declares no change);
//! * `tb/` — the same rows as TensorBoard scalars
//!   ([`crate::run::folder::RunLogs`]);
//! * `checkpoint/state.safetensors` — the learner
//!   ([`nsrl_agents::checkpoint`], or [`Sac::save`] for `sac`: its replay
//!   buffer included) plus the run's action log, written every
//!   `checkpoint_every` updates and at the end;
//! * `run.json` — written atomically when the run ends, with
//!   `mean_return_last_20` and the last update's statistics in `extra`.
//!
//! **Resuming.** Environments cannot be serialised through the [`Env`]
//! trait, so the checkpoint stores every action the learner sent. Resuming
//! rebuilds the vector env from the config, resets it with the learner's
//! seed and replays the actions (cheap next to learning: native CartPole
//! steps in well under a microsecond), checks that the observations reached
//! equal the saved ones bit for bit (an error otherwise: a non-deterministic
//! environment), truncates `episodes.csv` and `updates.csv` to the
//! checkpoint's counts, rewrites the event file in `tb/` from the rows kept
//! and continues. A resumed run writes the same logs as an uninterrupted
//! one (the event file differs only in its wall times).
//!
//! **SAC** (`algo = "sac"`, hyperparameters in the `[sac]` table, SB3's
//! defaults where absent; the `preset` and `[ppo]` keys are then unused).
//! An off-policy learner has no rollouts: one "update" of the run folder is
//! [`SAC_UPDATE_STEPS`] vector-env steps (each with its gradient steps), and
//! its `updates.csv` row holds [`SAC_METRICS`] of the last gradient step.
//!
//! **PlaNet** (`algo = "planet"`, hyperparameters in the `[planet]` table,
//! PlaNet's defaults where absent — about 30 s per update on one core
//! here: see `nsrl bench planet`, and the `quick` sizes in
//! [`nsrl_agents::planet::PlanetConfig::quick`]). PlaNet trains per
//! episode: one "update" of the run folder is one episode of
//! [`nsrl_agents::planet::Planet::train_episode`] (its model updates, then
//! one planned episode; a random one for the seed episodes) with the mean
//! losses of its updates as [`PLANET_METRICS`]. It steps one environment,
//! not a vector env; its checkpoint (taken between episodes) holds the
//! replay, and resuming replays the action log with PlaNet's action repeat.
//!
//! [`Env`]: nsrl_envs::Env

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nsrl_agents::hook::NoHook;
use nsrl_agents::planet::{ModelLosses, PlanetConfig};
use nsrl_agents::ppo::{Ppo, PpoConfig, UpdateStats, PRESETS};
use nsrl_agents::sac::{Sac, SacConfig};
use nsrl_agents::AgentError;
use nsrl_envs::VectorEnv;
use serde::{Deserialize, Serialize};

use crate::error::{ExperimentError, Result};
use crate::gradient::{metric_values, METRICS};
use crate::run::folder::{write_atomic, EpisodeRow, FolderLock, RunLogs, RunRecord};

/// The largest step budget of a run (about six days at PPO's speed here).
pub const MAX_STEPS: u64 = 10_000_000_000;
/// The largest episode budget of a run.
pub const MAX_EPISODES: u64 = 100_000_000;

mod build;
mod planet;
mod sac;

pub use build::build;
use build::{build_agent, replay};

use planet::PlanetRun;

/// The learners `nsrl train --algo` accepts.
pub const ALGOS: [&str; 3] = ["ppo", "sac", "planet"];

/// The per-update (per-episode) metrics of a PlaNet run: the mean losses
/// of the episode's model updates (NaN for the seed episodes), as the
/// runner's `planet` method logs them.
pub use crate::methods::planet::METRICS as PLANET_METRICS;
/// Vector-env steps per logged "update" of a SAC run.
pub const SAC_UPDATE_STEPS: u64 = 1000;

/// The per-update metrics of a SAC run (`updates.csv` columns): the last
/// gradient step's [`nsrl_agents::sac::TrainStats`] (NaN before learning
/// starts, and for the temperature loss when α is fixed).
pub const SAC_METRICS: [&str; 5] = [
    "losses/critic_loss",
    "losses/actor_loss",
    "losses/ent_coef_loss",
    "losses/entropy",
    "charts/ent_coef",
];

/// The resolved configuration of a run (`config.toml` in the run folder).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainSpec {
    /// Environment id (see `nsrl env list`).
    pub env: String,
    /// Learner (`ppo` or `sac`).
    pub algo: String,
    /// The preset the hyperparameters started from (`sb3`, `cleanrl`, `thesis`).
    pub preset: String,
    /// The run's seed.
    pub seed: u64,
    /// Budget in env steps (0 when the budget is in episodes). The last
    /// rollout may overshoot, as in SB3.
    pub steps: u64,
    /// Budget in episodes (0 when the budget is in steps).
    pub episodes: u64,
    /// Updates between checkpoints, 1..=1_000_000.
    pub checkpoint_every: u64,
    /// PPO hyperparameters.
    pub ppo: PpoConfig,
    /// SAC hyperparameters (`algo = "sac"`; a resolved SAC spec always has
    /// them, SB3's defaults for the fields a file leaves out).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sac: Option<SacConfig>,
    /// PlaNet hyperparameters (`algo = "planet"`; PlaNet's defaults for the
    /// fields a file leaves out).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planet: Option<PlanetConfig>,
}

impl TrainSpec {
    /// A spec for `env` with a preset's hyperparameters, seed 0, 100 000 steps.
    pub fn new(env: &str, preset: &str) -> Result<Self> {
        Ok(TrainSpec {
            env: env.to_string(),
            algo: "ppo".into(),
            preset: preset.to_string(),
            seed: 0,
            steps: 100_000,
            episodes: 0,
            checkpoint_every: 10,
            ppo: PpoConfig::preset(preset)?,
            sac: None,
            planet: None,
        })
    }

    /// Resolves a spec: the preset (from `preset`, else the file's `preset`
    /// key, else `sb3`), overlaid with the TOML `file` (any subset of the
    /// fields of `config.toml`; unknown fields are rejected), then with
    /// `edit` (command-line flags), then checked.
    pub fn resolve(
        preset: Option<&str>,
        file: Option<&str>,
        edit: impl FnOnce(&mut TrainSpec),
    ) -> Result<Self> {
        let table: toml::Table = match file {
            Some(text) => toml::from_str(text)
                .map_err(|e: toml::de::Error| AgentError::ConfigFile(e.message().to_string()))?,
            None => toml::Table::new(),
        };
        let preset = match (preset, table.get("preset")) {
            (Some(p), _) => p.to_string(),
            (None, Some(toml::Value::String(p))) => p.clone(),
            (None, Some(other)) => {
                return Err(AgentError::config("preset", other, &PRESETS.join(", ")).into())
            }
            (None, None) => "sb3".to_string(),
        };
        let base = TrainSpec::new("cartpole", &preset)?;
        let base_table =
            toml::Table::try_from(&base).map_err(|e| ExperimentError::Invalid(e.to_string()))?;
        let mut merged = base_table.clone();
        merge(&mut merged, table.clone());
        merged.insert("preset".into(), toml::Value::String(preset));
        let mut spec: TrainSpec =
            toml::Value::Table(merged)
                .try_into()
                .map_err(|e: toml::de::Error| {
                    // serde names the type, not the field: find the field.
                    let field = crate::config::first_bad_leaf(&table, |one| {
                        let mut m = base_table.clone();
                        merge(&mut m, one.clone());
                        toml::Value::Table(m).try_into::<TrainSpec>().is_ok()
                    })
                    .map(|f| format!("{f}: "))
                    .unwrap_or_default();
                    AgentError::ConfigFile(format!("{field}{}", e.message()))
                })?;
        edit(&mut spec);
        if spec.algo == "sac" && spec.sac.is_none() {
            spec.sac = Some(SacConfig::sb3());
        }
        if spec.algo == "planet" && spec.planet.is_none() {
            spec.planet = Some(PlanetConfig::planet());
        }
        spec.check()?;
        Ok(spec)
    }

    /// Checks every field (the error names it and its allowed values).
    pub fn check(&self) -> Result<()> {
        if !ALGOS.contains(&self.algo.as_str()) {
            return Err(AgentError::config("algo", &self.algo, &ALGOS.join(", ")).into());
        }
        if !PRESETS.contains(&self.preset.as_str()) {
            return Err(AgentError::UnknownPreset {
                name: self.preset.clone(),
                allowed: PRESETS.join(", "),
            }
            .into());
        }
        if (self.steps == 0) == (self.episodes == 0) {
            return Err(AgentError::config(
                "steps/episodes",
                format!("steps = {}, episodes = {}", self.steps, self.episodes),
                "exactly one of them > 0",
            )
            .into());
        }
        if self.steps > MAX_STEPS || self.episodes > MAX_EPISODES {
            return Err(AgentError::config(
                "steps/episodes",
                format!("steps = {}, episodes = {}", self.steps, self.episodes),
                &format!("steps <= {MAX_STEPS}, episodes <= {MAX_EPISODES}"),
            )
            .into());
        }
        if !(1..=1_000_000).contains(&self.checkpoint_every) {
            return Err(AgentError::config(
                "checkpoint_every",
                self.checkpoint_every,
                "1..=1000000",
            )
            .into());
        }
        match self.algo.as_str() {
            "sac" => Ok(self.sac_config().check()?),
            "planet" => Ok(self.planet_config().check()?),
            _ => Ok(self.ppo.check()?),
        }
    }

    /// The SAC hyperparameters of the spec (SB3's defaults when absent).
    pub fn sac_config(&self) -> SacConfig {
        self.sac.clone().unwrap_or_default()
    }

    /// The PlaNet hyperparameters of the spec (PlaNet's defaults when absent).
    pub fn planet_config(&self) -> PlanetConfig {
        self.planet.clone().unwrap_or_default()
    }

    /// Parallel envs of the run's learner.
    fn n_envs(&self) -> usize {
        if self.algo == "sac" {
            self.sac_config().n_envs
        } else {
            self.ppo.n_envs
        }
    }

    /// The spec as TOML text (what `config.toml` holds).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a TrainSpec always serialises")
    }
}

fn merge(dst: &mut toml::Table, src: toml::Table) {
    for (k, v) in src {
        match (dst.get_mut(&k), v) {
            (Some(toml::Value::Table(d)), toml::Value::Table(s)) => merge(d, s),
            (_, v) => {
                dst.insert(k, v);
            }
        }
    }
}

/// The learner of a run.
enum Agent {
    Ppo(Box<Ppo>),
    Sac(Box<Sac>),
    Planet(Box<PlanetRun>),
}

impl Agent {
    fn env_steps(&self) -> u64 {
        match self {
            Agent::Ppo(p) => p.env_steps(),
            Agent::Sac(s) => s.env_steps(),
            Agent::Planet(p) => p.agent.env_steps(),
        }
    }

    fn episodes(&self) -> u64 {
        match self {
            Agent::Ppo(p) => p.episodes(),
            Agent::Sac(s) => s.episodes(),
            Agent::Planet(p) => p.agent.episodes(),
        }
    }
}

/// A training run bound to its folder.
pub struct Trainer {
    spec: TrainSpec,
    dir: PathBuf,
    agent: Agent,
    /// Logged updates (PPO: its own count; SAC: chunks of
    /// [`SAC_UPDATE_STEPS`] steps).
    updates: u64,
    /// The vector env of a PPO or SAC run (a PlaNet run holds its one env).
    envs: Option<Box<dyn VectorEnv>>,
    actions: Vec<f32>,
    logs: RunLogs,
    recent: VecDeque<f64>,
    wall_before: f64,
    started: Instant,
    last: Option<UpdateStats>,
    last_sac: Option<nsrl_agents::sac::TrainStats>,
    last_planet: Option<ModelLosses>,
    _lock: FolderLock,
}

impl Trainer {
    /// Starts a new run in `dir` (created if missing; it must not already
    /// hold a run).
    pub fn create(spec: TrainSpec, dir: &Path) -> Result<Self> {
        spec.check()?;
        // The learner and its environments first: a bad env id must not
        // leave a folder behind.
        let built = build_agent(&spec)?;
        let lock = FolderLock::acquire(dir)?;
        if dir.join("config.toml").exists() {
            return Err(AgentError::config(
                "out",
                dir.display(),
                "a folder that holds no run yet (use --resume to continue one)",
            )
            .into());
        }
        write_atomic(&dir.join("config.toml"), spec.to_toml().as_bytes())?;
        for f in ["episodes.csv", "updates.csv", "detections.csv"] {
            let _ = std::fs::remove_file(dir.join(f));
        }
        Self::from_seed(spec, dir, lock, built)
    }

    /// A run at its start: the learner from its seed, the logs opened (rows
    /// already there are kept and checked as the run regenerates them).
    fn from_seed(
        spec: TrainSpec,
        dir: &Path,
        lock: FolderLock,
        (agent, envs): (Agent, Option<Box<dyn VectorEnv>>),
    ) -> Result<Self> {
        std::fs::create_dir_all(dir.join("checkpoint")).map_err(|e| ExperimentError::io(dir, e))?;
        let logs = RunLogs::open(dir, &metric_names(&spec))?;
        Ok(Trainer {
            spec,
            dir: dir.to_path_buf(),
            agent,
            updates: 0,
            envs,
            actions: Vec::new(),
            logs,
            recent: VecDeque::new(),
            wall_before: 0.0,
            started: Instant::now(),
            last: None,
            last_sac: None,
            last_planet: None,
            _lock: lock,
        })
    }

    /// Resumes the run in `dir` from its last checkpoint. A run killed
    /// before its first checkpoint starts again from its seed: runs are
    /// deterministic, so it regenerates the rows it had logged, which are
    /// checked against the files and kept.
    pub fn resume(dir: &Path) -> Result<Self> {
        let cfg_path = dir.join("config.toml");
        let text = std::fs::read_to_string(&cfg_path).map_err(|_| AgentError::NotARun {
            dir: dir.display().to_string(),
            why: "config.toml is missing (give the folder of an earlier `nsrl train`)".into(),
        })?;
        let spec: TrainSpec = toml::from_str(&text).map_err(|e| {
            AgentError::ConfigFile(format!("{}: {}", cfg_path.display(), e.message()))
        })?;
        spec.check()?;
        let lock = FolderLock::acquire(dir)?;
        let ck = dir.join("checkpoint").join("state.safetensors");
        if !ck.exists() {
            let built = build_agent(&spec)?;
            return Self::from_seed(spec, dir, lock, built);
        }
        let (agent, extra, tensors) = if spec.algo == "planet" {
            planet::load(&spec, &ck)?
        } else if spec.algo == "sac" {
            let (sac, extra, tensors) = Sac::load(&ck)?;
            if sac.config() != &spec.sac_config() {
                return Err(AgentError::Checkpoint(
                    "the checkpoint's config differs from config.toml".into(),
                )
                .into());
            }
            (Agent::Sac(Box::new(sac)), extra, tensors)
        } else {
            let (ppo, extra, tensors) = Ppo::load(&ck)?;
            if ppo.config() != &spec.ppo {
                return Err(AgentError::Checkpoint(
                    "the checkpoint's config differs from config.toml".into(),
                )
                .into());
            }
            (Agent::Ppo(Box::new(ppo)), extra, tensors)
        };
        let updates = match &agent {
            Agent::Ppo(p) => p.updates(),
            Agent::Sac(_) | Agent::Planet(_) => {
                extra.get("updates").and_then(|v| v.as_u64()).unwrap_or(0)
            }
        };
        let wall_before = extra.get("wall_s").and_then(|v| v.as_f64()).unwrap_or(0.0);
        let actions = tensors
            .into_iter()
            .find(|(n, _, _)| n == "actions")
            .map(|(_, _, v)| v)
            .unwrap_or_default();
        let (agent, envs) = match agent {
            Agent::Planet(mut run) => {
                run.replay(&actions)?;
                (Agent::Planet(run), None)
            }
            agent => {
                let (_, envs) = build_agent(&spec)?;
                let mut envs = envs.expect("a PPO or SAC run has a vector env");
                replay(&agent, envs.as_mut(), &actions)?;
                (agent, Some(envs))
            }
        };
        // Keep the rows the checkpoint covers: its episodes and updates.
        let keep = [
            ("episodes.csv", agent.episodes() as usize),
            ("updates.csv", updates as usize),
        ];
        let mut recent = VecDeque::new();
        for (name, n) in keep {
            let path = dir.join(name);
            let text = std::fs::read_to_string(&path).map_err(|e| ExperimentError::io(&path, e))?;
            let rows: Vec<&str> = text.lines().collect();
            if rows.len() < n + 1 {
                return Err(AgentError::Checkpoint(format!(
                    "{} holds {} rows, the checkpoint {n}",
                    path.display(),
                    rows.len().saturating_sub(1),
                ))
                .into());
            }
            if name == "episodes.csv" {
                for r in &rows[1..=n] {
                    let ret: f64 = r
                        .split(',')
                        .nth(4)
                        .and_then(|s| s.parse().ok())
                        .ok_or_else(|| {
                            AgentError::Checkpoint(format!("bad row in episodes.csv: {r}"))
                        })?;
                    push_recent(&mut recent, ret);
                }
            }
            let mut kept = rows[..=n].join("\n");
            kept.push('\n');
            write_atomic(&path, kept.as_bytes())?;
        }
        // The kept rows are past: new rows are appended after them.
        let mut logs = RunLogs::open(dir, &metric_names(&spec))?;
        logs.skip_kept();
        Ok(Trainer {
            spec,
            dir: dir.to_path_buf(),
            agent,
            updates,
            envs,
            actions,
            logs,
            recent,
            wall_before,
            started: Instant::now(),
            last: None,
            last_sac: None,
            last_planet: None,
            _lock: lock,
        })
    }

    /// The run's spec.
    pub fn spec(&self) -> &TrainSpec {
        &self.spec
    }

    /// The learner of a PPO run (`None` on a SAC or PlaNet run:
    /// [`Trainer::sac`], [`Trainer::planet`]; [`Trainer::env_steps`] and the
    /// other counters work for all).
    pub fn ppo(&self) -> Option<&Ppo> {
        match &self.agent {
            Agent::Ppo(p) => Some(p),
            _ => None,
        }
    }

    /// The learner of a SAC run.
    pub fn sac(&self) -> Option<&Sac> {
        match &self.agent {
            Agent::Sac(s) => Some(s),
            _ => None,
        }
    }

    /// The agent of a PlaNet run.
    pub fn planet(&self) -> Option<&nsrl_agents::planet::Planet> {
        match &self.agent {
            Agent::Planet(p) => Some(&p.agent),
            _ => None,
        }
    }

    /// Env steps taken (all envs together).
    pub fn env_steps(&self) -> u64 {
        self.agent.env_steps()
    }

    /// Episodes finished.
    pub fn episodes(&self) -> u64 {
        self.agent.episodes()
    }

    /// Updates logged (`updates.csv` rows).
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The run folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Whether the budget is spent.
    pub fn done(&self) -> bool {
        if self.spec.steps > 0 {
            self.agent.env_steps() >= self.spec.steps
        } else {
            self.agent.episodes() >= self.spec.episodes
        }
    }

    /// Fraction of the budget spent, in [0, 1].
    pub fn progress(&self) -> f64 {
        let f = if self.spec.steps > 0 {
            self.agent.env_steps() as f64 / self.spec.steps as f64
        } else {
            self.agent.episodes() as f64 / self.spec.episodes as f64
        };
        f.min(1.0)
    }

    /// Mean return of the last 20 finished episodes.
    pub fn mean_return_last_20(&self) -> Option<f64> {
        if self.recent.is_empty() {
            None
        } else {
            Some(self.recent.iter().sum::<f64>() / self.recent.len() as f64)
        }
    }

    /// Wall-clock seconds of training so far (all sessions).
    pub fn wall_s(&self) -> f64 {
        self.wall_before + self.started.elapsed().as_secs_f64()
    }

    /// One update: collect, update, log the finished episodes and the
    /// update, and checkpoint every `checkpoint_every` updates (SAC: see the
    /// module docs for what one update is).
    pub fn step(&mut self) -> Result<()> {
        match self.agent {
            Agent::Sac(_) => return self.sac_step(),
            Agent::Planet(_) => return self.planet_step(),
            Agent::Ppo(_) => {}
        }
        let (Agent::Ppo(ppo), Some(envs)) = (&mut self.agent, self.envs.as_mut()) else {
            unreachable!("a PPO run has a vector env")
        };
        let rollout = ppo.collect(envs.as_mut())?;
        self.actions.extend_from_slice(&rollout.actions);
        let stats = ppo.update(&rollout, &mut NoHook)?;
        let update = ppo.updates();
        self.updates = update;
        let first = ppo.episodes() - rollout.episodes.len() as u64;
        for (k, ep) in rollout.episodes.iter().enumerate() {
            let row = EpisodeRow {
                episode: first + k as u64,
                env_step: ep.env_step,
                update,
                stage: ep.stage,
                ret: ep.ret,
                length: ep.length,
            };
            self.logs.episode(&row)?;
            push_recent(&mut self.recent, ep.ret);
        }
        let (steps, episodes) = (ppo.env_steps(), ppo.episodes());
        self.logs
            .update(update, steps, episodes, &metric_values(&stats))?;
        self.logs.flush()?;
        self.last = Some(stats);
        if update.is_multiple_of(self.spec.checkpoint_every) {
            self.checkpoint()?;
        }
        Ok(())
    }

    /// Ends a logged update of a SAC or PlaNet run: its `updates.csv` row
    /// (flushed with the episodes before it), the count, and the checkpoint
    /// every `checkpoint_every` updates.
    fn end_update(
        &mut self,
        update: u64,
        steps: u64,
        episodes: u64,
        metrics: &[f64],
    ) -> Result<()> {
        self.logs.update(update, steps, episodes, metrics)?;
        self.logs.flush()?;
        self.updates = update;
        if update.is_multiple_of(self.spec.checkpoint_every) {
            self.checkpoint()?;
        }
        Ok(())
    }

    /// Writes the checkpoint now.
    pub fn checkpoint(&mut self) -> Result<()> {
        self.logs.flush()?;
        let path = self.dir.join("checkpoint").join("state.safetensors");
        let extra = serde_json::json!({ "wall_s": self.wall_s(), "updates": self.updates });
        let width = match &self.agent {
            Agent::Ppo(p) => self.spec.n_envs() * p.net().action_kind().stored_dim(),
            Agent::Sac(s) => self.spec.n_envs() * s.stored_action_dim(),
            Agent::Planet(p) => p.agent.model().action_dim(),
        };
        let t = (
            "actions".to_string(),
            vec![self.actions.len() / width, width],
            self.actions.clone(),
        );
        match &self.agent {
            Agent::Ppo(p) => p.save(&path, &extra, &[t])?,
            Agent::Sac(s) => s.save(&path, &extra, &[t])?,
            Agent::Planet(p) => p.agent.save(&path, &extra, &[t])?,
        }
        Ok(())
    }

    /// Ends the run: final checkpoint and `run.json`.
    pub fn finish(mut self) -> Result<RunRecord> {
        self.checkpoint()?;
        let wall_s = self.wall_s();
        let mut last = self.last.take();
        if let Some(l) = last.as_mut() {
            l.layer_deltas.clear();
        }
        let json = |v: serde_json::Result<serde_json::Value>| v.unwrap_or_default();
        let mut extra = serde_json::Map::new();
        extra.insert("env".into(), self.spec.env.clone().into());
        extra.insert(
            "mean_return_last_20".into(),
            json(serde_json::to_value(self.mean_return_last_20())),
        );
        match &self.agent {
            Agent::Ppo(_) => {
                extra.insert("last_update".into(), json(serde_json::to_value(&last)));
            }
            Agent::Sac(_) => {
                let l = self.last_sac;
                let v = serde_json::json!({
                    "critic_loss": l.map(|l| l.critic_loss),
                    "actor_loss": l.map(|l| l.actor_loss),
                    "ent_coef_loss": l.and_then(|l| l.ent_coef_loss),
                    "entropy": l.map(|l| l.entropy),
                    "ent_coef": l.map(|l| l.ent_coef),
                });
                extra.insert("last_update".into(), v);
            }
            Agent::Planet(_) => {
                let l = self.last_planet;
                let v = serde_json::json!({
                    "observation_loss": l.map(|l| l.observation),
                    "reward_loss": l.map(|l| l.reward),
                    "kl_loss": l.map(|l| l.kl),
                    "grad_norm": l.map(|l| l.grad_norm),
                });
                extra.insert("last_update".into(), v);
            }
        }
        let r = RunRecord {
            method: self.spec.algo.clone(),
            seed: self.spec.seed,
            episodes: self.agent.episodes(),
            env_steps: self.agent.env_steps(),
            updates: self.updates,
            wall_s,
            steps_per_s: self.agent.env_steps() as f64 / wall_s.max(1e-9),
            change_points: self.envs_change_points(),
            counters: Default::default(),
            extra,
        };
        let text = serde_json::to_string_pretty(&r)
            .map_err(|e| ExperimentError::Invalid(e.to_string()))?;
        write_atomic(&self.dir.join("run.json"), text.as_bytes())?;
        Ok(r)
    }

    /// The run's true change points, from the id's schedule (no second
    /// environment, and no Python worker, is made for them).
    fn envs_change_points(&self) -> Vec<u64> {
        nsrl_envs::registry::schedule_of(&self.spec.env, &Default::default())
            .ok()
            .flatten()
            .map(|s| s.change_points)
            .unwrap_or_default()
    }
}

/// The per-update metrics of `nsrl train` (PPO: the same as `nsrl run`'s;
/// SAC: [`SAC_METRICS`]).
fn metric_names(spec: &TrainSpec) -> Vec<String> {
    let names: &[&str] = match spec.algo.as_str() {
        "sac" => &SAC_METRICS,
        "planet" => &PLANET_METRICS,
        _ => &METRICS,
    };
    names.iter().map(|m| m.to_string()).collect()
}

fn push_recent(q: &mut VecDeque<f64>, r: f64) {
    q.push_back(r);
    if q.len() > 20 {
        q.pop_front();
    }
}
