//! An experiment's summary (`summary.json`): per method, the detection
//! scores and reward statistics over seeds, computed from each run's
//! returns and detections with [`crate::matching`] and [`crate::reward`].
//! The report ([`crate::report`]) is drawn from it alone.
//!
//! Per run, detections are matched to the true change points with the
//! window [c, c + tolerance] (SPEC.md §5): F1 = 2TP / (2TP + FP + FN) (0
//! when changes were all missed, NaN on a stationary stream without
//! alarms). Over seeds: the mean F1 of the seeds where it is defined;
//! precision and recall pooled; false alarms per run; the mean delay over
//! all true positives; the cumulative reward's mean with its 95 %
//! t-interval; the mean return after the first true change.

use serde::{Deserialize, Serialize};

use crate::matching::score;
use crate::reward::{mean_after, mean_ci, MeanCi};

/// F1 over seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct F1Summary {
    /// Mean over seeds with a defined F1 (NaN if none).
    pub mean: f64,
    /// Per seed (NaN where undefined).
    pub per_seed: Vec<f64>,
}

/// One method's line in `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodSummary {
    /// Method name (as written, e.g. `darl-oracle`).
    pub method: String,
    /// Oracle mode (true change points given).
    pub oracle: bool,
    /// Seeds, in the order of the per-seed fields.
    pub seeds: Vec<u64>,
    /// F1.
    pub f1: F1Summary,
    /// Precision pooled over seeds (NaN with no detection).
    pub precision: f64,
    /// Recall pooled over seeds (NaN with no true change).
    pub recall: f64,
    /// Mean false alarms per run.
    pub false_alarms: f64,
    /// Mean delay over all true positives, episodes (NaN if none).
    pub mean_delay: f64,
    /// Detected episodes per seed.
    pub detections: Vec<Vec<u64>>,
    /// Cumulative reward (sum of episode returns) over seeds, with its 95 %
    /// t-interval.
    pub cumulative_reward: MeanCi,
    /// Mean episode return after the first true change (mean over seeds).
    pub mean_return_after_first_change: f64,
    /// Mean env steps per second per run (learning included).
    pub steps_per_s: f64,
    /// Mean wall time of one run, seconds (0 in summaries written before
    /// it was recorded).
    #[serde(default)]
    pub wall_s_per_run: f64,
    /// The method's time per env step over plain PPO's in the same
    /// experiment (PPO's mean steps/s over this method's): its cost over
    /// its base learner. `None` when the experiment has no `ppo` row.
    #[serde(default)]
    pub time_vs_ppo: Option<f64>,
    /// Per seed, the return of every episode (kept so the report can be
    /// rebuilt from this file).
    pub returns: Vec<Vec<f64>>,
    /// The thesis's F1 for this method on this experiment, if it reports one.
    pub thesis_f1: Option<f64>,
    /// The thesis's detected points, if it reports them (e.g. `{508, 1021}`).
    pub thesis_detected: Option<String>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Experiment name (the report's title).
    pub name: String,
    /// Environment id.
    pub env: String,
    /// Episodes per run.
    pub episodes: u64,
    /// True change points, in episodes.
    pub change_points: Vec<u64>,
    /// Matching tolerance, episodes.
    pub tolerance: u64,
    /// Wall time of the experiment (this invocation), seconds.
    pub wall_s: f64,
    /// Per method.
    pub methods: Vec<MethodSummary>,
    /// Free-form lines shown under the tables (budget, choices, caveats).
    pub notes: Vec<String>,
}

/// One finished run, as the summary needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    /// Seed.
    pub seed: u64,
    /// The return of every episode.
    pub returns: Vec<f64>,
    /// Episodes at which a change was declared.
    pub detections: Vec<u64>,
    /// Env steps per second.
    pub steps_per_s: f64,
    /// Wall time of the run, seconds.
    pub wall_s: f64,
}

fn mean_or_nan(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        f64::NAN
    } else {
        xs.iter().sum::<f64>() / xs.len() as f64
    }
}

/// Fills each method's [`MethodSummary::time_vs_ppo`] from the `ppo` row's
/// speed (left `None` without one, or where a speed is not positive).
pub fn set_time_vs_ppo(methods: &mut [MethodSummary]) {
    let ppo = methods
        .iter()
        .find(|m| m.method == "ppo")
        .map(|m| m.steps_per_s);
    for m in methods.iter_mut() {
        m.time_vs_ppo = match ppo {
            Some(p) if p > 0.0 && m.steps_per_s > 0.0 => Some(p / m.steps_per_s),
            _ => None,
        };
    }
}

/// Scores one method's runs; `thesis` is the thesis's (F1, detected points).
pub fn summarize_method(
    method: &str,
    oracle: bool,
    runs: &[RunOutcome],
    change_points: &[u64],
    tolerance: u64,
    thesis: (Option<f64>, Option<String>),
) -> MethodSummary {
    let truth: Vec<i64> = change_points.iter().map(|&c| c as i64).collect();
    let scores: Vec<_> = runs
        .iter()
        .map(|r| {
            let d: Vec<i64> = r.detections.iter().map(|&x| x as i64).collect();
            score(&d, &truth, 0, tolerance as i64)
        })
        .collect();
    let per_seed: Vec<f64> = scores.iter().map(|s| s.f1).collect();
    let defined: Vec<f64> = per_seed.iter().copied().filter(|x| !x.is_nan()).collect();
    let tp: usize = scores.iter().map(|s| s.true_positives).sum();
    let fp: usize = scores.iter().map(|s| s.false_alarms).sum();
    let n_changes = change_points.len() * runs.len();
    let ratio = |a: usize, b: usize| {
        if b > 0 {
            a as f64 / b as f64
        } else {
            f64::NAN
        }
    };
    let delays: Vec<f64> = scores
        .iter()
        .flat_map(|s| s.delays.iter().map(|&d| d as f64))
        .collect();
    let cum: Vec<f64> = runs.iter().map(|r| r.returns.iter().sum()).collect();
    let first = change_points.first().copied().unwrap_or(0) as usize;
    let after: Vec<f64> = runs
        .iter()
        .filter(|r| r.returns.len() > first)
        .map(|r| mean_after(&r.returns, first))
        .collect();
    let speeds: Vec<f64> = runs.iter().map(|r| r.steps_per_s).collect();
    let walls: Vec<f64> = runs.iter().map(|r| r.wall_s).collect();
    MethodSummary {
        method: method.to_string(),
        oracle,
        seeds: runs.iter().map(|r| r.seed).collect(),
        f1: F1Summary {
            mean: mean_or_nan(&defined),
            per_seed,
        },
        precision: ratio(tp, tp + fp),
        recall: ratio(tp, n_changes),
        false_alarms: fp as f64 / runs.len().max(1) as f64,
        mean_delay: mean_or_nan(&delays),
        detections: runs.iter().map(|r| r.detections.clone()).collect(),
        cumulative_reward: mean_ci(&cum, 0.95),
        mean_return_after_first_change: mean_or_nan(&after),
        steps_per_s: if speeds.is_empty() {
            0.0
        } else {
            mean_or_nan(&speeds)
        },
        wall_s_per_run: mean_or_nan(&walls),
        time_vs_ppo: None,
        returns: runs.iter().map(|r| r.returns.clone()).collect(),
        thesis_f1: thesis.0,
        thesis_detected: thesis.1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(seed: u64, detections: Vec<u64>) -> RunOutcome {
        RunOutcome {
            seed,
            returns: vec![10.0, 20.0, 30.0, 40.0],
            detections,
            steps_per_s: 100.0 * (seed + 1) as f64,
            wall_s: 2.0 + seed as f64,
        }
    }

    #[test]
    fn time_vs_ppo_is_ppo_speed_over_the_method_speed() {
        // Hand calculation: ppo runs at 100 and 200 steps/s (mean 150), the
        // method at 100 (seed 0 only): 150 / 100 = 1.5; ppo's own is 1.
        let ppo = summarize_method(
            "ppo",
            false,
            &[run(0, vec![]), run(1, vec![])],
            &[2],
            1,
            (None, None),
        );
        let slow = summarize_method("darl", false, &[run(0, vec![])], &[2], 1, (None, None));
        assert_eq!(ppo.wall_s_per_run, 2.5);
        let mut ms = vec![ppo, slow];
        set_time_vs_ppo(&mut ms);
        assert_eq!(ms[0].time_vs_ppo, Some(1.0));
        assert_eq!(ms[1].time_vs_ppo, Some(1.5));
        let mut alone = vec![ms[1].clone()];
        set_time_vs_ppo(&mut alone);
        assert_eq!(alone[0].time_vs_ppo, None);
    }

    #[test]
    fn scores_pool_over_seeds() {
        // Changes at 500, 1000, tolerance 25. Seed 0: 508 hits (delay 8), 510
        // is a second alarm on the same change (false), 1030 too late
        // (false), 1000 missed: TP 1, FP 2, FN 1, F1 2/(2+2+1) = 0.4. Seed 1:
        // {508, 1021}, the thesis's DARL points: F1 1, delays 8 and 21.
        // Pooled: precision 3/5, recall 3/4, 1 false alarm per run, mean
        // delay (8 + 8 + 21)/3.
        let m = summarize_method(
            "darl",
            false,
            &[run(0, vec![508, 510, 1030]), run(1, vec![508, 1021])],
            &[500, 1000],
            25,
            (Some(1.0), None),
        );
        assert!((m.f1.per_seed[0] - 0.4).abs() < 1e-12 && m.f1.per_seed[1] == 1.0);
        assert!((m.f1.mean - 0.7).abs() < 1e-12);
        assert!((m.precision - 0.6).abs() < 1e-12 && m.recall == 0.75);
        assert_eq!(m.false_alarms, 1.0);
        assert!((m.mean_delay - 37.0 / 3.0).abs() < 1e-12);
        assert_eq!(m.cumulative_reward.mean, 100.0);
        assert_eq!(m.steps_per_s, 150.0);
        assert_eq!(m.thesis_f1, Some(1.0));
    }

    #[test]
    fn stationary_and_missed_streams() {
        // No change and no alarm: F1 undefined; no change, one alarm: 0.
        let m = summarize_method("ppo", false, &[run(0, vec![])], &[], 25, (None, None));
        assert!(m.f1.mean.is_nan() && m.recall.is_nan() && m.precision.is_nan());
        let m = summarize_method("x", false, &[run(0, vec![7])], &[], 25, (None, None));
        assert_eq!(m.f1.mean, 0.0);
        // Everything missed: F1 0; the return after the first change (at 2)
        // is the mean of 30 and 40.
        let m = summarize_method("x", false, &[run(0, vec![])], &[2], 25, (None, None));
        assert_eq!(m.f1.mean, 0.0);
        assert_eq!(m.mean_return_after_first_change, 35.0);
    }
}
