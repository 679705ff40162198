//! `nsrl stat` (owner: detection).
use clap::Subcommand;
/// Statistics commands.
#[derive(Subcommand, Debug)]
pub enum StatCmd {
    /// MMD.
    Mmd,
}
/// Runs a statistic.
pub fn run(_c: StatCmd) -> anyhow::Result<()> {
    anyhow::bail!("not built yet")
}
