//! CAGrad's conflict-averse direction (Liu et al. 2021, "Conflict-Averse
//! Gradient Descent for Multi-task Learning"), as a continual-learning
//! baseline run with the true change points.
//!
//! With the gradients `G = {g_0 = g (current), g_1 … g_K (memories)}`, all
//! loss gradients (the update is `θ ← θ − α d`), and their average `ḡ`,
//! CAGrad's direction maximises the worst improvement in a ball around the
//! average:
//!
//! ```text
//! max_d  min_i ⟨g_i, d⟩   s.t.  ‖d − ḡ‖ ≤ c‖ḡ‖
//! ```
//!
//! It is solved through the paper's dual, over the simplex:
//!
//! ```text
//! minimise F(w) = g_wᵀ ḡ + √φ ‖g_w‖,   g_w = Σ w_i g_i,  w ≥ 0,  Σ w_i = 1,
//! φ = c² ‖ḡ‖²;          then  d = ḡ + √φ / ‖g_w‖ · g_w
//! ```
//!
//! and at the optimum `min_i ⟨g_i, d⟩ = F(w*)` (strong duality). `F` only
//! needs the Gram matrix `A = [⟨g_i, g_j⟩]`: `g_wᵀ ḡ = wᵀ A 1/(K+1)`,
//! `‖g_w‖² = wᵀ A w`. Written with `A = Mᵀ M` (its eigen-decomposition,
//! [`super::gram::sym_eigen`]) and an epigraph variable `t ≥ ‖M w‖`, it is
//! a `(K+2)`-variable second-order-cone program, solved with clarabel as
//! DARL's is. The Gram matrix is divided by its largest diagonal entry
//! first: `w*` does not change (both terms of `F` scale alike) and the
//! solver's tolerances then do not depend on the gradients' scale.
//!
//! **Rescaling.** The paper's `d` is returned as is with `rescale = false`.
//! With `rescale = true` it is divided by `1 + c²`, as the authors' code
//! does by default (`rescale=1` in its NYUv2 and Cityscapes scripts, and its
//! Meta-World `cagrad` method; its `cagrad_exact` divides by `1 + √φ/‖g_w‖`
//! and `cagrad_fast` by `1 + c` instead).
//!
//! **Behaviour without conflict.** CAGrad has no switch for it: the
//! direction is computed whether or not any `⟨g_i, g_j⟩ < 0` (reported as
//! [`CagradSolution::conflicting`]). For gradients that all agree it still
//! differs from `g` — it leans on the average `ḡ` and on the gradient the
//! memories improve least; with identical gradients `v` it is `(1 + c) v`.
//!
//! **Degenerate cases.** With `c = 0`, or `ḡ = 0`, `d = ḡ`. When the convex
//! hull of the gradients holds 0 (`‖g_w*‖ ≈ 0`) the formula is 0/0; `d = ḡ`
//! then too, which is what the authors' code's `1e-4` guard in the
//! denominator amounts to.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus,
    SupportedConeT, ZeroConeT,
};

use super::gram::{dot, sym_eigen};
use super::AdapterError;

/// CAGrad's `c` in its paper (and the thesis's Fig. 3.10 baseline).
pub const CAGRAD_C: f64 = 0.5;

/// Relative size below which an eigenvalue of the scaled Gram matrix, or
/// `‖ḡ‖`, `‖g_w‖` relative to the largest gradient, counts as zero.
const TINY: f64 = 1e-12;

/// The result of a CAGrad step.
#[derive(Debug, Clone)]
pub struct CagradSolution {
    /// The direction `d` (divided by `1 + c²` when asked).
    pub grad: Vec<f32>,
    /// The dual weights `w*` on `(g, g_1, …, g_K)`; uniform in the
    /// degenerate cases.
    pub weights: Vec<f64>,
    /// Whether some pair of the gradients conflicts (`⟨g_i, g_j⟩ < 0`).
    pub conflicting: bool,
}

/// CAGrad's direction for the current gradient `g` and the stored gradients
/// `memories`, with radius `c ≥ 0` (the paper's `c`, [`CAGRAD_C`]); see the
/// module docs. Errors on a length mismatch, a non-finite entry, a bad `c`,
/// or when the solver fails ([`AdapterError::Solver`]).
pub fn cagrad_direction(
    g: &[f32],
    memories: &[&[f32]],
    c: f64,
    rescale: bool,
) -> Result<CagradSolution, AdapterError> {
    if !(c >= 0.0 && c.is_finite()) {
        return Err(AdapterError::OutOfRange {
            field: "c".into(),
            value: c,
            allowed: "[0, inf)".into(),
        });
    }
    let mut all: Vec<&[f32]> = Vec::with_capacity(memories.len() + 1);
    all.push(g);
    all.extend_from_slice(memories);
    for (k, m) in all.iter().enumerate() {
        if m.len() != g.len() {
            return Err(AdapterError::LengthMismatch {
                what: format!("memory gradient {}", k - 1),
                expected: g.len(),
                got: m.len(),
            });
        }
        if m.iter().any(|x| !x.is_finite()) {
            let what = if k == 0 {
                "g".to_string()
            } else {
                format!("memory gradient {}", k - 1)
            };
            return Err(AdapterError::NonFinite(what));
        }
    }
    let n = all.len();
    let mut gram = vec![0.0; n * n];
    for i in 0..n {
        for j in i..n {
            let v = dot(all[i], all[j]);
            gram[i * n + j] = v;
            gram[j * n + i] = v;
        }
    }
    let conflicting = (0..n).any(|i| (i + 1..n).any(|j| gram[i * n + j] < 0.0));
    let scale = (0..n).map(|i| gram[i * n + i]).fold(0.0, f64::max);
    let uniform = vec![1.0 / n as f64; n];
    // ‖ḡ‖² = 1ᵀ A 1 / n².
    let g0_sq = gram.iter().sum::<f64>() / (n * n) as f64;
    let finish = |w: Vec<f64>, coef: f64| {
        // d = ḡ + coef · g_w, over the full vectors.
        let mut d = vec![0.0f64; g.len()];
        for (i, v) in all.iter().enumerate() {
            let a = 1.0 / n as f64 + coef * w[i];
            for (di, x) in d.iter_mut().zip(v.iter()) {
                *di += a * *x as f64;
            }
        }
        let s = if rescale { 1.0 / (1.0 + c * c) } else { 1.0 };
        CagradSolution {
            grad: d.into_iter().map(|x| (x * s) as f32).collect(),
            weights: w,
            conflicting,
        }
    };
    if c == 0.0 || scale <= 0.0 || g0_sq <= TINY * TINY * scale {
        return Ok(finish(uniform, 0.0));
    }
    let a: Vec<f64> = gram.iter().map(|v| v / scale).collect();
    let g0_norm = (g0_sq / scale).sqrt();
    let sqrt_phi = c * g0_norm;
    let w = if n == 1 {
        vec![1.0]
    } else {
        solve_dual(&a, n, sqrt_phi)?
    };
    // ‖g_w‖ (scaled) from the Gram matrix.
    let gw_sq: f64 = (0..n)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .map(|(i, j)| w[i] * a[i * n + j] * w[j])
        .sum();
    let gw_norm = gw_sq.max(0.0).sqrt();
    if gw_norm <= TINY.sqrt() * g0_norm.max(TINY) {
        return Ok(finish(uniform, 0.0));
    }
    Ok(finish(w, sqrt_phi / gw_norm))
}

/// Solves the dual on the scaled Gram matrix `a` (`n × n`, row-major):
/// variables `(w_1 … w_n, t)`, minimise `(A 1/n)ᵀ w + √φ t` subject to
/// `Σ w = 1`, `w ≥ 0`, `(t, M w) ∈ SOC` with `Mᵀ M = A`.
fn solve_dual(a: &[f64], n: usize, sqrt_phi: f64) -> Result<Vec<f64>, AdapterError> {
    let (vals, vecs) = sym_eigen(a, n);
    let top = vals.iter().cloned().fold(0.0, f64::max);
    // Rows of M: √λ_j u_jᵀ for the eigenvalues that are not zero.
    let m_rows: Vec<Vec<f64>> = (0..n)
        .filter(|&j| vals[j] > TINY * top)
        .map(|j| (0..n).map(|i| vals[j].sqrt() * vecs[i * n + j]).collect())
        .collect();
    let r = m_rows.len();
    let nv = n + 1;
    let mut q: Vec<f64> = (0..n)
        .map(|i| (0..n).map(|j| a[i * n + j]).sum::<f64>() / n as f64)
        .collect();
    q.push(sqrt_phi);
    let mut rows: Vec<Vec<f64>> = Vec::with_capacity(1 + n + 1 + r);
    let mut b: Vec<f64> = Vec::with_capacity(rows.capacity());
    // Σ w = 1: the zero cone, s = 1 − Σ w = 0.
    let mut row = vec![1.0; n];
    row.push(0.0);
    rows.push(row);
    b.push(1.0);
    // w ≥ 0: s = w_i ≥ 0.
    for i in 0..n {
        let mut row = vec![0.0; nv];
        row[i] = -1.0;
        rows.push(row);
        b.push(0.0);
    }
    // (t, M w) ∈ SOC.
    let mut row = vec![0.0; nv];
    row[n] = -1.0;
    rows.push(row);
    b.push(0.0);
    for mr in &m_rows {
        let mut row: Vec<f64> = mr.iter().map(|x| -x).collect();
        row.push(0.0);
        rows.push(row);
        b.push(0.0);
    }
    let cones: Vec<SupportedConeT<f64>> =
        vec![ZeroConeT(1), NonnegativeConeT(n), SecondOrderConeT(r + 1)];
    let am = CscMatrix::from(&rows);
    let p = CscMatrix::zeros((nv, nv));
    // Tighter than clarabel's defaults (1e-8): where F is flat at its
    // minimum (a stationary point on the simplex's boundary) w* is only
    // found to about the square root of the gap tolerance.
    let settings = DefaultSettings {
        verbose: false,
        tol_gap_abs: 1e-12,
        tol_gap_rel: 1e-12,
        tol_feas: 1e-12,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &q, &am, &b, &cones, settings)
        .map_err(|e| AdapterError::Solver(e.to_string()))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        s => return Err(AdapterError::Solver(format!("CAGrad dual SOCP: {s:?}"))),
    }
    let mut w: Vec<f64> = solver.solution.x[..n].iter().map(|x| x.max(0.0)).collect();
    let total: f64 = w.iter().sum();
    if !(total > 0.0 && total.is_finite()) {
        return Err(AdapterError::Solver(
            "CAGrad dual SOCP: weights off the simplex".into(),
        ));
    }
    for x in &mut w {
        *x /= total;
    }
    Ok(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f32], b: &[f64], tol: f64) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (*x as f64 - y).abs() < tol)
    }

    fn mean(all: &[&[f32]]) -> Vec<f32> {
        let n = all.len() as f32;
        (0..all[0].len())
            .map(|j| all.iter().map(|v| v[j]).sum::<f32>() / n)
            .collect()
    }

    fn worst(all: &[&[f32]], d: &[f32]) -> f64 {
        all.iter().map(|v| dot(v, d)).fold(f64::INFINITY, f64::min)
    }

    fn dist(a: &[f32], b: &[f32]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (*x as f64 - *y as f64).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    #[test]
    fn a_hand_solved_conflicting_pair() {
        // g = (1, 0), g1 = (−1, 1): ḡ = (0, 0.5), ‖ḡ‖ = 0.5, c = 0.5, so
        // √φ = 0.25. With w on g: g_w = (2w − 1, 1 − w), g_wᵀḡ = 0.5(1 − w),
        // ‖g_w‖ = √(5w² − 6w + 2), F(w) = 0.5(1 − w) + 0.25√(5w² − 6w + 2).
        // F'(w) = 0 ⇔ 5w − 3 = 2√(5w² − 6w + 2) (w ≥ 0.6) ⇔ 5w² − 6w + 1 = 0
        // ⇔ w ∈ {0.2, 1}: w* = 1 (F(1) = 0.25 < F(0) = 0.5 + 0.25√2).
        // g_w = g = (1, 0), ‖g_w‖ = 1, d = (0, 0.5) + 0.25(1, 0) = (0.25, 0.5):
        // ⟨g, d⟩ = ⟨g1, d⟩ = 0.25 = F(w*) and ‖d − ḡ‖ = 0.25 = c‖ḡ‖.
        // Rescaled by 1/(1 + c²) = 0.8: (0.2, 0.4).
        let g = [1.0f32, 0.0];
        let g1 = [-1.0f32, 1.0];
        let r = cagrad_direction(&g, &[&g1], CAGRAD_C, false).unwrap();
        assert!(r.conflicting);
        assert!(close(&r.grad, &[0.25, 0.5], 1e-6), "{:?}", r.grad);
        assert!((r.weights[0] - 1.0).abs() < 1e-5, "{:?}", r.weights);
        let r = cagrad_direction(&g, &[&g1], CAGRAD_C, true).unwrap();
        assert!(close(&r.grad, &[0.2, 0.4], 1e-5), "{:?}", r.grad);
        // Plain gradient descent on g would hurt g1: ⟨g1, g⟩ = −1.
        assert!(dot(&g1, &r.grad) > 0.0);
    }

    #[test]
    fn a_hand_solved_orthogonal_pair_is_not_a_conflict() {
        // g = (1, 0), g1 = (0, 1): ḡ = (0.5, 0.5), g_wᵀḡ = 0.5 for every w,
        // so F is least where ‖g_w‖ = √(w² + (1 − w)²) is, at w = ½:
        // g_w = ḡ, d = ḡ + c‖ḡ‖/‖ḡ‖ · ḡ = (1 + c)ḡ = (0.75, 0.75);
        // rescaled: 0.75 / 1.25 = 0.6.
        let g = [1.0f32, 0.0];
        let g1 = [0.0f32, 1.0];
        let r = cagrad_direction(&g, &[&g1], CAGRAD_C, false).unwrap();
        assert!(!r.conflicting);
        assert!(close(&r.grad, &[0.75, 0.75], 1e-5), "{:?}", r.grad);
        let r = cagrad_direction(&g, &[&g1], CAGRAD_C, true).unwrap();
        assert!(close(&r.grad, &[0.6, 0.6], 1e-5), "{:?}", r.grad);
        // Identical gradients v: g_w = v for every w and d = (1 + c) v.
        let v = [0.3f32, -0.7, 2.0];
        let r = cagrad_direction(&v, &[&v, &v], CAGRAD_C, false).unwrap();
        let want: Vec<f64> = v.iter().map(|x| 1.5 * *x as f64).collect();
        assert!(close(&r.grad, &want, 1e-5), "{:?}", r.grad);
    }

    #[test]
    fn the_direction_is_optimal_and_inside_the_ball() {
        // Three gradients in R^4 that conflict, at several scales: the
        // solution is in the ball ‖d − ḡ‖ ≤ c‖ḡ‖, improves the worst
        // gradient at least as much as ḡ, attains the dual value F(w*)
        // (strong duality), and F(w*) is below F on a grid of the simplex.
        for scale in [1e-4f32, 1.0, 1e3] {
            let g: Vec<f32> = [1.0, 0.2, -0.4, 0.3].iter().map(|x| x * scale).collect();
            let m1: Vec<f32> = [-0.8, 0.5, 0.1, 0.0].iter().map(|x| x * scale).collect();
            let m2: Vec<f32> = [0.1, -0.9, 0.3, 0.4].iter().map(|x| x * scale).collect();
            let all: [&[f32]; 3] = [&g, &m1, &m2];
            let r = cagrad_direction(&g, &[&m1, &m2], CAGRAD_C, false).unwrap();
            assert!(r.conflicting);
            let g0 = mean(&all);
            let g0n = dot(&g0, &g0).sqrt();
            let tol = 1e-5 * (scale as f64).powi(2);
            assert!(dist(&r.grad, &g0) <= CAGRAD_C * g0n * (1.0 + 1e-5));
            let wd = worst(&all, &r.grad);
            assert!(wd >= worst(&all, &g0) - tol, "{wd}");
            let f = |w: [f64; 3]| {
                let gw: Vec<f32> = (0..4)
                    .map(|j| (0..3).map(|i| w[i] * all[i][j] as f64).sum::<f64>() as f32)
                    .collect();
                dot(&gw, &g0) + CAGRAD_C * g0n * dot(&gw, &gw).sqrt()
            };
            let w = &r.weights;
            let fw = f([w[0], w[1], w[2]]);
            assert!((wd - fw).abs() <= tol, "{wd} vs {fw}");
            let steps = 50;
            for i in 0..=steps {
                for j in 0..=(steps - i) {
                    let (a, b) = (i as f64 / steps as f64, j as f64 / steps as f64);
                    assert!(fw <= f([a, b, 1.0 - a - b]) + tol);
                }
            }
            // The rescaled direction is the same one, shorter.
            let s = cagrad_direction(&g, &[&m1, &m2], CAGRAD_C, true).unwrap();
            let want: Vec<f64> = r.grad.iter().map(|x| *x as f64 / 1.25).collect();
            assert!(close(&s.grad, &want, 1e-5 * scale as f64));
        }
    }

    #[test]
    fn degenerate_cases_return_the_average() {
        // c = 0: d = ḡ.
        let g = [1.0f32, 0.0];
        let g1 = [-1.0f32, 1.0];
        let r = cagrad_direction(&g, &[&g1], 0.0, false).unwrap();
        assert!(close(&r.grad, &[0.0, 0.5], 1e-7));
        // Opposite gradients: ḡ = 0, so d = 0.
        let r = cagrad_direction(&g, &[&[-1.0, 0.0]], CAGRAD_C, false).unwrap();
        assert!(close(&r.grad, &[0.0, 0.0], 1e-7));
        // 0 in the hull but ḡ ≠ 0: g_w* = 0 and d = ḡ.
        let r = cagrad_direction(&g, &[&[-1.0, 0.0], &[0.0, 3.0]], CAGRAD_C, false).unwrap();
        assert!(close(&r.grad, &[0.0, 1.0], 1e-5), "{:?}", r.grad);
        // All zero.
        let r = cagrad_direction(&[0.0, 0.0], &[&[0.0, 0.0]], CAGRAD_C, true).unwrap();
        assert_eq!(r.grad, vec![0.0, 0.0]);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let g = [1.0f32, 0.0];
        assert!(cagrad_direction(&g, &[&[1.0]], CAGRAD_C, false).is_err());
        assert!(cagrad_direction(&g, &[&[f32::NAN, 0.0]], CAGRAD_C, false).is_err());
        assert!(cagrad_direction(&[f32::NAN, 0.0], &[&g], CAGRAD_C, false).is_err());
        assert!(cagrad_direction(&g, &[&g], -0.1, false).is_err());
    }
}
