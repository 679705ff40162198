//! Running methods × seeds: one learner per thread, a run folder each,
//! progress bars, and resuming.
//!
//! A run folder `{env}__{method}__{seed}` holds:
//!
//! * `config.toml`: the resolved configuration (experiment, method, seed,
//!   the PPO hyperparameters actually used);
//! * `episodes.csv`: `episode,return,length,stage,env_step,update`, one row
//!   per finished episode, appended as the run goes;
//! * `detections.csv`: `update,episode,env_step,p_value,score,extent`, one
//!   row per declared change (`episode` = episodes finished when declared);
//! * `updates.csv`: `update,episodes,env_step,d_c,grad_norm` per update;
//! * `run.json`: written last (atomically), marks the run finished and holds
//!   its wall time, steps per second and adapter counters.
//!
//! **Resume.** A run with `run.json` is not redone. An unfinished run is run
//! again from its seed: runs are deterministic, so it regenerates exactly
//! the episodes already logged. Those rows are checked against the file
//! (a mismatch is an error: the run would not be reproducible) and kept as
//! they are; only new rows are appended. Nothing logged is lost or rewritten.
//! (A checkpoint of the learner alone would not do: detectors and adapters
//! hold state too.)

use std::collections::VecDeque;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use nsrl_agents::ppo::{LrHorizon, Ppo};
use nsrl_agents::rollout::Rollout;
use nsrl_envs::vector::{SyncVectorEnv, VectorEnv};
use nsrl_envs::Env;
use serde::{Deserialize, Serialize};

use super::config::ExperimentConfig;
use super::episodes::EpisodeSplitter;
use super::methods::{self, AdapterCounters, ChangeContext, Evidence, MethodSpec};
use super::ExperimentError;

/// A finished run's record (`run.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Method name.
    pub method: String,
    /// Seed.
    pub seed: u64,
    /// Episodes run.
    pub episodes: u64,
    /// Env steps taken.
    pub env_steps: u64,
    /// Updates done.
    pub updates: u64,
    /// Wall time of the run, seconds (of the last, completing attempt).
    pub wall_s: f64,
    /// Env steps per second (learning included).
    pub steps_per_s: f64,
    /// True change points of the run's environment.
    pub change_points: Vec<u64>,
    /// DARL solver outcomes / GEM projections / changes acted on.
    pub adapter: AdapterCountersRecord,
}

/// Serialisable copy of [`AdapterCounters`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AdapterCountersRecord {
    /// DARL: full problem solved.
    pub full: u64,
    /// DARL: norm constraints dropped.
    pub norm_dropped: u64,
    /// DARL: fell back to g.
    pub fallback: u64,
    /// GEM: projections.
    pub projected: u64,
    /// Changes acted on.
    pub changes: u64,
}

impl From<AdapterCounters> for AdapterCountersRecord {
    fn from(c: AdapterCounters) -> Self {
        Self {
            full: c.full,
            norm_dropped: c.norm_dropped,
            fallback: c.fallback,
            projected: c.projected,
            changes: c.changes,
        }
    }
}

/// One logged episode, as read back from `episodes.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRow {
    /// Episode index.
    pub episode: u64,
    /// Return.
    pub ret: f64,
    /// Length.
    pub length: u64,
    /// Stage.
    pub stage: usize,
}

/// A run's results, read back from its folder.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The record.
    pub record: RunRecord,
    /// Returns per episode.
    pub returns: Vec<f64>,
    /// Detected episodes.
    pub detections: Vec<u64>,
}

/// The folder name of a run.
pub fn run_dir_name(env: &str, method: &str, seed: u64) -> String {
    let env: String = env
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{env}__{method}__{seed}")
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> ExperimentError + '_ {
    move |e| ExperimentError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Writes `text` to `path` atomically (temp file + rename).
pub fn write_atomic(path: &Path, text: &str) -> Result<(), ExperimentError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))?;
    Ok(())
}

/// An append-only CSV log that first checks regenerated rows against the
/// rows already in the file (see the module docs on resuming).
struct ReplayLog {
    path: PathBuf,
    existing: Vec<String>,
    pos: usize,
    file: File,
}

impl ReplayLog {
    fn open(path: &Path, header: &str) -> Result<Self, ExperimentError> {
        let mut existing = Vec::new();
        if path.exists() {
            let f = File::open(path).map_err(io(path))?;
            let mut lines = BufReader::new(f).lines();
            let first = lines.next().transpose().map_err(io(path))?;
            if first.as_deref() != Some(header) {
                return Err(ExperimentError::Resume(format!(
                    "{} does not start with the header `{header}`",
                    path.display()
                )));
            }
            for l in lines {
                let l = l.map_err(io(path))?;
                if !l.is_empty() {
                    existing.push(l);
                }
            }
            // A torn last line (killed mid-write) is dropped from the file.
            let text = std::fs::read_to_string(path).map_err(io(path))?;
            if !text.ends_with('\n') {
                existing.pop();
                let mut keep = String::from(header);
                keep.push('\n');
                for l in &existing {
                    keep.push_str(l);
                    keep.push('\n');
                }
                std::fs::write(path, keep).map_err(io(path))?;
            }
        } else {
            std::fs::write(path, format!("{header}\n")).map_err(io(path))?;
        }
        let file = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(io(path))?;
        Ok(Self {
            path: path.to_path_buf(),
            existing,
            pos: 0,
            file,
        })
    }

    fn row(&mut self, line: String) -> Result<(), ExperimentError> {
        if self.pos < self.existing.len() {
            if self.existing[self.pos] != line {
                return Err(ExperimentError::Resume(format!(
                    "{} line {}: logged `{}` but the rerun gives `{line}`; the run is not reproducible, start it afresh",
                    self.path.display(),
                    self.pos + 2,
                    self.existing[self.pos]
                )));
            }
        } else {
            writeln!(self.file, "{line}").map_err(io(&self.path))?;
        }
        self.pos += 1;
        Ok(())
    }

    fn flush(&mut self) -> Result<(), ExperimentError> {
        self.file.flush().map_err(io(&self.path))
    }
}

fn opt(x: Option<f64>) -> String {
    x.map(|v| format!("{v}")).unwrap_or_default()
}

/// The resolved configuration written to a run's `config.toml`.
#[derive(Serialize)]
struct ResolvedRun<'a> {
    method: String,
    seed: u64,
    experiment: &'a ExperimentConfig,
    ppo_resolved: nsrl_agents::ppo::PpoConfig,
}

/// Makes the run's vector env (the experiment's overrides and noise). With
/// several sub-environments their schedules share one episode counter, so
/// the change points count the episodes of all of them, as the logs do.
pub fn make_envs(
    cfg: &ExperimentConfig,
    n: usize,
    seed: u64,
) -> Result<SyncVectorEnv, ExperimentError> {
    let mut ov = cfg.env_overrides.clone();
    if cfg.velocity_noise > 0.0 {
        ov.params
            .insert("velocity_noise_std".into(), cfg.velocity_noise);
    }
    let envs: Vec<Box<dyn Env>> = (0..n)
        .map(|i| nsrl_envs::registry::make_with(&cfg.env, seed.wrapping_add(i as u64), &ov))
        .collect::<Result<_, _>>()
        .map_err(|e| ExperimentError::Invalid(format!("env: {e}")))?;
    let mut v =
        SyncVectorEnv::new(envs).map_err(|e| ExperimentError::Invalid(format!("env: {e}")))?;
    v.share_schedule_if_scheduled()
        .map_err(|e| ExperimentError::Invalid(format!("env: {e}")))?;
    Ok(v)
}

/// The true change points of the experiment's environment.
pub fn change_points(cfg: &ExperimentConfig) -> Result<Vec<u64>, ExperimentError> {
    let envs = make_envs(cfg, 1, 0)?;
    Ok(envs.envs()[0].change_points())
}

/// Checks that a run folder's `config.toml` describes the run about to be
/// kept or resumed: everything but the experiment's name, seed count and
/// method list (which only say which other runs exist) must be equal.
fn same_run_config(path: &Path, new_text: &str) -> Result<(), ExperimentError> {
    let old = std::fs::read_to_string(path).map_err(io(path))?;
    let strip = |t: &str| -> Option<toml::Table> {
        let mut v: toml::Table = toml::from_str(t).ok()?;
        if let Some(toml::Value::Table(e)) = v.get_mut("experiment") {
            for k in ["name", "seeds", "methods"] {
                e.remove(k);
            }
        }
        Some(v)
    };
    match (strip(&old), strip(new_text)) {
        (Some(a), Some(b)) if a == b => Ok(()),
        _ => Err(ExperimentError::Resume(format!(
            "{} was made with a different configuration than this experiment's; use another --out folder",
            path.display()
        ))),
    }
}

/// Runs (or resumes) one method with one seed in `dir`; returns its result.
pub fn run_one(
    cfg: &ExperimentConfig,
    spec: &MethodSpec,
    seed: u64,
    dir: &Path,
    bar: &ProgressBar,
) -> Result<RunResult, ExperimentError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let ppo_cfg = cfg.ppo.resolve()?;
    let resolved = ResolvedRun {
        method: spec.label(),
        seed,
        experiment: cfg,
        ppo_resolved: ppo_cfg.clone(),
    };
    let text = toml::to_string(&resolved).map_err(|e| ExperimentError::Invalid(e.to_string()))?;
    let cfg_path = dir.join("config.toml");
    if cfg_path.exists() {
        same_run_config(&cfg_path, &text)?;
    }
    if dir.join("run.json").exists() {
        let r = read_run(dir)?;
        bar.set_position(r.record.episodes);
        bar.finish_with_message("done (kept)");
        return Ok(r);
    }
    let t0 = Instant::now();
    let mut envs = make_envs(cfg, ppo_cfg.n_envs, seed)?;
    let cps = envs.envs()[0].change_points();
    write_atomic(&cfg_path, &text)?;

    let mut ppo = Ppo::new(
        ppo_cfg,
        envs.single_observation_space(),
        envs.single_action_space(),
        seed,
    )
    .map_err(|e| ExperimentError::Invalid(format!("learner: {e}")))?;
    ppo.set_lr_horizon(LrHorizon::Episodes(cfg.episodes));
    let act_space = envs.single_action_space().clone();
    let obs_space = envs.single_observation_space().clone();
    let mut detector = methods::build_detector(spec, cfg, &cps, &obs_space, &act_space, seed)?;
    let mut adapter = methods::build_adapter(spec, cfg, &ppo, seed)?;

    let mut ep_log = ReplayLog::open(
        &dir.join("episodes.csv"),
        "episode,return,length,stage,env_step,update",
    )?;
    let mut det_log = ReplayLog::open(
        &dir.join("detections.csv"),
        "update,episode,env_step,p_value,score,extent",
    )?;
    let mut upd_log = ReplayLog::open(
        &dir.join("updates.csv"),
        "update,episodes,env_step,d_c,grad_norm",
    )?;

    let mut splitter = EpisodeSplitter::default();
    let mut recent: VecDeque<Vec<f64>> = VecDeque::new();
    let recent_cap = cfg.darl.memory_states.max(cfg.gem.memory_size) * 4;
    let mut previous: Option<Rollout> = None;
    let mut returns = Vec::new();
    let mut detections = Vec::new();
    let learner = |e: nsrl_agents::AgentError| ExperimentError::Invalid(format!("learner: {e}"));
    while splitter.episodes() < cfg.episodes {
        let rollout = ppo.collect(&mut envs).map_err(learner)?;
        adapter.before_update(&ppo, &rollout)?;
        let stats = ppo.update(&rollout, adapter.as_mut()).map_err(learner)?;
        let update = ppo.updates();
        let mut eps = splitter.split(&rollout);
        eps.retain(|e| e.index < cfg.episodes);
        for e in &eps {
            ep_log.row(format!(
                "{},{},{},{},{},{}",
                e.index, e.ret, e.length, e.stage, e.env_step, update
            ))?;
            returns.push(e.ret);
            for s in &e.states {
                recent.push_back(s.clone());
            }
        }
        while recent.len() > recent_cap {
            recent.pop_front();
        }
        let d_c = stats.policy_change();
        let episodes_done = splitter.episodes().min(cfg.episodes);
        upd_log.row(format!(
            "{update},{episodes_done},{},{d_c},{}",
            ppo.env_steps(),
            stats.grad_norm
        ))?;
        let ev = Evidence {
            update,
            episodes_done,
            env_step: ppo.env_steps(),
            d_c,
            new_episodes: &eps,
        };
        if let Some(d) = detector.observe(&ev)? {
            det_log.row(format!(
                "{update},{episodes_done},{},{},{},{}",
                ppo.env_steps(),
                opt(d.p_value),
                opt(d.score),
                opt(d.extent)
            ))?;
            detections.push(episodes_done);
            let states: Vec<Vec<f64>> = recent.iter().cloned().collect();
            let ctx = ChangeContext {
                recent_states: &states,
                previous_rollout: previous.as_ref(),
            };
            adapter.on_change(&mut ppo, &ctx)?;
        }
        previous = Some(rollout);
        bar.set_position(episodes_done);
        let el = t0.elapsed().as_secs_f64().max(1e-9);
        bar.set_message(format!("{:.0} steps/s", ppo.env_steps() as f64 / el));
    }
    ep_log.flush()?;
    det_log.flush()?;
    upd_log.flush()?;
    let wall_s = t0.elapsed().as_secs_f64();
    let record = RunRecord {
        method: spec.label(),
        seed,
        episodes: cfg.episodes,
        env_steps: ppo.env_steps(),
        updates: ppo.updates(),
        wall_s,
        steps_per_s: ppo.env_steps() as f64 / wall_s.max(1e-9),
        change_points: cps,
        adapter: adapter.counters().into(),
    };
    let text = serde_json::to_string_pretty(&record)
        .map_err(|e| ExperimentError::Invalid(e.to_string()))?;
    write_atomic(&dir.join("run.json"), &text)?;
    bar.finish_with_message(format!(
        "{:.0} steps/s, {:.0} s",
        record.steps_per_s, wall_s
    ));
    Ok(RunResult {
        record,
        returns,
        detections,
    })
}

/// Reads a finished run's folder.
pub fn read_run(dir: &Path) -> Result<RunResult, ExperimentError> {
    let p = dir.join("run.json");
    let text = std::fs::read_to_string(&p).map_err(io(&p))?;
    let record: RunRecord = serde_json::from_str(&text)
        .map_err(|e| ExperimentError::Resume(format!("{}: {e}", p.display())))?;
    let bad = |p: &Path, e: String| ExperimentError::Resume(format!("{}: {e}", p.display()));
    let p = dir.join("episodes.csv");
    let mut rdr = csv::Reader::from_path(&p).map_err(|e| bad(&p, e.to_string()))?;
    let mut returns = Vec::new();
    for r in rdr.records() {
        let r = r.map_err(|e| bad(&p, e.to_string()))?;
        let v: f64 = r
            .get(1)
            .unwrap_or("")
            .parse()
            .map_err(|_| bad(&p, "bad return".into()))?;
        returns.push(v);
    }
    let p = dir.join("detections.csv");
    let mut rdr = csv::Reader::from_path(&p).map_err(|e| bad(&p, e.to_string()))?;
    let mut detections = Vec::new();
    for r in rdr.records() {
        let r = r.map_err(|e| bad(&p, e.to_string()))?;
        let v: u64 = r
            .get(1)
            .unwrap_or("")
            .parse()
            .map_err(|_| bad(&p, "bad episode".into()))?;
        detections.push(v);
    }
    Ok(RunResult {
        record,
        returns,
        detections,
    })
}

/// Runs every method × seed of `cfg` into `out` with `jobs` threads.
/// Returns the results in (method, seed) order.
pub fn run_all(
    cfg: &ExperimentConfig,
    out: &Path,
    jobs: usize,
    show_progress: bool,
) -> Result<Vec<(MethodSpec, Vec<RunResult>)>, ExperimentError> {
    let specs = cfg.method_specs()?;
    let seeds = cfg.seed_list();
    let plan: Vec<(usize, usize)> = (0..specs.len())
        .flat_map(|m| (0..seeds.len()).map(move |s| (m, s)))
        .collect();
    let multi = MultiProgress::new();
    if !show_progress {
        multi.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let style = ProgressStyle::with_template("{prefix:>28} [{bar:30}] {pos:>5}/{len} ep  {msg}")
        .map_err(|e| ExperimentError::Invalid(e.to_string()))?
        .progress_chars("=> ");
    let total = multi.add(ProgressBar::new(plan.len() as u64));
    total.set_style(
        ProgressStyle::with_template("{prefix:>28} [{bar:30}] {pos}/{len} runs  {elapsed_precise}")
            .map_err(|e| ExperimentError::Invalid(e.to_string()))?
            .progress_chars("#> "),
    );
    total.set_prefix(cfg.name.clone());
    let results: Mutex<Vec<Option<RunResult>>> = Mutex::new(vec![None; plan.len()]);
    let first_err: Mutex<Option<ExperimentError>> = Mutex::new(None);
    let next = AtomicUsize::new(0);
    let jobs = jobs.clamp(1, plan.len().max(1));
    std::thread::scope(|sc| {
        for _ in 0..jobs {
            sc.spawn(|| loop {
                if first_err.lock().map(|e| e.is_some()).unwrap_or(true) {
                    return;
                }
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= plan.len() {
                    return;
                }
                let (m, s) = plan[i];
                let spec = &specs[m];
                let seed = seeds[s];
                let bar = multi.add(ProgressBar::new(cfg.episodes));
                bar.set_style(style.clone());
                bar.set_prefix(format!("{} s{seed}", spec.label()));
                let dir = out.join(run_dir_name(&cfg.env, &spec.label(), seed));
                match run_one(cfg, spec, seed, &dir, &bar) {
                    Ok(r) => {
                        if let Ok(mut v) = results.lock() {
                            v[i] = Some(r);
                        }
                        total.inc(1);
                    }
                    Err(e) => {
                        if let Ok(mut fe) = first_err.lock() {
                            if fe.is_none() {
                                *fe = Some(ExperimentError::Run {
                                    run: format!("{} seed {seed}", spec.label()),
                                    message: e.to_string(),
                                });
                            }
                        }
                        bar.abandon_with_message("failed");
                    }
                }
            });
        }
    });
    total.finish();
    if let Some(e) = first_err.into_inner().ok().flatten() {
        return Err(e);
    }
    let mut flat = results.into_inner().unwrap_or_default().into_iter();
    Ok(specs
        .into_iter()
        .map(|spec| {
            let rs: Vec<RunResult> = (0..seeds.len())
                .filter_map(|_| flat.next().flatten())
                .collect();
            (spec, rs)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nsrl_envs::Action;

    #[test]
    fn several_sub_envs_count_the_change_points_together() {
        // cartpole-ns changes at episodes 500 and 1000 (Table 3.1). With 4
        // sub-environments the 500 episodes started first (4 by the reset,
        // 496 autoresets) run under stage 0; each sub-env counting its own
        // episodes would keep stage 0 until episode 2000.
        let cfg = crate::experiment::presets::base("t", "cartpole-ns", &["ppo"]);
        let mut v = make_envs(&cfg, 4, 0).unwrap();
        v.reset(Some(0)).unwrap();
        let mut stages = vec![];
        while stages.len() < 600 {
            let s = v.step(&vec![Action::Discrete(0); 4]).unwrap();
            stages.extend(s.episode.iter().flatten().map(|e| e.stage));
        }
        // Episodes finish in a different order than they start, but only by
        // a few places: exactly 500 episodes ran under stage 0 all the same.
        assert_eq!(stages.iter().filter(|&&s| s == 0).count(), 500);
        assert_eq!(v.stages(), vec![1; 4]);
    }
}
