//! `nsrl train` and `nsrl bench ppo` (owner: learning core).
use clap::Args;
/// `nsrl train` arguments.
#[derive(Args, Debug)]
pub struct TrainArgs {}
/// `nsrl bench ppo` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {}
/// Runs training.
pub fn run(_a: TrainArgs) -> anyhow::Result<()> {
    anyhow::bail!("not built yet")
}
/// Runs the PPO benchmark.
pub fn bench(_a: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("not built yet")
}
