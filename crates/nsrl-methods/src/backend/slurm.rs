//! The Slurm backend: an experiment's unfinished runs as one job array
//! (`sbatch --array`), each task running a few runs with `nsrl run-task`,
//! and a job after them (`--dependency=afterany`) that runs `nsrl report`.
//!
//! [`submit`] checks everything first (sbatch on PATH, the partition, the
//! experiment and what its folder holds, no task of an earlier submission
//! still queued), then writes into `DIR/slurm/` the two scripts it submits
//! (`submit-K.sh`, `report-K.sh` for the K-th submission; their logs go to
//! `slurm/logs/`) and records the job ids in `backend.json`
//! ([`super::BackendRecord`]). Finished runs are never submitted again; an
//! interrupted run is rerun by its next task from its seed and keeps every
//! row it logged ([`crate::run`]'s resume).
//!
//! Slurm's commands run as child processes, with the environment of this
//! one (`SLURM_CONF` included); sbatch passes that environment on to the
//! tasks, as it does by default.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Serialize};

use super::{
    plan, read_record, unix_now, write_record, Backend, BackendError, BackendRecord, Submission,
    SLURM_DIR,
};
use crate::config::ExperimentConfig;
use crate::error::ExperimentError;
use crate::experiment;
use crate::registry::Registry;
use crate::run::folder::{write_atomic, FolderLock};

/// The most runs one array task may run.
pub const MAX_RUNS_PER_TASK: usize = 10_000;

/// What a submission asks Slurm for. `None` leaves a setting to the
/// cluster's defaults.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time` (Slurm's formats: `MM`, `HH:MM:SS`, `D-HH`, ...).
    pub time: Option<String>,
    /// `--cpus-per-task` (default 1: a run uses one core).
    pub cpus_per_task: Option<u32>,
    /// `--mem` (`4G`, `500M`, ...).
    pub mem: Option<String>,
    /// More sbatch arguments, passed as given (`--qos=high`, `--account=x`).
    pub sbatch_args: Vec<String>,
    /// Runs per array task (default 1).
    pub runs_per_task: Option<usize>,
}

impl SlurmOptions {
    /// Checks the values: none empty or holding a control character, at
    /// least one CPU and one run per task.
    pub fn check(&self) -> Result<(), BackendError> {
        let text = [
            ("--partition", self.partition.as_deref()),
            ("--time", self.time.as_deref()),
            ("--mem", self.mem.as_deref()),
        ]
        .into_iter()
        .filter_map(|(k, v)| v.map(|v| (k, v)))
        .chain(
            self.sbatch_args
                .iter()
                .map(|v| ("--sbatch-arg", v.as_str())),
        );
        for (k, v) in text {
            if v.trim().is_empty() || v.chars().any(char::is_control) {
                return Err(BackendError::Invalid(format!(
                    "{k} {v:?} is invalid; allowed: a non-empty value without control characters"
                )));
            }
        }
        if self.cpus_per_task == Some(0) {
            return Err(BackendError::Invalid(
                "--cpus-per-task 0 is invalid; allowed: 1 or more".into(),
            ));
        }
        if let Some(n) = self.runs_per_task {
            if !(1..=MAX_RUNS_PER_TASK).contains(&n) {
                return Err(BackendError::Invalid(format!(
                    "--runs-per-task {n} is invalid; allowed: 1..={MAX_RUNS_PER_TASK}"
                )));
            }
        }
        Ok(())
    }

    /// These options, with each one not set here taken from `earlier` (a
    /// resume keeps what the experiment was submitted with).
    pub fn or(&self, earlier: &SlurmOptions) -> SlurmOptions {
        SlurmOptions {
            partition: self.partition.clone().or(earlier.partition.clone()),
            time: self.time.clone().or(earlier.time.clone()),
            cpus_per_task: self.cpus_per_task.or(earlier.cpus_per_task),
            mem: self.mem.clone().or(earlier.mem.clone()),
            sbatch_args: if self.sbatch_args.is_empty() {
                earlier.sbatch_args.clone()
            } else {
                self.sbatch_args.clone()
            },
            runs_per_task: self.runs_per_task.or(earlier.runs_per_task),
        }
    }

    /// The sbatch arguments shared by the array and the report job.
    fn common_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(p) = &self.partition {
            a.push(format!("--partition={p}"));
        }
        if let Some(t) = &self.time {
            a.push(format!("--time={t}"));
        }
        if let Some(m) = &self.mem {
            a.push(format!("--mem={m}"));
        }
        a.extend(self.sbatch_args.iter().cloned());
        a
    }
}

/// What [`submit`] did.
#[derive(Debug, Clone, PartialEq)]
pub enum Submitted {
    /// The unfinished runs were submitted.
    Jobs {
        /// The submission as recorded in `backend.json`.
        submission: Box<Submission>,
        /// Runs submitted.
        runs: usize,
        /// Runs already finished (kept, not submitted).
        kept: usize,
    },
    /// Every run is finished already: nothing was submitted.
    AllDone,
}

/// A Slurm command's output, or its error as one line.
pub(crate) fn slurm_cmd(cmd: &str, args: &[String]) -> Result<String, BackendError> {
    let out = Command::new(cmd).args(args).output().map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            if cmd == "sbatch" {
                BackendError::NoSbatch
            } else {
                BackendError::Slurm {
                    command: cmd.into(),
                    message: format!("{cmd} is not on PATH"),
                }
            }
        } else {
            BackendError::Slurm {
                command: cmd.into(),
                message: e.to_string(),
            }
        }
    })?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    } else {
        Err(BackendError::Slurm {
            command: cmd.into(),
            message: last_line(&String::from_utf8_lossy(&out.stderr))
                .unwrap_or_else(|| format!("exit status {}", out.status)),
        })
    }
}

/// The last non-empty line of `text`, trimmed.
pub(crate) fn last_line(text: &str) -> Option<String> {
    text.lines()
        .rev()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .map(String::from)
}

/// The cluster's partitions (`sinfo`).
pub fn partitions() -> Result<Vec<String>, BackendError> {
    let out = slurm_cmd("sinfo", &["-h".into(), "-o".into(), "%R".into()])?;
    let mut p: Vec<String> = out
        .lines()
        .map(|l| l.trim().to_string())
        .filter(|l| !l.is_empty())
        .collect();
    p.dedup();
    Ok(p)
}

/// `s` quoted for a POSIX shell.
fn sh_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// `s` with `%` doubled (sbatch's file-name patterns).
fn pct_escape(s: &str) -> String {
    s.replace('%', "%%")
}

/// `p` as UTF-8 text (a script names it).
fn utf8(p: &Path) -> Result<String, BackendError> {
    p.to_str().map(String::from).ok_or_else(|| {
        BackendError::Invalid(format!(
            "{}: a folder for --backend slurm must have a UTF-8 path",
            p.display()
        ))
    })
}

/// The job id in `sbatch --parsable`'s output (`123` or `123;cluster`).
fn job_id(out: &str) -> Option<String> {
    let id = out.trim().split(';').next()?.trim();
    (!id.is_empty() && id.chars().all(|c| c.is_ascii_digit())).then(|| id.to_string())
}

/// Slurm states of a job that is not over yet.
pub(crate) fn is_active(state: &str) -> bool {
    matches!(
        state,
        "PENDING"
            | "CONFIGURING"
            | "RUNNING"
            | "COMPLETING"
            | "SUSPENDED"
            | "REQUEUED"
            | "REQUEUE_FED"
            | "REQUEUE_HOLD"
            | "RESIZING"
            | "SIGNALING"
            | "STAGE_OUT"
            | "STOPPED"
            | "RESV_DEL_HOLD"
    )
}

/// The queue's state of each of `jobs` (array tasks as `A_i`), from
/// `squeue` (which also lists jobs that ended a few minutes ago). Jobs the
/// controller no longer knows are absent.
pub fn queue_states(
    jobs: &[String],
) -> Result<std::collections::BTreeMap<String, String>, BackendError> {
    let mut m = std::collections::BTreeMap::new();
    if jobs.is_empty() {
        return Ok(m);
    }
    let args: Vec<String> = [
        "-h",
        "-r",
        "--states=all",
        "-o",
        "%i|%T",
        "-j",
        &jobs.join(","),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let out = match slurm_cmd("squeue", &args) {
        Ok(o) => o,
        // Every id given has left the controller's memory.
        Err(BackendError::Slurm { message, .. }) if message.contains("Invalid job id") => {
            return Ok(m)
        }
        Err(e) => return Err(e),
    };
    for l in out.lines() {
        if let Some((id, state)) = l.trim().split_once('|') {
            m.insert(id.to_string(), state.trim().to_string());
        }
    }
    Ok(m)
}

/// Submits `cfg`'s unfinished runs from `dir` (made or resumed): see the
/// module docs. `nsrl` is the binary the tasks run (the same path on every
/// node: a shared filesystem).
pub fn submit(
    reg: &Registry,
    cfg: &ExperimentConfig,
    dir: &Path,
    opts: &SlurmOptions,
    nsrl: &Path,
) -> Result<Submitted, BackendError> {
    opts.check()?;
    reg.check(cfg)?;
    // sbatch first: without it nothing is touched.
    slurm_cmd("sbatch", &["--version".into()])?;
    // The folder, the options and the partition before anything is written
    // (the folder is checked again once it is locked).
    experiment::check_experiment_on(reg, cfg, dir, Backend::Slurm)?;
    let merged = |rec: &Option<BackendRecord>| match rec.as_ref().and_then(|r| r.submissions.last())
    {
        Some(s) => opts.or(&s.options),
        None => opts.clone(),
    };
    if let Some(p) = &merged(&read_record(dir)?).partition {
        let known = partitions()?;
        if !known.contains(p) {
            return Err(BackendError::UnknownPartition {
                name: p.clone(),
                known: known.join(", "),
            });
        }
    }
    let _lock = FolderLock::acquire(dir)?;
    experiment::check_experiment_on(reg, cfg, dir, Backend::Slurm)?;
    let dir = dir
        .canonicalize()
        .map_err(|e| ExperimentError::io(dir, e))?;
    let rec = read_record(&dir)?;
    let opts = merged(&rec);
    let mut rec = rec.unwrap_or(BackendRecord {
        backend: Backend::Slurm,
        submissions: Vec::new(),
    });
    check_none_active(&rec, &dir)?;
    let runs = plan(reg, cfg)?;
    let todo: Vec<usize> = runs
        .iter()
        .filter(|r| !dir.join(&r.dir_name).join("run.json").exists())
        .map(|r| r.index)
        .collect();
    if todo.is_empty() {
        return Ok(Submitted::AllDone);
    }
    let tasks: Vec<Vec<usize>> = todo
        .chunks(opts.runs_per_task.unwrap_or(1))
        .map(<[usize]>::to_vec)
        .collect();
    let task_runs: Vec<Vec<String>> = tasks
        .iter()
        .map(|t| t.iter().map(|&i| runs[i].dir_name.clone()).collect())
        .collect();
    let sdir = dir.join(SLURM_DIR);
    let logs = sdir.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| ExperimentError::io(&logs, e))?;
    write_atomic(&dir.join("experiment.toml"), cfg.to_toml()?.as_bytes())?;
    let k = rec.submissions.len() + 1;
    let (dir_s, logs_s, nsrl_s) = (utf8(&dir)?, utf8(&logs)?, utf8(nsrl)?);
    let job_name = format!("nsrl-{}", cfg.name);

    // The array.
    let mut array_args = vec![
        "--parsable".to_string(),
        format!("--job-name={job_name}"),
        format!("--array=0-{}", tasks.len() - 1),
        format!("--output={}/%A_%a.out", pct_escape(&logs_s)),
        format!("--error={}/%A_%a.err", pct_escape(&logs_s)),
        format!("--chdir={dir_s}"),
        format!("--cpus-per-task={}", opts.cpus_per_task.unwrap_or(1)),
    ];
    array_args.extend(opts.common_args());
    let script = sdir.join(format!("submit-{k}.sh"));
    array_args.push(utf8(&script)?);
    let mut text = format!(
        "#!/bin/bash\n# Submission {k} of experiment '{}', written by `nsrl run --backend slurm`:\n#   sbatch {}\n# Array task i runs the runs RUNS[i] (indices in (method, seed) order):\n",
        cfg.name,
        array_args.iter().map(|a| sh_quote(a)).collect::<Vec<_>>().join(" ")
    );
    for (i, t) in task_runs.iter().enumerate() {
        text.push_str(&format!("#   {i}: {}\n", t.join(" ")));
    }
    let list: Vec<String> = tasks
        .iter()
        .map(|t| {
            let ix: Vec<String> = t.iter().map(|r| r.to_string()).collect();
            format!("'{}'", ix.join(" "))
        })
        .collect();
    text.push_str(&format!(
        "RUNS=({})\nexec {} run-task {} ${{RUNS[$SLURM_ARRAY_TASK_ID]}}\n",
        list.join(" "),
        sh_quote(&nsrl_s),
        sh_quote(&dir_s)
    ));
    write_atomic(&script, text.as_bytes())?;
    let out = slurm_cmd("sbatch", &array_args).map_err(|e| rejected(e, "job array"))?;
    let array = job_id(&out).ok_or_else(|| BackendError::Rejected {
        what: "job array".into(),
        message: format!("unexpected output {:?}", out.trim()),
    })?;
    let mut sub = Submission {
        array_job: array.clone(),
        report_job: None,
        submitted_at: unix_now(),
        tasks: task_runs,
        options: opts.clone(),
    };
    rec.submissions.push(sub.clone());
    write_record(&dir, &rec)?;

    // The report, after every task however it ended.
    let mut report_args = vec![
        "--parsable".to_string(),
        format!("--job-name={job_name}-report"),
        format!("--dependency=afterany:{array}"),
        format!("--output={}/%j.report.out", pct_escape(&logs_s)),
        format!("--error={}/%j.report.err", pct_escape(&logs_s)),
        format!("--chdir={dir_s}"),
        "--cpus-per-task=1".to_string(),
    ];
    report_args.extend(opts.common_args());
    let rscript = sdir.join(format!("report-{k}.sh"));
    report_args.push(utf8(&rscript)?);
    let rtext = format!(
        "#!/bin/bash\n# The report of submission {k} of experiment '{}', after job {array}:\n#   sbatch {}\nexec {} report {}\n",
        cfg.name,
        report_args.iter().map(|a| sh_quote(a)).collect::<Vec<_>>().join(" "),
        sh_quote(&nsrl_s),
        sh_quote(&dir_s)
    );
    write_atomic(&rscript, rtext.as_bytes())?;
    let refused = |message: String| BackendError::ReportRejected {
        array: array.clone(),
        dir: dir_s.clone(),
        message: format!("{message} ({})", rscript.display()),
    };
    let report = match slurm_cmd("sbatch", &report_args) {
        Ok(o) => job_id(&o).ok_or_else(|| refused(format!("unexpected output {:?}", o.trim())))?,
        Err(BackendError::Slurm { message, .. }) => return Err(refused(message)),
        Err(e) => return Err(refused(e.to_string())),
    };
    sub.report_job = Some(report.clone());
    if let Some(last) = rec.submissions.last_mut() {
        last.report_job = Some(report);
    }
    write_record(&dir, &rec)?;
    Ok(Submitted::Jobs {
        runs: todo.len(),
        kept: runs.len() - todo.len(),
        submission: Box::new(sub),
    })
}

/// A failed sbatch as a refused submission (sbatch's own line kept).
fn rejected(e: BackendError, what: &str) -> BackendError {
    match e {
        BackendError::Slurm { message, .. } => BackendError::Rejected {
            what: what.into(),
            message,
        },
        e => e,
    }
}

/// Refuses a new submission while a task of an earlier one is queued or
/// running (it would run the same runs twice at once).
fn check_none_active(rec: &BackendRecord, dir: &Path) -> Result<(), BackendError> {
    let ids: Vec<String> = rec
        .submissions
        .iter()
        .map(|s| s.array_job.clone())
        .collect();
    let states = queue_states(&ids)?;
    let mut jobs: Vec<String> = Vec::new();
    let mut n = 0;
    for (id, st) in &states {
        let base = id.split('_').next().unwrap_or(id).to_string();
        if ids.contains(&base) && is_active(st) {
            n += 1;
            if !jobs.contains(&base) {
                jobs.push(base);
            }
        }
    }
    if n > 0 {
        return Err(BackendError::Active {
            dir: dir.display().to_string(),
            n,
            jobs: jobs.join(","),
        });
    }
    Ok(())
}

/// The path of the binary the tasks run: this one.
pub fn this_binary() -> Result<PathBuf, BackendError> {
    std::env::current_exe().map_err(|e| {
        BackendError::Invalid(format!(
            "cannot find the nsrl binary's path for the Slurm script: {e}"
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_are_checked_and_a_resume_keeps_the_earlier_ones() {
        let bad = SlurmOptions {
            partition: Some("a\nb".into()),
            ..Default::default()
        };
        assert!(bad.check().unwrap_err().to_string().contains("--partition"));
        let bad = SlurmOptions {
            runs_per_task: Some(0),
            ..Default::default()
        };
        assert!(bad
            .check()
            .unwrap_err()
            .to_string()
            .contains("--runs-per-task"));
        let first = SlurmOptions {
            partition: Some("gpu".into()),
            time: Some("10".into()),
            sbatch_args: vec!["--qos=low".into()],
            ..Default::default()
        };
        let now = SlurmOptions {
            time: Some("20".into()),
            ..Default::default()
        };
        let o = now.or(&first);
        assert_eq!(o.partition.as_deref(), Some("gpu"));
        assert_eq!(o.time.as_deref(), Some("20"));
        assert_eq!(o.sbatch_args, ["--qos=low"]);
    }

    #[test]
    fn scripts_quote_and_sbatch_ids_parse() {
        assert_eq!(sh_quote("a'b c"), r"'a'\''b c'");
        assert_eq!(pct_escape("/x/100%"), "/x/100%%");
        assert_eq!(job_id("123\n").as_deref(), Some("123"));
        assert_eq!(job_id("45;cluster\n").as_deref(), Some("45"));
        assert_eq!(job_id("Submitted batch job 4"), None);
        assert_eq!(last_line("a\nb\n\n").as_deref(), Some("b"));
    }
}
