//! The run-folder format, shared by `nsrl run` (one folder per method and
//! seed of an experiment) and `nsrl train` (one learner):
//!
//! * `config.toml`: the resolved configuration;
//! * `episodes.csv`: [`EPISODES_HEADER`], one row per finished episode,
//!   appended as the run goes (`episode` from 0, `env_step` = env steps of
//!   the run when it finished, `update` = updates done when it finished,
//!   `stage` = the hidden stage, ground truth for logs only);
//! * `updates.csv`: `update,env_step,episodes` and the method's metrics,
//!   one row per update (metric names namespaced as CleanRL's:
//!   `losses/approx_kl`, `charts/learning_rate`, ...);
//! * `detections.csv`: [`DETECTIONS_HEADER`], one row per declared change
//!   (`episode` = episodes finished when it was declared);
//! * `run.json`: written last, atomically: marks the run finished.
//!
//! Logs are appended and flushed as rows are produced, so a killed run
//! keeps every row it wrote; whole files are replaced only atomically
//! ([`write_atomic`]).

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{ExperimentError, Result};

/// The header of `episodes.csv`.
pub const EPISODES_HEADER: &str =
    "episode,env_step,update,stage,charts/episodic_return,charts/episodic_length";
/// The header of `detections.csv`.
pub const DETECTIONS_HEADER: &str =
    "update,episode,env_step,detect/p_value,detect/score,detect/extent";
/// The first columns of `updates.csv` (the method's metrics follow).
pub const UPDATES_PREFIX: &str = "update,env_step,episodes";

/// One finished episode, as logged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeRow {
    /// Index in the run, from 0.
    pub episode: u64,
    /// Env steps of the run when it finished.
    pub env_step: u64,
    /// Updates done when it finished.
    pub update: u64,
    /// Hidden stage (ground truth).
    pub stage: usize,
    /// Undiscounted return.
    pub ret: f64,
    /// Length in steps.
    pub length: u64,
}

impl EpisodeRow {
    /// The CSV line (no newline).
    pub fn line(&self) -> String {
        format!(
            "{},{},{},{},{},{}",
            self.episode, self.env_step, self.update, self.stage, self.ret, self.length
        )
    }
}

/// A finished run's record (`run.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Method (or learner) name.
    pub method: String,
    /// Seed.
    pub seed: u64,
    /// Episodes run.
    pub episodes: u64,
    /// Env steps taken.
    pub env_steps: u64,
    /// Updates done.
    pub updates: u64,
    /// Wall time of the run, seconds (of the last, completing attempt).
    pub wall_s: f64,
    /// Env steps per second (learning included).
    pub steps_per_s: f64,
    /// True change points of the run's environment.
    pub change_points: Vec<u64>,
    /// The method's counters (solver outcomes, projections, changes acted on).
    pub counters: std::collections::BTreeMap<String, u64>,
    /// Anything else the run reports (e.g. `nsrl train`'s last update).
    #[serde(default, skip_serializing_if = "serde_json::Map::is_empty")]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

/// An advisory lock on a folder (`.nsrl.lock` in it, holding the owner's
/// pid), held as long as the value lives: a second `nsrl run`, `nsrl
/// report` or `nsrl train` on the same folder is refused with the owner's
/// pid instead of interleaving its rows with the first one's. The operating
/// system releases the lock when the process ends, however it ends.
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
}

impl FolderLock {
    /// Creates `dir` if needed and locks it.
    pub fn acquire(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| ExperimentError::io(dir, e))?;
        let path = dir.join(".nsrl.lock");
        let io = |e| ExperimentError::io(&path, e);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {
                file.set_len(0).map_err(io)?;
                write!(file, "{}", std::process::id()).map_err(io)?;
                file.flush().map_err(io)?;
                Ok(Self { _file: file })
            }
            Err(std::fs::TryLockError::WouldBlock) => {
                let pid = std::fs::read_to_string(&path).unwrap_or_default();
                let by = match pid.trim() {
                    "" => "another process".to_string(),
                    p => format!("pid {p}"),
                };
                Err(ExperimentError::Busy {
                    dir: dir.display().to_string(),
                    by,
                })
            }
            Err(std::fs::TryLockError::Error(e)) => Err(io(e)),
        }
    }
}

/// Writes `bytes` to `path` atomically (temp file in the same folder, then
/// rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(|e| ExperimentError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| ExperimentError::io(path, e))?;
    Ok(())
}

/// An append-only CSV log. Opened on an existing file it keeps the rows
/// there and, as the run regenerates them (resume by deterministic rerun),
/// checks each regenerated row against the kept one instead of writing it;
/// rows past the kept ones are appended. A torn last line (killed
/// mid-write) is dropped first.
#[derive(Debug)]
pub struct ReplayLog {
    path: PathBuf,
    existing: Vec<String>,
    pos: usize,
    file: File,
}

impl ReplayLog {
    /// Opens (or creates) the log at `path` with `header`.
    pub fn open(path: &Path, header: &str) -> Result<Self> {
        let io = |e| ExperimentError::io(path, e);
        let mut existing = Vec::new();
        if path.exists() {
            let f = File::open(path).map_err(io)?;
            let mut lines = BufReader::new(f).lines();
            let first = lines.next().transpose().map_err(io)?;
            if first.as_deref() != Some(header) {
                return Err(ExperimentError::Resume(format!(
                    "{} does not start with the header `{header}`",
                    path.display()
                )));
            }
            for l in lines {
                let l = l.map_err(io)?;
                if !l.is_empty() {
                    existing.push(l);
                }
            }
            let text = std::fs::read_to_string(path).map_err(io)?;
            if !text.ends_with('\n') {
                existing.pop();
                let mut keep = String::from(header);
                keep.push('\n');
                for l in &existing {
                    keep.push_str(l);
                    keep.push('\n');
                }
                write_atomic(path, keep.as_bytes())?;
            }
        } else {
            std::fs::write(path, format!("{header}\n")).map_err(io)?;
        }
        let file = OpenOptions::new().append(true).open(path).map_err(io)?;
        Ok(Self {
            path: path.to_path_buf(),
            existing,
            pos: 0,
            file,
        })
    }

    /// Rows kept from an earlier attempt.
    pub fn kept(&self) -> &[String] {
        &self.existing
    }

    /// Treats the kept rows as done: later rows are appended after them
    /// unchecked (a run continued from a checkpoint, not rerun).
    pub fn skip_kept(&mut self) {
        self.pos = self.existing.len();
    }

    /// Logs one row (checks it against the kept row at this position, if any).
    pub fn row(&mut self, line: &str) -> Result<()> {
        if self.pos < self.existing.len() {
            if self.existing[self.pos] != line {
                return Err(ExperimentError::Resume(format!(
                    "{} line {}: logged `{}` but the rerun gives `{line}`; the run is not reproducible, start it afresh",
                    self.path.display(),
                    self.pos + 2,
                    self.existing[self.pos]
                )));
            }
        } else {
            writeln!(self.file, "{line}").map_err(|e| ExperimentError::io(&self.path, e))?;
        }
        self.pos += 1;
        Ok(())
    }

    /// Flushes the file.
    pub fn flush(&mut self) -> Result<()> {
        self.file
            .flush()
            .map_err(|e| ExperimentError::io(&self.path, e))
    }
}

/// The logs of one run folder.
pub struct RunLogs {
    /// `episodes.csv`.
    pub episodes: ReplayLog,
    /// `updates.csv`.
    pub updates: ReplayLog,
    /// `detections.csv`.
    pub detections: ReplayLog,
}

impl RunLogs {
    /// Opens the three logs of `dir`; `metrics` are the names of the
    /// per-update metrics.
    pub fn open(dir: &Path, metrics: &[String]) -> Result<Self> {
        let mut uh = String::from(UPDATES_PREFIX);
        for m in metrics {
            uh.push(',');
            uh.push_str(m);
        }
        Ok(Self {
            episodes: ReplayLog::open(&dir.join("episodes.csv"), EPISODES_HEADER)?,
            updates: ReplayLog::open(&dir.join("updates.csv"), &uh)?,
            detections: ReplayLog::open(&dir.join("detections.csv"), DETECTIONS_HEADER)?,
        })
    }

    /// Logs one update's row of `updates.csv`.
    pub fn update(
        &mut self,
        update: u64,
        env_step: u64,
        episodes: u64,
        metrics: &[f64],
    ) -> Result<()> {
        let mut line = format!("{update},{env_step},{episodes}");
        for v in metrics {
            line.push_str(&format!(",{v}"));
        }
        self.updates.row(&line)
    }

    /// [`ReplayLog::skip_kept`] on all three.
    pub fn skip_kept(&mut self) {
        self.episodes.skip_kept();
        self.updates.skip_kept();
        self.detections.skip_kept();
    }

    /// Flushes all three.
    pub fn flush(&mut self) -> Result<()> {
        self.episodes.flush()?;
        self.updates.flush()?;
        self.detections.flush()
    }
}

/// `Some(v)` as `v`, `None` as an empty field.
pub fn opt(x: Option<f64>) -> String {
    x.map(|v| format!("{v}")).unwrap_or_default()
}

/// A finished run read back from its folder.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Its record.
    pub record: RunRecord,
    /// The return of every episode.
    pub returns: Vec<f64>,
    /// Episodes at which a change was declared.
    pub detections: Vec<u64>,
}

/// One column of a CSV file, by header name, parsed.
fn column<T: std::str::FromStr>(path: &Path, name: &str) -> Result<Vec<T>> {
    let bad = |e: String| ExperimentError::Resume(format!("{}: {e}", path.display()));
    let mut rdr = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    let headers = rdr.headers().map_err(|e| bad(e.to_string()))?;
    let i = headers
        .iter()
        .position(|h| h == name)
        .ok_or_else(|| bad(format!("no column `{name}`")))?;
    let mut out = Vec::new();
    for (line, r) in rdr.records().enumerate() {
        let r = r.map_err(|e| bad(e.to_string()))?;
        let v = r.get(i).unwrap_or("");
        out.push(
            v.parse()
                .map_err(|_| bad(format!("line {}: bad {name} `{v}`", line + 2)))?,
        );
    }
    Ok(out)
}

/// Reads a finished run's folder.
pub fn read_run(dir: &Path) -> Result<RunResult> {
    let p = dir.join("run.json");
    let text = std::fs::read_to_string(&p).map_err(|e| ExperimentError::io(&p, e))?;
    let record: RunRecord = serde_json::from_str(&text)
        .map_err(|e| ExperimentError::Resume(format!("{}: {e}", p.display())))?;
    Ok(RunResult {
        record,
        returns: column(&dir.join("episodes.csv"), "charts/episodic_return")?,
        detections: column(&dir.join("detections.csv"), "episode")?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_locked_folder_is_refused_with_its_owner() {
        let dir = std::env::temp_dir().join(format!("nsrl-lock-{}", std::process::id()));
        let first = FolderLock::acquire(&dir).unwrap();
        let e = FolderLock::acquire(&dir).unwrap_err().to_string();
        assert!(
            e.contains("in use") && e.contains(&format!("pid {}", std::process::id())),
            "{e}"
        );
        drop(first);
        let again = FolderLock::acquire(&dir).unwrap();
        drop(again);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn replay_checks_kept_rows_and_drops_a_torn_line() {
        let dir = std::env::temp_dir().join(format!("nsrl-replay-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("log.csv");
        std::fs::write(&p, "a,b\n1,2\n3,4\n5,").unwrap();
        let mut log = ReplayLog::open(&p, "a,b").unwrap();
        assert_eq!(log.kept(), ["1,2", "3,4"]);
        log.row("1,2").unwrap();
        let e = log.row("3,5").unwrap_err().to_string();
        assert!(
            e.contains("line 3") && e.contains("not reproducible"),
            "{e}"
        );
        let mut log = ReplayLog::open(&p, "a,b").unwrap();
        for r in ["1,2", "3,4", "5,6"] {
            log.row(r).unwrap();
        }
        log.flush().unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "a,b\n1,2\n3,4\n5,6\n");
        let e = ReplayLog::open(&p, "a,c").unwrap_err().to_string();
        assert!(e.contains("header"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
