//! `nsrl detect` and `nsrl bench detect` (owner: detection).
use clap::Args;
/// `nsrl detect` arguments.
#[derive(Args, Debug)]
pub struct DetectArgs {}
/// `nsrl bench detect` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {}
/// Runs a detector.
pub fn run(_a: DetectArgs) -> anyhow::Result<()> {
    anyhow::bail!("not built yet")
}
/// Runs the detection benchmark.
pub fn bench(_a: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("not built yet")
}
