//! Experiments: methods × seeds of an [`ExperimentConfig`] run into one
//! folder, then scored into `summary.json` and a report.
//!
//! An experiment folder holds `experiment.toml` (the resolved experiment,
//! used by `--resume` and `nsrl report`), one folder per run (see
//! [`crate::run`]), `summary.json` ([`nsrl_eval::summary::Summary`]),
//! `report.md`, `rewards.png` and `detections.png`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nsrl_eval::summary::{summarize_method, RunOutcome, Summary};

use crate::backend::{self, Backend};
use crate::config::ExperimentConfig;
use crate::error::{ExperimentError, Result};
use crate::registry::{MethodSpec, Registry};
use crate::run::folder::{read_run, write_atomic, FolderLock, RunResult};
use crate::run::{self, Progress};

/// The true change points that a run of `cfg` reaches (those before the
/// episode budget). One past the budget is an error unless `cfg.budget_cut`
/// says the budget was cut on purpose (`nsrl run --episodes` on a preset):
/// those changes are then not scored, and the report says so.
pub fn reached_change_points(cfg: &ExperimentConfig) -> Result<Vec<u64>> {
    let cps = run::change_points(cfg)?;
    let past: Vec<u64> = cps.iter().copied().filter(|&c| c >= cfg.episodes).collect();
    if !past.is_empty() && !cfg.budget_cut {
        return Err(ExperimentError::field(
            "episodes",
            cfg.episodes,
            &format!(
                "more than the last change point of `{}` ({}; change points {cps:?}), or move the changes inside the budget",
                cfg.env,
                past.last().copied().unwrap_or(0)
            ),
        ));
    }
    Ok(cps.into_iter().filter(|&c| c < cfg.episodes).collect())
}

/// Checks everything about running `cfg` into `out` without writing
/// anything: the experiment and its methods' options, its change points
/// against the budget, and what `out` already holds. Returns the change
/// points that will be scored.
pub fn check_experiment(reg: &Registry, cfg: &ExperimentConfig, out: &Path) -> Result<Vec<u64>> {
    check_experiment_on(reg, cfg, out, Backend::Local)
}

/// [`check_experiment`] for a run by `backend`: `out` must also be free or
/// owned by it ([`backend::check_owner`]).
pub fn check_experiment_on(
    reg: &Registry,
    cfg: &ExperimentConfig,
    out: &Path,
    backend: Backend,
) -> Result<Vec<u64>> {
    reg.check(cfg)?;
    let cps = reached_change_points(cfg)?;
    backend::check_owner(out, backend)?;
    run::check_folder(reg, cfg, out)?;
    Ok(cps)
}

/// Reads and checks the experiment of a folder made by `nsrl run` (its
/// `experiment.toml`).
pub fn load_experiment(reg: &Registry, dir: &Path) -> Result<ExperimentConfig> {
    let p = dir.join("experiment.toml");
    let text = std::fs::read_to_string(&p).map_err(|e| ExperimentError::Io {
        path: p.display().to_string(),
        message: format!("{e} (is this an experiment folder made by `nsrl run`?)"),
    })?;
    let named = |e: ExperimentError| ExperimentError::Invalid(format!("{}: {e}", p.display()));
    let cfg = ExperimentConfig::from_toml(&text).map_err(named)?;
    reg.check(&cfg).map_err(named)?;
    Ok(cfg)
}

/// Runs (or resumes) one experiment into `out` and writes its summary and
/// report. Finished runs already in `out` are kept. Everything is checked
/// before anything is written into `out` (which is locked for the call:
/// a second writer is refused).
pub fn run_experiment(
    reg: &Registry,
    cfg: &ExperimentConfig,
    out: &Path,
    jobs: usize,
    progress: &dyn Progress,
) -> Result<Summary> {
    reg.check(cfg)?;
    let t0 = Instant::now();
    let _lock = FolderLock::acquire(out)?;
    let cps = check_experiment(reg, cfg, out)?;
    backend::claim(out, Backend::Local)?;
    write_atomic(&out.join("experiment.toml"), cfg.to_toml()?.as_bytes())?;
    let results = run::run_all(reg, cfg, out, jobs, progress)?;
    let s = summarize(reg, cfg, &results, &cps, t0.elapsed().as_secs_f64());
    write_summary(out, &s)?;
    Ok(s)
}

/// Rebuilds the summary and report of an experiment folder from its
/// finished runs.
pub fn rebuild_report(reg: &Registry, dir: &Path) -> Result<Summary> {
    let cfg = load_experiment(reg, dir)?;
    let cps = reached_change_points(&cfg)?;
    let _lock = FolderLock::acquire(dir)?;
    let mut results = Vec::new();
    for spec in reg.specs(&cfg)? {
        let mut runs = Vec::new();
        for seed in cfg.seed_list() {
            let d = dir.join(run::run_dir_name(&cfg.env, &spec.label(), seed));
            if d.join("run.json").exists() {
                runs.push(read_run(&d)?);
            }
        }
        results.push((spec, runs));
    }
    if results.iter().all(|(_, r)| r.is_empty()) {
        return Err(ExperimentError::Resume(format!(
            "{} holds no finished runs yet (finish them with nsrl run --resume {})",
            dir.display(),
            dir.display()
        )));
    }
    let wall_s = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("wall_s").and_then(|w| w.as_f64()))
        .or_else(|| backend::since_first_submission(dir))
        .unwrap_or(f64::NAN);
    let s = summarize(reg, &cfg, &results, &cps, wall_s);
    write_summary(dir, &s)?;
    Ok(s)
}

/// Scores every method's runs and builds the summary.
pub fn summarize(
    reg: &Registry,
    cfg: &ExperimentConfig,
    results: &[(MethodSpec<'_>, Vec<RunResult>)],
    change_points: &[u64],
    wall_s: f64,
) -> Summary {
    let mut methods: Vec<_> = results
        .iter()
        .map(|(spec, runs)| {
            let label = spec.label();
            let outcomes: Vec<RunOutcome> = runs
                .iter()
                .map(|r| RunOutcome {
                    seed: r.record.seed,
                    returns: r.returns.clone(),
                    detections: r.detections.clone(),
                    steps_per_s: r.record.steps_per_s,
                    wall_s: r.record.wall_s,
                })
                .collect();
            let t = spec.def.thesis(cfg, &label);
            summarize_method(
                &label,
                spec.oracle,
                &outcomes,
                change_points,
                cfg.tolerance,
                (t.f1, t.detected),
            )
        })
        .collect();
    nsrl_eval::summary::set_time_vs_ppo(&mut methods);
    Summary {
        name: cfg.name.clone(),
        env: cfg.env.clone(),
        episodes: cfg.episodes,
        change_points: change_points.to_vec(),
        tolerance: cfg.tolerance,
        wall_s,
        methods,
        notes: notes(reg, cfg),
    }
}

/// The report's notes: the budget, the learner, each method's own.
fn notes(reg: &Registry, cfg: &ExperimentConfig) -> Vec<String> {
    let thesis = crate::thesis::table3_budget(&cfg.env)
        .map(|b| format!(" (thesis: {b} episodes, 10 seeds)"))
        .unwrap_or_default();
    let mut n = vec![format!(
        "Budget: {} episodes per run, {} seed(s){thesis}; PPO preset `{}`.",
        cfg.episodes, cfg.seeds, cfg.ppo.preset
    )];
    if cfg.budget_cut {
        if let Ok(all) = run::change_points(cfg) {
            let cut: Vec<u64> = all.into_iter().filter(|&c| c >= cfg.episodes).collect();
            if !cut.is_empty() {
                n.push(format!(
                    "The budget was cut to {} episodes, below the schedule: the change points {cut:?} were not reached and are not scored.",
                    cfg.episodes
                ));
            }
        }
    }
    if cfg.velocity_noise > 0.0 {
        n.push(format!(
            "Gaussian noise sigma = {} on the velocities after each step.",
            cfg.velocity_noise
        ));
    }
    n.extend(reg.notes(cfg));
    n.push("Detections are in episodes finished when the change was declared (decisions are made once per update).".into());
    n.push("`gem` runs with the true change points, as the thesis runs it; `-oracle` methods bypass their detector.".into());
    n
}

/// Writes `summary.json` (atomically) and the report into `dir`; returns the
/// report's path.
pub fn write_summary(dir: &Path, s: &Summary) -> Result<PathBuf> {
    // serde_json writes NaN as null.
    let text =
        serde_json::to_string_pretty(s).map_err(|e| ExperimentError::Invalid(e.to_string()))?;
    write_atomic(&dir.join("summary.json"), text.as_bytes())?;
    nsrl_eval::report::write_report(dir, s)
        .map_err(|e| ExperimentError::Invalid(format!("report: {e}")))
}
