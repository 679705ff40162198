//! `nsrl env` and `nsrl bench env` (owner: environments work).
use clap::{Args, Subcommand};
/// Environment commands.
#[derive(Subcommand, Debug)]
pub enum EnvCmd {
    /// List environments.
    List,
}
/// `nsrl bench env` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {}
/// Runs an environment command.
pub fn run(_c: EnvCmd) -> anyhow::Result<()> {
    anyhow::bail!("not built yet")
}
/// Runs the environment benchmark.
pub fn bench(_a: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("not built yet")
}
