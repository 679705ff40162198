//! The `nsrl` command line: environments, training, change detection,
//! evaluation, experiments and benchmarks.
//!
//! Every user error (bad id, bad config field, malformed file, ...) is printed
//! as one line on stderr and exits with code 2; nothing panics on user input.

use clap::{Parser, Subcommand};

mod cmd;

/// Deep reinforcement learning in non-stationary environments.
#[derive(Parser, Debug)]
#[command(name = "nsrl", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Environments: list them, replay actions through one.
    #[command(subcommand)]
    Env(cmd::env::EnvCmd),
    /// Train a learner on an environment.
    Train(cmd::train::TrainArgs),
    /// Two-sample statistics on CSV files (MMD, Wasserstein, Welch).
    #[command(subcommand)]
    Stat(cmd::stat::StatCmd),
    /// Run a change detector on a stream read from a CSV file.
    Detect(cmd::detect::DetectArgs),
    /// Score detections against true change points.
    #[command(subcommand)]
    Eval(cmd::eval::EvalCmd),
    /// Run an experiment (methods x seeds); with no arguments, the default
    /// experiment.
    Run(cmd::run::RunArgs),
    /// Rebuild the report of an experiment folder.
    Report(cmd::run::ReportArgs),
    /// The state of every run of an experiment folder (exit code 0 when all
    /// are done).
    Status(cmd::status::StatusArgs),
    /// Run some runs of an experiment folder (what a Slurm array task runs).
    #[command(hide = true)]
    RunTask(cmd::run_task::RunTaskArgs),
    /// Benchmarks (speed and memory).
    #[command(subcommand)]
    Bench(cmd::bench::BenchCmd),
}

/// Tells glibc's allocator to keep freed memory for reuse instead of handing
/// it back to the kernel at once.
///
/// Training allocates and frees the same large buffers (im2col matrices,
/// activations, gradients of several MB) at every step. With glibc's defaults
/// each one comes from a fresh `mmap` whose pages fault in, zeroed, on first
/// touch: `perf` put 20–25 % of a conv training step in the kernel's page
/// fault path, and with both thresholds raised through glibc's
/// `MALLOC_MMAP_THRESHOLD_` / `MALLOC_TRIM_THRESHOLD_` variables a dev build's
/// `nsrl bench conv` thesis-encoder step went from 43 to 29–35 ms. Blocks up
/// to 32 MiB (glibc's maximum mmap
/// threshold on 64-bit) now come from the heap, and up to 512 MiB of free heap
/// is kept before trimming. Other platforms keep their allocator's defaults.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator parameters; it is called before
    // any other thread exists. A refused value leaves the default (returns 0).
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 512 << 20);
    }
}

fn main() {
    keep_freed_memory();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("NSRL_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    // Command-line errors are one line (no usage block), exit code 2; help
    // and version print as clap does.
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind::*;
            if matches!(
                e.kind(),
                DisplayHelp | DisplayVersion | DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                e.exit();
            }
            let text = e.render().to_string();
            // The error's own lines (up to the blank line before the usage
            // block), joined: "error: ... not provided: --input <INPUT>".
            let parts: Vec<&str> = text
                .lines()
                .skip_while(|l| l.trim().is_empty())
                .take_while(|l| !l.trim().is_empty() && !l.starts_with("Usage:"))
                .map(str::trim)
                .collect();
            if parts.is_empty() {
                eprintln!("error: bad command line");
            } else {
                eprintln!("{}", parts.join(" "));
            }
            std::process::exit(2);
        }
    };
    let result = match cli.command {
        Command::Env(c) => cmd::env::run(c),
        Command::Train(a) => cmd::train::run(a),
        Command::Stat(c) => cmd::stat::run(c),
        Command::Detect(a) => cmd::detect::run(a),
        Command::Eval(c) => cmd::eval::run(c),
        Command::Run(a) => cmd::run::run(a),
        Command::Report(a) => cmd::run::report(a),
        Command::Status(a) => cmd::status::run(a),
        Command::RunTask(a) => cmd::run_task::run(a),
        Command::Bench(c) => cmd::bench::run(c),
    };
    if let Err(e) = result {
        // A closed stdout that surfaced as an error (`| head`): end quietly.
        if cmd::is_broken_pipe(&e) {
            std::process::exit(0);
        }
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}
