//! `nsrl._nsrl.run_experiment` and `run_preset`: `nsrl run`'s experiments
//! from Python, returning `summary.json`'s content (as JSON text; the
//! Python package turns it into a dict). The GIL is released while the
//! runs go.

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use nsrl_methods::registry::Registry;
use nsrl_methods::run::NoProgress;
use nsrl_methods::{experiment, ExperimentConfig};

use crate::convert::value_error;

fn jobs(j: Option<usize>) -> PyResult<usize> {
    match j {
        Some(0) => Err(PyValueError::new_err("jobs must be at least 1")),
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)),
    }
}

fn run_one(
    py: Python<'_>,
    reg: &Registry,
    cfg: &ExperimentConfig,
    out: PathBuf,
    jobs: usize,
) -> PyResult<String> {
    experiment::check_experiment(reg, cfg, &out).map_err(value_error)?;
    let s = py
        .detach(|| experiment::run_experiment(reg, cfg, &out, jobs, &NoProgress))
        .map_err(value_error)?;
    let mut v = serde_json::to_value(&s).map_err(value_error)?;
    v["out"] = serde_json::Value::String(out.display().to_string());
    Ok(v.to_string())
}

/// Runs the experiment given as TOML text (an experiment file's content)
/// into `out` (default `runs/<name>`) with `jobs` runs side by side;
/// returns the summary as JSON text. Errors are `nsrl run`'s messages.
#[pyfunction]
#[pyo3(signature = (toml_text, out=None, jobs=None))]
fn run_experiment(
    py: Python<'_>,
    toml_text: &str,
    out: Option<PathBuf>,
    jobs: Option<usize>,
) -> PyResult<String> {
    let reg = Registry::builtin();
    let cfg = ExperimentConfig::from_toml(toml_text).map_err(value_error)?;
    let jobs = self::jobs(jobs)?;
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&cfg.name));
    run_one(py, &reg, &cfg, out, jobs)
}

/// Runs preset `name` (`nsrl run --list`) with `nsrl run`'s `--seeds`,
/// `--episodes` and `--methods`; returns one summary (JSON text) per
/// experiment of the preset. A preset of several experiments writes each
/// into `out/<name>`.
#[pyfunction]
#[pyo3(signature = (name, seeds=None, episodes=None, methods=None, out=None, jobs=None))]
fn run_preset(
    py: Python<'_>,
    name: &str,
    seeds: Option<usize>,
    episodes: Option<u64>,
    methods: Option<Vec<String>>,
    out: Option<PathBuf>,
    jobs: Option<usize>,
) -> PyResult<Vec<String>> {
    let reg = Registry::builtin();
    let experiments = reg.preset(name).map_err(value_error)?.experiments;
    let jobs = self::jobs(jobs)?;
    let many = experiments.len() > 1;
    // Every experiment is checked before the first one runs.
    let mut planned = Vec::new();
    for mut cfg in experiments {
        if let Some(s) = seeds {
            cfg.seeds = s;
        }
        if let Some(e) = episodes {
            cfg.episodes = e;
        }
        if let Some(ms) = &methods {
            for m in ms {
                reg.parse(m).map_err(value_error)?;
                if !cfg.methods.contains(m) {
                    return Err(PyValueError::new_err(format!(
                        "method '{m}' is not part of experiment '{}'; it runs: {}",
                        cfg.name,
                        cfg.methods.join(", ")
                    )));
                }
            }
            cfg.methods = ms.clone();
        }
        reg.check(&cfg).map_err(value_error)?;
        if let Some(e) = episodes {
            // As `nsrl run --episodes` on a preset: changes past the budget
            // are not scored (the summary's notes say so).
            let cps = nsrl_methods::run::change_points(&cfg).map_err(value_error)?;
            if cps.iter().any(|&c| c >= e) {
                cfg.budget_cut = true;
            }
        }
        let dir = match (&out, many) {
            (Some(o), false) => o.clone(),
            (Some(o), true) => o.join(&cfg.name),
            (None, _) => PathBuf::from("runs").join(&cfg.name),
        };
        experiment::check_experiment(&reg, &cfg, &dir).map_err(value_error)?;
        planned.push((cfg, dir));
    }
    planned
        .into_iter()
        .map(|(cfg, dir)| run_one(py, &reg, &cfg, dir, jobs))
        .collect()
}

/// An experiment given as JSON text (a dict from Python) as TOML text, so
/// that it is read, checked and reported on exactly as an experiment file.
#[pyfunction]
fn toml_from_json(json_text: &str) -> PyResult<String> {
    let v: toml::Value = serde_json::from_str(json_text).map_err(|e| {
        value_error(format!(
            "experiment config: {e} (TOML has no null: leave the field out)"
        ))
    })?;
    if !v.is_table() {
        return Err(PyValueError::new_err(
            "experiment config must be a dict (a TOML table)",
        ));
    }
    toml::to_string(&v).map_err(|e| value_error(format!("experiment config: {e}")))
}

/// The presets: `(name, description)` each.
#[pyfunction]
fn presets() -> Vec<(String, String)> {
    Registry::builtin()
        .presets()
        .into_iter()
        .map(|p| (p.name.to_string(), p.description.to_string()))
        .collect()
}

/// Adds this module's items to `m`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run_experiment, m)?)?;
    m.add_function(wrap_pyfunction!(run_preset, m)?)?;
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    m.add_function(wrap_pyfunction!(toml_from_json, m)?)?;
    Ok(())
}
