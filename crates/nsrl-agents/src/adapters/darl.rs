//! DARL's distance-relaxed gradient constraint (thesis Eq. 3.11–3.12,
//! SPEC.md §4).
//!
//! After the k-th confirmed change DARL stores the outgoing policy π_k. Each
//! later update computes the current gradient `g` and, for every stored k,
//! `g_k` (the same loss's gradient at π_k's parameters on the current data),
//! then solves
//!
//! ```text
//! maximise   ḡᵀ h
//! subject to hᵀ g_k ≥ d_k^(m) ‖g_k‖                 (direction, Eq. 3.11)
//!            ‖v·h − g_k‖ ≤ (d_k^(c) − 1) ‖g_k‖       (distance, Eq. 3.12)
//!            ‖h‖ ≤ 1,   v = ‖g‖
//! ```
//!
//! and uses `g̃ = v·h`. `d_k^(c) ≥ 1` is the policy distance of Eq. 3.5
//! between the current and the stored weights ([`policy_distance`]);
//! `d_k^(m) ∈ [−1, 0]` is the state MMD between π_k's stored states and the
//! current ones, normalised so the largest gives −1 (no constraint).
//!
//! **Choices.** The thesis's `‖h‖ = 1` is a non-convex equality; it is relaxed
//! to the convex `‖h‖ ≤ 1` (the optimum of a linear objective lies on the
//! boundary of the feasible set; when the other constraints cut the unit ball
//! `‖h‖` may come out below 1, and `g̃` is then shorter than `g`, which is the
//! conservative reading). The problem is solved exactly in the coordinates of
//! `span{g, g_1 … g_K}` ([`super::gram::SpanBasis`]): any component of `h`
//! orthogonal to the span changes none of the inner products and only uses up
//! norm, so the optimum lies in the span. The second-order-cone program is
//! solved with [clarabel](https://clarabel.org). If it is infeasible the norm
//! constraints (Eq. 3.12) are dropped; if that fails too (a degenerate `g`,
//! or a numerical failure) the plain gradient is used. Which path was taken
//! is returned in [`DarlOutcome`].

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus,
    SupportedConeT,
};

use super::gram::{norm, SpanBasis};
use super::AdapterError;

/// One stored policy's constraint data.
#[derive(Debug, Clone, Copy)]
pub struct DarlRef<'a> {
    /// `g_k`: the loss gradient at the stored policy's parameters on the
    /// current data (flat, same layout as `g`).
    pub grad: &'a [f32],
    /// `d_k^(m) ∈ [−1, 0]`: normalised state distance; −1 removes the
    /// direction constraint, 0 asks for `hᵀ g_k ≥ 0` (GEM's constraint).
    pub d_m: f64,
    /// `d_k^(c) ≥ 1`: policy distance (Eq. 3.5), or `None` to leave out the
    /// norm constraint of this reference.
    pub d_c: Option<f64>,
}

/// Which problem produced the returned gradient.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum DarlOutcome {
    /// No stored policy: `g` unchanged.
    Unconstrained,
    /// The full problem (direction and norm constraints) was solved.
    Full,
    /// Solved with the direction constraints only: the full problem was
    /// infeasible (or failed), or no norm constraint was given.
    NormDropped,
    /// Both problems failed (degenerate gradient or numerical failure): `g`
    /// unchanged.
    FallbackToG,
}

/// The adapted gradient and how it was obtained.
#[derive(Debug, Clone)]
pub struct DarlSolution {
    /// `g̃ = v·h`, the gradient to apply (flat).
    pub grad: Vec<f32>,
    /// `h`, the unit-ball direction (flat).
    pub h: Vec<f32>,
    /// Which path produced it.
    pub outcome: DarlOutcome,
    /// `ḡᵀ h` at the solution (1 when `h = ḡ`).
    pub objective: f64,
}

/// Policy distance of Eq. 3.5 between two sets of layer weights:
/// `Π_l (1 + ‖W_l − W'_l‖ / ‖W'_l‖)` (`reference` gives the denominators; a
/// zero-norm reference layer counts its difference's norm unscaled).
pub fn policy_distance(current: &[Vec<f32>], reference: &[Vec<f32>]) -> f64 {
    current
        .iter()
        .zip(reference)
        .map(|(c, r)| {
            let diff: f64 = c
                .iter()
                .zip(r)
                .map(|(a, b)| (*a as f64 - *b as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            let nr = norm(r);
            1.0 + if nr > 0.0 { diff / nr } else { diff }
        })
        .product()
}

/// Solves DARL's constrained problem; see the module docs.
///
/// Errors only on malformed input (lengths differ, non-finite values,
/// `d_m ∉ [−1, 0]`, `d_c < 1`); an infeasible problem is not an error but an
/// outcome.
pub fn darl_gradient(g: &[f32], refs: &[DarlRef<'_>]) -> Result<DarlSolution, AdapterError> {
    check_inputs(g, refs)?;
    let v = norm(g);
    if refs.is_empty() {
        return Ok(unchanged(g, v, DarlOutcome::Unconstrained));
    }
    if v <= 0.0 {
        return Ok(unchanged(g, v, DarlOutcome::FallbackToG));
    }
    let mut vectors: Vec<&[f32]> = vec![g];
    vectors.extend(refs.iter().map(|r| r.grad));
    let basis = SpanBasis::new(&vectors);
    let any_norms = refs.iter().any(|r| r.d_c.is_some());
    let passes: &[bool] = if any_norms { &[true, false] } else { &[false] };
    for &with_norms in passes {
        if let Some((y, obj)) = solve_in_span(&basis, v, refs, with_norms) {
            let h = basis.lift(&vectors, &y);
            if norm(&h) > 1e-9 {
                let grad = h.iter().map(|x| (*x as f64 * v) as f32).collect();
                let outcome = if with_norms {
                    DarlOutcome::Full
                } else {
                    DarlOutcome::NormDropped
                };
                return Ok(DarlSolution {
                    grad,
                    h,
                    outcome,
                    objective: obj,
                });
            }
        }
    }
    Ok(unchanged(g, v, DarlOutcome::FallbackToG))
}

fn unchanged(g: &[f32], v: f64, outcome: DarlOutcome) -> DarlSolution {
    let h = if v > 0.0 {
        g.iter().map(|x| (*x as f64 / v) as f32).collect()
    } else {
        g.to_vec()
    };
    DarlSolution {
        grad: g.to_vec(),
        h,
        outcome,
        objective: if v > 0.0 { 1.0 } else { 0.0 },
    }
}

fn check_inputs(g: &[f32], refs: &[DarlRef<'_>]) -> Result<(), AdapterError> {
    if g.iter().any(|x| !x.is_finite()) {
        return Err(AdapterError::NonFinite("g".into()));
    }
    for (k, r) in refs.iter().enumerate() {
        if r.grad.len() != g.len() {
            return Err(AdapterError::LengthMismatch {
                what: format!("g_{k}"),
                expected: g.len(),
                got: r.grad.len(),
            });
        }
        if r.grad.iter().any(|x| !x.is_finite()) {
            return Err(AdapterError::NonFinite(format!("g_{k}")));
        }
        if !(-1.0..=0.0).contains(&r.d_m) {
            return Err(AdapterError::OutOfRange {
                field: format!("d_m[{k}]"),
                value: r.d_m,
                allowed: "[-1, 0]".into(),
            });
        }
        if let Some(dc) = r.d_c {
            if !(dc >= 1.0 && dc.is_finite()) {
                return Err(AdapterError::OutOfRange {
                    field: format!("d_c[{k}]"),
                    value: dc,
                    allowed: "[1, inf)".into(),
                });
            }
        }
    }
    Ok(())
}

/// The SOCP in span coordinates `y ∈ R^r`. Clarabel's form is
/// `min ½yᵀPy + qᵀy  s.t.  A y + s = b, s ∈ K`.
fn solve_in_span(
    basis: &SpanBasis,
    v: f64,
    refs: &[DarlRef<'_>],
    with_norms: bool,
) -> Option<(Vec<f64>, f64)> {
    let r = basis.rank();
    if r == 0 {
        return None;
    }
    let gc = basis.coords(0);
    let q: Vec<f64> = gc.iter().map(|x| -x / v).collect();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut b: Vec<f64> = Vec::new();
    let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
    // Direction constraints: -c_kᵀ y + s = -d_m ‖g_k‖, s ≥ 0.
    for (k, rf) in refs.iter().enumerate() {
        let ck = basis.coords(k + 1);
        let nk = ck.iter().map(|x| x * x).sum::<f64>().sqrt();
        rows.push(ck.iter().map(|x| -x).collect());
        b.push(-rf.d_m * nk);
    }
    cones.push(NonnegativeConeT(refs.len()));
    // Norm constraints: s = ((d_c − 1)‖g_k‖, v y − c_k) ∈ SOC.
    if with_norms {
        for (k, rf) in refs.iter().enumerate() {
            let Some(dc) = rf.d_c else { continue };
            let ck = basis.coords(k + 1);
            let nk = ck.iter().map(|x| x * x).sum::<f64>().sqrt();
            rows.push(vec![0.0; r]);
            b.push((dc - 1.0) * nk);
            for i in 0..r {
                let mut row = vec![0.0; r];
                row[i] = -v;
                rows.push(row);
                b.push(-ck[i]);
            }
            cones.push(SecondOrderConeT(r + 1));
        }
    }
    // Unit ball: s = (1, y) ∈ SOC.
    rows.push(vec![0.0; r]);
    b.push(1.0);
    for i in 0..r {
        let mut row = vec![0.0; r];
        row[i] = -1.0;
        rows.push(row);
        b.push(0.0);
    }
    cones.push(SecondOrderConeT(r + 1));

    let a = CscMatrix::from(&rows);
    let p = CscMatrix::zeros((r, r));
    let settings = DefaultSettings {
        verbose: false,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let y = solver.solution.x.clone();
            let obj = -solver.solution.obj_val;
            Some((y, obj))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::super::gem::gem_project;
    use super::super::gram::dot;
    use super::*;

    fn cos(a: &[f32], b: &[f32]) -> f64 {
        dot(a, b) / (norm(a) * norm(b))
    }

    /// DARL's gradient with one reference `(g_1, d_m, d_c)`.
    fn solve_one(
        g: &[f32],
        g1: &[f32],
        d_m: f64,
        d_c: Option<f64>,
    ) -> Result<DarlSolution, AdapterError> {
        darl_gradient(g, &[DarlRef { grad: g1, d_m, d_c }])
    }

    #[test]
    fn no_references_leaves_g_alone() {
        let g = [1.0f32, -2.0, 0.5];
        let s = darl_gradient(&g, &[]).unwrap();
        assert_eq!(s.grad, g.to_vec());
        assert_eq!(s.outcome, DarlOutcome::Unconstrained);
    }

    #[test]
    fn a_satisfied_direction_constraint_returns_g() {
        // g_k at 60° from g with d_m = 0: hᵀg_k ≥ 0 already holds at h = ḡ,
        // which maximises ḡᵀh on the unit ball, so the answer is g itself.
        let g = [1.0f32, 0.0, 0.0];
        let gk = [0.5f32, 0.866, 0.0];
        let s = solve_one(&g, &gk, 0.0, None).unwrap();
        for (a, b) in s.grad.iter().zip(g.iter()) {
            assert!((a - b).abs() < 1e-5, "{:?}", s.grad);
        }
    }

    #[test]
    fn reduces_to_gem_projection_when_dm_zero_and_no_norms() {
        // Two conflicting stored gradients in R^5. With d_m = 0 and no norm
        // constraints the KKT conditions of max ḡᵀh s.t. hᵀg_k ≥ 0, ‖h‖ ≤ 1
        // are GEM's (h ∝ g + Σ μ_k g_k, μ ≥ 0, complementary slackness), so
        // h must be GEM's projection normalised, and g̃ = ‖g‖·h.
        let g = [1.0f32, 0.2, -0.4, 0.3, 0.0];
        let g1 = [-0.8f32, 0.5, 0.1, 0.0, 0.2];
        let g2 = [0.1f32, -0.9, 0.3, 0.4, -0.1];
        let refs = [
            DarlRef {
                grad: &g1,
                d_m: 0.0,
                d_c: None,
            },
            DarlRef {
                grad: &g2,
                d_m: 0.0,
                d_c: None,
            },
        ];
        let s = darl_gradient(&g, &refs).unwrap();
        assert_eq!(s.outcome, DarlOutcome::NormDropped);
        let gem = gem_project(&g, &[&g1, &g2], 0.0, 0.0).unwrap();
        assert!(gem.projected, "the example must violate GEM's constraint");
        let c = cos(&s.grad, &gem.grad);
        assert!(c > 1.0 - 1e-6, "cosine {c}");
        assert!((norm(&s.grad) - norm(&g)).abs() < 1e-4 * norm(&g));
        // Every direction constraint holds.
        assert!(dot(&s.grad, &g1) >= -1e-6 && dot(&s.grad, &g2) >= -1e-6);
    }

    #[test]
    fn a_feasible_solution_satisfies_every_constraint() {
        let g = [0.3f32, -1.0, 0.7, 0.2];
        let g1 = [0.2f32, -0.7, 0.9, -0.1];
        let g2 = [-0.5f32, -0.8, 0.1, 0.6];
        let refs = [
            DarlRef {
                grad: &g1,
                d_m: -0.3,
                d_c: Some(1.6),
            },
            DarlRef {
                grad: &g2,
                d_m: -0.1,
                d_c: Some(1.9),
            },
        ];
        let s = darl_gradient(&g, &refs).unwrap();
        assert_eq!(s.outcome, DarlOutcome::Full);
        let v = norm(&g);
        let tol = 1e-5;
        assert!(norm(&s.h) <= 1.0 + tol);
        for r in &refs {
            let nk = norm(r.grad);
            assert!(dot(&s.h, r.grad) >= r.d_m * nk - tol);
            let dist: f64 =
                s.h.iter()
                    .zip(r.grad)
                    .map(|(h, gk)| (v * *h as f64 - *gk as f64).powi(2))
                    .sum::<f64>()
                    .sqrt();
            assert!(dist <= (r.d_c.unwrap() - 1.0) * nk + tol, "{dist}");
        }
        // The constraints bind: the objective is below the unconstrained 1,
        // and at most the direction-only problem's optimum.
        let loose: Vec<DarlRef> = refs.iter().map(|r| DarlRef { d_c: None, ..*r }).collect();
        let l = darl_gradient(&g, &loose).unwrap();
        assert!(s.objective < 1.0 - 1e-3);
        assert!(s.objective <= l.objective + 1e-6);
    }

    #[test]
    fn single_norm_constraint_has_the_hand_solution() {
        // g = (1, 0), g_1 = (0, 1), v = 1, d_c − 1 = 1: h must lie in the
        // unit disc around g_1 and in the unit disc at 0. Maximising h_x over
        // their intersection gives h = (√3/2, 1/2) (hand calculation: the
        // discs' upper crossing point), with the direction constraint slack
        // at d_m = −1.
        let g = [1.0f32, 0.0];
        let g1 = [0.0f32, 1.0];
        let s = solve_one(&g, &g1, -1.0, Some(2.0)).unwrap();
        assert_eq!(s.outcome, DarlOutcome::Full);
        assert!(
            (s.h[0] as f64 - 3f64.sqrt() / 2.0).abs() < 1e-5,
            "{:?}",
            s.h
        );
        assert!((s.h[1] as f64 - 0.5).abs() < 1e-5, "{:?}", s.h);
    }

    #[test]
    fn infeasible_norm_constraint_is_dropped_then_direction_only() {
        // d_c = 1 asks for v·h = g_k exactly; with ‖g_k‖ = 3 > v = 1 and
        // ‖h‖ ≤ 1 that is impossible, so the norm constraint is dropped and
        // the answer is GEM-like: g_k = (−1, 3, 0)/…, d_m = 0.
        let g = [1.0f32, 0.0, 0.0];
        let gk = [-3.0f32, 1.0, 0.0];
        let s = solve_one(&g, &gk, 0.0, Some(1.0)).unwrap();
        assert_eq!(s.outcome, DarlOutcome::NormDropped);
        assert!(dot(&s.grad, &gk) >= -1e-6);
        let gem = gem_project(&g, &[&gk], 0.0, 0.0).unwrap();
        assert!(cos(&s.grad, &gem.grad) > 1.0 - 1e-6);
    }

    #[test]
    fn zero_gradient_falls_back_to_g() {
        let g = [0.0f32, 0.0];
        let gk = [1.0f32, 0.0];
        let s = solve_one(&g, &gk, 0.0, Some(1.5)).unwrap();
        assert_eq!(s.outcome, DarlOutcome::FallbackToG);
        assert_eq!(s.grad, g.to_vec());
    }

    #[test]
    fn bad_inputs_are_errors_naming_the_field() {
        let g = [1.0f32, 0.0];
        let gk = [1.0f32, 0.0];
        let e = solve_one(&g, &gk, 0.5, None).unwrap_err();
        assert!(e.to_string().contains("d_m[0]"), "{e}");
        let short = [1.0f32];
        let e = solve_one(&g, &short, 0.0, None).unwrap_err();
        assert!(e.to_string().contains("g_0"), "{e}");
    }

    #[test]
    fn policy_distance_matches_hand_value() {
        // Layer 1: ‖(1,0)−(0,0)... ‖: W' = (3,4) norm 5, W = (3,4)+(0.6,0.8)
        // diff norm 1 → 1.2; layer 2 identical → 1. Product 1.2.
        let cur = vec![vec![3.6f32, 4.8], vec![1.0, 2.0]];
        let old = vec![vec![3.0f32, 4.0], vec![1.0, 2.0]];
        assert!((policy_distance(&cur, &old) - 1.2).abs() < 1e-6);
    }
}
