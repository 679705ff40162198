//! `nsrl status DIR`: the state of every run of an experiment folder
//! (done, running, pending, failed, cancelled; see
//! [`nsrl_methods::backend::status`]). Exit code 0 when every run is done,
//! 1 while some are not, 2 on an error.

use std::path::PathBuf;

use clap::Args;
use nsrl_methods::backend::status::{self, RunState};
use nsrl_methods::registry::Registry;

/// `nsrl status` arguments.
#[derive(Args, Debug)]
pub struct StatusArgs {
    /// An experiment folder made by `nsrl run` (either backend).
    pub dir: PathBuf,
}

/// Prints the status; exits with code 1 unless every run is done.
pub fn run(a: StatusArgs) -> anyhow::Result<()> {
    let s = status::status(&Registry::builtin(), &a.dir)?;
    let mut out = super::Out::new();
    out.line(format_args!(
        "{} ({} backend): {} run(s): {}",
        s.name,
        s.backend,
        s.runs.len(),
        s.counts()
    ));
    let w = s.runs.iter().map(|r| r.name.len()).max().unwrap_or(0);
    for r in &s.runs {
        let mut line = format!("  {:<w$}  {:<10}", r.name, r.state.name());
        if let Some(j) = &r.job {
            line.push_str(&format!("  job {j}"));
        }
        if let Some(n) = &r.note {
            line.push_str(&format!("  {n}"));
        }
        out.line(line.trim_end());
    }
    if let Some((id, st)) = &s.report {
        out.line(format_args!("report: job {id} {st}"));
    }
    for n in &s.notes {
        out.line(format_args!("note: {n}"));
    }
    let again = s
        .runs
        .iter()
        .any(|r| matches!(r.state, RunState::Failed | RunState::Cancelled));
    if again {
        out.line(format_args!(
            "resubmit the failed and cancelled runs with: nsrl run --resume {} --backend slurm",
            a.dir.display()
        ));
    }
    out.finish();
    if !s.all_done() {
        std::process::exit(1);
    }
    Ok(())
}
