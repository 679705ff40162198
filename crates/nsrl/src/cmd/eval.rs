//! `nsrl eval f1`: scores detections against true change points (SPEC §5:
//! a detection in [c − pre, c + tolerance] of an unmatched change is a hit)
//! and prints precision, recall, F1, delays and false alarms as JSON.

use super::stat::emit;
use anyhow::{bail, Result};
use clap::{Args, Subcommand};
use nsrl_eval::matching::{score, DetectionScore};
use serde_json::json;

/// Evaluation commands.
#[derive(Subcommand, Debug)]
pub enum EvalCmd {
    /// Precision, recall, F1 and delays of detections against true changes.
    F1(F1Args),
}

/// `nsrl eval f1` arguments.
#[derive(Args, Debug)]
pub struct F1Args {
    /// Detection times, comma separated (may be empty: "").
    #[arg(long, allow_hyphen_values = true)]
    detections: std::ffi::OsString,
    /// True change times, comma separated.
    #[arg(long, allow_hyphen_values = true)]
    truth: std::ffi::OsString,
    /// A detection up to this many steps after a change is a hit (≥ 0; the
    /// window saturates at the i64 range).
    #[arg(long, allow_negative_numbers = true, default_value_t = 5)]
    tolerance: i64,
    /// A detection up to this many steps before a change is a hit (≥ 0).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0)]
    pre: i64,
}

/// Parses a comma-separated list of integers (empty string = none).
/// A flag's value as text, or an error naming the flag.
pub(crate) fn utf8<'a>(flag: &str, v: &'a std::ffi::OsStr) -> Result<&'a str> {
    v.to_str().ok_or_else(|| {
        anyhow::anyhow!("{flag}: the value is not valid UTF-8 (expected e.g. 500,1000)")
    })
}

pub(crate) fn parse_times(flag: &str, s: &str) -> Result<Vec<i64>> {
    s.split(',')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(|p| {
            p.parse::<i64>().map_err(|_| {
                anyhow::anyhow!("{flag}: `{p}` is not an integer (expected e.g. 500,1000)")
            })
        })
        .collect()
}

/// The JSON form of a score.
pub(crate) fn score_json(s: &DetectionScore) -> serde_json::Value {
    json!({
        "precision": s.precision,
        "recall": s.recall,
        "f1": s.f1,
        "delays": s.delays,
        "mean_delay": s.mean_delay,
        "false_alarms": s.false_alarms,
        "true_positives": s.true_positives,
        "missed": s.missed,
    })
}

/// Runs an evaluation.
pub fn run(c: EvalCmd) -> Result<()> {
    match c {
        EvalCmd::F1(a) => {
            if a.tolerance < 0 {
                bail!("--tolerance must be >= 0, got {}", a.tolerance);
            }
            if a.pre < 0 {
                bail!("--pre must be >= 0, got {}", a.pre);
            }
            let det = parse_times("--detections", utf8("--detections", &a.detections)?)?;
            let truth = parse_times("--truth", utf8("--truth", &a.truth)?)?;
            let s = score(&det, &truth, a.pre, a.tolerance);
            emit(score_json(&s));
            Ok(())
        }
    }
}
