//! Weighted MMD² (WMMD): the squared RKHS distance between weighted kernel
//! mean embeddings, ‖Σ_i w_i φ(x_i) − Σ_j v_j φ(y_j)‖², weights normalised
//! to sum 1 per side:
//!
//! WMMD² = Σ_ii' w_i w_i' k(x_i, x_i') + Σ_jj' v_j v_j' k(y_j, y_j')
//!         − 2 Σ_ij w_i v_j k(x_i, y_j)     (RBF kernel as in [`super::mmd`]).
//!
//! The thesis cites WMMD \[220\] without defining the weights and the paper
//! could not be read; nsrl's choice (documented in the `wmmd` detector):
//! weights belong to positions in the window (recency), so the permutation
//! test permutes the values and keeps the weights in place. With uniform
//! weights this is the biased (V-statistic) MMD².

use crate::error::{DetectError, Result};
use crate::stats::mmd::{check_pair, median_heuristic, Bandwidth};
use crate::stats::permutation::{permutation_test, TestResult};

/// WMMD² between `x` with weights `wx` and `y` with weights `wy`
/// (non-negative, normalised here), a permutation p-value (0 permutations =
/// none), and the σ used.
pub fn wmmd_test(
    x: &[Vec<f64>],
    wx: &[f64],
    y: &[Vec<f64>],
    wy: &[f64],
    bandwidth: Bandwidth,
    permutations: usize,
    seed: u64,
) -> Result<(TestResult, f64)> {
    check_pair("wmmd", x, y, 1)?;
    if wx.len() != x.len() || wy.len() != y.len() {
        return Err(DetectError::Input(
            "wmmd: one weight per row is needed".into(),
        ));
    }
    let norm = |w: &[f64]| -> Result<Vec<f64>> {
        let s: f64 = w.iter().sum();
        if w.iter().any(|v| !(v.is_finite() && *v >= 0.0)) || s <= 0.0 {
            return Err(DetectError::Input(
                "wmmd: weights must be >= 0 with a positive sum".into(),
            ));
        }
        Ok(w.iter().map(|v| v / s).collect())
    };
    let (wx, wy) = (norm(wx)?, norm(wy)?);
    let pooled = crate::util::pooled(x, y);
    crate::limits::check_pooled("wmmd", pooled.len(), crate::limits::MAX_PAIRWISE_ROWS)?;
    let sigma = match bandwidth {
        Bandwidth::Median => median_heuristic(&pooled),
        Bandwidth::Fixed(s) if s > 0.0 && s.is_finite() => s,
        Bandwidth::Fixed(s) => {
            return Err(crate::error::bad("bandwidth", s, "a finite number > 0"))
        }
    };
    let n = pooled.len();
    // Scaled rows and σ (WMMD² is unchanged by a common factor).
    let s = crate::limits::max_abs(&pooled);
    let (rows, sig) = if s > 0.0 {
        (crate::limits::scaled(&pooled, s), sigma / s)
    } else {
        (crate::limits::scaled(&pooled, 0.0), sigma)
    };
    let k = crate::stats::mmd::kernel_matrix(&rows, sig);
    let t = permutation_test(x.len(), y.len(), None, permutations, seed, |a, b| {
        // Position p of side A carries weight wx[p]; the row at that position
        // is a[p] (the identity split on the observed data).
        let mut s = 0.0;
        for (p, &i) in a.iter().enumerate() {
            for (q, &j) in a.iter().enumerate() {
                s += wx[p] * wx[q] * k[i * n + j];
            }
            for (q, &j) in b.iter().enumerate() {
                s -= 2.0 * wx[p] * wy[q] * k[i * n + j];
            }
        }
        for (p, &i) in b.iter().enumerate() {
            for (q, &j) in b.iter().enumerate() {
                s += wy[p] * wy[q] * k[i * n + j];
            }
        }
        s
    })?;
    Ok((t, sigma))
}
