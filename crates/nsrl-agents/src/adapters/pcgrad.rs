//! PCGrad's gradient surgery (Yu et al. 2020, "Gradient Surgery for
//! Multi-Task Learning"), as a continual-learning baseline run with the true
//! change points.
//!
//! Given the current gradient `g` and stored gradients `g_k` (one per
//! earlier stage, the learner's loss gradient on that stage's memory), the
//! stored gradients are visited in a given order (the paper shuffles them:
//! the caller passes a seeded random permutation) and, whenever the running
//! gradient conflicts with one of them, it is projected onto that one's
//! normal plane:
//!
//! ```text
//! h ← g;  for k in order:  if ⟨h, g_k⟩ < 0:  h ← h − ⟨h, g_k⟩ / ‖g_k‖² · g_k
//! ```
//!
//! The projections use the stored gradients as they are (not themselves
//! projected), as in the paper's Algorithm 1. Unlike the multi-task PCGrad,
//! which sums every task's projected gradient, only the current stage's
//! gradient is the update here: the earlier stages are represented by their
//! memories alone, as in GEM ([`super::gem`]). With no conflict `g` is
//! returned unchanged. A stored gradient of norm zero never conflicts.
//! Arithmetic is in `f64`.

use super::gram::dot;
use super::AdapterError;

/// The result of a PCGrad projection.
#[derive(Debug, Clone)]
pub struct PcgradProjection {
    /// The projected gradient (`g` itself when nothing conflicted).
    pub grad: Vec<f32>,
    /// How many projections were made (0 ..= the number of memories).
    pub projections: usize,
}

/// Projects `g` off every stored gradient it conflicts with, visiting the
/// stored gradients in `order` (a permutation of `0..memories.len()`); see
/// the module docs. Errors on a length mismatch, a non-finite entry (in `g`
/// or a memory) or an `order` that is not a permutation.
pub fn pcgrad_project(
    g: &[f32],
    memories: &[&[f32]],
    order: &[usize],
) -> Result<PcgradProjection, AdapterError> {
    for (k, m) in memories.iter().enumerate() {
        if m.len() != g.len() {
            return Err(AdapterError::LengthMismatch {
                what: format!("memory gradient {k}"),
                expected: g.len(),
                got: m.len(),
            });
        }
        if m.iter().any(|x| !x.is_finite()) {
            return Err(AdapterError::NonFinite(format!("memory gradient {k}")));
        }
    }
    if g.iter().any(|x| !x.is_finite()) {
        return Err(AdapterError::NonFinite("g".into()));
    }
    if order.len() != memories.len() {
        return Err(AdapterError::LengthMismatch {
            what: "order".into(),
            expected: memories.len(),
            got: order.len(),
        });
    }
    let mut seen = vec![false; memories.len()];
    for &k in order {
        if k >= memories.len() || seen[k] {
            return Err(AdapterError::OutOfRange {
                field: "order".into(),
                value: k as f64,
                allowed: format!("a permutation of 0..{}", memories.len()),
            });
        }
        seen[k] = true;
    }
    let mut h: Vec<f64> = g.iter().map(|x| *x as f64).collect();
    let mut projections = 0;
    for &k in order {
        let m = memories[k];
        let nn = dot(m, m);
        if nn <= 0.0 {
            continue;
        }
        let ip: f64 = h.iter().zip(m.iter()).map(|(a, b)| a * *b as f64).sum();
        if ip < 0.0 {
            let s = ip / nn;
            for (hi, mi) in h.iter_mut().zip(m.iter()) {
                *hi -= s * *mi as f64;
            }
            projections += 1;
        }
    }
    let grad = if projections == 0 {
        g.to_vec()
    } else {
        h.into_iter().map(|x| x as f32).collect()
    };
    Ok(PcgradProjection { grad, projections })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f32], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (*x as f64 - y).abs() < 1e-6)
    }

    #[test]
    fn a_hand_solved_two_gradient_case() {
        // g = (1, 0), g1 = (−1, 1): ⟨g, g1⟩ = −1 < 0 and ‖g1‖² = 2, so
        // g ← g − (−1/2)·g1 = (1, 0) + ½(−1, 1) = (0.5, 0.5), which is
        // orthogonal to g1: ⟨(0.5, 0.5), (−1, 1)⟩ = 0.
        let r = pcgrad_project(&[1.0, 0.0], &[&[-1.0, 1.0]], &[0]).unwrap();
        assert_eq!(r.projections, 1);
        assert!(close(&r.grad, &[0.5, 0.5]), "{:?}", r.grad);
    }

    #[test]
    fn the_order_of_the_stored_gradients_matters() {
        // g = (1, 0), g1 = (−1, 1), g2 = (0, −1).
        // Order (g1, g2): off g1 → (0.5, 0.5) as above; then
        //   ⟨(0.5, 0.5), (0, −1)⟩ = −0.5 < 0, ‖g2‖² = 1:
        //   (0.5, 0.5) − (−0.5)(0, −1) = (0.5, 0): two projections.
        // Order (g2, g1): ⟨(1, 0), (0, −1)⟩ = 0 is no conflict; then off g1
        //   → (0.5, 0.5); one projection.
        let g = [1.0f32, 0.0];
        let m: [&[f32]; 2] = [&[-1.0, 1.0], &[0.0, -1.0]];
        let a = pcgrad_project(&g, &m, &[0, 1]).unwrap();
        assert_eq!(a.projections, 2);
        assert!(close(&a.grad, &[0.5, 0.0]), "{:?}", a.grad);
        let b = pcgrad_project(&g, &m, &[1, 0]).unwrap();
        assert_eq!(b.projections, 1);
        assert!(close(&b.grad, &[0.5, 0.5]), "{:?}", b.grad);
    }

    #[test]
    fn no_conflict_returns_g_unchanged() {
        // ⟨g, g1⟩ = 1 ≥ 0, ⟨g, g2⟩ = 0 (orthogonal is no conflict), and a
        // zero stored gradient never conflicts.
        let g = [1.0f32, 2.0, -0.5];
        let m: [&[f32]; 3] = [&[1.0, 0.0, 0.0], &[0.0, 0.25, 1.0], &[0.0; 3]];
        let r = pcgrad_project(&g, &m, &[2, 0, 1]).unwrap();
        assert_eq!(r.projections, 0);
        assert_eq!(r.grad, g.to_vec());
        // No memories at all.
        let r = pcgrad_project(&g, &[], &[]).unwrap();
        assert_eq!((r.grad, r.projections), (g.to_vec(), 0));
    }

    #[test]
    fn one_projection_removes_the_conflict_with_that_memory() {
        // After a projection off g_k the result is orthogonal to g_k.
        let g = [0.3f32, -1.2, 0.8, 0.1];
        let m = [0.5f32, 0.9, -0.2, 0.4];
        assert!(dot(&g, &m) < 0.0);
        let r = pcgrad_project(&g, &[&m], &[0]).unwrap();
        assert_eq!(r.projections, 1);
        assert!(dot(&r.grad, &m).abs() < 1e-6);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let g = [1.0f32, 0.0];
        let m = [-1.0f32, 1.0];
        assert!(pcgrad_project(&g, &[&m], &[1]).is_err());
        assert!(pcgrad_project(&g, &[&m, &m], &[0, 0]).is_err());
        assert!(pcgrad_project(&g, &[&m], &[]).is_err());
        assert!(pcgrad_project(&g, &[&[1.0]], &[0]).is_err());
        assert!(pcgrad_project(&g, &[&[f32::NAN, 0.0]], &[0]).is_err());
        assert!(pcgrad_project(&[f32::INFINITY, 0.0], &[&m], &[0]).is_err());
    }
}
