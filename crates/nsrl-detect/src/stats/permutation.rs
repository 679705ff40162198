//! Permutation p-values for two-sample statistics, with optional grouping
//! (block permutation: all rows of a group move together).
//!
//! Samples within an episode are not exchangeable (a prototype MMD test that
//! permuted single states rejected on 58 % of stationary CartPole episodes,
//! one that permuted whole episodes on 14 %: `findings/darl-cartpole-study.md`),
//! so wherever the input has episode structure the detectors permute whole
//! episodes.
//!
//! The p-value is `(1 + #{b : T_b ≥ T_obs}) / (1 + B)` over `B` random
//! relabellings, which is valid (P(p ≤ α) ≤ α under exchangeability) and
//! exactly reproducible for a seed (ChaCha8).

use crate::error::{DetectError, Result};
use crate::util::rng;
use rand::seq::SliceRandom;
use serde::Serialize;

/// A statistic and, when permutations were run, its p-value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TestResult {
    /// The observed statistic.
    pub statistic: f64,
    /// The permutation p-value (`None` when no permutations were asked for).
    pub p_value: Option<f64>,
}

/// Group labels for the rows of the two samples (one label per row). Rows
/// with the same label on the same side move together; labels of side A and
/// side B are distinct groups even when equal.
#[derive(Debug, Clone, Copy)]
pub struct Groups<'a> {
    /// One label per row of sample A.
    pub a: &'a [i64],
    /// One label per row of sample B.
    pub b: &'a [i64],
}

/// Units that are permuted: each a list of pooled row indices (A's rows are
/// `0..n_a`, B's `n_a..n_a + n_b`).
pub(crate) fn units(
    n_a: usize,
    n_b: usize,
    groups: Option<Groups<'_>>,
) -> Result<(Vec<Vec<usize>>, usize)> {
    match groups {
        None => Ok(((0..n_a + n_b).map(|i| vec![i]).collect(), n_a)),
        Some(g) => {
            if g.a.len() != n_a || g.b.len() != n_b {
                return Err(DetectError::Input(format!(
                    "groups: {} and {} labels for samples of {n_a} and {n_b} rows",
                    g.a.len(),
                    g.b.len()
                )));
            }
            let mut out: Vec<Vec<usize>> = Vec::new();
            for (offset, labels) in [(0usize, g.a), (n_a, g.b)] {
                let mut seen: Vec<(i64, usize)> = Vec::new();
                for (i, &l) in labels.iter().enumerate() {
                    match seen.iter().find(|(k, _)| *k == l) {
                        Some(&(_, u)) => out[u].push(offset + i),
                        None => {
                            seen.push((l, out.len()));
                            out.push(vec![offset + i]);
                        }
                    }
                }
            }
            let units_a = {
                let mut labels: Vec<i64> = g.a.to_vec();
                labels.sort_unstable();
                labels.dedup();
                labels.len()
            };
            Ok((out, units_a))
        }
    }
}

/// Computes `stat(a_rows, b_rows)` on the observed split and on
/// `permutations` random relabellings of the units (rows, or groups of rows),
/// and returns the statistic with its p-value (larger = more different).
///
/// `stat` gets pooled row indices. With `permutations == 0` only the
/// statistic is computed. A relabelling on which the statistic is undefined
/// (NaN, e.g. a side left with one row) counts as not exceeding.
pub fn permutation_test<F>(
    n_a: usize,
    n_b: usize,
    groups: Option<Groups<'_>>,
    permutations: usize,
    seed: u64,
    mut stat: F,
) -> Result<TestResult>
where
    F: FnMut(&[usize], &[usize]) -> f64,
{
    let (units, units_a) = units(n_a, n_b, groups)?;
    let ia: Vec<usize> = (0..n_a).collect();
    let ib: Vec<usize> = (n_a..n_a + n_b).collect();
    let observed = stat(&ia, &ib);
    if permutations == 0 {
        return Ok(TestResult {
            statistic: observed,
            p_value: None,
        });
    }
    let mut r = rng(seed);
    let mut order: Vec<usize> = (0..units.len()).collect();
    let tol = 1e-12 * observed.abs().max(1e-300);
    let mut exceed = 0usize;
    let (mut pa, mut pb) = (Vec::with_capacity(n_a + n_b), Vec::with_capacity(n_a + n_b));
    for _ in 0..permutations {
        order.shuffle(&mut r);
        pa.clear();
        pb.clear();
        for (k, &u) in order.iter().enumerate() {
            if k < units_a {
                pa.extend_from_slice(&units[u]);
            } else {
                pb.extend_from_slice(&units[u]);
            }
        }
        let t = stat(&pa, &pb);
        if t >= observed - tol {
            exceed += 1;
        }
    }
    Ok(TestResult {
        statistic: observed,
        p_value: Some((1 + exceed) as f64 / (1 + permutations) as f64),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_form_units_per_side() {
        let g = Groups {
            a: &[1, 1, 2],
            b: &[1, 3, 3],
        };
        let (u, ua) = units(3, 3, Some(g)).unwrap();
        assert_eq!(ua, 2);
        assert_eq!(u, vec![vec![0, 1], vec![2], vec![3], vec![4, 5]]);
    }

    #[test]
    fn p_value_is_reproducible_and_bounded() {
        // Difference of means on two tiny samples: same seed, same p-value.
        let x = [0.0, 1.0, 2.0, 10.0, 11.0, 12.0];
        let f = |a: &[usize], b: &[usize]| {
            let ma: f64 = a.iter().map(|&i| x[i]).sum::<f64>() / a.len() as f64;
            let mb: f64 = b.iter().map(|&i| x[i]).sum::<f64>() / b.len() as f64;
            (ma - mb).abs()
        };
        let r1 = permutation_test(3, 3, None, 199, 7, f).unwrap();
        let r2 = permutation_test(3, 3, None, 199, 7, f).unwrap();
        assert_eq!(r1, r2);
        assert_eq!(r1.statistic, 10.0);
        // Only the observed split and its mirror reach 10 among the 20
        // splits, so p ≈ 2/20 = 0.1 (here within sampling error of 199 draws).
        let p = r1.p_value.unwrap();
        assert!(p > 0.04 && p < 0.18, "p = {p}");
    }
}
