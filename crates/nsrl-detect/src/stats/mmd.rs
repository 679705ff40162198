//! Unbiased MMD² with an RBF kernel k(x, y) = exp(−‖x − y‖² / (2σ²)) and its
//! permutation p-value (Gretton et al. 2012, Eq. 3):
//!
//! MMD²_u = 1/(n(n−1)) Σ_{i≠j} k(x_i, x_j) + 1/(m(m−1)) Σ_{i≠j} k(y_i, y_j)
//!          − 2/(nm) Σ_{i,j} k(x_i, y_j).
//!
//! σ is given, or by the median heuristic: the median (NumPy's, averaging the
//! two middle values) of the Euclidean distances between all pairs i < j of
//! the pooled sample; 1 when that median is 0. The bandwidth is computed once
//! on the pooled sample, so it is the same under every permutation.
//!
//! ```
//! use nsrl_detect::stats::mmd::{mmd_test, Bandwidth};
//! let x: Vec<Vec<f64>> = (0..20).map(|i| vec![(i as f64 * 0.37).sin()]).collect();
//! let y: Vec<Vec<f64>> = (0..20).map(|i| vec![3.0 + (i as f64 * 0.37).cos()]).collect();
//! let r = mmd_test(&x, &y, Bandwidth::Median, 199, 0, None).unwrap();
//! assert!(r.test.statistic > 0.5);
//! assert_eq!(r.test.p_value, Some(1.0 / 200.0));
//! ```

use crate::error::{DetectError, Result};
use crate::stats::permutation::{permutation_test, units, Groups, TestResult};
use crate::util::{median_in_place, sq_dist};
use serde::{Deserialize, Serialize};

/// How σ of the RBF kernel is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Bandwidth {
    /// Median heuristic on the pooled sample.
    Median,
    /// A given σ > 0.
    Fixed(f64),
}

/// An MMD test's result: statistic, optional p-value, and the σ used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MmdResult {
    /// MMD²_u and its permutation p-value.
    pub test: TestResult,
    /// The kernel bandwidth σ used.
    pub sigma: f64,
}

/// Median of the pairwise Euclidean distances (i < j) of `rows`; 1 when it
/// is 0, not finite, or there are fewer than two rows. Computed on the rows
/// scaled by their largest magnitude, so values near ±1e308 or subnormal
/// give the true median.
pub fn median_heuristic(rows: &[&[f64]]) -> f64 {
    let s = crate::limits::max_abs(rows);
    if !(s > 0.0 && s.is_finite()) {
        return 1.0;
    }
    median_sigma(&pair_sq_dists(&crate::limits::scaled(rows, s)), s)
}

/// The median heuristic's σ from the pairs' squared distances of rows
/// scaled by `s`: the median distance times `s`; 1 when that is 0, not
/// finite, or there are no pairs.
fn median_sigma(d2: &[f64], s: f64) -> f64 {
    if d2.is_empty() {
        return 1.0;
    }
    let mut d: Vec<f64> = d2.iter().map(|v| v.sqrt()).collect();
    let m = median_in_place(&mut d) * s;
    if m > 0.0 && m.is_finite() {
        m
    } else {
        1.0
    }
}

/// The pooled rows scaled by their largest magnitude `s`, and σ in those
/// units: MMD² is unchanged when the data and σ are divided by one factor.
fn scale_with_sigma(rows: &[&[f64]], sigma: f64) -> (Vec<Vec<f64>>, f64) {
    let s = crate::limits::max_abs(rows);
    if s > 0.0 && s.is_finite() {
        (crate::limits::scaled(rows, s), sigma / s)
    } else {
        (crate::limits::scaled(rows, 0.0), sigma)
    }
}

/// The pooled kernel matrix (row-major, N × N) for pooled rows.
/// σ may be subnormal or huge (the rows are scaled): a zero distance always
/// gives 1, and g = ∞ (σ² underflowed) gives 0 for every other pair.
pub(crate) fn kernel_matrix(rows: &[Vec<f64>], sigma: f64) -> Vec<f64> {
    kernel_from_dists(&pair_sq_dists(rows), rows.len(), sigma)
}

/// Calls `f(i, j, k(x_i, x_j))` for every pair i ≤ j of `n` rows, row by
/// row, the diagonal (k = 1) first in each row, from the squared distances
/// of the pairs i < j ([`pair_sq_dists`]'s order).
fn each_kernel_pair(d2: &[f64], n: usize, sigma: f64, mut f: impl FnMut(usize, usize, f64)) {
    let g = 1.0 / (2.0 * sigma * sigma);
    let mut pair = 0;
    for i in 0..n {
        f(i, i, 1.0);
        for j in i + 1..n {
            let d = d2[pair];
            pair += 1;
            f(i, j, if d == 0.0 { 1.0 } else { (-g * d).exp() });
        }
    }
}

/// The N × N kernel matrix from the pairs' squared distances
/// ([`pair_sq_dists`]'s order).
fn kernel_from_dists(d2: &[f64], n: usize, sigma: f64) -> Vec<f64> {
    let mut k = vec![0.0; n * n];
    each_kernel_pair(d2, n, sigma, |i, j, v| {
        k[i * n + j] = v;
        k[j * n + i] = v;
    });
    k
}

/// MMD²_u from a pooled kernel matrix and the two index sets (NaN when a
/// side has fewer than two rows). Rows outside both sets are ignored.
pub(crate) fn mmd2_from_kernel(k: &[f64], n: usize, a: &[usize], b: &[usize]) -> f64 {
    let (na, nb) = (a.len(), b.len());
    if na < 2 || nb < 2 {
        return f64::NAN;
    }
    // Membership weights: one dense matrix-vector product per call instead
    // of gathering the three blocks (sequential memory access vectorises).
    let mut za = vec![0.0; n];
    let mut zb = vec![0.0; n];
    for &i in a {
        za[i] = 1.0;
    }
    for &j in b {
        zb[j] = 1.0;
    }
    // Upper triangle only (K is symmetric): each unordered pair once.
    let (mut saa, mut sab, mut sbb) = (0.0, 0.0, 0.0);
    for i in 0..n {
        if za[i] == 0.0 && zb[i] == 0.0 {
            continue;
        }
        let row = &k[i * n + i + 1..i * n + n];
        let (mut ra, mut rb) = (0.0, 0.0);
        for ((kv, wa), wb) in row.iter().zip(&za[i + 1..]).zip(&zb[i + 1..]) {
            ra += kv * wa;
            rb += kv * wb;
        }
        if za[i] != 0.0 {
            saa += 2.0 * ra;
            sab += rb;
        } else {
            sab += ra;
            sbb += 2.0 * rb;
        }
    }
    let (fa, fb) = (na as f64, nb as f64);
    saa / (fa * (fa - 1.0)) + sbb / (fb * (fb - 1.0)) - 2.0 * sab / (fa * fb)
}

/// Checks two samples: non-empty, same dimension, finite.
pub(crate) fn check_pair(name: &str, x: &[Vec<f64>], y: &[Vec<f64>], min: usize) -> Result<usize> {
    if x.len() < min || y.len() < min {
        return Err(DetectError::Input(format!(
            "{name} needs at least {min} rows per sample, got {} and {}",
            x.len(),
            y.len()
        )));
    }
    let d = x[0].len();
    if d == 0 {
        return Err(DetectError::Input(format!("{name}: rows have no columns")));
    }
    crate::util::check_rows(name, x, d)?;
    crate::util::check_rows(name, y, d).map_err(|_| {
        DetectError::Input(format!(
            "{name}: sample B's rows must have {d} columns like sample A's, and be finite"
        ))
    })?;
    Ok(d)
}

/// MMD²_u between `x` and `y` with kernel bandwidth `sigma`.
///
/// NaN when a side has fewer than two rows or `sigma` is not > 0; at most
/// [`crate::limits::MAX_PAIRWISE_ROWS`] pooled rows are used (NaN past it:
/// use [`mmd_test`] for an error that names the limit).
pub fn mmd2_unbiased(x: &[Vec<f64>], y: &[Vec<f64>], sigma: f64) -> f64 {
    let pooled = crate::util::pooled(x, y);
    if sigma.is_nan() || sigma <= 0.0 || pooled.len() > crate::limits::MAX_PAIRWISE_ROWS {
        return f64::NAN;
    }
    let (scaled, sig) = scale_with_sigma(&pooled, sigma);
    let k = kernel_matrix(&scaled, sig);
    let a: Vec<usize> = (0..x.len()).collect();
    let b: Vec<usize> = (x.len()..pooled.len()).collect();
    mmd2_from_kernel(&k, pooled.len(), &a, &b)
}

/// MMD²_u test: statistic, permutation p-value over `permutations`
/// relabellings (0 = none), optionally permuting whole groups.
///
/// The pairwise distances are computed once for the median heuristic and
/// the kernel. With groups, each permutation's statistic is read off the
/// groups' block sums of the kernel (U × U for U groups) instead of the
/// N × N matrix: the same value up to the order of the additions (the
/// permutation test's tolerance of 1e-12 × |observed| absorbs it), at
/// O(N + U²) per permutation instead of O(N²).
pub fn mmd_test(
    x: &[Vec<f64>],
    y: &[Vec<f64>],
    bandwidth: Bandwidth,
    permutations: usize,
    seed: u64,
    groups: Option<Groups<'_>>,
) -> Result<MmdResult> {
    check_pair("mmd", x, y, 2)?;
    let pooled = crate::util::pooled(x, y);
    crate::limits::check_pooled("mmd", pooled.len(), crate::limits::MAX_PAIRWISE_ROWS)?;
    if let Bandwidth::Fixed(s) = bandwidth {
        if !(s > 0.0 && s.is_finite()) {
            return Err(crate::error::bad("bandwidth", s, "a finite number > 0"));
        }
    }
    let n = pooled.len();
    let s = crate::limits::max_abs(&pooled);
    let (d2, sigma_out, sigma) = if s > 0.0 && s.is_finite() {
        // The rows that median_heuristic and scale_with_sigma both scale
        // by s, and their squared distances, computed once.
        let d2 = pair_sq_dists(&crate::limits::scaled(&pooled, s));
        let sigma = match bandwidth {
            Bandwidth::Median => median_sigma(&d2, s),
            Bandwidth::Fixed(f) => f,
        };
        (d2, sigma, sigma / s)
    } else {
        // All rows zero (they are finite): every distance is 0 and σ is 1
        // (or the given one).
        let sigma = match bandwidth {
            Bandwidth::Median => 1.0,
            Bandwidth::Fixed(f) => f,
        };
        (vec![0.0; n * (n - 1) / 2], sigma, sigma)
    };
    let test = match groups {
        Some(_) => {
            // Each pooled row's unit, as the permutation test moves them.
            let (unit_rows, _) = units(x.len(), y.len(), groups)?;
            let units = unit_rows.len();
            let mut unit = vec![0; n];
            for (u, rows) in unit_rows.iter().enumerate() {
                for &i in rows {
                    unit[i] = u;
                }
            }
            // Block sums G[u][v] = Σ_{i ∈ u, j ∈ v} k(x_i, x_j), diagonal
            // entries (k = 1) included.
            let mut blocks = vec![0.0; units * units];
            each_kernel_pair(&d2, n, sigma, |i, j, v| {
                blocks[unit[i] * units + unit[j]] += v;
                if i != j {
                    blocks[unit[j] * units + unit[i]] += v;
                }
            });
            let mut in_a = vec![false; units];
            permutation_test(x.len(), y.len(), groups, permutations, seed, |a, b| {
                in_a.iter_mut().for_each(|f| *f = false);
                for &i in a {
                    in_a[unit[i]] = true;
                }
                mmd2_from_blocks(&blocks, &in_a, a.len(), b.len())
            })?
        }
        None => {
            let k = kernel_from_dists(&d2, n, sigma);
            permutation_test(x.len(), y.len(), None, permutations, seed, |a, b| {
                mmd2_from_kernel(&k, n, a, b)
            })?
        }
    };
    Ok(MmdResult {
        test,
        sigma: sigma_out,
    })
}

/// The squared distances of all pairs i < j, in the order (0,1), (0,2), …,
/// (1,2), ….
fn pair_sq_dists(rows: &[Vec<f64>]) -> Vec<f64> {
    let n = rows.len();
    let mut d = Vec::with_capacity(n * n.saturating_sub(1) / 2);
    for i in 0..n {
        for j in i + 1..n {
            d.push(sq_dist(&rows[i], &rows[j]));
        }
    }
    d
}

/// MMD²_u from the units' kernel block sums, the units in sample A and the
/// two sample sizes (NaN when a side has fewer than two rows): the sums over
/// pairs i ≠ j are the blocks' sums less the na (nb) diagonal ones.
fn mmd2_from_blocks(blocks: &[f64], in_a: &[bool], na: usize, nb: usize) -> f64 {
    if na < 2 || nb < 2 {
        return f64::NAN;
    }
    let units = in_a.len();
    let (mut saa, mut sab, mut sbb) = (0.0, 0.0, 0.0);
    for u in 0..units {
        let row = &blocks[u * units..(u + 1) * units];
        for (v, b) in row.iter().enumerate() {
            match (in_a[u], in_a[v]) {
                (true, true) => saa += b,
                (false, false) => sbb += b,
                (true, false) => sab += b,
                (false, true) => {}
            }
        }
    }
    let (fa, fb) = (na as f64, nb as f64);
    (saa - fa) / (fa * (fa - 1.0)) + (sbb - fb) / (fb * (fb - 1.0)) - 2.0 * sab / (fa * fb)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The test as the N × N route computes it: median heuristic, kernel
    /// matrix, and every permutation's statistic from the whole matrix.
    fn direct(
        x: &[Vec<f64>],
        y: &[Vec<f64>],
        perms: usize,
        seed: u64,
        g: Option<Groups<'_>>,
    ) -> TestResult {
        let pooled = crate::util::pooled(x, y);
        let sigma = median_heuristic(&pooled);
        let (scaled, sig) = scale_with_sigma(&pooled, sigma);
        let k = kernel_matrix(&scaled, sig);
        let n = pooled.len();
        permutation_test(x.len(), y.len(), g, perms, seed, |a, b| {
            mmd2_from_kernel(&k, n, a, b)
        })
        .unwrap()
    }

    #[test]
    fn block_sums_give_the_direct_statistic_and_p_value() {
        // Episodes of 3..9 states of a 4-d walk; sample B shifted by 0, 0.3
        // or 1.5 (no change, a small one, a large one), over 30 seeds.
        for case in 0..30u64 {
            let shift = [0.0, 0.3, 1.5][(case % 3) as usize];
            let mut r = crate::util::rng(case);
            let mut side = |off: f64| {
                let (mut rows, mut labels) = (Vec::new(), Vec::new());
                for ep in 0..5i64 {
                    let len = 3 + rand::Rng::random_range(&mut r, 0..7);
                    for _ in 0..len {
                        let v: Vec<f64> = (0..4)
                            .map(|_| rand::Rng::random::<f64>(&mut r) + off)
                            .collect();
                        rows.push(v);
                        labels.push(ep);
                    }
                }
                (rows, labels)
            };
            let (x, ga) = side(0.0);
            let (y, gb) = side(shift);
            let groups = Some(Groups { a: &ga, b: &gb });
            let fast = mmd_test(&x, &y, Bandwidth::Median, 199, case, groups).unwrap();
            let slow = direct(&x, &y, 199, case, groups);
            // The terms are kernel means in [0, 1]: rounding is absolute.
            let diff = (fast.test.statistic - slow.statistic).abs();
            assert!(diff <= 1e-12, "case {case}: {diff}");
            assert_eq!(fast.test.p_value, slow.p_value, "case {case}");
            assert_eq!(fast.sigma, median_heuristic(&crate::util::pooled(&x, &y)));
            // Without groups the route is the matrix's, bit for bit.
            let fast = mmd_test(&x, &y, Bandwidth::Median, 99, case, None).unwrap();
            assert_eq!(fast.test, direct(&x, &y, 99, case, None), "case {case}");
        }
    }
}
