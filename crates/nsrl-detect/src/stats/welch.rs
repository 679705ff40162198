//! Welch's unequal-variance t-test (two-sided), as
//! `scipy.stats.ttest_ind(a, b, equal_var=False)`.
//!
//! t = (x̄_a − x̄_b) / √(s²_a/n_a + s²_b/n_b) with sample variances (n − 1),
//! Welch–Satterthwaite degrees of freedom
//! ν = (s²_a/n_a + s²_b/n_b)² / ((s²_a/n_a)²/(n_a − 1) + (s²_b/n_b)²/(n_b − 1)),
//! p = 2·P(T_ν > |t|) from statrs' Student-t.
//!
//! ```
//! use nsrl_detect::stats::welch::welch;
//! let r = welch(&[1.0, 2.0, 3.0, 4.0], &[2.0, 4.0, 6.0, 8.0, 10.0]).unwrap();
//! // scipy.stats.ttest_ind([1,2,3,4],[2,4,6,8,10],equal_var=False)
//! // -> statistic -2.2514363231593695, pvalue 0.06913359319239237, df 5.5208
//! assert!((r.statistic + 2.2514363231593695).abs() < 1e-12);
//! assert!((r.p_value - 0.06913359319239237).abs() < 1e-12);
//! ```

use crate::error::{DetectError, Result};
use crate::util::{mean, sample_var};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// The result of Welch's test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WelchResult {
    /// The t statistic (positive when mean(a) > mean(b)).
    pub statistic: f64,
    /// Welch–Satterthwaite degrees of freedom.
    pub df: f64,
    /// Two-sided p-value.
    pub p_value: f64,
}

/// Welch's t-test between samples `a` and `b` (each at least 2 values).
///
/// When both samples have zero variance the statistic is 0 with p = 1 if the
/// means are equal and ±∞ with p = 0 otherwise (SciPy returns NaN there).
pub fn welch(a: &[f64], b: &[f64]) -> Result<WelchResult> {
    if a.len() < 2 || b.len() < 2 {
        return Err(DetectError::Input(format!(
            "welch needs at least 2 values per sample, got {} and {}",
            a.len(),
            b.len()
        )));
    }
    if a.iter().chain(b).any(|v| !v.is_finite()) {
        return Err(DetectError::Input("welch: non-finite value".into()));
    }
    // t and ν are unchanged when both samples are divided by one factor:
    // scale by the largest magnitude so sums of squares neither overflow
    // (±1e308) nor underflow (subnormals).
    let s = a.iter().chain(b).fold(0.0f64, |m, v| m.max(v.abs()));
    let (a, b): (Vec<f64>, Vec<f64>) = if s > 0.0 {
        (
            a.iter().map(|v| v / s).collect(),
            b.iter().map(|v| v / s).collect(),
        )
    } else {
        (a.to_vec(), b.to_vec())
    };
    let (a, b) = (a.as_slice(), b.as_slice());
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (ma, mb) = (mean(a), mean(b));
    let (va, vb) = (sample_var(a) / na, sample_var(b) / nb);
    let se2 = va + vb;
    if se2 == 0.0 {
        let diff = ma - mb;
        return Ok(WelchResult {
            statistic: if diff == 0.0 {
                0.0
            } else {
                diff.signum() * f64::INFINITY
            },
            df: na + nb - 2.0,
            p_value: if diff == 0.0 { 1.0 } else { 0.0 },
        });
    }
    let t = (ma - mb) / se2.sqrt();
    let df = se2 * se2 / (va * va / (na - 1.0) + vb * vb / (nb - 1.0));
    let dist =
        StudentsT::new(0.0, 1.0, df).map_err(|e| DetectError::Input(format!("welch: {e}")))?;
    let p = (2.0 * dist.sf(t.abs())).min(1.0);
    Ok(WelchResult {
        statistic: t,
        df,
        p_value: p,
    })
}
