//! `nsrl eval` (owner: detection/eval).
use clap::Subcommand;
/// Evaluation commands.
#[derive(Subcommand, Debug)]
pub enum EvalCmd {
    /// F1.
    F1,
}
/// Runs an evaluation.
pub fn run(_c: EvalCmd) -> anyhow::Result<()> {
    anyhow::bail!("not built yet")
}
