//! Conjugate gradient for `A x = b` with `A` symmetric positive definite,
//! given only as a matrix-vector product: sb3-contrib's
//! `conjugate_gradient_solver` (`sb3_contrib/common/utils.py`) step for
//! step — start at `x0` (sb3-contrib draws `1e-4 · N(0, 1)`), return early
//! when `‖r‖² < residual_tol`, at most `max_iter` products after the first.
//!
//! Vectors are `f32` (as torch's); dot products accumulate in `f64`.

use crate::error::Result;
use crate::layout::dot;

/// What [`conjugate_gradient`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct CgSolution {
    /// The approximate solution.
    pub x: Vec<f32>,
    /// Iterations done (matrix-vector products after the one of `x0`).
    pub iterations: usize,
    /// `‖b − A x‖²` of the last residual the recursion computed (that of
    /// the iterate before the last when it stopped at `max_iter`, as
    /// sb3-contrib does not update the residual on its last iteration).
    pub residual_sq: f64,
}

/// Solves `A x = b` by conjugate gradient, `A` given by `matvec`.
///
/// Control flow exactly as sb3-contrib's solver: `r = b − A x0`; if
/// `‖r‖² < residual_tol` return `x0`; then for `i in 0..max_iter`:
/// `α = ‖r‖² / pᵀAp`, `x += α p`, stop at the last iteration, `r −= α Ap`,
/// stop if `‖r‖² < residual_tol`, `p = r + (‖r_new‖² / ‖r‖²) p`.
///
/// ```
/// use nsrl_agents::trpo::conjugate_gradient;
/// // [[4, 1], [1, 3]] x = [1, 2]  →  x = [1/11, 7/11]
/// let a = [[4.0f32, 1.0], [1.0, 3.0]];
/// let mv = |v: &[f32]| Ok(vec![a[0][0] * v[0] + a[0][1] * v[1], a[1][0] * v[0] + a[1][1] * v[1]]);
/// let s = conjugate_gradient(mv, &[1.0, 2.0], vec![0.0; 2], 10, 1e-10).unwrap();
/// assert!((s.x[0] - 1.0 / 11.0).abs() < 1e-6 && (s.x[1] - 7.0 / 11.0).abs() < 1e-6);
/// assert_eq!(s.iterations, 2); // exact in n = 2 steps
/// ```
pub fn conjugate_gradient<F>(
    mut matvec: F,
    b: &[f32],
    x0: Vec<f32>,
    max_iter: usize,
    residual_tol: f64,
) -> Result<CgSolution>
where
    F: FnMut(&[f32]) -> Result<Vec<f32>>,
{
    let mut x = x0;
    let ax = matvec(&x)?;
    let mut r: Vec<f32> = b.iter().zip(&ax).map(|(bi, ai)| bi - ai).collect();
    let mut rs = dot(&r, &r);
    if rs < residual_tol {
        return Ok(CgSolution {
            x,
            iterations: 0,
            residual_sq: rs,
        });
    }
    let mut p = r.clone();
    for i in 0..max_iter {
        let ap = matvec(&p)?;
        let alpha = (rs / dot(&p, &ap)) as f32;
        x.iter_mut().zip(&p).for_each(|(xi, pi)| *xi += alpha * pi);
        if i + 1 == max_iter {
            return Ok(CgSolution {
                x,
                iterations: i + 1,
                residual_sq: rs,
            });
        }
        r.iter_mut().zip(&ap).for_each(|(ri, ai)| *ri -= alpha * ai);
        let rs_new = dot(&r, &r);
        if rs_new < residual_tol {
            return Ok(CgSolution {
                x,
                iterations: i + 1,
                residual_sq: rs_new,
            });
        }
        let beta = (rs_new / rs) as f32;
        rs = rs_new;
        p.iter_mut()
            .zip(&r)
            .for_each(|(pi, ri)| *pi = ri + beta * *pi);
    }
    Ok(CgSolution {
        x,
        iterations: max_iter,
        residual_sq: rs,
    })
}
