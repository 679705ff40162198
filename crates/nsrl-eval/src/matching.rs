//! Matching detections to true change points: precision, recall, F1, delay
//! (SPEC §5).
//!
//! A detection at time d is a true positive for the true change c when
//! c − pre ≤ d ≤ c + tol and neither is matched yet. Changes are taken in
//! time order, each matched to the earliest free detection in its window
//! (for windows of equal shape this greedy matching is a maximum matching).
//! Everything unmatched is a false alarm (detections) or a miss (changes).
//!
//! precision = TP / #detections (NaN with no detections), recall = TP /
//! #changes (NaN with no changes), F1 = 2TP / (2TP + FP + FN) (the harmonic
//! mean of the two where both exist; 0 when there are changes but no
//! detections; NaN only when there are neither). Delay = d − c of each
//! match; mean delay NaN with no match.
//!
//! ```
//! use nsrl_eval::matching::score;
//! let s = score(&[505, 1020, 1300], &[500, 1000], 0, 25);
//! assert_eq!((s.true_positives, s.false_alarms, s.missed), (2, 1, 0));
//! assert_eq!(s.delays, vec![5, 20]);
//! assert!((s.precision - 2.0 / 3.0).abs() < 1e-12 && s.recall == 1.0);
//! assert!((s.f1 - 0.8).abs() < 1e-12 && s.mean_delay == 12.5);
//! ```

use serde::Serialize;

/// Detection scores against the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectionScore {
    /// TP / #detections (NaN when there are no detections).
    pub precision: f64,
    /// TP / #changes (NaN when there are no changes).
    pub recall: f64,
    /// 2TP / (2TP + FP + FN) (NaN when there are neither).
    pub f1: f64,
    /// d − c of each matched pair, in the order of the changes.
    pub delays: Vec<i64>,
    /// Mean of `delays` (NaN when empty).
    pub mean_delay: f64,
    /// Detections matched to no change.
    pub false_alarms: usize,
    /// Matched pairs.
    pub true_positives: usize,
    /// Changes matched to no detection.
    pub missed: usize,
    /// The matched pairs (change, detection).
    pub matched: Vec<(i64, i64)>,
    /// The detections that were false alarms.
    pub false_alarm_times: Vec<i64>,
}

/// Scores `detections` against `truth` with the window [c − pre, c + tol].
/// Inputs need not be sorted. Window bounds and delays saturate at the i64
/// range (issue 16: `tol = i64::MAX` overflowed), so any `pre`, `tol` and
/// times are accepted; a negative `pre` or `tol` narrows the window from
/// that side (callers that refuse them check before).
pub fn score(detections: &[i64], truth: &[i64], pre: i64, tol: i64) -> DetectionScore {
    let mut det = detections.to_vec();
    det.sort_unstable();
    let mut tr = truth.to_vec();
    tr.sort_unstable();
    let mut used = vec![false; det.len()];
    let mut matched = Vec::new();
    for &c in &tr {
        if let Some(i) = (0..det.len()).find(|&i| {
            !used[i] && det[i] >= c.saturating_sub(pre) && det[i] <= c.saturating_add(tol)
        }) {
            used[i] = true;
            matched.push((c, det[i]));
        }
    }
    let tp = matched.len();
    let fp = det.len() - tp;
    let fnn = tr.len() - tp;
    let nan_div = |a: f64, b: f64| if b == 0.0 { f64::NAN } else { a / b };
    let delays: Vec<i64> = matched.iter().map(|(c, d)| d.saturating_sub(*c)).collect();
    let delay_sum: i128 = delays.iter().map(|&d| i128::from(d)).sum();
    DetectionScore {
        precision: nan_div(tp as f64, det.len() as f64),
        recall: nan_div(tp as f64, tr.len() as f64),
        f1: nan_div(2.0 * tp as f64, (2 * tp + fp + fnn) as f64),
        mean_delay: nan_div(delay_sum as f64, delays.len() as f64),
        delays,
        false_alarms: fp,
        true_positives: tp,
        missed: fnn,
        matched,
        false_alarm_times: det
            .iter()
            .zip(&used)
            .filter(|(_, u)| !**u)
            .map(|(d, _)| *d)
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_detection_used_once_each_change_once() {
        // Two detections in one window: one match, one false alarm.
        let s = score(&[501, 502], &[500], 0, 25);
        assert_eq!((s.true_positives, s.false_alarms), (1, 1));
        assert_eq!(s.matched, vec![(500, 501)]);
        // One detection in the overlap of two windows matches only one change.
        let s = score(&[510], &[500, 505], 0, 25);
        assert_eq!((s.true_positives, s.missed), (1, 1));
        assert_eq!(s.matched, vec![(500, 510)]);
    }

    #[test]
    fn window_bounds_are_inclusive_and_pre_allows_early() {
        let s = score(&[525, 1000], &[500, 1003], 0, 25);
        assert_eq!(s.delays, vec![25]);
        assert_eq!(s.false_alarms, 1);
        let s = score(&[525, 1000], &[500, 1003], 3, 25);
        assert_eq!(s.delays, vec![25, -3]);
    }

    /// Issue 16: `nsrl eval f1 --tolerance 9223372036854775807` overflowed.
    #[test]
    fn extreme_tolerances_and_times_saturate() {
        let s = score(&[i64::MAX, i64::MIN], &[0, i64::MIN], i64::MAX, i64::MAX);
        assert_eq!(s.true_positives, 2);
        assert_eq!(s.matched, vec![(i64::MIN, i64::MIN), (0, i64::MAX)]);
        assert_eq!(s.delays, vec![0, i64::MAX]);
        assert!((s.mean_delay - i64::MAX as f64 / 2.0).abs() < 1e3);
        let s = score(&[0], &[i64::MAX], i64::MAX, 0);
        assert_eq!(s.delays, vec![-i64::MAX]);
        let s = score(&[5], &[i64::MAX], 0, i64::MAX);
        assert_eq!(s.true_positives, 0);
    }

    #[test]
    fn undefined_cases_are_nan() {
        let s = score(&[], &[500], 0, 5);
        assert!(s.precision.is_nan());
        assert_eq!((s.recall, s.f1), (0.0, 0.0));
        assert!(s.mean_delay.is_nan());
        let s = score(&[3], &[], 0, 5);
        assert!(s.recall.is_nan());
        assert_eq!((s.precision, s.f1), (0.0, 0.0));
        let s = score(&[], &[], 0, 5);
        assert!(s.precision.is_nan() && s.recall.is_nan() && s.f1.is_nan());
    }
}
