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
//! ln y_k, so prefix sums make every split O(d · iterations); the MLE is
//! [`dirichlet_mle`].

use crate::error::{DetectError, Result};
use statrs::function::gamma::{digamma, ln_gamma};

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

/// Trigamma ψ′(x) for x > 0: recurrence up to x ≥ 10, then the asymptotic
/// series (relative error below 1e-12).
pub fn trigamma(x: f64) -> f64 {
    let mut x = x;
    let mut r = 0.0;
    while x < 10.0 {
        r += 1.0 / (x * x);
        x += 1.0;
    }
    let f = 1.0 / (x * x);
    r + 1.0 / x + f / 2.0 + f / x * (1.0 / 6.0 - f * (1.0 / 30.0 - f * (1.0 / 42.0 - f / 30.0)))
}

/// Inverse digamma by Newton's method from Minka's starting point (statrs'
/// `inv_digamma` bisects, which is ~10× slower; this is called in every
/// permutation of ODCP).
pub fn inverse_digamma(y: f64) -> f64 {
    let mut x = if y >= -2.22 {
        y.exp() + 0.5
    } else {
        -1.0 / (y + 0.577_215_664_901_532_9)
    };
    for _ in 0..8 {
        x -= (digamma(x) - y) / trigamma(x);
    }
    x
}

/// Maximum-likelihood Dirichlet parameters from the mean log-composition
/// `mean_log` (length K): Newton's method with the diagonal-plus-rank-one
/// Hessian (Minka 2000, §1), falling back to the fixed point
/// α_k ← ψ⁻¹(ψ(Σα) + mean ln y_k) whenever a step would leave α > 0; stops
/// at a relative change below 1e-13.
pub fn dirichlet_mle(mean_log: &[f64]) -> Vec<f64> {
    let k = mean_log.len();
    let mut alpha = vec![1.0; k];
    let mut next = vec![0.0; k];
    for _ in 0..500 {
        let s: f64 = alpha.iter().sum();
        let ps = digamma(s);
        let z = trigamma(s);
        let mut sum_gq = 0.0;
        let mut sum_1q = 0.0;
        let g: Vec<f64> = (0..k)
            .map(|i| ps - digamma(alpha[i]) + mean_log[i])
            .collect();
        let q: Vec<f64> = alpha.iter().map(|a| -trigamma(*a)).collect();
        for i in 0..k {
            sum_gq += g[i] / q[i];
            sum_1q += 1.0 / q[i];
        }
        let b = sum_gq / (1.0 / z + sum_1q);
        let mut ok = true;
        for i in 0..k {
            next[i] = alpha[i] - (g[i] - b) / q[i];
            if !(next[i] > 0.0 && next[i].is_finite()) {
                ok = false;
            }
        }
        if !ok {
            for i in 0..k {
                next[i] = inverse_digamma(ps + mean_log[i]);
            }
        }
        let change = (0..k)
            .map(|i| ((next[i] - alpha[i]) / alpha[i]).abs())
            .fold(0.0, f64::max);
        alpha.copy_from_slice(&next);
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
/// (NaN, 0) when `y` is empty or ragged or `order` indexes outside it.
pub fn change_statistic(y: &[Vec<f64>], order: &[usize], min_seg: usize) -> (f64, usize) {
    let n = order.len();
    let Some(k) = y.first().map(Vec::len) else {
        return (f64::NAN, 0);
    };
    if y.iter().any(|r| r.len() != k) || order.iter().any(|&i| i >= y.len()) {
        return (f64::NAN, 0);
    }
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
    crate::util::check_rows("dirichlet change statistic", x, x[0].len())?;
    let y: Vec<Vec<f64>> = x.iter().map(|r| inverse_alr(r)).collect();
    let order: Vec<usize> = (0..y.len()).collect();
    let (z, tau) = change_statistic(&y, &order, min_seg);
    if z.is_nan() {
        return Err(DetectError::Input(
            "dirichlet change statistic: the rows map to compositions with parts that underflow to 0 (values too large in magnitude); rescale the input".into(),
        ));
    }
    Ok((z, tau))
}
