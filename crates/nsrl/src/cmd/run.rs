//! `nsrl run` and `nsrl report`: experiments (methods × seeds) and their
//! reports. With no arguments `nsrl run` runs the `chapter3-cartpole` preset
//! at a reduced seed count that finishes in a few minutes on two cores.
//! With `--backend slurm` it submits the runs to a Slurm cluster instead
//! ([`nsrl_methods::backend::slurm`]).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::Args;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use nsrl_eval::summary::Summary;
use nsrl_methods::backend::slurm::{self, SlurmOptions, Submitted};
use nsrl_methods::registry::Registry;
use nsrl_methods::run::{Progress, RunProgress};
use nsrl_methods::{experiment, ExperimentConfig};

/// Seeds of the default `nsrl run` (the preset has 5; see [`run`]).
const DEFAULT_SEEDS: usize = 3;

/// Progress bars on stderr: one for the experiment, one per run.
struct Bars {
    multi: MultiProgress,
    total: ProgressBar,
    style: ProgressStyle,
}

impl Bars {
    fn new() -> anyhow::Result<Self> {
        let multi = MultiProgress::new();
        if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            multi.set_draw_target(ProgressDrawTarget::hidden());
        }
        let total = multi.add(ProgressBar::new(0));
        total.set_style(
            ProgressStyle::with_template(
                "{prefix:>28} [{bar:30}] {pos}/{len} runs  {elapsed_precise}",
            )?
            .progress_chars("#> "),
        );
        let style =
            ProgressStyle::with_template("{prefix:>28} [{bar:30}] {pos:>5}/{len} ep  {msg}")?
                .progress_chars("=> ");
        Ok(Self {
            multi,
            total,
            style,
        })
    }
}

struct RunBar {
    bar: ProgressBar,
    total: ProgressBar,
}

impl Progress for Bars {
    fn experiment(&self, name: &str, runs: usize) {
        self.total.reset();
        self.total.set_length(runs as u64);
        self.total.set_prefix(name.to_string());
    }
    fn run(&self, label: &str, seed: u64, episodes: u64) -> Box<dyn RunProgress> {
        let bar = self.multi.add(ProgressBar::new(episodes));
        bar.set_style(self.style.clone());
        bar.set_prefix(format!("{label} s{seed}"));
        Box::new(RunBar {
            bar,
            total: self.total.clone(),
        })
    }
}

impl RunProgress for RunBar {
    fn update(&self, episodes: u64, steps_per_s: f64) {
        self.bar.set_position(episodes);
        self.bar.set_message(format!("{steps_per_s:.0} steps/s"));
    }
    fn finish(&self, message: &str) {
        self.bar.finish_with_message(message.to_string());
        self.total.inc(1);
    }
    fn fail(&self) {
        self.bar.abandon_with_message("failed");
    }
}

/// `nsrl run` arguments.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// An experiment TOML file (see the README for the schema).
    pub file: Option<PathBuf>,
    /// A built-in preset instead of a file (`--list` shows them).
    #[arg(long)]
    pub preset: Option<String>,
    /// Number of seeds (overrides the experiment's).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// The first seed (overrides the experiment's `first_seed`): a preset's
    /// runs on seeds nobody tuned on, e.g. `--first-seed 20`.
    #[arg(long)]
    pub first_seed: Option<u64>,
    /// Episodes per run (overrides the experiment's budget).
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Methods to run, comma-separated (a subset of the experiment's, or any
    /// known method for a file).
    #[arg(long, value_delimiter = ',')]
    pub methods: Option<Vec<String>>,
    /// Output folder (default `runs/<name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Resume the experiment in this folder: finished runs are kept,
    /// unfinished ones are rerun and keep every logged episode.
    #[arg(long, conflicts_with_all = ["file", "preset", "out"])]
    pub resume: Option<PathBuf>,
    /// Runs side by side (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// List presets and methods and exit.
    #[arg(long)]
    pub list: bool,
    /// Where the runs execute: `local` (this machine) or `slurm` (a job
    /// array submitted with sbatch, one task per run; `nsrl status DIR`
    /// follows it).
    #[arg(long, value_enum, default_value_t = BackendArg::Local)]
    pub backend: BackendArg,
    /// Slurm: the partition (default: the cluster's default partition).
    #[arg(long, help_heading = "Slurm (--backend slurm)")]
    pub partition: Option<String>,
    /// Slurm: each task's time limit (sbatch --time: MM, HH:MM:SS, D-HH, ...).
    #[arg(long, help_heading = "Slurm (--backend slurm)")]
    pub time: Option<String>,
    /// Slurm: CPUs per task (default 1: a run uses one core).
    #[arg(long, help_heading = "Slurm (--backend slurm)")]
    pub cpus_per_task: Option<u32>,
    /// Slurm: memory per task (sbatch --mem: 4G, 500M, ...).
    #[arg(long, help_heading = "Slurm (--backend slurm)")]
    pub mem: Option<String>,
    /// Slurm: one more sbatch argument, as given (repeatable:
    /// --sbatch-arg=--qos=high --sbatch-arg=--account=lab).
    #[arg(
        long = "sbatch-arg",
        allow_hyphen_values = true,
        help_heading = "Slurm (--backend slurm)"
    )]
    pub sbatch_arg: Vec<String>,
    /// Slurm: runs per array task, run one after the other (default 1).
    #[arg(long, help_heading = "Slurm (--backend slurm)")]
    pub runs_per_task: Option<usize>,
}

/// `--backend`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendArg {
    /// This machine.
    Local,
    /// A Slurm cluster.
    Slurm,
}

impl RunArgs {
    /// The Slurm options given (for `--backend slurm`).
    fn slurm_options(&self) -> SlurmOptions {
        SlurmOptions {
            partition: self.partition.clone(),
            time: self.time.clone(),
            cpus_per_task: self.cpus_per_task,
            mem: self.mem.clone(),
            sbatch_args: self.sbatch_arg.clone(),
            runs_per_task: self.runs_per_task,
        }
    }

    /// Refuses flags that the chosen backend does not take.
    fn check_backend_flags(&self) -> anyhow::Result<()> {
        let slurm_flags = [
            ("--partition", self.partition.is_some()),
            ("--time", self.time.is_some()),
            ("--cpus-per-task", self.cpus_per_task.is_some()),
            ("--mem", self.mem.is_some()),
            ("--sbatch-arg", !self.sbatch_arg.is_empty()),
            ("--runs-per-task", self.runs_per_task.is_some()),
        ];
        match self.backend {
            BackendArg::Local => {
                if let Some((f, _)) = slurm_flags.iter().find(|(_, given)| *given) {
                    bail!("{f} is an option of --backend slurm; add --backend slurm or drop {f}");
                }
            }
            BackendArg::Slurm => {
                if self.jobs.is_some() {
                    bail!("--jobs is an option of --backend local; with --backend slurm every run is a task of its own (--runs-per-task groups them)");
                }
            }
        }
        Ok(())
    }
}

/// `nsrl report` arguments.
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// An experiment folder made by `nsrl run`.
    pub dir: PathBuf,
}

fn jobs(a: Option<usize>) -> anyhow::Result<usize> {
    match a {
        Some(0) => bail!("--jobs must be at least 1"),
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)),
    }
}

/// Applies `--seeds`, `--first-seed`, `--episodes`, `--methods` to an
/// experiment.
fn apply(
    reg: &Registry,
    cfg: &mut ExperimentConfig,
    a: &RunArgs,
    from_preset: bool,
) -> anyhow::Result<()> {
    if let Some(s) = a.seeds {
        cfg.seeds = s;
    }
    if let Some(f) = a.first_seed {
        cfg.first_seed = f;
    }
    if let Some(e) = a.episodes {
        cfg.episodes = e;
    }
    if let Some(ms) = &a.methods {
        for m in ms {
            reg.parse(m)?;
            if from_preset && !cfg.methods.contains(m) {
                bail!(
                    "method '{m}' is not part of experiment '{}'; it runs: {}",
                    cfg.name,
                    cfg.methods.join(", ")
                );
            }
        }
        cfg.methods = ms.clone();
    }
    reg.check(cfg)?;
    if let (Some(e), true) = (a.episodes, from_preset) {
        // A shorter budget for a preset is a quick look, not an error:
        // changes it does not reach are not scored (and the report says so).
        let cut: Vec<u64> = nsrl_methods::run::change_points(cfg)?
            .into_iter()
            .filter(|&c| c >= e)
            .collect();
        if !cut.is_empty() {
            cfg.budget_cut = true;
            eprintln!(
                "warning: {}: --episodes {e} ends before the change points {cut:?}; they are not scored",
                cfg.name
            );
        }
    }
    Ok(())
}

fn print_list(reg: &Registry) {
    super::emit("presets:");
    let presets = reg.presets();
    // The name column fits the longest name (and at least 28 characters).
    let w = presets
        .iter()
        .map(|p| p.name.len() + 1)
        .max()
        .unwrap_or(0)
        .max(28);
    for p in &presets {
        super::emit(format_args!("  {:<w$} {}", p.name, p.description));
    }
    super::emit(format_args!(
        "methods (options: [method.<table>] in an experiment file, with their defaults):"
    ));
    let mut shown = Vec::new();
    for d in reg.defs() {
        super::emit(format_args!("  {:<28} {}", d.name(), d.summary()));
        let key = d.options_key();
        if shown.contains(&key) {
            continue;
        }
        shown.push(key);
        let cfg = ExperimentConfig::new("list", "cartpole", 10, 1, &[d.name()]);
        if let Ok(toml::Value::Table(t)) = d.resolved(&cfg, &toml::Table::new()) {
            if let Some(toml::Value::Table(o)) = t.get("options") {
                for (k, v) in o {
                    super::emit(format_args!("  {:<28}   [method.{key}] {k} = {v}", ""));
                }
            }
        }
    }
    super::emit(format_args!(
        "  <method>-oracle              the method with the true change points (detector bypassed)"
    ));
}

fn finish(s: &Summary, dir: &Path) {
    super::emit(format_args!("\n{}", s.name));
    super::emit_text(nsrl_eval::report::f1_table(s));
    super::emit(format_args!("report: {}", dir.join("report.md").display()));
}

/// Runs an experiment.
pub fn run(a: RunArgs) -> anyhow::Result<()> {
    nsrl_agents::single_threaded();
    let reg = Registry::builtin();
    if a.list {
        print_list(&reg);
        return Ok(());
    }
    a.check_backend_flags()?;
    let bars = Bars::new()?;
    let jobs = jobs(a.jobs)?;
    if let Some(dir) = &a.resume {
        let p = dir.join("experiment.toml");
        let text = std::fs::read_to_string(&p).with_context(|| {
            format!("cannot resume {}: no experiment.toml there", dir.display())
        })?;
        let mut cfg =
            ExperimentConfig::from_toml(&text).with_context(|| format!("{}", p.display()))?;
        if a.seeds.is_some()
            || a.first_seed.is_some()
            || a.episodes.is_some()
            || a.methods.is_some()
        {
            bail!("--resume runs the experiment as it was started; drop --seeds, --first-seed, --episodes and --methods");
        }
        apply(&reg, &mut cfg, &a, false)?;
        if a.backend == BackendArg::Slurm {
            return submit(&reg, &cfg, dir, &a);
        }
        let s = experiment::run_experiment(&reg, &cfg, dir, jobs, &bars)?;
        finish(&s, dir);
        return Ok(());
    }
    let (experiments, from_preset, default_run) = match (&a.file, &a.preset) {
        (Some(_), Some(_)) => bail!("give an experiment file or --preset, not both"),
        (Some(f), None) => {
            let text =
                std::fs::read_to_string(f).with_context(|| format!("reading {}", f.display()))?;
            let cfg =
                ExperimentConfig::from_toml(&text).with_context(|| format!("{}", f.display()))?;
            (vec![cfg], false, false)
        }
        (None, Some(p)) => (reg.preset(p)?.experiments, true, false),
        (None, None) => (reg.preset("chapter3-cartpole")?.experiments, true, true),
    };
    let many = experiments.len() > 1;
    let mut parts = Vec::new();
    for mut cfg in experiments {
        if default_run && a.seeds.is_none() {
            cfg.seeds = DEFAULT_SEEDS;
        }
        apply(&reg, &mut cfg, &a, from_preset)?;
        let out = match (&a.out, many) {
            (Some(o), false) => o.clone(),
            (Some(o), true) => o.join(&cfg.name),
            (None, _) => PathBuf::from("runs").join(&cfg.name),
        };
        if a.backend == BackendArg::Slurm {
            submit(&reg, &cfg, &out, &a)?;
            continue;
        }
        experiment::check_experiment(&reg, &cfg, &out)?;
        let runs = cfg.methods.len() * cfg.seeds;
        let est = reg
            .specs(&cfg)?
            .iter()
            .map(|s| s.def.est_run_s())
            .sum::<f64>()
            * cfg.seeds as f64
            * (cfg.episodes as f64 / 1500.0)
            / jobs.min(runs) as f64;
        eprintln!(
            "{}: {} method(s) x {} seed(s), {} episodes per run, {} at a time; expected about {:.0} min; output {}",
            cfg.name,
            cfg.methods.len(),
            cfg.seeds,
            cfg.episodes,
            jobs.min(runs),
            (est / 60.0).max(0.1),
            out.display()
        );
        let s = experiment::run_experiment(&reg, &cfg, &out, jobs, &bars)?;
        finish(&s, &out);
        eprintln!("{}: {:.0} s", cfg.name, s.wall_s);
        parts.push(s);
    }
    if let (true, Some(preset), false) = (many, &a.preset, parts.is_empty()) {
        // The preset's experiments side by side (e.g. Table 3.3's rows),
        // beside their folders.
        let root = a.out.clone().unwrap_or_else(|| PathBuf::from("runs"));
        let path = root.join(format!("{preset}.md"));
        let text = nsrl_eval::report::preset_table(preset, &parts);
        nsrl_methods::run::folder::write_atomic(&path, text.as_bytes())?;
        super::emit(format_args!("\n{preset}: {}", path.display()));
    }
    Ok(())
}

/// `--backend slurm`: submits the experiment's unfinished runs from `dir`.
fn submit(reg: &Registry, cfg: &ExperimentConfig, dir: &Path, a: &RunArgs) -> anyhow::Result<()> {
    let nsrl = slurm::this_binary()?;
    match slurm::submit(reg, cfg, dir, &a.slurm_options(), &nsrl)? {
        Submitted::Jobs {
            submission,
            runs,
            kept,
        } => {
            let kept = if kept > 0 {
                format!(" ({kept} finished run(s) kept)")
            } else {
                String::new()
            };
            super::emit(format_args!(
                "{}: submitted {runs} run(s) in {} task(s) as Slurm job {}{kept}; the report job {} runs after them",
                cfg.name,
                submission.tasks.len(),
                submission.array_job,
                submission.report_job.as_deref().unwrap_or("-"),
            ));
            super::emit(format_args!(
                "follow it with: nsrl status {}",
                dir.display()
            ));
        }
        Submitted::AllDone => {
            eprintln!(
                "{}: every run is finished; nothing to submit, rebuilding the report",
                cfg.name
            );
            let s = experiment::rebuild_report(reg, dir)?;
            finish(&s, dir);
        }
    }
    Ok(())
}

/// Rebuilds a report.
pub fn report(a: ReportArgs) -> anyhow::Result<()> {
    let s = experiment::rebuild_report(&Registry::builtin(), &a.dir)?;
    finish(&s, &a.dir);
    Ok(())
}
