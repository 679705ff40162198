//! The inverse of a small symmetric positive-definite matrix by Cholesky
//! factorisation (FROMP inverts its per-class kernels K_d + εI this way).
//!
//! Hand-written: the kernels are at most a few hundred rows, candle has no
//! Cholesky, and the project's dependencies have no dense linear-algebra
//! crate (clarabel's factorisations are internal to its solver).

use crate::error::{AgentError, Result};

/// The lower Cholesky factor L (row-major, `n × n`) of the SPD matrix `a`,
/// or an error naming the first non-positive pivot.
pub fn cholesky(a: &[f64], n: usize) -> Result<Vec<f64>> {
    if a.len() != n * n {
        return Err(AgentError::Length {
            what: "Cholesky matrix".into(),
            expected: n * n,
            got: a.len(),
        });
    }
    let mut l = vec![0f64; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
            if i == j {
                let d = a[i * n + i] - s;
                if !(d > 0.0 && d.is_finite()) {
                    return Err(AgentError::Config {
                        field: "kernel matrix".into(),
                        value: format!("pivot {d:e} at row {i}"),
                        allowed: "a symmetric positive-definite matrix (raise the jitter)".into(),
                    });
                }
                l[i * n + i] = d.sqrt();
            } else {
                l[i * n + j] = (a[i * n + j] - s) / l[j * n + j];
            }
        }
    }
    Ok(l)
}

/// A⁻¹ (row-major) of the SPD matrix `a` (`n × n`) from its Cholesky factor.
pub fn spd_inverse(a: &[f64], n: usize) -> Result<Vec<f64>> {
    let l = cholesky(a, n)?;
    // L⁻¹ by forward substitution, then A⁻¹ = L⁻ᵀ L⁻¹.
    let mut li = vec![0f64; n * n];
    for c in 0..n {
        for i in c..n {
            let s: f64 = (c..i).map(|k| l[i * n + k] * li[k * n + c]).sum();
            let rhs = if i == c { 1.0 } else { 0.0 };
            li[i * n + c] = (rhs - s) / l[i * n + i];
        }
    }
    let mut inv = vec![0f64; n * n];
    for i in 0..n {
        for j in 0..=i {
            let v: f64 = (i..n).map(|k| li[k * n + i] * li[k * n + j]).sum();
            inv[i * n + j] = v;
            inv[j * n + i] = v;
        }
    }
    Ok(inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-checked 2 × 2 case: [[4, 2], [2, 3]]⁻¹ = [[3, −2], [−2, 4]] / 8.
    #[test]
    fn inverse_of_a_two_by_two() {
        let inv = spd_inverse(&[4.0, 2.0, 2.0, 3.0], 2).unwrap();
        let want = [0.375, -0.25, -0.25, 0.5];
        for (a, b) in inv.iter().zip(want) {
            assert!((a - b).abs() < 1e-15, "{inv:?}");
        }
    }

    /// A · A⁻¹ = I for a 5 × 5 SPD matrix BᵀB + I.
    #[test]
    fn inverse_times_matrix_is_identity() {
        let n = 5;
        let b: Vec<f64> = (0..n * n)
            .map(|k| ((k * 7 % 11) as f64 - 5.0) / 3.0)
            .collect();
        let mut a = vec![0f64; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = (0..n).map(|k| b[k * n + i] * b[k * n + j]).sum::<f64>()
                    + if i == j { 1.0 } else { 0.0 };
            }
        }
        let inv = spd_inverse(&a, n).unwrap();
        for i in 0..n {
            for j in 0..n {
                let v: f64 = (0..n).map(|k| a[i * n + k] * inv[k * n + j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((v - want).abs() < 1e-12, "({i},{j}) = {v}");
            }
        }
    }

    /// A matrix with a zero pivot is refused with a clear error.
    #[test]
    fn singular_matrix_is_an_error() {
        let e = spd_inverse(&[1.0, 1.0, 1.0, 1.0], 2).unwrap_err();
        assert!(e.to_string().contains("positive-definite"), "{e}");
    }
}
