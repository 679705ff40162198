//! GEM's gradient projection (Lopez-Paz & Ranzato 2017), as the thesis runs
//! it as a baseline with the true change points.
//!
//! Given the current gradient `g` and stored gradients `g_k` (one per earlier
//! stage, evaluated on that stage's memory), GEM returns `g̃` closest to `g`
//! with `⟨g̃, g_k⟩ ≥ 0` for every k. When every constraint already holds `g`
//! is returned as is. Otherwise the dual QP of the authors' code is solved:
//!
//! ```text
//! minimise ½ vᵀ (M Mᵀ) v + (M g)ᵀ v   s.t.  v ≥ margin,    g̃ = Mᵀ v + g
//! ```
//!
//! with `M` the stored gradients as rows (GEM's `memory_strength`, 0.5 in
//! their code, is the margin; a tiny ridge `1e-3` is added to `M Mᵀ` as they
//! do). The QP is `K × K` and solved with clarabel.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};

use super::gram::dot;
use super::AdapterError;

/// The ridge GEM's code adds to the dual QP's matrix (`eps = 1e-3`).
pub const GEM_RIDGE: f64 = 1e-3;

/// The result of a GEM projection.
#[derive(Debug, Clone)]
pub struct GemProjection {
    /// The projected gradient (or `g` when no constraint was violated).
    pub grad: Vec<f32>,
    /// Whether a projection was made.
    pub projected: bool,
}

/// Projects `g` so that it has a non-negative inner product with every
/// stored gradient; see the module docs. `margin ≥ 0`; `ridge ≥ 0` is added
/// to the diagonal of `M Mᵀ` ([`GEM_RIDGE`] in the authors' code).
pub fn gem_project(
    g: &[f32],
    memories: &[&[f32]],
    margin: f64,
    ridge: f64,
) -> Result<GemProjection, AdapterError> {
    if !(ridge >= 0.0 && ridge.is_finite()) {
        return Err(AdapterError::OutOfRange {
            field: "ridge".into(),
            value: ridge,
            allowed: "[0, inf)".into(),
        });
    }
    if !(margin >= 0.0 && margin.is_finite()) {
        return Err(AdapterError::OutOfRange {
            field: "margin".into(),
            value: margin,
            allowed: "[0, inf)".into(),
        });
    }
    for (k, m) in memories.iter().enumerate() {
        if m.len() != g.len() {
            return Err(AdapterError::LengthMismatch {
                what: format!("memory gradient {k}"),
                expected: g.len(),
                got: m.len(),
            });
        }
    }
    if g.iter().any(|x| !x.is_finite()) {
        return Err(AdapterError::NonFinite("g".into()));
    }
    if memories.iter().all(|m| dot(g, m) >= 0.0) {
        return Ok(GemProjection {
            grad: g.to_vec(),
            projected: false,
        });
    }
    let k = memories.len();
    let mut p = vec![vec![0.0; k]; k];
    for i in 0..k {
        for j in 0..k {
            p[i][j] = dot(memories[i], memories[j]) + if i == j { ridge } else { 0.0 };
        }
    }
    let q: Vec<f64> = memories.iter().map(|m| dot(m, g)).collect();
    // v ≥ margin  ⇔  −v + s = −margin, s ≥ 0.
    let a_rows: Vec<Vec<f64>> = (0..k)
        .map(|i| (0..k).map(|j| if i == j { -1.0 } else { 0.0 }).collect())
        .collect();
    let b = vec![-margin; k];
    let pm = CscMatrix::from(&p).to_triu();
    let am = CscMatrix::from(&a_rows);
    let settings = DefaultSettings {
        verbose: false,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&pm, &q, &am, &b, &[NonnegativeConeT(k)], settings)
        .map_err(|e| AdapterError::Solver(e.to_string()))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        s => return Err(AdapterError::Solver(format!("GEM dual QP: {s:?}"))),
    }
    let v = &solver.solution.x;
    let mut out: Vec<f64> = g.iter().map(|x| *x as f64).collect();
    for (vk, m) in v.iter().zip(memories) {
        for (o, mi) in out.iter_mut().zip(m.iter()) {
            *o += vk * *mi as f64;
        }
    }
    Ok(GemProjection {
        grad: out.into_iter().map(|x| x as f32).collect(),
        projected: true,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_violated_constraint_matches_the_closed_form() {
        // One memory: GEM's projection is g − (gᵀm / (‖m‖² + ridge)) m
        // (closed form of the 1-D dual: v = −gᵀm / (mᵀm + 1e-3)).
        let g = [1.0f32, 1.0, 0.0];
        let m = [-1.0f32, 0.0, 0.0];
        let r = gem_project(&g, &[&m], 0.0, GEM_RIDGE).unwrap();
        assert!(r.projected);
        let v = 1.0 / (1.0 + 1e-3);
        let want = [1.0 - v, 1.0, 0.0];
        for (a, b) in r.grad.iter().zip(want.iter()) {
            assert!((*a as f64 - b).abs() < 1e-5, "{:?}", r.grad);
        }
    }

    #[test]
    fn satisfied_constraints_leave_g() {
        let g = [1.0f32, 2.0];
        let m = [1.0f32, 0.0];
        let r = gem_project(&g, &[&m], 0.5, GEM_RIDGE).unwrap();
        assert!(!r.projected);
        assert_eq!(r.grad, g.to_vec());
    }

    #[test]
    fn projection_satisfies_all_constraints() {
        let g = [1.0f32, 0.2, -0.4, 0.3];
        let m1 = [-0.8f32, 0.5, 0.1, 0.0];
        let m2 = [0.1f32, -0.9, 0.3, 0.4];
        let r = gem_project(&g, &[&m1, &m2], 0.0, 0.0).unwrap();
        assert!(r.projected);
        assert!(dot(&r.grad, &m1) >= -1e-5 && dot(&r.grad, &m2) >= -1e-5);
    }

    #[test]
    fn negative_margin_is_rejected() {
        let e = gem_project(&[1.0], &[&[1.0]], -1.0, 0.0).unwrap_err();
        assert!(e.to_string().contains("margin"));
    }
}
