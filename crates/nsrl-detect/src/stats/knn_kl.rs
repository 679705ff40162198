//! k-nearest-neighbour estimate of the KL divergence D(P‖Q) from samples
//! x ~ P (n rows) and y ~ Q (m rows) (Wang, Kulkarni & Verdú 2009, Eq. 5):
//!
//! D̂ = (d/n) Σ_i ln(ν_k(i) / ρ_k(i)) + ln(m / (n − 1)),
//!
//! ρ_k(i) the distance from x_i to its k-th nearest neighbour among the other
//! x's, ν_k(i) to its k-th nearest neighbour among the y's. Distances of 0
//! (duplicate points) are raised to 1e-12 so the estimate stays finite.
//! Brute force, O(n (n + m) d): the sizes used here are small.

use crate::error::{DetectError, Result};
use crate::stats::mmd::check_pair;
use crate::stats::permutation::{permutation_test, Groups, TestResult};
use crate::util::sq_dist;

const FLOOR: f64 = 1e-12;

/// k-th smallest value (1-based k) of `v`; reorders it.
fn kth(v: &mut [f64], k: usize) -> f64 {
    let (_, x, _) = v.select_nth_unstable_by(k - 1, |a, b| a.total_cmp(b));
    *x
}

/// The estimator on pooled rows `p`, sides `a` (the P sample) and `b`.
fn estimate(p: &[Vec<f64>], a: &[usize], b: &[usize], k: usize, d: usize, floor: f64) -> f64 {
    let (n, m) = (a.len(), b.len());
    if n < k + 1 || m < k {
        return f64::NAN;
    }
    let mut within = Vec::with_capacity(n);
    let mut between = Vec::with_capacity(m);
    let mut s = 0.0;
    for &i in a {
        within.clear();
        within.extend(
            a.iter()
                .filter(|&&j| j != i)
                .map(|&j| sq_dist(&p[i], &p[j])),
        );
        between.clear();
        between.extend(b.iter().map(|&j| sq_dist(&p[i], &p[j])));
        let rho = kth(&mut within, k).sqrt().max(floor);
        let nu = kth(&mut between, k).sqrt().max(floor);
        s += (nu / rho).ln();
    }
    d as f64 * s / n as f64 + (m as f64 / (n as f64 - 1.0)).ln()
}

/// D̂(P‖Q) with the k-th neighbour (k ≥ 1; x needs more than k rows, y at
/// least k).
pub fn knn_kl(x: &[Vec<f64>], y: &[Vec<f64>], k: usize) -> Result<f64> {
    Ok(knn_kl_test(x, y, k, 0, 0, None)?.statistic)
}

/// D̂(P‖Q) with a permutation p-value (larger = more different).
pub fn knn_kl_test(
    x: &[Vec<f64>],
    y: &[Vec<f64>],
    k: usize,
    permutations: usize,
    seed: u64,
    groups: Option<Groups<'_>>,
) -> Result<TestResult> {
    if k == 0 {
        return Err(crate::error::bad("k", k, "an integer >= 1"));
    }
    let d = check_pair("knn-kl", x, y, 1)?;
    if x.len() < k + 1 || y.len() < k {
        return Err(DetectError::Input(format!(
            "knn-kl with k = {k} needs more than {k} rows in x and at least {k} in y, got {} and {}",
            x.len(),
            y.len()
        )));
    }
    let raw = crate::util::pooled(x, y);
    crate::limits::check_pooled("knn-kl", raw.len(), crate::limits::MAX_PAIRWISE_ROWS)?;
    // Distances on rows scaled by their largest magnitude (the estimate is a
    // ratio of distances), the floor kept at 1e-12 in the input's units.
    let s = crate::limits::max_abs(&raw);
    let pooled = crate::limits::scaled(&raw, s);
    let floor = if s > 0.0 {
        (FLOOR / s).min(f64::MAX)
    } else {
        FLOOR
    };
    permutation_test(x.len(), y.len(), groups, permutations, seed, |a, b| {
        estimate(&pooled, a, b, k, d, floor)
    })
}
