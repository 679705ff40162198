//! `nsrl status DIR`: the state of every run of an experiment folder.
//!
//! A run is **done** when its folder holds `run.json`, whatever ran it.
//! Otherwise, for a folder of the Slurm backend, its state is that of the
//! array task of its latest submission ([`super::BackendRecord::task_of`]),
//! found in this order:
//!
//! 1. `squeue` (pending and running tasks, and those that ended in the last
//!    few minutes, the controller's `MinJobAge`);
//! 2. `sacct`, where accounting is enabled (without `slurmdbd` it answers
//!    "accounting storage is disabled", and the report says so);
//! 3. the task's own log, `slurm/logs/A_i.err`: Slurm writes
//!    `*** JOB .. CANCELLED AT .. ***` there when a task is cancelled, and
//!    nsrl's last line there is its error.
//!
//! A failed or cancelled run carries the last line of its task's stderr.

use std::collections::BTreeMap;
use std::path::Path;

use super::slurm::{is_active, last_line, queue_states, slurm_cmd};
use super::{plan, read_record, Backend, BackendError, SLURM_DIR};
use crate::experiment;
use crate::registry::Registry;

/// The state of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    /// Finished (`run.json` written).
    Done,
    /// Its task runs.
    Running,
    /// Its task waits in the queue (or runs an earlier run of its task).
    Pending,
    /// Its task ended without finishing it (an error, a time limit, a node
    /// failure).
    Failed,
    /// Its task was cancelled (`scancel`).
    Cancelled,
    /// Never submitted (or a local run not finished).
    Unfinished,
    /// Slurm could not be asked.
    Unknown,
}

impl RunState {
    /// The state's name as printed.
    pub fn name(self) -> &'static str {
        match self {
            RunState::Done => "done",
            RunState::Running => "running",
            RunState::Pending => "pending",
            RunState::Failed => "failed",
            RunState::Cancelled => "cancelled",
            RunState::Unfinished => "unfinished",
            RunState::Unknown => "unknown",
        }
    }
}

/// One run's line of the status.
#[derive(Debug, Clone, PartialEq)]
pub struct RunStatus {
    /// Its folder's name.
    pub name: String,
    /// Its state.
    pub state: RunState,
    /// The Slurm task of its latest submission (`A_i`).
    pub job: Option<String>,
    /// Why it failed (its task's last stderr line), or what to do.
    pub note: Option<String>,
}

/// The status of an experiment folder.
#[derive(Debug, Clone, PartialEq)]
pub struct Status {
    /// The experiment's name.
    pub name: String,
    /// The folder's backend.
    pub backend: Backend,
    /// Every run, in (method, seed) order.
    pub runs: Vec<RunStatus>,
    /// The latest report job and its state.
    pub report: Option<(String, String)>,
    /// Notes on where the states came from.
    pub notes: Vec<String>,
}

impl Status {
    /// Whether every run is done.
    pub fn all_done(&self) -> bool {
        self.runs.iter().all(|r| r.state == RunState::Done)
    }

    /// How many runs are in each state, as `2 done, 1 running`.
    pub fn counts(&self) -> String {
        let mut c: Vec<(RunState, usize)> = Vec::new();
        for r in &self.runs {
            match c.iter_mut().find(|(s, _)| *s == r.state) {
                Some((_, n)) => *n += 1,
                None => c.push((r.state, 1)),
            }
        }
        c.iter()
            .map(|(s, n)| format!("{n} {}", s.name()))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The state of a task that Slurm reports as `state`.
fn from_slurm(state: &str) -> RunState {
    match state {
        "RUNNING" | "COMPLETING" | "SIGNALING" | "STAGE_OUT" => RunState::Running,
        "CANCELLED" => RunState::Cancelled,
        s if is_active(s) => RunState::Pending,
        _ => RunState::Failed,
    }
}

/// `A_[0-3,7]` (as sacct may print a pending array) as `A_0 .. A_3, A_7`.
fn expand_array(id: &str) -> Vec<String> {
    let Some((base, rest)) = id.split_once("_[") else {
        return vec![id.to_string()];
    };
    let list = rest.trim_end_matches(']');
    let list = list.split('%').next().unwrap_or(list);
    let mut out = Vec::new();
    for part in list.split(',') {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                    out.extend((a..=b.min(a + 100_000)).map(|i| format!("{base}_{i}")));
                }
            }
            None => out.push(format!("{base}_{part}")),
        }
    }
    out
}

/// States from `sacct` (`Err` with its message where accounting is off).
fn accounting_states(jobs: &[String]) -> Result<BTreeMap<String, String>, String> {
    let args: Vec<String> = ["-n", "-P", "-X", "-o", "JobID,State", "-j", &jobs.join(",")]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let out = slurm_cmd("sacct", &args).map_err(|e| match e {
        BackendError::Slurm { message, .. } => message,
        e => e.to_string(),
    })?;
    let mut m = BTreeMap::new();
    for l in out.lines() {
        if let Some((id, state)) = l.trim().split_once('|') {
            // "CANCELLED by 0" -> CANCELLED
            let st = state.split_whitespace().next().unwrap_or("").to_string();
            for id in expand_array(id) {
                m.insert(id, st.clone());
            }
        }
    }
    Ok(m)
}

/// What a task's stderr log says: cancelled or failed, and its last line.
fn from_log(path: &Path) -> Option<(RunState, String)> {
    let text = std::fs::read_to_string(path).ok()?;
    let last = last_line(&text)?;
    let cancelled = text
        .lines()
        .any(|l| l.contains("CANCELLED AT") && !l.contains("DUE TO"));
    Some((
        if cancelled {
            RunState::Cancelled
        } else {
            RunState::Failed
        },
        last,
    ))
}

/// The status of every run of the experiment in `dir`.
pub fn status(reg: &Registry, dir: &Path) -> Result<Status, BackendError> {
    let cfg = experiment::load_experiment(reg, dir)?;
    let runs = plan(reg, &cfg)?;
    let rec = read_record(dir)?;
    let d = dir.display();
    let mut notes = Vec::new();
    let Some(rec) = rec.filter(|r| r.backend == Backend::Slurm) else {
        let runs = runs
            .iter()
            .map(|r| {
                let done = dir.join(&r.dir_name).join("run.json").exists();
                RunStatus {
                    name: r.dir_name.clone(),
                    state: if done {
                        RunState::Done
                    } else {
                        RunState::Unfinished
                    },
                    job: None,
                    note: (!done).then(|| format!("not finished (unless an `nsrl run` is writing it now: `nsrl run --resume {d}`)")),
                }
            })
            .collect();
        return Ok(Status {
            name: cfg.name,
            backend: Backend::Local,
            runs,
            report: None,
            notes,
        });
    };
    // The tasks to ask Slurm about: those of unfinished runs, and the report.
    let mut tasks: Vec<String> = Vec::new();
    for r in &runs {
        if !dir.join(&r.dir_name).join("run.json").exists() {
            if let Some((s, t)) = rec.task_of(&r.dir_name) {
                let id = format!("{}_{t}", s.array_job);
                if !tasks.contains(&id) {
                    tasks.push(id);
                }
            }
        }
    }
    let report_job = rec.submissions.last().and_then(|s| s.report_job.clone());
    let mut ask = tasks.clone();
    ask.extend(report_job.iter().cloned());
    let (queue, queue_ok) = match queue_states(&ask) {
        Ok(q) => (q, true),
        Err(e) => {
            notes.push(format!(
                "{e}; states from the run folders and the task logs only"
            ));
            (BTreeMap::new(), false)
        }
    };
    let unknown: Vec<String> = ask
        .iter()
        .filter(|t| !queue.contains_key(*t))
        .cloned()
        .collect();
    let acct = if unknown.is_empty() {
        BTreeMap::new()
    } else {
        match accounting_states(&unknown) {
            Ok(a) => a,
            Err(m) => {
                notes.push(format!(
                    "accounting is disabled (sacct: {m}): states of tasks that left the queue come from the run folders and the task logs"
                ));
                BTreeMap::new()
            }
        }
    };
    let logs = dir.join(SLURM_DIR).join("logs");
    // Whether a run before `index` in its task is still to finish (the task
    // runs its runs one after the other).
    let earlier_unfinished = |task: &[String], run: &str| {
        task.iter()
            .take_while(|r| *r != run)
            .any(|r| !dir.join(r).join("run.json").exists())
    };
    let mut out = Vec::new();
    for r in &runs {
        let run_dir = dir.join(&r.dir_name);
        let Some((sub, t)) = rec.task_of(&r.dir_name) else {
            let done = run_dir.join("run.json").exists();
            out.push(RunStatus {
                name: r.dir_name.clone(),
                state: if done {
                    RunState::Done
                } else {
                    RunState::Unfinished
                },
                job: None,
                note: (!done).then(|| {
                    format!("not submitted; submit it with `nsrl run --resume {d} --backend slurm`")
                }),
            });
            continue;
        };
        let job = format!("{}_{t}", sub.array_job);
        let log = logs.join(format!("{job}.err"));
        let (state, note) = if run_dir.join("run.json").exists() {
            (RunState::Done, None)
        } else if let Some(st) = queue.get(&job).or_else(|| acct.get(&job)) {
            match from_slurm(st) {
                RunState::Running if earlier_unfinished(&sub.tasks[t], &r.dir_name) => (
                    RunState::Pending,
                    Some("its task runs an earlier run first".to_string()),
                ),
                s @ (RunState::Running | RunState::Pending) => (s, None),
                s => (
                    s,
                    Some(from_log(&log).map(|(_, l)| l).unwrap_or_else(|| {
                        format!("Slurm state {st}, no log ({})", log.display())
                    })),
                ),
            }
        } else if let Some((s, line)) = from_log(&log) {
            (s, Some(line))
        } else if queue_ok {
            (
                RunState::Failed,
                Some("its task left the queue without a log (cancelled before it started?)".into()),
            )
        } else {
            (RunState::Unknown, None)
        };
        out.push(RunStatus {
            name: r.dir_name.clone(),
            state,
            job: Some(job),
            note,
        });
    }
    let report = report_job.map(|id| {
        let st = queue
            .get(&id)
            .or_else(|| acct.get(&id))
            .map(|s| s.to_lowercase())
            .unwrap_or_else(|| {
                if dir.join("summary.json").exists() {
                    "ended (summary.json is there)".into()
                } else {
                    "ended (no summary.json yet)".into()
                }
            });
        (id, st)
    });
    Ok(Status {
        name: cfg.name,
        backend: Backend::Slurm,
        runs: out,
        report,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slurm_states_and_logs_map_to_run_states() {
        assert_eq!(from_slurm("PENDING"), RunState::Pending);
        assert_eq!(from_slurm("RUNNING"), RunState::Running);
        assert_eq!(from_slurm("CANCELLED"), RunState::Cancelled);
        assert_eq!(from_slurm("TIMEOUT"), RunState::Failed);
        assert_eq!(from_slurm("NODE_FAIL"), RunState::Failed);
        assert_eq!(from_slurm("COMPLETED"), RunState::Failed);
        assert_eq!(expand_array("7_[0-2,5%2]"), ["7_0", "7_1", "7_2", "7_5"]);
        assert_eq!(expand_array("7_3"), ["7_3"]);
        let d = std::env::temp_dir().join(format!("nsrl-status-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("a.err");
        std::fs::write(
            &p,
            "slurmstepd-vm: error: *** JOB 4 ON vm CANCELLED AT 2026-12-15T06:04:07 ***\n",
        )
        .unwrap();
        assert_eq!(from_log(&p).unwrap().0, RunState::Cancelled);
        std::fs::write(
            &p,
            "x\nslurmstepd: error: *** JOB 4 ON vm CANCELLED AT 2026-12-15T06:04:07 DUE TO TIME LIMIT ***\n",
        )
        .unwrap();
        assert_eq!(from_log(&p).unwrap().0, RunState::Failed);
        std::fs::write(&p, "error: run ppo seed 0 failed: boom\n\n").unwrap();
        assert_eq!(
            from_log(&p).unwrap(),
            (
                RunState::Failed,
                "error: run ppo seed 0 failed: boom".to_string()
            )
        );
        assert!(from_log(&d.join("missing.err")).is_none());
        std::fs::remove_dir_all(&d).ok();
    }
}
