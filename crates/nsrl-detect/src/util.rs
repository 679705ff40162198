//! Small numeric helpers shared by the statistics and detectors.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The seeded generator every random choice in this crate uses.
pub(crate) fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// The seed of a detector's next permutation test: the detector's own seed
/// plus a golden-ratio stride per test already run (so consecutive tests draw
/// independent permutations, reproducibly). Counts the test in `tests`.
pub(crate) fn next_test_seed(seed: u64, tests: &mut u64) -> u64 {
    let s = seed.wrapping_add(tests.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    *tests += 1;
    s
}

/// Squared Euclidean distance.
#[inline]
pub(crate) fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// The rows of `x` then `y` as one pooled sample (the permutation tests'
/// layout: indices below `x.len()` are x's).
pub(crate) fn pooled<'a>(x: &'a [Vec<f64>], y: &'a [Vec<f64>]) -> Vec<&'a [f64]> {
    x.iter().chain(y).map(|r| r.as_slice()).collect()
}

/// Mean of a slice (NaN when empty).
pub(crate) fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Population variance (divisor n).
pub(crate) fn pop_var(x: &[f64]) -> f64 {
    let m = mean(x);
    x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / x.len() as f64
}

/// Sample variance (divisor n − 1).
pub(crate) fn sample_var(x: &[f64]) -> f64 {
    let m = mean(x);
    x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (x.len() as f64 - 1.0)
}

/// Median as NumPy computes it (mean of the two middle values for an even
/// count). Reorders `v`.
pub(crate) fn median_in_place(v: &mut [f64]) -> f64 {
    quantile_in_place(v, 0.5)
}

/// The `q`-quantile of `v` (reordered), interpolated linearly between order
/// statistics as NumPy's default (`np.quantile(v, q)`; q = ½ is the
/// median). NaN for an empty slice.
pub(crate) fn quantile_in_place(v: &mut [f64], q: f64) -> f64 {
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    let h = (n - 1) as f64 * q;
    let lo = (h.floor() as usize).min(n - 1);
    let f = h - lo as f64;
    let (_, a, upper) = v.select_nth_unstable_by(lo, |x, y| x.total_cmp(y));
    let a = *a;
    if f == 0.0 || upper.is_empty() {
        return a;
    }
    let b = upper.iter().copied().fold(f64::INFINITY, f64::min);
    (1.0 - f) * a + f * b
}

/// Checks that every row of `rows` has `dim` columns and finite values.
pub(crate) fn check_rows(name: &str, rows: &[Vec<f64>], dim: usize) -> crate::error::Result<()> {
    for (i, r) in rows.iter().enumerate() {
        if r.len() != dim {
            return Err(crate::error::DetectError::Input(format!(
                "{name}: row {i} has {} columns, expected {dim}",
                r.len()
            )));
        }
        if r.iter().any(|v| !v.is_finite()) {
            return Err(crate::error::DetectError::Input(format!(
                "{name}: row {i} has a non-finite value"
            )));
        }
    }
    Ok(())
}
