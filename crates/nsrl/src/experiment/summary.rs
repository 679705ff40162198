//! Scoring an experiment's runs and writing `summary.json` and the report.
//!
//! Per run, detections are matched to the true change points with the
//! experiment's tolerance (SPEC.md §5, `nsrl_eval::matching`): a detection
//! in [c, c + tol] of a still unmatched true change c is a true positive,
//! every other detection a false alarm. F1 = 2TP / (2TP + FP + FN) (0 when
//! changes were all missed, NaN on a stationary stream without alarms),
//! delay = detection − c over the true positives.

use std::path::Path;

use nsrl_eval::report::{mean_ci95, write_report, MethodReport, ReportInput};
use serde::{Deserialize, Serialize};

use super::config::ExperimentConfig;
use super::methods::MethodSpec;
use super::runner::{write_atomic, RunResult};
use super::ExperimentError;

/// The score of one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunScore {
    /// True positives.
    pub tp: usize,
    /// False alarms.
    pub fp: usize,
    /// Missed changes.
    pub missed: usize,
    /// Precision (NaN with no detection).
    pub precision: f64,
    /// Recall (NaN with no true change).
    pub recall: f64,
    /// F1 (NaN where undefined).
    pub f1: f64,
    /// Mean delay of the true positives, episodes (NaN if none).
    pub delay: f64,
}

/// Matches `detections` to `changes` (both in episodes) with tolerance `tol`
/// ([`nsrl_eval::matching::score`] with the window [c, c + tol]).
pub fn score(detections: &[u64], changes: &[u64], tol: u64) -> RunScore {
    let d: Vec<i64> = detections.iter().map(|&x| x as i64).collect();
    let c: Vec<i64> = changes.iter().map(|&x| x as i64).collect();
    let s = nsrl_eval::matching::score(&d, &c, 0, tol as i64);
    RunScore {
        tp: s.true_positives,
        fp: s.false_alarms,
        missed: s.missed,
        precision: s.precision,
        recall: s.recall,
        f1: s.f1,
        delay: s.mean_delay,
    }
}

/// Mean and 95 % half-width (as two fields in JSON).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanCi {
    /// Mean over seeds.
    pub mean: f64,
    /// 95 % half-width (Student-t over seeds).
    pub ci95: f64,
}

/// F1 over seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct F1Summary {
    /// Mean over seeds with a defined F1 (NaN if none).
    pub mean: f64,
    /// Per seed.
    pub per_seed: Vec<f64>,
}

/// One method's line in `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodSummary {
    /// Method name.
    pub method: String,
    /// Oracle mode.
    pub oracle: bool,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// F1.
    pub f1: F1Summary,
    /// Precision pooled over seeds.
    pub precision: f64,
    /// Recall pooled over seeds.
    pub recall: f64,
    /// Mean false alarms per run.
    pub false_alarms: f64,
    /// Mean delay over all true positives.
    pub mean_delay: f64,
    /// Detected episodes per seed.
    pub detections: Vec<Vec<u64>>,
    /// Cumulative reward (sum of episode returns) over seeds.
    pub cumulative_reward: MeanCi,
    /// Mean episode return after the first true change (mean over seeds).
    pub mean_return_after_first_change: f64,
    /// Mean env steps per second per run.
    pub steps_per_s: f64,
    /// Per seed returns (kept so the report can be rebuilt from this file).
    pub returns: Vec<Vec<f64>>,
    /// The thesis's F1 for this method here, if it reports one.
    pub thesis_f1: Option<f64>,
    /// The thesis's detected points, if it reports them.
    pub thesis_detected: Option<String>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Experiment name.
    pub name: String,
    /// Environment id.
    pub env: String,
    /// Episodes per run.
    pub episodes: u64,
    /// True change points.
    pub change_points: Vec<u64>,
    /// Tolerance, episodes.
    pub tolerance: u64,
    /// Wall time of the experiment (this invocation), seconds.
    pub wall_s: f64,
    /// Per method.
    pub methods: Vec<MethodSummary>,
    /// Notes for the report.
    pub notes: Vec<String>,
}

/// The thesis's numbers for a method on an experiment (Tables 3.3–3.5),
/// where it reports them (CartPole, two change points).
pub fn thesis_numbers(cfg: &ExperimentConfig, method: &str) -> (Option<f64>, Option<String>) {
    let table31 = matches!(cfg.env.as_str(), "cartpole-ns" | "cartpole-ns-3")
        && cfg.env_overrides.schedule.is_none()
        && cfg.velocity_noise == 0.0;
    if !table31 {
        return (None, None);
    }
    match method {
        // Table 3.6 gives DARL's F1 per window S (CartPole); S = 250 is
        // Table 3.3's setting, with Table 3.5's detected points.
        "darl" => match cfg.darl.policy_window {
            250 => (Some(1.0), Some("{508, 1021}".into())),
            100 => (Some(0.67), None),
            150 => (Some(0.5), None),
            200 => (Some(0.8), None),
            300 | 350 => (Some(1.0), None),
            _ => (None, None),
        },
        "crl-unsup" => (Some(1.0), Some("{502, 1003}".into())),
        "odcp" => (Some(0.67), None),
        "darl-policy-only" => (Some(0.36), None),
        "darl-episodic-only" => (Some(0.57), None),
        _ => (None, None),
    }
}

/// Scores every method and builds the summary.
pub fn summarize(
    cfg: &ExperimentConfig,
    results: &[(MethodSpec, Vec<RunResult>)],
    change_points: &[u64],
    wall_s: f64,
    notes: Vec<String>,
) -> Summary {
    let methods = results
        .iter()
        .map(|(spec, runs)| {
            let label = spec.label();
            let scores: Vec<RunScore> = runs
                .iter()
                .map(|r| score(&r.detections, change_points, cfg.tolerance))
                .collect();
            let per_seed: Vec<f64> = scores.iter().map(|s| s.f1).collect();
            let defined: Vec<f64> = per_seed.iter().cloned().filter(|x| !x.is_nan()).collect();
            let f1_mean = if defined.is_empty() {
                f64::NAN
            } else {
                defined.iter().sum::<f64>() / defined.len() as f64
            };
            let tp: usize = scores.iter().map(|s| s.tp).sum();
            let fp: usize = scores.iter().map(|s| s.fp).sum();
            let precision = if tp + fp > 0 {
                tp as f64 / (tp + fp) as f64
            } else {
                f64::NAN
            };
            let n_changes = change_points.len() * runs.len();
            let recall = if n_changes > 0 {
                tp as f64 / n_changes as f64
            } else {
                f64::NAN
            };
            let delays: Vec<f64> = scores
                .iter()
                .filter(|s| s.tp > 0)
                .flat_map(|s| std::iter::repeat_n(s.delay, s.tp))
                .collect();
            let cum: Vec<f64> = runs.iter().map(|r| r.returns.iter().sum()).collect();
            let (cm, ch) = mean_ci95(&cum);
            let first = change_points.first().copied().unwrap_or(0) as usize;
            let after: Vec<f64> = runs
                .iter()
                .filter(|r| r.returns.len() > first)
                .map(|r| {
                    let tail = &r.returns[first..];
                    tail.iter().sum::<f64>() / tail.len() as f64
                })
                .collect();
            let (thesis_f1, thesis_detected) = thesis_numbers(cfg, &label);
            MethodSummary {
                method: label,
                oracle: spec.oracle,
                seeds: runs.iter().map(|r| r.record.seed).collect(),
                f1: F1Summary {
                    mean: f1_mean,
                    per_seed,
                },
                precision,
                recall,
                false_alarms: fp as f64 / runs.len().max(1) as f64,
                mean_delay: if delays.is_empty() {
                    f64::NAN
                } else {
                    delays.iter().sum::<f64>() / delays.len() as f64
                },
                detections: runs.iter().map(|r| r.detections.clone()).collect(),
                cumulative_reward: MeanCi { mean: cm, ci95: ch },
                mean_return_after_first_change: if after.is_empty() {
                    f64::NAN
                } else {
                    after.iter().sum::<f64>() / after.len() as f64
                },
                steps_per_s: runs.iter().map(|r| r.record.steps_per_s).sum::<f64>()
                    / runs.len().max(1) as f64,
                returns: runs.iter().map(|r| r.returns.clone()).collect(),
                thesis_f1,
                thesis_detected,
            }
        })
        .collect();
    Summary {
        name: cfg.name.clone(),
        env: cfg.env.clone(),
        episodes: cfg.episodes,
        change_points: change_points.to_vec(),
        tolerance: cfg.tolerance,
        wall_s,
        methods,
        notes,
    }
}

/// The report's input from a summary.
pub fn report_input(s: &Summary) -> ReportInput {
    ReportInput {
        title: s.name.clone(),
        env: s.env.clone(),
        episodes: s.episodes,
        change_points: s.change_points.clone(),
        tolerance: s.tolerance,
        wall_s: s.wall_s,
        notes: s.notes.clone(),
        methods: s
            .methods
            .iter()
            .map(|m| MethodReport {
                name: m.method.clone(),
                seeds: m.seeds.clone(),
                returns: m.returns.clone(),
                detections: m.detections.clone(),
                f1_per_seed: m.f1.per_seed.clone(),
                f1_mean: m.f1.mean,
                precision: m.precision,
                recall: m.recall,
                false_alarms_mean: m.false_alarms,
                delay_mean: m.mean_delay,
                cumulative_reward_mean: m.cumulative_reward.mean,
                cumulative_reward_ci95: m.cumulative_reward.ci95,
                mean_return_after_first_change: m.mean_return_after_first_change,
                oracle: m.oracle,
                steps_per_s: m.steps_per_s,
                thesis_f1: m.thesis_f1,
                thesis_detected: m.thesis_detected.clone(),
            })
            .collect(),
    }
}

/// Writes `summary.json` (atomically) and the report into `dir`; returns the
/// report's path.
pub fn write_summary(dir: &Path, s: &Summary) -> Result<std::path::PathBuf, ExperimentError> {
    // serde_json writes NaN as null; the reader maps null back to NaN.
    let text =
        serde_json::to_string_pretty(s).map_err(|e| ExperimentError::Invalid(e.to_string()))?;
    write_atomic(&dir.join("summary.json"), &text)?;
    write_report(dir, &report_input(s))
        .map_err(|e| ExperimentError::Invalid(format!("report: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matching_counts_hits_false_alarms_and_delay() {
        // Changes at 500, 1000, tolerance 25: 508 hits (delay 8), 510 is a
        // second alarm on the same change (false), 1030 is too late (false),
        // 1000 is missed. Hand count: TP 1, FP 2, P 1/3, R 1/2, F1 0.4.
        let s = score(&[508, 510, 1030], &[500, 1000], 25);
        assert_eq!((s.tp, s.fp, s.missed), (1, 2, 1));
        assert!((s.f1 - 0.4).abs() < 1e-12);
        assert_eq!(s.delay, 8.0);
        // The thesis's DARL points {508, 1021}: F1 1.
        assert_eq!(score(&[508, 1021], &[500, 1000], 25).f1, 1.0);
        // Nothing detected: every change missed, F1 0.
        assert_eq!(score(&[], &[500], 25).f1, 0.0);
        // Stationary stream: F1 undefined without alarms, 0 with one.
        assert!(score(&[], &[], 25).f1.is_nan());
        assert_eq!(score(&[7], &[], 25).f1, 0.0);
    }
}
