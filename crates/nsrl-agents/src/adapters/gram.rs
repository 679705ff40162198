//! Small dense linear algebra in the span of a few gradients.
//!
//! The DARL and GEM problems live in `span{g, g_1, ..., g_K}` with K of at
//! most a handful of stored policies, while the gradients themselves have
//! thousands of entries. Everything the solvers need is in the Gram matrix
//! `G = Bᵀ B` of the basis `B = [b_0, ..., b_m]`: an orthonormal basis of the
//! span is `Q = B U Λ^{-1/2}` (eigen-decomposition `G = U Λ Uᵀ`, near-zero
//! eigenvalues dropped), a vector `b_i` has coordinates `Λ^{-1/2} Uᵀ G e_i`,
//! and a point `y` lifts back to `h = B (U Λ^{-1/2} y)` with `‖h‖ = ‖y‖`.
//!
//! The symmetric eigen-decomposition is a hand-written cyclic Jacobi sweep:
//! the workspace carries no linear-algebra crate and the matrices here are at
//! most about 10 × 10, where Jacobi is exact to machine precision and short.

/// Dot product in `f64` of two equally long `f32` slices.
pub fn dot(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(x, y)| *x as f64 * *y as f64).sum()
}

/// Euclidean norm in `f64` of an `f32` slice.
pub fn norm(a: &[f32]) -> f64 {
    dot(a, a).sqrt()
}

/// Eigen-decomposition of a symmetric matrix (row-major `n × n`) by cyclic
/// Jacobi rotations. Returns `(eigenvalues, eigenvectors)` with eigenvector
/// `j` in column `j` of the row-major `n × n` matrix.
pub fn sym_eigen(a: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut m = a.to_vec();
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| m[i * n + j] * m[i * n + j])
            .sum();
        let scale: f64 = (0..n).map(|i| m[i * n + i] * m[i * n + i]).sum::<f64>() + off;
        if off <= 1e-30 * scale.max(1e-300) {
            break;
        }
        for p in 0..n {
            for q in (p + 1)..n {
                let apq = m[p * n + q];
                if apq.abs() < 1e-300 {
                    continue;
                }
                let theta = (m[q * n + q] - m[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let mkp = m[k * n + p];
                    let mkq = m[k * n + q];
                    m[k * n + p] = c * mkp - s * mkq;
                    m[k * n + q] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let mpk = m[p * n + k];
                    let mqk = m[q * n + k];
                    m[p * n + k] = c * mpk - s * mqk;
                    m[q * n + k] = s * mpk + c * mqk;
                }
                for k in 0..n {
                    let vkp = v[k * n + p];
                    let vkq = v[k * n + q];
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    ((0..n).map(|i| m[i * n + i]).collect(), v)
}

/// An orthonormal coordinate system for the span of a few vectors.
#[derive(Debug, Clone)]
pub struct SpanBasis {
    /// Number of basis vectors given.
    m: usize,
    /// Rank kept (eigenvalues above the relative tolerance).
    r: usize,
    /// `U Λ^{-1/2}` restricted to the kept eigenpairs, row-major `m × r`.
    lift: Vec<f64>,
    /// Coordinates of each given vector, `m` rows of length `r`.
    coords: Vec<Vec<f64>>,
}

impl SpanBasis {
    /// Builds the coordinates of `vectors` (all the same length). Directions
    /// whose Gram eigenvalue is below `1e-12 ×` the largest are dropped (the
    /// vectors are then linearly dependent and the span is smaller).
    pub fn new(vectors: &[&[f32]]) -> Self {
        let m = vectors.len();
        let mut gram = vec![0.0; m * m];
        for i in 0..m {
            for j in i..m {
                let d = dot(vectors[i], vectors[j]);
                gram[i * m + j] = d;
                gram[j * m + i] = d;
            }
        }
        let (vals, vecs) = sym_eigen(&gram, m);
        let vmax = vals.iter().cloned().fold(0.0_f64, f64::max);
        let keep: Vec<usize> = (0..m)
            .filter(|&j| vals[j] > 1e-12 * vmax && vals[j] > 0.0)
            .collect();
        let r = keep.len();
        let mut lift = vec![0.0; m * r];
        for (c, &j) in keep.iter().enumerate() {
            let s = 1.0 / vals[j].sqrt();
            for i in 0..m {
                lift[i * r + c] = vecs[i * m + j] * s;
            }
        }
        // coords of b_i = (U Λ^{-1/2})ᵀ G e_i
        let coords = (0..m)
            .map(|i| {
                (0..r)
                    .map(|c| (0..m).map(|k| lift[k * r + c] * gram[k * m + i]).sum())
                    .collect()
            })
            .collect();
        Self { m, r, lift, coords }
    }

    /// Dimension of the span.
    pub fn rank(&self) -> usize {
        self.r
    }

    /// Coordinates of the `i`-th given vector.
    pub fn coords(&self, i: usize) -> &[f64] {
        &self.coords[i]
    }

    /// Lifts coordinates `y` back to the full space: `h = Σ_i α_i b_i` with
    /// `α = U Λ^{-1/2} y`.
    pub fn lift(&self, vectors: &[&[f32]], y: &[f64]) -> Vec<f32> {
        let n = vectors.first().map_or(0, |v| v.len());
        let mut h = vec![0.0f64; n];
        for (i, v) in vectors.iter().enumerate().take(self.m) {
            let alpha: f64 = (0..self.r).map(|c| self.lift[i * self.r + c] * y[c]).sum();
            for (hj, vj) in h.iter_mut().zip(v.iter()) {
                *hj += alpha * *vj as f64;
            }
        }
        h.into_iter().map(|x| x as f32).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_reconstructs_a_symmetric_matrix() {
        // A 3x3 symmetric matrix; U diag(λ) Uᵀ must give it back (hand check
        // of the decomposition's definition, not of particular eigenvalues).
        let a = [4.0, 1.0, 2.0, 1.0, 3.0, 0.5, 2.0, 0.5, 5.0];
        let (l, u) = sym_eigen(&a, 3);
        for i in 0..3 {
            for j in 0..3 {
                let r: f64 = (0..3).map(|k| u[i * 3 + k] * l[k] * u[j * 3 + k]).sum();
                assert!((r - a[i * 3 + j]).abs() < 1e-12, "{i},{j}: {r}");
            }
        }
        // Trace is the sum of eigenvalues: 4 + 3 + 5 = 12.
        assert!((l.iter().sum::<f64>() - 12.0).abs() < 1e-12);
    }

    #[test]
    fn coordinates_preserve_inner_products_and_lift_back() {
        let a = [1.0f32, 2.0, 0.0, -1.0];
        let b = [0.5f32, -1.0, 3.0, 0.0];
        let c = [1.5f32, 1.0, 3.0, -1.0]; // a + b: rank 2
        let vs: Vec<&[f32]> = vec![&a, &b, &c];
        let s = SpanBasis::new(&vs);
        assert_eq!(s.rank(), 2);
        for i in 0..3 {
            for j in 0..3 {
                let ip: f64 = s
                    .coords(i)
                    .iter()
                    .zip(s.coords(j))
                    .map(|(x, y)| x * y)
                    .sum();
                assert!((ip - dot(vs[i], vs[j])).abs() < 1e-9);
            }
        }
        let back = s.lift(&vs, s.coords(1));
        for (x, y) in back.iter().zip(b.iter()) {
            assert!((x - y).abs() < 1e-5);
        }
    }
}
