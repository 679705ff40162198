//! `nsrl bench baseline`: nsrl's PPO against Stable-Baselines3's PPO with
//! the same hyperparameters on `cartpole-ns` (issue 18: every "vs PPO"
//! figure is only as honest as the PPO). The reference is SB3's per-seed
//! cumulative reward as `scripts/sb3_cartpole_ns.py` wrote it (committed in
//! `scripts/data/sb3_cartpole_ns.json`); this runs nsrl's `ppo` on the same
//! schedule, preset and number of seeds and prints both means with their
//! 95 % intervals, the ratio and Welch's test.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use nsrl_detect::stats::welch::welch;
use nsrl_eval::reward::mean_ci;
use nsrl_methods::registry::Registry;
use nsrl_methods::run::progress::NoProgress;
use nsrl_methods::{experiment::run_experiment, ExperimentConfig};

/// `nsrl bench baseline` arguments.
#[derive(Args, Debug)]
pub struct BaselineArgs {
    /// SB3's numbers (JSON of scripts/sb3_cartpole_ns.py).
    #[arg(long, default_value = "scripts/data/sb3_cartpole_ns.json")]
    pub reference: PathBuf,
    /// nsrl seeds (0..N; default: as many as the reference has).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// Where nsrl's runs go (an experiment folder; resumable).
    #[arg(long, default_value = "runs/bench-baseline")]
    pub out: PathBuf,
    /// Runs side by side.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
}

/// Runs the comparison.
pub fn bench(a: BaselineArgs) -> anyhow::Result<()> {
    nsrl_agents::single_threaded();
    if a.seeds.is_some_and(|s| !(2..=1000).contains(&s)) || !(1..=64).contains(&a.jobs) {
        bail!("--seeds must be in 2..=1000 and --jobs in 1..=64");
    }
    let text = std::fs::read_to_string(&a.reference)
        .with_context(|| format!("cannot read the reference {}", a.reference.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not JSON", a.reference.display()))?;
    let sb3: Vec<f64> = v["runs"]
        .as_array()
        .map(|r| r.iter().filter_map(|r| r["cumulative"].as_f64()).collect())
        .unwrap_or_default();
    if sb3.len() < 2 {
        bail!(
            "{}: needs runs[].cumulative for at least 2 seeds (write it with scripts/sb3_cartpole_ns.py)",
            a.reference.display()
        );
    }
    let seeds = a.seeds.unwrap_or(sb3.len().min(1000));
    let cfg = ExperimentConfig::new("bench-baseline", "cartpole-ns", 1500, seeds, &["ppo"]);
    let s = run_experiment(&Registry::builtin(), &cfg, &a.out, a.jobs, &NoProgress)?;
    let ours: Vec<f64> = s.methods[0]
        .returns
        .iter()
        .map(|r| r.iter().sum())
        .collect();
    let (n, r) = (mean_ci(&ours, 0.95), mean_ci(&sb3, 0.95));
    let t = welch(&ours, &sb3)?;
    let show = |name: &str, c: &nsrl_eval::reward::MeanCi, k: usize| {
        super::emit(format_args!(
            "{name:<6} {:>9.0}  (95 % interval {:.0} to {:.0}, {k} seeds)",
            c.mean, c.lower, c.upper
        ))
    };
    super::emit("cumulative reward on cartpole-ns, PPO preset thesis, 1500 episodes:");
    show("nsrl", &n, ours.len());
    show("sb3", &r, sb3.len());
    super::emit(format_args!(
        "ratio nsrl / sb3 = {:.3}; Welch t = {:.2}, p = {:.3}",
        n.mean / r.mean,
        t.statistic,
        t.p_value
    ));
    Ok(())
}
