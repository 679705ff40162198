//! Backends: where an experiment's runs execute.
//!
//! * **local** (the default): [`crate::experiment::run_experiment`] runs
//!   methods × seeds on this machine's cores;
//! * **slurm** ([`slurm`]): `nsrl run --backend slurm` writes the same
//!   experiment folder, submits one Slurm job array whose tasks each run a
//!   few of the experiment's runs ([`run_task`], the local runner's
//!   [`crate::run::run_one`]), and a dependent job that rebuilds the
//!   summary and report. [`status`] reads a folder's state back from its run
//!   folders and the Slurm queue.
//!
//! Runs are numbered in (method, seed) order, the order of the experiment's
//! `methods` and seeds ([`plan`]). Whichever backend runs them, a run's
//! folder is written by the same code, so its files are the same byte for
//! byte.
//!
//! A folder records the backend that owns it in `backend.json`
//! ([`BackendRecord`]; for Slurm also every submission: job ids and which
//! runs each array task runs). One backend never resumes another's folder:
//! a local resume of a folder whose runs Slurm may still be writing would
//! interleave rows. A folder without a record that already holds run
//! folders was made by the local runner before records existed.

pub mod slurm;
pub mod status;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::ExperimentConfig;
use crate::error::ExperimentError;
use crate::registry::{MethodSpec, Registry};
use crate::run::folder::{write_atomic, FolderLock, RunResult};
use crate::run::{self, NoProgress};

/// The file in an experiment folder that says which backend owns it.
pub const RECORD_FILE: &str = "backend.json";

/// The folder (inside an experiment folder) of the Slurm backend's scripts,
/// logs and per-run locks.
pub const SLURM_DIR: &str = "slurm";

/// Errors of the backends: each names its cause and what to do, as one line.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// An error of the experiment or its folder.
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    /// No `sbatch` to submit with.
    #[error("sbatch is not on PATH: run this on a Slurm login node (with Slurm's commands on PATH), or use --backend local")]
    NoSbatch,
    /// A partition the cluster does not have.
    #[error("unknown partition '{name}'; this cluster's partitions: {known} (sinfo lists them)")]
    UnknownPartition {
        /// The partition given.
        name: String,
        /// The cluster's partitions.
        known: String,
    },
    /// `sbatch` refused a job.
    #[error("sbatch refused the {what}: {message}; check --partition, --time, --mem and --sbatch-arg (nothing was submitted; finished runs are kept)")]
    Rejected {
        /// Which job (`job array`, `report job`).
        what: String,
        /// sbatch's own message (its last line).
        message: String,
    },
    /// The tasks were submitted, but the report job was not.
    #[error("the runs were submitted as job {array}, but sbatch refused the report job: {message}; when `nsrl status {dir}` shows every run done, run `nsrl report {dir}`")]
    ReportRejected {
        /// The array's job id.
        array: String,
        /// The folder.
        dir: String,
        /// sbatch's message.
        message: String,
    },
    /// A Slurm command failed.
    #[error("{command} failed: {message}; is the Slurm controller reachable (SLURM_CONF)?")]
    Slurm {
        /// The command.
        command: String,
        /// Its message.
        message: String,
    },
    /// Tasks of the folder are still queued or running.
    #[error("{dir} still has {n} task(s) queued or running (job {jobs}); wait for them (`nsrl status {dir}`) or cancel them (`scancel {jobs}`), then resume")]
    Active {
        /// The folder.
        dir: String,
        /// How many tasks.
        n: usize,
        /// Their array job ids, comma-separated.
        jobs: String,
    },
    /// A bad backend option or argument.
    #[error("{0}")]
    Invalid(String),
}

/// Which backend runs an experiment's runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// This machine (`nsrl run`).
    Local,
    /// A Slurm cluster (`nsrl run --backend slurm`).
    Slurm,
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Backend::Local => "local",
            Backend::Slurm => "slurm",
        })
    }
}

/// One `sbatch` submission of an experiment's runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Submission {
    /// The job array's id.
    pub array_job: String,
    /// The dependent report job's id (none if sbatch refused it).
    pub report_job: Option<String>,
    /// When it was submitted (seconds since the Unix epoch).
    pub submitted_at: f64,
    /// For each array task (its index), the runs it runs (their folders'
    /// names; its script names them by their [`plan`] indices at the time).
    pub tasks: Vec<Vec<String>>,
    /// The options it was submitted with.
    pub options: slurm::SlurmOptions,
}

/// `backend.json`: the backend that owns a folder (and, for Slurm, every
/// submission, oldest first).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BackendRecord {
    /// The owner.
    pub backend: Backend,
    /// Slurm's submissions.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub submissions: Vec<Submission>,
}

impl BackendRecord {
    /// The latest submission that covers the run in folder `run`, and its
    /// array task.
    pub fn task_of(&self, run: &str) -> Option<(&Submission, usize)> {
        self.submissions.iter().rev().find_map(|s| {
            s.tasks
                .iter()
                .position(|t| t.iter().any(|r| r == run))
                .map(|t| (s, t))
        })
    }
}

/// Reads `dir`'s `backend.json` (none if absent).
pub fn read_record(dir: &Path) -> Result<Option<BackendRecord>, ExperimentError> {
    let p = dir.join(RECORD_FILE);
    if !p.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p).map_err(|e| ExperimentError::io(&p, e))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| ExperimentError::Invalid(format!("{}: {e}", p.display())))
}

/// Writes `dir`'s `backend.json` atomically.
pub fn write_record(dir: &Path, rec: &BackendRecord) -> Result<(), ExperimentError> {
    let text =
        serde_json::to_string_pretty(rec).map_err(|e| ExperimentError::Invalid(e.to_string()))?;
    write_atomic(&dir.join(RECORD_FILE), text.as_bytes())
}

/// The backend that owns `dir`: its record's, else `local` if it already
/// holds a run folder (made before records existed), else none.
pub fn owner(dir: &Path) -> Result<Option<Backend>, ExperimentError> {
    if let Some(r) = read_record(dir)? {
        return Ok(Some(r.backend));
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(None);
    };
    let has_run = entries
        .flatten()
        .any(|e| e.path().join("config.toml").is_file());
    Ok(has_run.then_some(Backend::Local))
}

/// Checks that `dir` is free or owned by `backend`; the error says how to
/// continue the folder with its own backend.
pub fn check_owner(dir: &Path, backend: Backend) -> Result<(), ExperimentError> {
    let d = dir.display();
    match owner(dir)? {
        Some(b) if b != backend => Err(ExperimentError::Invalid(match b {
            Backend::Slurm => format!(
                "{d} is run by the slurm backend; continue it with `nsrl run --resume {d} --backend slurm` (`nsrl status {d}` shows its tasks), or use another --out folder"
            ),
            Backend::Local => format!(
                "{d} was started by the local backend; finish it with `nsrl run --resume {d}`, or use another --out folder for --backend slurm"
            ),
        })),
        _ => Ok(()),
    }
}

/// Records `backend` as `dir`'s owner unless a record is there already.
pub fn claim(dir: &Path, backend: Backend) -> Result<(), ExperimentError> {
    if read_record(dir)?.is_none() {
        write_record(
            dir,
            &BackendRecord {
                backend,
                submissions: Vec::new(),
            },
        )?;
    }
    Ok(())
}

/// One run of an experiment, as numbered by [`plan`].
#[derive(Debug, Clone)]
pub struct PlannedRun<'r> {
    /// Its index: (method, seed) order.
    pub index: usize,
    /// The method.
    pub spec: MethodSpec<'r>,
    /// The seed.
    pub seed: u64,
    /// Its folder's name inside the experiment folder.
    pub dir_name: String,
}

/// The experiment's runs in (method, seed) order: the order the local
/// runner starts them in, and the indices `nsrl run-task` takes.
pub fn plan<'r>(
    reg: &'r Registry,
    cfg: &ExperimentConfig,
) -> Result<Vec<PlannedRun<'r>>, ExperimentError> {
    let mut out = Vec::new();
    for spec in reg.specs(cfg)? {
        for seed in cfg.seed_list() {
            out.push(PlannedRun {
                index: out.len(),
                spec,
                seed,
                dir_name: run::run_dir_name(&cfg.env, &spec.label(), seed),
            });
        }
    }
    Ok(out)
}

/// Runs (or resumes) the runs `indices` of the experiment in `dir`, one
/// after the other, through the local runner's [`run::run_one`]: a run
/// already finished is kept, an unfinished one is rerun and keeps every
/// logged row. Each run is locked while it runs (in `slurm/locks/`, so the
/// run folders hold what the local runner writes and nothing else). This
/// is what one array task of the Slurm backend does (`nsrl run-task`).
pub fn run_task(
    reg: &Registry,
    dir: &Path,
    indices: &[usize],
    mut done: impl FnMut(&PlannedRun<'_>, &RunResult),
) -> Result<(), BackendError> {
    let cfg = crate::experiment::load_experiment(reg, dir)?;
    check_owner(dir, Backend::Slurm)?;
    let runs = plan(reg, &cfg)?;
    if let Some(&bad) = indices.iter().find(|&&i| i >= runs.len()) {
        return Err(BackendError::Invalid(format!(
            "run index {bad} is out of range: experiment '{}' has {} runs (0..={})",
            cfg.name,
            runs.len(),
            runs.len() - 1
        )));
    }
    for &i in indices {
        let r = &runs[i];
        let _lock = FolderLock::acquire(&dir.join(SLURM_DIR).join("locks").join(&r.dir_name))?;
        let res = run::run_one(&cfg, r.spec, r.seed, &dir.join(&r.dir_name), &NoProgress).map_err(
            |e| ExperimentError::Run {
                run: format!("{} seed {}", r.spec.label(), r.seed),
                message: e.to_string(),
            },
        )?;
        done(r, &res);
    }
    Ok(())
}

/// Seconds from `dir`'s first Slurm submission to now (the wall time of an
/// experiment run by Slurm), if it has one.
pub fn since_first_submission(dir: &Path) -> Option<f64> {
    let rec = read_record(dir).ok()??;
    let t = rec.submissions.first()?.submitted_at;
    Some((unix_now() - t).max(0.0))
}

/// Seconds since the Unix epoch.
pub(crate) fn unix_now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("nsrl-backend-{}-{name}", std::process::id()));
        std::fs::remove_dir_all(&d).ok();
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_folder_is_owned_by_its_record_or_by_local_if_it_has_runs() {
        let d = tmp("owner");
        assert_eq!(owner(&d).unwrap(), None);
        check_owner(&d, Backend::Slurm).unwrap();
        std::fs::create_dir_all(d.join("cartpole__ppo__0")).unwrap();
        std::fs::write(d.join("cartpole__ppo__0/config.toml"), "").unwrap();
        assert_eq!(owner(&d).unwrap(), Some(Backend::Local));
        let e = check_owner(&d, Backend::Slurm).unwrap_err().to_string();
        assert!(e.contains("local backend") && e.contains("--resume"), "{e}");
        write_record(
            &d,
            &BackendRecord {
                backend: Backend::Slurm,
                submissions: vec![],
            },
        )
        .unwrap();
        let e = check_owner(&d, Backend::Local).unwrap_err().to_string();
        assert!(
            e.contains("--backend slurm") && e.contains("nsrl status"),
            "{e}"
        );
        check_owner(&d, Backend::Slurm).unwrap();
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn runs_are_numbered_in_method_seed_order() {
        let reg = Registry::builtin();
        let mut cfg = ExperimentConfig::new("t", "cartpole", 10, 2, &["ppo", "darl-plus"]);
        cfg.first_seed = 3;
        let p = plan(&reg, &cfg).unwrap();
        let names: Vec<&str> = p.iter().map(|r| r.dir_name.as_str()).collect();
        assert_eq!(
            names,
            [
                "cartpole__ppo__3",
                "cartpole__ppo__4",
                "cartpole__darl-plus__3",
                "cartpole__darl-plus__4"
            ]
        );
        let names: Vec<String> = names.iter().map(|n| n.to_string()).collect();
        let rec = BackendRecord {
            backend: Backend::Slurm,
            submissions: vec![
                Submission {
                    array_job: "7".into(),
                    report_job: None,
                    submitted_at: 0.0,
                    tasks: vec![names[..2].to_vec(), names[2..].to_vec()],
                    options: Default::default(),
                },
                Submission {
                    array_job: "9".into(),
                    report_job: Some("10".into()),
                    submitted_at: 1.0,
                    tasks: vec![vec![names[3].clone()]],
                    options: Default::default(),
                },
            ],
        };
        assert_eq!(
            rec.task_of(&names[1])
                .map(|(s, t)| (s.array_job.as_str(), t)),
            Some(("7", 0))
        );
        assert_eq!(
            rec.task_of(&names[3])
                .map(|(s, t)| (s.array_job.as_str(), t)),
            Some(("9", 0))
        );
        assert!(rec.task_of("cartpole__ppo__9").is_none());
    }
}
