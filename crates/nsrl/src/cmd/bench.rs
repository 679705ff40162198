//! `nsrl bench`: speed (and memory) benchmarks, one subcommand per area.
//! Each area's benchmark lives beside its command.

use clap::Subcommand;

/// Benchmarks.
#[derive(Subcommand, Debug)]
pub enum BenchCmd {
    /// Environment steps per second, single and vectorized.
    Env(super::env::BenchArgs),
    /// PPO training speed on CartPole (sb3 and cleanrl presets).
    Ppo(super::train::BenchArgs),
    /// Statistics and detectors at the sizes the thesis uses.
    Detect(super::detect::BenchArgs),
    /// Convolution forward + backward + Adam step timings.
    Conv(super::conv::BenchArgs),
}

/// Runs a benchmark.
pub fn run(cmd: BenchCmd) -> anyhow::Result<()> {
    match cmd {
        BenchCmd::Env(a) => super::env::bench(a),
        BenchCmd::Ppo(a) => super::train::bench(a),
        BenchCmd::Detect(a) => super::detect::bench(a),
        BenchCmd::Conv(a) => super::conv::bench(a),
    }
}
