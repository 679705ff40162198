//! `nsrl run` and `nsrl report` (owner: experiment runner).
use clap::Args;
/// `nsrl run` arguments.
#[derive(Args, Debug)]
pub struct RunArgs {}
/// `nsrl report` arguments.
#[derive(Args, Debug)]
pub struct ReportArgs {}
/// Runs an experiment.
pub fn run(_a: RunArgs) -> anyhow::Result<()> {
    anyhow::bail!("not built yet")
}
/// Rebuilds a report.
pub fn report(_a: ReportArgs) -> anyhow::Result<()> {
    anyhow::bail!("not built yet")
}
