//! The runner: methods × seeds on all cores, one run folder each
//! ([`folder`]), resume, progress ([`progress`]).
//!
//! A run folder is `{env}__{method}__{seed}` inside the experiment's
//! folder. The runner makes the run's environment, builds the method from
//! the registry, and calls [`crate::method::Method::step`] until the
//! episode budget is spent, logging every finished episode (seen through
//! [`recorder::Recorder`]), every update and every declared change.
//!
//! **Resume.** A run with `run.json` is not redone. An unfinished run is
//! run again from its seed: runs are deterministic, so it regenerates
//! exactly the rows already logged. Those rows are checked against the
//! files (a mismatch is an error: the run would not be reproducible) and
//! kept as they are; only new rows are appended. Nothing logged is lost or
//! rewritten. (A checkpoint of the learner alone would not do: detectors
//! and adapters hold state too.)

pub mod folder;
pub mod progress;
pub mod recorder;
pub mod tensorboard;

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use nsrl_envs::vector::{SyncVectorEnv, VectorEnv};
use nsrl_envs::Env;
use serde::Serialize;

use crate::config::ExperimentConfig;
use crate::error::{ExperimentError, Result};
use crate::method::RunContext;
use crate::registry::{MethodSpec, Registry};
use folder::{read_run, write_atomic, DetectionRow, EpisodeRow, RunLogs, RunRecord, RunResult};
pub use progress::{NoProgress, Progress, RunProgress};
use recorder::Recorder;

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

/// The resolved configuration written to a run's `config.toml`.
#[derive(Serialize)]
struct ResolvedRun<'a> {
    method: String,
    seed: u64,
    experiment: &'a ExperimentConfig,
    resolved: toml::Value,
}

/// Makes the run's vector env (the experiment's overrides and noise) as
/// copies stepped one after the other in this thread. With several
/// sub-environments their schedules share one episode counter, so the
/// change points count the episodes of all of them, as the logs do. The
/// runner itself uses [`make_run_envs`] (bridged copies in parallel).
pub fn make_envs(cfg: &ExperimentConfig, n: usize, seed: u64) -> Result<SyncVectorEnv> {
    let env_err = |e: nsrl_envs::EnvError| ExperimentError::Invalid(format!("env: {e}"));
    let ov = run_overrides(cfg);
    let envs: Vec<Box<dyn Env>> = (0..n)
        .map(|i| nsrl_envs::registry::make_with(&cfg.env, seed.wrapping_add(i as u64), &ov))
        .collect::<std::result::Result<_, _>>()
        .map_err(env_err)?;
    let mut v = SyncVectorEnv::new(envs).map_err(env_err)?;
    v.share_schedule_if_scheduled().map_err(env_err)?;
    Ok(v)
}

/// The run's vector env as the runner steps it, and the true change points
/// of its environment. For a bridged id (a Gymnasium env in Python workers)
/// with several sub-environments the sub-environments step in parallel in
/// worker processes ([`nsrl_envs::gym::make_vector_with`]), with exactly
/// the observations, rewards, episode ends and stages of [`make_envs`]'s
/// sequential copies (the same overrides and noise, one shared episode
/// counter); a schedule counted in steps keeps the sequential copies.
/// Every other id (and one sub-environment) is [`make_envs`]'s.
pub fn make_run_envs(
    cfg: &ExperimentConfig,
    n: usize,
    seed: u64,
) -> Result<(Box<dyn VectorEnv>, Vec<u64>)> {
    if n > 1 {
        let env_err = |e: nsrl_envs::EnvError| ExperimentError::Invalid(format!("env: {e}"));
        let ov = run_overrides(cfg);
        let workers = std::thread::available_parallelism().map_or(1, |p| p.get());
        if let Some(v) = nsrl_envs::gym::make_vector_with(&cfg.env, n, n.min(workers), seed, &ov)
            .map_err(env_err)?
        {
            let cps = nsrl_envs::registry::schedule_of(&cfg.env, &ov)
                .map_err(env_err)?
                .map(|s| s.change_points)
                .unwrap_or_default();
            return Ok((Box::new(v), cps));
        }
    }
    let v = make_envs(cfg, n, seed)?;
    let cps = v.envs()[0].change_points();
    Ok((Box::new(v), cps))
}

/// The experiment's env overrides with its velocity noise.
fn run_overrides(cfg: &ExperimentConfig) -> nsrl_envs::registry::EnvOverrides {
    let mut ov = cfg.env_overrides.clone();
    if cfg.velocity_noise > 0.0 {
        ov.params
            .insert("velocity_noise_std".into(), cfg.velocity_noise);
    }
    ov
}

/// The true change points of the experiment's environment.
pub fn change_points(cfg: &ExperimentConfig) -> Result<Vec<u64>> {
    let envs = make_envs(cfg, 1, 0)?;
    Ok(envs.envs()[0].change_points())
}

/// The fields of an experiment that only say which runs exist (or how its
/// folder is named), not how any run runs.
const WHICH_RUNS: [&str; 5] = ["name", "seeds", "first_seed", "methods", "method"];

/// `t` without [`WHICH_RUNS`] (at its top, or under `experiment`).
fn strip_which_runs(t: &str) -> Option<toml::Table> {
    let mut v: toml::Table = toml::from_str(t).ok()?;
    let target = match v.get_mut("experiment") {
        Some(toml::Value::Table(e)) => e,
        _ => &mut v,
    };
    for k in WHICH_RUNS {
        target.remove(k);
    }
    Some(v)
}

/// Checks that a run folder's `config.toml` describes the run about to be
/// kept or resumed: everything but the experiment's name, seeds and method
/// list (which only say which other runs exist) must be equal; the run's
/// own method options are compared through its resolved settings.
fn same_run_config(path: &Path, new_text: &str) -> Result<()> {
    let old = std::fs::read_to_string(path).map_err(|e| ExperimentError::io(path, e))?;
    match (strip_which_runs(&old), strip_which_runs(new_text)) {
        (Some(a), Some(b)) if a == b => Ok(()),
        _ => Err(ExperimentError::Resume(format!(
            "{} was made with a different configuration than this experiment's; use another --out folder",
            path.display()
        ))),
    }
}

/// The text of a run's `config.toml`.
fn resolved_text(cfg: &ExperimentConfig, spec: MethodSpec<'_>, seed: u64) -> Result<String> {
    let def = spec.def;
    let resolved = ResolvedRun {
        method: spec.label(),
        seed,
        experiment: cfg,
        resolved: def.resolved(cfg, &cfg.options(def.options_key()))?,
    };
    toml::to_string(&resolved).map_err(|e| ExperimentError::Invalid(e.to_string()))
}

/// Checks, before anything is written, that `out` can take `cfg`'s runs: an
/// `experiment.toml` there describes the same experiment (up to which runs
/// exist), and every run folder already there was made by the same run.
pub fn check_folder(reg: &Registry, cfg: &ExperimentConfig, out: &Path) -> Result<()> {
    if out.exists() && !out.is_dir() {
        return Err(ExperimentError::Invalid(format!(
            "--out {} is a file, not a folder",
            out.display()
        )));
    }
    let exp = out.join("experiment.toml");
    if exp.exists() {
        let old = std::fs::read_to_string(&exp).map_err(|e| ExperimentError::io(&exp, e))?;
        let same = match (strip_which_runs(&old), strip_which_runs(&cfg.to_toml()?)) {
            (Some(a), Some(b)) => a == b,
            _ => false,
        };
        if !same {
            return Err(ExperimentError::Resume(format!(
                "{} holds a different experiment; use another --out folder (or --resume {} to finish that one)",
                out.display(),
                out.display()
            )));
        }
    }
    for spec in reg.specs(cfg)? {
        for seed in cfg.seed_list() {
            let p = out
                .join(run_dir_name(&cfg.env, &spec.label(), seed))
                .join("config.toml");
            if p.exists() {
                same_run_config(&p, &resolved_text(cfg, spec, seed)?)?;
            }
        }
    }
    Ok(())
}

/// Runs (or resumes) one method with one seed in `dir`; returns its result.
pub fn run_one(
    cfg: &ExperimentConfig,
    spec: MethodSpec<'_>,
    seed: u64,
    dir: &Path,
    progress: &dyn RunProgress,
) -> Result<RunResult> {
    let def = spec.def;
    let label = spec.label();
    let options = cfg.options(def.options_key());
    std::fs::create_dir_all(dir).map_err(|e| ExperimentError::io(dir, e))?;
    let text = resolved_text(cfg, spec, seed)?;
    let cfg_path = dir.join("config.toml");
    if cfg_path.exists() {
        same_run_config(&cfg_path, &text)?;
    }
    if dir.join("run.json").exists() {
        let r = read_run(dir)?;
        progress.update(r.record.episodes, r.record.steps_per_s);
        progress.finish("done (kept)");
        return Ok(r);
    }
    let t0 = Instant::now();
    let (mut envs, cps) = make_run_envs(cfg, def.num_envs(cfg, &options)?, seed)?;
    write_atomic(&cfg_path, text.as_bytes())?;
    let ctx = RunContext {
        config: cfg,
        options: &options,
        label: &label,
        oracle: spec.oracle,
        seed,
        change_points: &cps,
        obs_space: &envs.single_observation_space().clone(),
        act_space: &envs.single_action_space().clone(),
        dir,
    };
    let mut method = def.build(&ctx)?;
    let mut logs = RunLogs::open(dir, &method.metric_names())?;
    let mut rec = Recorder::new(&mut *envs);
    let (mut episodes, mut updates) = (0u64, 0u64);
    let (mut returns, mut detections) = (Vec::new(), Vec::new());
    while episodes < cfg.episodes {
        let before = rec.env_steps();
        let report = method.step(&mut rec)?;
        if rec.env_steps() == before {
            return Err(ExperimentError::Invalid(format!(
                "method {label}: a step took no environment step; the run cannot end"
            )));
        }
        updates = report.updates;
        for f in rec.drain() {
            if episodes < cfg.episodes {
                let row = EpisodeRow {
                    episode: episodes,
                    env_step: f.env_step,
                    update: updates,
                    stage: f.end.stage,
                    ret: f.end.ret,
                    length: f.end.length,
                };
                logs.episode(&row)?;
                returns.push(f.end.ret);
                episodes += 1;
            }
        }
        let env_step = rec.env_steps();
        if let Some(m) = &report.metrics {
            logs.update(updates, env_step, episodes, m)?;
        }
        if let Some(d) = report.detection {
            logs.detection(&DetectionRow {
                update: updates,
                episode: episodes,
                env_step,
                p_value: d.p_value,
                score: d.score,
                extent: d.extent,
            })?;
            detections.push(episodes);
        }
        progress.update(
            episodes,
            env_step as f64 / t0.elapsed().as_secs_f64().max(1e-9),
        );
    }
    logs.flush()?;
    let env_steps = rec.env_steps();
    let wall_s = t0.elapsed().as_secs_f64();
    let record = RunRecord {
        method: label,
        seed,
        episodes: cfg.episodes,
        env_steps,
        updates,
        wall_s,
        steps_per_s: env_steps as f64 / wall_s.max(1e-9),
        change_points: cps,
        counters: method.counters(),
        extra: Default::default(),
    };
    let json = serde_json::to_string_pretty(&record)
        .map_err(|e| ExperimentError::Invalid(e.to_string()))?;
    write_atomic(&dir.join("run.json"), json.as_bytes())?;
    progress.finish(&format!(
        "{:.0} steps/s, {:.0} s",
        record.steps_per_s, wall_s
    ));
    Ok(RunResult {
        record,
        returns,
        detections,
    })
}

/// Warns, once per experiment, of each `[env_overrides.params]` value that a
/// stage of the schedule replaces: such a value is not a stationary setting
/// (`wind_power = 5` on `lunarlander-ns` lasts until its stage sets 10).
fn warn_replaced_params(cfg: &ExperimentConfig) -> Result<()> {
    for r in nsrl_envs::registry::replaced_params(&cfg.env, &cfg.env_overrides)? {
        tracing::warn!(
            "env_overrides.params.{k} holds only for the first {at} {unit}: stage {stage} of {env}'s schedule sets {k} again there; for a fixed {k}, give a schedule (or a stationary id) without it",
            k = r.param,
            unit = r.unit,
            at = r.at,
            stage = r.stage,
            env = cfg.env
        );
    }
    Ok(())
}

/// Runs every method × seed of `cfg` into `out` with `jobs` threads.
/// Returns the results in (method, seed) order.
pub fn run_all<'r>(
    reg: &'r Registry,
    cfg: &ExperimentConfig,
    out: &Path,
    jobs: usize,
    progress: &dyn Progress,
) -> Result<Vec<(MethodSpec<'r>, Vec<RunResult>)>> {
    let specs = reg.specs(cfg)?;
    let seeds = cfg.seed_list();
    warn_replaced_params(cfg)?;
    let plan: Vec<(usize, usize)> = (0..specs.len())
        .flat_map(|m| (0..seeds.len()).map(move |s| (m, s)))
        .collect();
    progress.experiment(&cfg.name, plan.len());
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
                let spec = specs[m];
                let seed = seeds[s];
                let bar = progress.run(&spec.label(), seed, cfg.episodes);
                let dir = out.join(run_dir_name(&cfg.env, &spec.label(), seed));
                match run_one(cfg, spec, seed, &dir, bar.as_ref()) {
                    Ok(r) => {
                        if let Ok(mut v) = results.lock() {
                            v[i] = Some(r);
                        }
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
                        bar.fail();
                    }
                }
            });
        }
    });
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
        let cfg = crate::presets::base("t", "cartpole-ns", &["ppo"]);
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
