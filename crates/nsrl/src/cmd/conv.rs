//! `nsrl bench conv` (owner: convolutions).
use clap::Args;
/// `nsrl bench conv` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {}
/// Runs the convolution benchmark.
pub fn bench(_a: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("not built yet")
}
