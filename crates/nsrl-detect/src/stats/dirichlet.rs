//! The Dirichlet likelihood-ratio change statistic used by ODCP
//! (Prabuchandran et al.; Padakandla et al. 2020; SOURCES.md):
//!
//! Z* = max_τ [ℓ(α̂₁; x_{1:τ}) + ℓ(α̂₂; x_{τ+1:n})] − ℓ(α̂; x_{1:n}),
//!
//! ℓ the Dirichlet log-likelihood at its maximum-likelihood α̂. Rows are first
//! mapped to compositions by the inverse additive-log-ratio transform
//! y_i = exp(x_i) / (1 + Σ_j exp(x_j)), with 1 − Σ y appended.
//!
//! The MLE depends on a segment only through its length and the mean of
//! ln y_k, so prefix sums make every split O(d · iterations). The MLE is
//! Minka's fixed point α_k ← ψ⁻¹(ψ(Σα) + mean ln y_k) (Minka 2000, Eq. 9),
//! run to a relative change below 1e-13.

use crate::error::{DetectError, Result};
use statrs::function::gamma::{digamma, inv_digamma, ln_gamma};

/// Inverse additive-log-ratio: a point of R^d to a composition in the
/// d-simplex (d + 1 parts, each > 0, summing to 1). Computed stably by
/// shifting with the largest exponent.
pub fn inverse_alr(x: &[f64]) -> Vec<f64> {
    let m = x.iter().copied().fold(0.0f64, f64::max);
    let e: Vec<f64> = x.iter().map(|v| (v - m).exp()).collect();
    let denom = (-m).exp() + e.iter().sum::<f64>();
    let mut y: Vec<f64> = e.iter().map(|v| v / denom).collect();
    y.push((-m).exp() / denom);
    y
}

/// Maximum-likelihood Dirichlet parameters from the mean log-composition
/// `mean_log` (length K).
pub fn dirichlet_mle(mean_log: &[f64]) -> Vec<f64> {
    // Start from α = 1 scaled by a moment guess of the precision.
    let mut alpha = vec![1.0; mean_log.len()];
    for _ in 0..10_000 {
        let s: f64 = alpha.iter().sum();
        let ps = digamma(s);
        let mut change = 0.0f64;
        for (a, &ml) in alpha.iter_mut().zip(mean_log) {
            let new = inv_digamma(ps + ml);
            change = change.max(((new - *a) / *a).abs());
            *a = new;
        }
        if change < 1e-13 {
            break;
        }
    }
    alpha
}

/// Dirichlet log-likelihood of n compositions with mean log-composition
/// `mean_log` at parameters `alpha`.
pub fn dirichlet_loglik(alpha: &[f64], n: f64, mean_log: &[f64]) -> f64 {
    let s: f64 = alpha.iter().sum();
    let mut l = ln_gamma(s);
    for (a, ml) in alpha.iter().zip(mean_log) {
        l += -ln_gamma(*a) + (a - 1.0) * ml;
    }
    n * l
}

/// The maximised log-likelihood of a segment, from sums of ln y.
fn seg_loglik(sum_log: &[f64], n: usize) -> f64 {
    let ml: Vec<f64> = sum_log.iter().map(|s| s / n as f64).collect();
    let a = dirichlet_mle(&ml);
    dirichlet_loglik(&a, n as f64, &ml)
}

/// The change statistic over compositions `y` (rows summing to 1, parts > 0)
/// in the order given by `order` (indices into `y`): Z* and the split τ (the
/// first segment is `order[..τ]`), each segment at least `min_seg` rows.
pub fn change_statistic(y: &[Vec<f64>], order: &[usize], min_seg: usize) -> (f64, usize) {
    let n = order.len();
    let k = y[0].len();
    let mut prefix = vec![0.0; (n + 1) * k];
    for (t, &i) in order.iter().enumerate() {
        for c in 0..k {
            prefix[(t + 1) * k + c] = prefix[t * k + c] + y[i][c].ln();
        }
    }
    let total: Vec<f64> = prefix[n * k..].to_vec();
    let l_all = seg_loglik(&total, n);
    let mut best = (f64::NEG_INFINITY, 0);
    let mut right = vec![0.0; k];
    for tau in min_seg..=n.saturating_sub(min_seg) {
        let left = &prefix[tau * k..(tau + 1) * k];
        for c in 0..k {
            right[c] = total[c] - left[c];
        }
        let z = seg_loglik(left, tau) + seg_loglik(&right, n - tau) - l_all;
        if z > best.0 {
            best = (z, tau);
        }
    }
    best
}

/// Z* on raw rows (mapped by [`inverse_alr`]) in their order.
pub fn dirichlet_change(x: &[Vec<f64>], min_seg: usize) -> Result<(f64, usize)> {
    if min_seg < 2 || x.len() < 2 * min_seg {
        return Err(DetectError::Input(format!(
            "dirichlet change statistic needs min_seg >= 2 and at least 2·min_seg rows, got min_seg {min_seg} and {} rows",
            x.len()
        )));
    }
    let y: Vec<Vec<f64>> = x.iter().map(|r| inverse_alr(r)).collect();
    let order: Vec<usize> = (0..y.len()).collect();
    Ok(change_statistic(&y, &order, min_seg))
}
