//! `nsrl run` and `nsrl report`: experiments (methods × seeds) and their
//! reports. With no arguments `nsrl run` runs the `chapter3-cartpole` preset
//! at a reduced seed count that finishes in a few minutes on two cores.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::Args;
use nsrl::experiment::{self, presets, ExperimentConfig};

/// Seeds of the default `nsrl run` (the preset has 5; see [`run`]).
const DEFAULT_SEEDS: usize = 3;

/// Seconds one 1500-episode CartPole run of a method takes on the 2-core
/// development machine with two runs side by side, with a 1.5× margin for a
/// busier machine (used for the time estimate only). Measured in the default
/// run (3 seeds, release build): ppo 6–8 s, crl-unsup 3–5, odcp 7–9, gem
/// 21–24, darl-plus 16–20, darl 32–62.
fn est_run_s(method: &str) -> f64 {
    match method.trim_end_matches("-oracle") {
        "ppo" | "crl-unsup" | "odcp" | "restart" => 12.0,
        "gem" => 35.0,
        "darl-plus" => 30.0,
        _ => 90.0, // darl and its ablations (MMD test per episode, K extra gradients per minibatch)
    }
}

/// `nsrl run` arguments.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// An experiment TOML file (see the README for the schema).
    pub file: Option<PathBuf>,
    /// A built-in preset instead of a file (`--list` shows them).
    #[arg(long)]
    pub preset: Option<String>,
    /// Number of seeds (overrides the experiment's).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// Episodes per run (overrides the experiment's budget).
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Methods to run, comma-separated (a subset of the experiment's, or any
    /// known method for a file).
    #[arg(long, value_delimiter = ',')]
    pub methods: Option<Vec<String>>,
    /// Output folder (default `runs/<name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Resume the experiment in this folder: finished runs are kept,
    /// unfinished ones are rerun and keep every logged episode.
    #[arg(long, conflicts_with_all = ["file", "preset", "out"])]
    pub resume: Option<PathBuf>,
    /// Runs side by side (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// List presets and methods and exit.
    #[arg(long)]
    pub list: bool,
}

/// `nsrl report` arguments.
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// An experiment folder made by `nsrl run`.
    pub dir: PathBuf,
}

fn jobs(a: Option<usize>) -> anyhow::Result<usize> {
    match a {
        Some(0) => bail!("--jobs must be at least 1"),
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)),
    }
}

/// Applies `--seeds`, `--episodes`, `--methods` to an experiment.
fn apply(cfg: &mut ExperimentConfig, a: &RunArgs, from_preset: bool) -> anyhow::Result<()> {
    if let Some(s) = a.seeds {
        cfg.seeds = s;
    }
    if let Some(e) = a.episodes {
        cfg.episodes = e;
    }
    if let Some(ms) = &a.methods {
        for m in ms {
            experiment::methods::parse(m)?;
            if from_preset && !cfg.methods.contains(m) {
                bail!(
                    "method '{m}' is not part of experiment '{}'; it runs: {}",
                    cfg.name,
                    cfg.methods.join(", ")
                );
            }
        }
        cfg.methods = ms.clone();
    }
    cfg.check()?;
    Ok(())
}

fn print_list() {
    println!("presets:");
    for (n, d) in presets::PRESETS {
        println!("  {n:<28} {d}");
    }
    println!("methods:");
    for (n, d) in experiment::methods::METHODS {
        println!("  {n:<28} {d}");
    }
    println!(
        "  <method>-oracle              the method with the true change points (detector bypassed)"
    );
}

fn finish(s: &experiment::Summary, dir: &Path) {
    let input = experiment::summary::report_input(s);
    println!("\n{}", s.name);
    print!("{}", nsrl_eval::report::f1_table(&input));
    println!("report: {}", dir.join("report.md").display());
}

/// Runs an experiment.
pub fn run(a: RunArgs) -> anyhow::Result<()> {
    nsrl_agents::single_threaded();
    if a.list {
        print_list();
        return Ok(());
    }
    let jobs = jobs(a.jobs)?;
    if let Some(dir) = &a.resume {
        let p = dir.join("experiment.toml");
        let text = std::fs::read_to_string(&p).with_context(|| {
            format!("cannot resume {}: no experiment.toml there", dir.display())
        })?;
        let mut cfg = ExperimentConfig::from_toml(&text)?;
        if a.seeds.is_some() || a.episodes.is_some() || a.methods.is_some() {
            bail!("--resume runs the experiment as it was started; drop --seeds, --episodes and --methods");
        }
        apply(&mut cfg, &a, false)?;
        let s = experiment::run_experiment(&cfg, dir, jobs, true)?;
        finish(&s, dir);
        return Ok(());
    }
    let (experiments, from_preset, default_run) = match (&a.file, &a.preset) {
        (Some(_), Some(_)) => bail!("give an experiment file or --preset, not both"),
        (Some(f), None) => {
            let text =
                std::fs::read_to_string(f).with_context(|| format!("reading {}", f.display()))?;
            let cfg =
                ExperimentConfig::from_toml(&text).with_context(|| format!("{}", f.display()))?;
            (vec![cfg], false, false)
        }
        (None, Some(p)) => (presets::preset(p)?.experiments, true, false),
        (None, None) => (
            presets::preset("chapter3-cartpole")?.experiments,
            true,
            true,
        ),
    };
    let many = experiments.len() > 1;
    for mut cfg in experiments {
        if default_run && a.seeds.is_none() {
            cfg.seeds = DEFAULT_SEEDS;
        }
        apply(&mut cfg, &a, from_preset)?;
        let out = match (&a.out, many) {
            (Some(o), false) => o.clone(),
            (Some(o), true) => o.join(&cfg.name),
            (None, _) => PathBuf::from("runs").join(&cfg.name),
        };
        let runs = cfg.methods.len() * cfg.seeds;
        let est = cfg.methods.iter().map(|m| est_run_s(m)).sum::<f64>()
            * cfg.seeds as f64
            * (cfg.episodes as f64 / 1500.0)
            / jobs.min(runs) as f64;
        eprintln!(
            "{}: {} method(s) x {} seed(s), {} episodes per run, {} at a time; expected about {:.0} min; output {}",
            cfg.name,
            cfg.methods.len(),
            cfg.seeds,
            cfg.episodes,
            jobs.min(runs),
            (est / 60.0).max(0.1),
            out.display()
        );
        let s = experiment::run_experiment(&cfg, &out, jobs, true)?;
        finish(&s, &out);
        eprintln!("{}: {:.0} s", cfg.name, s.wall_s);
    }
    Ok(())
}

/// Rebuilds a report.
pub fn report(a: ReportArgs) -> anyhow::Result<()> {
    let s = experiment::rebuild_report(&a.dir)?;
    finish(&s, &a.dir);
    Ok(())
}
