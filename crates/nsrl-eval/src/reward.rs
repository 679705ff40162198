//! Reward statistics over seeds (SPEC §5): mean and 95 % t-interval,
//! cumulative reward, mean reward after the first change, episodes to
//! recover a fraction of the pre-change level.
//!
//! ```
//! use nsrl_eval::reward::{mean_ci, episodes_to_recover};
//! // scipy.stats.t.interval(0.95, 4, loc=3, scale=stats.sem([1,2,3,4,5]))
//! // = (1.0367568385224428, 4.963243161477557)
//! let ci = mean_ci(&[1.0, 2.0, 3.0, 4.0, 5.0], 0.95);
//! assert!((ci.lower - 1.0367568385224428).abs() < 1e-9);
//! let r = [10.0, 10.0, 10.0, 1.0, 2.0, 8.0, 9.5, 10.0];
//! // Level before the change at 3 is 10; 90 % of it (9) is first reached at
//! // episode 6 (smoothing 1): 3 episodes after the change.
//! assert_eq!(episodes_to_recover(&r, 3, 0.9, 3, 1), Some(3));
//! ```

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// A mean with a t-interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanCi {
    /// Number of values.
    pub n: usize,
    /// Sample mean (NaN when empty).
    pub mean: f64,
    /// Sample standard deviation (n − 1; NaN when n < 2).
    pub sd: f64,
    /// Lower bound of the interval (NaN when n < 2).
    pub lower: f64,
    /// Upper bound of the interval (NaN when n < 2).
    pub upper: f64,
}

impl MeanCi {
    /// The interval's half-width (`upper − mean`): 0 for a single value,
    /// NaN for none.
    pub fn half_width(&self) -> f64 {
        match self.n {
            0 => f64::NAN,
            1 => 0.0,
            _ => self.upper - self.mean,
        }
    }
}

/// Mean and two-sided `level` t-interval (mean ± t_{(1+level)/2, n−1} · sd/√n).
pub fn mean_ci(values: &[f64], level: f64) -> MeanCi {
    let n = values.len();
    let mean = if n == 0 {
        f64::NAN
    } else {
        values.iter().sum::<f64>() / n as f64
    };
    if n < 2 {
        return MeanCi {
            n,
            mean,
            sd: f64::NAN,
            lower: f64::NAN,
            upper: f64::NAN,
        };
    }
    let sd =
        (values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n as f64 - 1.0)).sqrt();
    let t = StudentsT::new(0.0, 1.0, n as f64 - 1.0)
        .map(|d| d.inverse_cdf(0.5 + level / 2.0))
        .unwrap_or(f64::NAN);
    let h = t * sd / (n as f64).sqrt();
    MeanCi {
        n,
        mean,
        sd,
        lower: mean - h,
        upper: mean + h,
    }
}

/// Per-episode mean and interval across seeds: `runs[seed][episode]`; runs
/// of unequal length are cut to the shortest.
pub fn per_episode_ci(runs: &[Vec<f64>], level: f64) -> Vec<MeanCi> {
    let len = runs.iter().map(|r| r.len()).min().unwrap_or(0);
    (0..len)
        .map(|e| mean_ci(&runs.iter().map(|r| r[e]).collect::<Vec<_>>(), level))
        .collect()
}

/// Running sum of the returns.
pub fn cumulative(returns: &[f64]) -> Vec<f64> {
    returns
        .iter()
        .scan(0.0, |s, r| {
            *s += r;
            Some(*s)
        })
        .collect()
}

/// Mean return from episode `first_change` on (NaN when none).
pub fn mean_after(returns: &[f64], first_change: usize) -> f64 {
    let tail = returns.get(first_change..).unwrap_or(&[]);
    if tail.is_empty() {
        f64::NAN
    } else {
        tail.iter().sum::<f64>() / tail.len() as f64
    }
}

/// Episodes after the change at `change` until the return recovers
/// `fraction` of the pre-change level.
///
/// The level is the mean of the `pre_window` episodes before `change`; the
/// target is level − (1 − fraction)·|level| (= fraction · level for a
/// positive level); recovered at the first episode e ≥ change whose mean
/// over the `smooth` episodes ending at e reaches the target (smoothing
/// starts at the change). Returns e − change, or `None` if never (or if
/// there is no pre-change data).
pub fn episodes_to_recover(
    returns: &[f64],
    change: usize,
    fraction: f64,
    pre_window: usize,
    smooth: usize,
) -> Option<usize> {
    let smooth = smooth.max(1);
    if change == 0 || change > returns.len() || pre_window == 0 {
        return None;
    }
    let start = change.saturating_sub(pre_window);
    let pre = &returns[start..change];
    let level = pre.iter().sum::<f64>() / pre.len() as f64;
    let target = level - (1.0 - fraction) * level.abs();
    (change..returns.len()).find_map(|e| {
        let lo = (e + 1).saturating_sub(smooth).max(change);
        let w = &returns[lo..=e];
        let m = w.iter().sum::<f64>() / w.len() as f64;
        (m >= target).then_some(e - change)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_width_matches_scipy() {
        // scipy.stats.t.ppf(0.975, 4) = 2.7764451051977987; sample
        // [1, 2, 3, 4, 5]: sd 1.5811, half-width 2.776 · 1.5811 / √5 = 1.9632.
        let ci = mean_ci(&[1.0, 2.0, 3.0, 4.0, 5.0], 0.95);
        assert!((ci.mean - 3.0).abs() < 1e-12);
        assert!((ci.half_width() - 1.963_243_6).abs() < 1e-6, "{ci:?}");
        assert_eq!(mean_ci(&[2.0], 0.95).half_width(), 0.0);
        assert!(mean_ci(&[], 0.95).half_width().is_nan());
    }

    #[test]
    fn cumulative_and_after() {
        assert_eq!(cumulative(&[1.0, 2.0, 3.0]), vec![1.0, 3.0, 6.0]);
        assert_eq!(mean_after(&[1.0, 2.0, 3.0, 5.0], 2), 4.0);
        assert!(mean_after(&[1.0], 3).is_nan());
    }

    #[test]
    fn recovery_with_negative_level_and_smoothing() {
        // Level -100; target with fraction 0.9 is -110.
        let r = [-100.0, -100.0, -300.0, -200.0, -105.0, -100.0];
        assert_eq!(episodes_to_recover(&r, 2, 0.9, 2, 1), Some(2));
        // Smoothing 2: mean(-105, -100) at e = 5 is the first >= -110.
        assert_eq!(episodes_to_recover(&r, 2, 0.9, 2, 2), Some(3));
        assert_eq!(episodes_to_recover(&r[..4], 2, 0.9, 2, 1), None);
    }

    #[test]
    fn interval_needs_two_values() {
        let c = mean_ci(&[3.0], 0.95);
        assert_eq!(c.mean, 3.0);
        assert!(c.lower.is_nan());
    }
}
