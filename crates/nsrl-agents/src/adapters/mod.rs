//! Adapters: reshape the gradient or add a loss term after a detected change
//! (SPEC.md §4).
//!
//! They work on plain flat `f32` gradient and parameter vectors, so they are
//! independent of the learner and testable on hand-made problems:
//!
//! * [`darl`]: DARL's distance-relaxed gradient constraint (Eq. 3.11–3.12),
//!   a second-order-cone program in the span of the gradients, solved with
//!   clarabel, with the infeasible fallbacks SPEC.md asks for.
//! * [`gem`]: GEM's projection (dual QP with margin).
//! * [`pcgrad`]: PCGrad's projection off each conflicting stored gradient.
//! * [`cagrad`]: CAGrad's conflict-averse direction (a small SOCP on the
//!   Gram matrix, solved with clarabel).
//! * [`ewc`]: elastic weight consolidation with a diagonal Fisher.
//! * [`functional`]: FDA's functional regulariser on a memory of states
//!   (Eq. 5.14), a loss term through the same hook;
//! * [`quadratic`]: a weighted quadratic penalty `(λ/2) Σ w (θ − a)²` as a
//!   loss term — an [`crate::hook::UpdateHook`] using `extra_loss` (L2
//!   anchor, or EWC as a loss), the one adapter tied to the hook API.
//! * restart (a fresh network at each change) needs no code here: it is
//!   `Ppo::reinit`, which derives each new initialisation from the run seed.
//! * [`gram`]: the small dense algebra the solvers share.
//!
//! ```
//! use nsrl_agents::adapters::darl::{darl_gradient, DarlRef};
//! // A gradient that fights a stored one is turned until it does not.
//! let g = [1.0f32, 0.0];
//! let old = [-1.0f32, 1.0];
//! let s = darl_gradient(&g, &[DarlRef { grad: &old, d_m: 0.0, d_c: None }]).unwrap();
//! let ip: f32 = s.grad.iter().zip(old.iter()).map(|(a, b)| a * b).sum();
//! assert!(ip >= -1e-5);
//! ```

pub mod cagrad;
pub mod consolidation;
pub mod darl;
pub mod ewc;
pub mod functional;
pub mod gem;
pub mod gram;
pub mod pcgrad;
pub mod quadratic;

/// Errors from adapters: malformed inputs (never an infeasible problem,
/// which is an outcome).
#[derive(Debug, thiserror::Error)]
pub enum AdapterError {
    /// Two vectors that must have the same length do not.
    #[error("{what} has length {got}, expected {expected}")]
    LengthMismatch {
        /// Which vector.
        what: String,
        /// The length expected.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A value outside its allowed range.
    #[error("{field} = {value} is out of range; allowed {allowed}")]
    OutOfRange {
        /// The field's name.
        field: String,
        /// The value given.
        value: f64,
        /// The allowed range.
        allowed: String,
    },
    /// A NaN or infinite entry.
    #[error("{0} contains a non-finite value")]
    NonFinite(String),
    /// The QP/SOCP solver failed on a problem that should be solvable.
    #[error("solver: {0}")]
    Solver(String),
}
