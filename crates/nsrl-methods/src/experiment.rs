//! Experiments: the TOML schema ([`config`]), the built-in presets
//! ([`presets`]), the methods ([`methods`]: learner + detector + adapter),
//! the runner ([`runner`]: methods × seeds on all cores, run folders,
//! resume) and scoring with the report ([`summary`]).
//!
//! An experiment folder holds `experiment.toml` (the resolved experiment,
//! used by `--resume` and `nsrl report`), one folder per run (see
//! [`runner`]), `summary.json`, `report.md`, `rewards.png` and
//! `detections.png`.
//!
//! ```no_run
//! use nsrl::experiment::{presets, run_experiment};
//! let mut cfg = presets::preset("chapter3-cartpole").unwrap().experiments.remove(0);
//! cfg.seeds = 1;
//! cfg.episodes = 100;
//! let s = run_experiment(&cfg, std::path::Path::new("runs/demo"), 2, false).unwrap();
//! println!("{}", s.methods[0].f1.mean);
//! ```

use std::path::Path;
use std::time::Instant;

pub mod config;
pub mod episodes;
pub mod methods;
pub mod presets;
pub mod runner;
#[cfg(test)]
mod study;
pub mod summary;

pub use config::ExperimentConfig;
pub use summary::Summary;

/// Errors of experiments; each names its cause (and the allowed values).
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A config field out of range.
    #[error("experiment field '{field}' = {value} is invalid; allowed: {allowed}")]
    Config {
        /// Dotted field name.
        field: String,
        /// Value given.
        value: String,
        /// Allowed values.
        allowed: String,
    },
    /// A TOML parse error (unknown or misspelt fields included).
    #[error("experiment file: {0}")]
    Parse(String),
    /// An unknown method name.
    #[error("unknown method '{name}'; known methods: {known}")]
    UnknownMethod {
        /// Name given.
        name: String,
        /// Known names.
        known: String,
    },
    /// An unknown preset.
    #[error("unknown preset '{name}'; known presets: {known}")]
    UnknownPreset {
        /// Name given.
        name: String,
        /// Known names.
        known: String,
    },
    /// Another invalid setting (from a component's own check).
    #[error("{0}")]
    Invalid(String),
    /// A file-system error.
    #[error("{path}: {message}")]
    Io {
        /// Path involved.
        path: String,
        /// Cause.
        message: String,
    },
    /// A run folder that cannot be resumed.
    #[error("resume: {0}")]
    Resume(String),
    /// A run failed.
    #[error("run {run} failed: {message}")]
    Run {
        /// Which run.
        run: String,
        /// Why.
        message: String,
    },
}

/// Runs (or resumes) one experiment into `out` and writes its summary and
/// report. Finished runs already in `out` are kept.
pub fn run_experiment(
    cfg: &ExperimentConfig,
    out: &Path,
    jobs: usize,
    show_progress: bool,
) -> Result<Summary, ExperimentError> {
    cfg.check()?;
    let t0 = Instant::now();
    std::fs::create_dir_all(out).map_err(|e| ExperimentError::Io {
        path: out.display().to_string(),
        message: e.to_string(),
    })?;
    let text = toml::to_string(cfg).map_err(|e| ExperimentError::Invalid(e.to_string()))?;
    runner::write_atomic(&out.join("experiment.toml"), &text)?;
    let cps = runner::change_points(cfg)?;
    let results = runner::run_all(cfg, out, jobs, show_progress)?;
    let wall_s = t0.elapsed().as_secs_f64();
    let s = summary::summarize(cfg, &results, &cps, wall_s, notes(cfg));
    summary::write_summary(out, &s)?;
    Ok(s)
}

/// Rebuilds the summary and report of an experiment folder from its runs.
pub fn rebuild_report(dir: &Path) -> Result<Summary, ExperimentError> {
    let p = dir.join("experiment.toml");
    let text = std::fs::read_to_string(&p).map_err(|e| ExperimentError::Io {
        path: p.display().to_string(),
        message: format!("{e} (is this an experiment folder made by `nsrl run`?)"),
    })?;
    let cfg = ExperimentConfig::from_toml(&text)?;
    let cps = runner::change_points(&cfg)?;
    let mut results = Vec::new();
    for spec in cfg.method_specs()? {
        let mut runs = Vec::new();
        for seed in cfg.seed_list() {
            let d = dir.join(runner::run_dir_name(&cfg.env, &spec.label(), seed));
            if d.join("run.json").exists() {
                runs.push(runner::read_run(&d)?);
            }
        }
        results.push((spec, runs));
    }
    let wall_s = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("wall_s").and_then(|w| w.as_f64()))
        .unwrap_or(f64::NAN);
    let s = summary::summarize(&cfg, &results, &cps, wall_s, notes(&cfg));
    summary::write_summary(dir, &s)?;
    Ok(s)
}

fn notes(cfg: &ExperimentConfig) -> Vec<String> {
    let mut n = vec![format!(
        "Budget: {} episodes per run, {} seed(s) (thesis: 1500 episodes, 10 seeds); PPO preset `{}`; DARL window S = {} updates.",
        cfg.episodes, cfg.seeds, cfg.ppo.preset, cfg.darl.policy_window
    )];
    if cfg.velocity_noise > 0.0 {
        n.push(format!(
            "Gaussian noise sigma = {} on the velocities after each step.",
            cfg.velocity_noise
        ));
    }
    n.push("Detections are in episodes finished when the change was declared (decisions are made once per update).".into());
    n.push("`gem` runs with the true change points, as the thesis runs it; `-oracle` methods bypass their detector.".into());
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs a preset without the binary (a tool, not a test):
    /// `PROBE_PRESET=chapter3-cartpole PROBE_SEEDS=5 PROBE_OUT=runs/x cargo test -p nsrl --lib -- --ignored probe --nocapture`.
    #[test]
    #[ignore]
    fn probe() {
        nsrl_agents::single_threaded();
        let var = |k: &str| std::env::var(k).ok();
        let preset = var("PROBE_PRESET").unwrap_or("chapter3-cartpole".into());
        let out = std::path::PathBuf::from(var("PROBE_OUT").unwrap_or("/tmp/nsrl-probe".into()));
        for mut cfg in presets::preset(&preset).unwrap().experiments {
            if let Some(s) = var("PROBE_SEEDS") {
                cfg.seeds = s.parse().unwrap();
            }
            if let Some(e) = var("PROBE_EPISODES") {
                cfg.episodes = e.parse().unwrap();
            }
            if let Some(m) = var("PROBE_METHODS") {
                cfg.methods = m.split(',').map(String::from).collect();
            }
            let dir = out.join(&cfg.name);
            let s = run_experiment(&cfg, &dir, 2, false).unwrap();
            for m in &s.methods {
                println!(
                    "{} {} f1 {:?} det {:?} steps/s {:.0} cum {:.0}",
                    s.name,
                    m.method,
                    m.f1.per_seed,
                    m.detections,
                    m.steps_per_s,
                    m.cumulative_reward.mean
                );
            }
            println!("{} wall {:.1}", s.name, s.wall_s);
        }
    }
}
