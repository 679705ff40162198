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
//! * `tb/events.out.tfevents.0.nsrl` ([`TB_DIR`], [`TB_FILE`]): the same
//!   rows as TensorBoard scalars (see [`RunLogs`]);
//! * `run.json`: written last, atomically: marks the run finished.
//!
//! Logs are appended and flushed as rows are produced, so a killed run
//! keeps every row it wrote; whole files are replaced only atomically
//! ([`write_atomic`]). The event file is the exception: it is derived from
//! the CSV files and rewritten from them whenever the logs are opened.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::tensorboard::EventWriter;
use crate::error::{ExperimentError, Result};

/// The header of `episodes.csv`.
pub const EPISODES_HEADER: &str =
    "episode,env_step,update,stage,charts/episodic_return,charts/episodic_length";
/// The header of `detections.csv`.
pub const DETECTIONS_HEADER: &str =
    "update,episode,env_step,detect/p_value,detect/score,detect/extent";
/// The first columns of `updates.csv` (the method's metrics follow).
pub const UPDATES_PREFIX: &str = "update,env_step,episodes";
/// The folder of a run's TensorBoard event file.
pub const TB_DIR: &str = "tb";
/// The name of a run's TensorBoard event file in [`TB_DIR`]. TensorBoard's
/// own writers name the file `events.out.tfevents.<seconds>.<host>`; its
/// readers need only `tfevents` in the name. A fixed name keeps a run
/// folder's set of files independent of when and where it ran, and lets a
/// resumed run replace the file instead of adding a second one, which
/// TensorBoard would merge with the first (every scalar twice).
pub const TB_FILE: &str = "events.out.tfevents.0.nsrl";
/// The TensorBoard tag of the hidden stage of each episode: ground truth,
/// which no method sees.
pub const TAG_STAGE: &str = "ground_truth/stage";
/// The TensorBoard tag with one point per declared change (at its env
/// step; the value is the `episode` column of `detections.csv`).
pub const TAG_CHANGE: &str = "detect/change";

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

    /// Parses a CSV line written by [`EpisodeRow::line`].
    pub fn parse(line: &str) -> Option<Self> {
        let f: Vec<&str> = line.split(',').collect();
        match f[..] {
            [episode, env_step, update, stage, ret, length] => Some(Self {
                episode: episode.parse().ok()?,
                env_step: env_step.parse().ok()?,
                update: update.parse().ok()?,
                stage: stage.parse().ok()?,
                ret: ret.parse().ok()?,
                length: length.parse().ok()?,
            }),
            _ => None,
        }
    }
}

/// One declared change, as logged (`detections.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectionRow {
    /// Updates done when it was declared.
    pub update: u64,
    /// Episodes finished when it was declared.
    pub episode: u64,
    /// Env steps of the run when it was declared.
    pub env_step: u64,
    /// The detector's p-value, if it tests.
    pub p_value: Option<f64>,
    /// Its score (statistic).
    pub score: Option<f64>,
    /// Its extent.
    pub extent: Option<f64>,
}

impl DetectionRow {
    /// The CSV line (no newline; `None` is an empty field).
    pub fn line(&self) -> String {
        format!(
            "{},{},{},{},{},{}",
            self.update,
            self.episode,
            self.env_step,
            opt(self.p_value),
            opt(self.score),
            opt(self.extent)
        )
    }

    /// Parses a CSV line written by [`DetectionRow::line`].
    pub fn parse(line: &str) -> Option<Self> {
        let field = |s: &str| -> Option<Option<f64>> {
            if s.is_empty() {
                Some(None)
            } else {
                s.parse().ok().map(Some)
            }
        };
        let f: Vec<&str> = line.split(',').collect();
        match f[..] {
            [update, episode, env_step, p, score, extent] => Some(Self {
                update: update.parse().ok()?,
                episode: episode.parse().ok()?,
                env_step: env_step.parse().ok()?,
                p_value: field(p)?,
                score: field(score)?,
                extent: field(extent)?,
            }),
            _ => None,
        }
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

    /// Whether the next [`ReplayLog::row`] is checked against a kept row
    /// (rather than appended).
    pub fn replaying(&self) -> bool {
        self.pos < self.existing.len()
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

/// The logs of one run folder: the three CSV files and the TensorBoard
/// event file that mirrors them, written through one place so that both
/// `nsrl run` and `nsrl train` get all four.
///
/// **The event file** (`tb/events.out.tfevents.0.nsrl`) holds, at step =
/// the row's `env_step`:
///
/// * per episode: `charts/episodic_return`, `charts/episodic_length` and
///   [`TAG_STAGE`] (`ground_truth/stage`, the hidden stage: what a method
///   must detect, never shown to it);
/// * per update: every metric column of `updates.csv` under its column name
///   (`losses/policy_loss`, `losses/approx_kl`, `charts/learning_rate`, ...);
/// * per declared change: `detect/p_value`, `detect/score`, `detect/extent`
///   (those the detector reports) and [`TAG_CHANGE`] (`detect/change`, the
///   `episode` column).
///
/// Each value is the CSV's `f64` rounded to `f32` (the type of a TensorBoard
/// scalar). The event file is derived from the CSV files: opening the logs
/// rewrites it from the rows kept there (so a resumed run, rerun or
/// continued from a checkpoint, ends with each row's scalars exactly once),
/// and after that only rows appended to the CSV files add events; a row a
/// rerun regenerates and checks is already in the event file. Events are
/// flushed with every update and declared change; a killed run loses at
/// most the episodes since its last update there, which the next opening
/// restores from `episodes.csv`. `wall_time` is the time of writing.
pub struct RunLogs {
    episodes: ReplayLog,
    updates: ReplayLog,
    detections: ReplayLog,
    metrics: Vec<String>,
    tb: EventWriter,
}

impl RunLogs {
    /// Opens the three logs of `dir` and rewrites its event file from their
    /// rows; `metrics` are the names of the per-update metrics.
    pub fn open(dir: &Path, metrics: &[String]) -> Result<Self> {
        let mut uh = String::from(UPDATES_PREFIX);
        for m in metrics {
            uh.push(',');
            uh.push_str(m);
        }
        let episodes = ReplayLog::open(&dir.join("episodes.csv"), EPISODES_HEADER)?;
        let updates = ReplayLog::open(&dir.join("updates.csv"), &uh)?;
        let detections = ReplayLog::open(&dir.join("detections.csv"), DETECTIONS_HEADER)?;
        let tb_dir = dir.join(TB_DIR);
        std::fs::create_dir_all(&tb_dir).map_err(|e| ExperimentError::io(&tb_dir, e))?;
        let tb = EventWriter::create(&tb_dir.join(TB_FILE))?;
        let mut logs = Self {
            episodes,
            updates,
            detections,
            metrics: metrics.to_vec(),
            tb,
        };
        logs.board_kept_rows()?;
        logs.tb.flush()?;
        Ok(logs)
    }

    /// Writes the events of every kept row, in the order the run produced
    /// them (by env step; at one env step episodes, then the update, then a
    /// declared change).
    fn board_kept_rows(&mut self) -> Result<()> {
        enum Kept {
            Episode(EpisodeRow),
            Update(u64, Vec<f64>),
            Detection(DetectionRow),
        }
        let bad = |log: &ReplayLog, i: usize| {
            ExperimentError::Resume(format!(
                "{} line {}: `{}` is not a row of this file; start the run afresh",
                log.path.display(),
                i + 2,
                log.existing[i]
            ))
        };
        let mut kept: Vec<(u64, u8, Kept)> = Vec::new();
        for (i, l) in self.episodes.kept().iter().enumerate() {
            let r = EpisodeRow::parse(l).ok_or_else(|| bad(&self.episodes, i))?;
            kept.push((r.env_step, 0, Kept::Episode(r)));
        }
        for (i, l) in self.updates.kept().iter().enumerate() {
            let f: Vec<&str> = l.split(',').collect();
            let parsed = (f.len() == 3 + self.metrics.len())
                .then(|| {
                    let env_step: u64 = f[1].parse().ok()?;
                    let values: Option<Vec<f64>> = f[3..].iter().map(|v| v.parse().ok()).collect();
                    Some((env_step, values?))
                })
                .flatten();
            let (env_step, values) = parsed.ok_or_else(|| bad(&self.updates, i))?;
            kept.push((env_step, 1, Kept::Update(env_step, values)));
        }
        for (i, l) in self.detections.kept().iter().enumerate() {
            let r = DetectionRow::parse(l).ok_or_else(|| bad(&self.detections, i))?;
            kept.push((r.env_step, 2, Kept::Detection(r)));
        }
        kept.sort_by_key(|(step, kind, _)| (*step, *kind));
        for (_, _, k) in kept {
            match k {
                Kept::Episode(r) => self.board_episode(&r)?,
                Kept::Update(step, v) => self.board_update(step, &v)?,
                Kept::Detection(r) => self.board_detection(&r)?,
            }
        }
        Ok(())
    }

    fn board_episode(&mut self, r: &EpisodeRow) -> Result<()> {
        self.tb.scalars(
            tb_step(r.env_step),
            &[
                ("charts/episodic_return", r.ret as f32),
                ("charts/episodic_length", r.length as f32),
                (TAG_STAGE, r.stage as f32),
            ],
        )
    }

    fn board_update(&mut self, env_step: u64, metrics: &[f64]) -> Result<()> {
        let values: Vec<(&str, f32)> = self
            .metrics
            .iter()
            .zip(metrics)
            .map(|(n, v)| (n.as_str(), *v as f32))
            .collect();
        self.tb.scalars(tb_step(env_step), &values)
    }

    fn board_detection(&mut self, r: &DetectionRow) -> Result<()> {
        let mut values = vec![(TAG_CHANGE, r.episode as f32)];
        for (tag, v) in [
            ("detect/p_value", r.p_value),
            ("detect/score", r.score),
            ("detect/extent", r.extent),
        ] {
            if let Some(v) = v {
                values.push((tag, v as f32));
            }
        }
        self.tb.scalars(tb_step(r.env_step), &values)
    }

    /// Logs one finished episode (`episodes.csv` and its scalars).
    pub fn episode(&mut self, row: &EpisodeRow) -> Result<()> {
        let new = !self.episodes.replaying();
        self.episodes.row(&row.line())?;
        if new {
            self.board_episode(row)?;
        }
        Ok(())
    }

    /// Logs one update's row of `updates.csv` and its scalars, and flushes
    /// the event file.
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
        let new = !self.updates.replaying();
        self.updates.row(&line)?;
        if new {
            self.board_update(env_step, metrics)?;
            self.tb.flush()?;
        }
        Ok(())
    }

    /// Logs one declared change (`detections.csv` and its scalars), and
    /// flushes the event file.
    pub fn detection(&mut self, row: &DetectionRow) -> Result<()> {
        let new = !self.detections.replaying();
        self.detections.row(&row.line())?;
        if new {
            self.board_detection(row)?;
            self.tb.flush()?;
        }
        Ok(())
    }

    /// [`ReplayLog::skip_kept`] on all three (the event file already holds
    /// the kept rows).
    pub fn skip_kept(&mut self) {
        self.episodes.skip_kept();
        self.updates.skip_kept();
        self.detections.skip_kept();
    }

    /// Flushes all four files.
    pub fn flush(&mut self) -> Result<()> {
        self.episodes.flush()?;
        self.updates.flush()?;
        self.detections.flush()?;
        self.tb.flush()
    }
}

/// An env step as a TensorBoard step (an `int64`).
fn tb_step(env_step: u64) -> i64 {
    i64::try_from(env_step).unwrap_or(i64::MAX)
}

/// `Some(v)` as `v`, `None` as an empty field. Rust's `{}` never writes an
/// exponent (a p-value of 1e-300 would be three hundred zeros), so a value
/// below 1e-5 or from 1e16 in magnitude is written as `{:e}`; both forms
/// keep the shortest digits that read back to the same `f64`.
pub fn opt(x: Option<f64>) -> String {
    x.map(|v| {
        let a = v.abs();
        if a != 0.0 && a.is_finite() && !(1e-5..1e16).contains(&a) {
            format!("{v:e}")
        } else {
            format!("{v}")
        }
    })
    .unwrap_or_default()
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
mod tests;
