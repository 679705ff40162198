//! `nsrl bench`: speed (and memory) benchmarks, one subcommand per area,
//! and the reward of nsrl's PPO against SB3's (`baseline`).
//! Each area's benchmark lives beside its command.

use clap::Subcommand;

/// Benchmarks.
#[derive(Subcommand, Debug)]
pub enum BenchCmd {
    /// Environment steps per second, single and vectorized.
    Env(super::env::BenchArgs),
    /// PPO training speed on CartPole (sb3 and cleanrl presets).
    Ppo(super::train::BenchArgs),
    /// PPO's, TRPO's and BGPG's update cost at the same batch on CartPole.
    Learners(super::learners::BenchArgs),
    /// Statistics and detectors at the sizes the thesis uses.
    Detect(super::detect::BenchArgs),
    /// Convolution forward + backward + Adam step timings.
    Conv(super::conv::BenchArgs),
    /// FDA's DNN2GP pass (per-sample Jacobians + kernels) beside PyTorch's.
    Dnn2gp(super::dnn2gp::BenchArgs),
    /// PlaNet's world-model update and CEM plan beside PyTorch's.
    Planet(super::planet::BenchArgs),
    /// nsrl's PPO against SB3's committed numbers on cartpole-ns (reward).
    Baseline(super::baseline::BaselineArgs),
}

/// Runs a benchmark.
pub fn run(cmd: BenchCmd) -> anyhow::Result<()> {
    match cmd {
        BenchCmd::Env(a) => super::env::bench(a),
        BenchCmd::Ppo(a) => super::train::bench(a),
        BenchCmd::Learners(a) => super::learners::bench(a),
        BenchCmd::Detect(a) => super::detect::bench(a),
        BenchCmd::Conv(a) => super::conv::bench(a),
        BenchCmd::Dnn2gp(a) => super::dnn2gp::bench(a),
        BenchCmd::Planet(a) => super::planet::bench(a),
        BenchCmd::Baseline(a) => super::baseline::bench(a),
    }
}

/// Runs the PyTorch side of a benchmark: `scripts/<script> --bench <args>`
/// with `NSRL_PYTHON` (default `python3`), and parses the JSON it prints.
/// Errors say that `--torch false` skips it.
pub fn torch_timing(script: &str, args: &[&str]) -> anyhow::Result<serde_json::Value> {
    use anyhow::Context;
    let python = std::env::var("NSRL_PYTHON").unwrap_or_else(|_| "python3".into());
    let path = format!("{}/../../scripts/{script}", env!("CARGO_MANIFEST_DIR"));
    let res = std::process::Command::new(&python)
        .arg(&path)
        .arg("--bench")
        .args(args)
        .output()
        .with_context(|| {
            format!("running {python} for the PyTorch timing (--torch false skips it)")
        })?;
    if !res.status.success() {
        anyhow::bail!(
            "the PyTorch timing failed (--torch false skips it): {}",
            String::from_utf8_lossy(&res.stderr)
                .lines()
                .last()
                .unwrap_or("no output")
        );
    }
    serde_json::from_slice(&res.stdout).context("the PyTorch timing printed no JSON")
}
