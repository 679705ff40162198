//! `nsrl run-task DIR INDEX...` (hidden): what one array task of
//! `nsrl run --backend slurm` runs. It runs (or resumes) the experiment's
//! runs with these indices ((method, seed) order) through the local
//! runner's code, one after the other, and prints one line per finished
//! run. See [`nsrl_methods::backend::run_task`].

use std::path::PathBuf;

use clap::Args;
use nsrl_methods::backend;
use nsrl_methods::registry::Registry;

/// `nsrl run-task` arguments.
#[derive(Args, Debug)]
pub struct RunTaskArgs {
    /// The experiment folder (written by `nsrl run --backend slurm`).
    pub dir: PathBuf,
    /// Indices of the runs to run, in (method, seed) order from 0.
    #[arg(required = true)]
    pub index: Vec<usize>,
}

/// Runs the runs.
pub fn run(a: RunTaskArgs) -> anyhow::Result<()> {
    nsrl_agents::single_threaded();
    backend::run_task(&Registry::builtin(), &a.dir, &a.index, |r, res| {
        super::emit(format_args!(
            "{}: done, {} episodes, {:.0} steps/s, {:.1} s",
            r.dir_name, res.record.episodes, res.record.steps_per_s, res.record.wall_s
        ));
    })?;
    Ok(())
}
