//! Orthogonal initialisation (Saxe et al. 2014), as `torch.nn.init.orthogonal_`.
//!
//! Hand-written because candle 0.11 has no QR decomposition: a modified
//! Gram–Schmidt on a seeded standard-normal matrix, in `f64`. Gram–Schmidt
//! yields an `R` with a positive diagonal, which is PyTorch's sign convention
//! (`q *= sign(diag(r))`).

use rand::Rng;
use rand_distr::StandardNormal;

/// A `rows × cols` matrix (row-major) with orthonormal rows or columns
/// (whichever are fewer), scaled by `gain`.
pub fn orthogonal<R: Rng + ?Sized>(rows: usize, cols: usize, gain: f64, rng: &mut R) -> Vec<f32> {
    // Work on a tall matrix m × n (m >= n) and orthonormalise its columns.
    let (m, n) = if rows >= cols {
        (rows, cols)
    } else {
        (cols, rows)
    };
    let mut a: Vec<f64> = (0..m * n)
        .map(|_| rng.sample::<f64, _>(StandardNormal))
        .collect();
    // a[i * n + j]: row i, column j.
    for j in 0..n {
        for k in 0..j {
            let d: f64 = (0..m).map(|i| a[i * n + j] * a[i * n + k]).sum();
            for i in 0..m {
                a[i * n + j] -= d * a[i * n + k];
            }
        }
        let norm: f64 = (0..m)
            .map(|i| a[i * n + j] * a[i * n + j])
            .sum::<f64>()
            .sqrt();
        let norm = if norm > 0.0 { norm } else { 1.0 };
        for i in 0..m {
            a[i * n + j] /= norm;
        }
    }
    let mut out = vec![0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            let v = if rows >= cols {
                a[r * n + c]
            } else {
                a[c * n + r]
            };
            out[r * cols + c] = (v * gain) as f32;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn gram(w: &[f32], rows: usize, cols: usize, by_rows: bool) -> Vec<f64> {
        let k = if by_rows { rows } else { cols };
        let mut g = vec![0.0; k * k];
        for a in 0..k {
            for b in 0..k {
                g[a * k + b] = if by_rows {
                    (0..cols)
                        .map(|c| w[a * cols + c] as f64 * w[b * cols + c] as f64)
                        .sum()
                } else {
                    (0..rows)
                        .map(|r| w[r * cols + a] as f64 * w[r * cols + b] as f64)
                        .sum()
                };
            }
        }
        g
    }

    #[test]
    fn rows_or_columns_are_orthonormal_times_gain() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for &(rows, cols, by_rows) in &[(64usize, 4usize, false), (2, 64, true), (64, 64, true)] {
            let g = 2f64.sqrt();
            let w = orthogonal(rows, cols, g, &mut rng);
            let k = rows.min(cols);
            let gm = gram(&w, rows, cols, by_rows);
            for a in 0..k {
                for b in 0..k {
                    let want = if a == b { 2.0 } else { 0.0 }; // gain² δ_ab
                    assert!((gm[a * k + b] - want).abs() < 1e-5, "{rows}x{cols} {a},{b}");
                }
            }
        }
    }
}
