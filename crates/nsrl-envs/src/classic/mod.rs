//! Native classic-control environments with Gymnasium 1.2.2's exact
//! dynamics, constants, observation dtypes and termination rules.
//!
//! Each environment here is the *unwrapped* Gymnasium environment: the time
//! limit of the registered `*-v*` id is added by [`crate::wrappers::TimeLimit`]
//! in the [registry](crate::registry). Physical state is kept in `f64` as
//! Gymnasium keeps it (and rounded to `f32` exactly where Gymnasium's NumPy
//! code does); observations are `f32`. Random initial states use a seeded
//! `ChaCha8Rng` (not NumPy's stream), so use `set_state` to replay a
//! Gymnasium trajectory exactly.

pub mod acrobot;
pub mod cartpole;
pub mod continuous_mountain_car;
pub mod mountain_car;
pub mod pendulum;

pub use acrobot::Acrobot;
pub use cartpole::CartPole;
pub use continuous_mountain_car::ContinuousMountainCar;
pub use mountain_car::MountainCar;
pub use pendulum::Pendulum;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::env::{Action, EnvError};
use crate::space::Space;

/// Where an environment is in its episode life cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Phase {
    /// `reset` has never been called.
    NotReset,
    /// An episode is running.
    Running,
    /// The episode terminated; `step` needs a `reset` first.
    Done,
}

impl Phase {
    /// Checks that a step is allowed now.
    pub(crate) fn check_step(self) -> Result<(), EnvError> {
        match self {
            Phase::NotReset => Err(EnvError::NotReset),
            Phase::Done => Err(EnvError::NeedsReset),
            Phase::Running => Ok(()),
        }
    }
}

/// Reseeds `rng` when a seed is given (Gymnasium's `reset(seed=...)`).
pub(crate) fn reseed(rng: &mut ChaCha8Rng, seed: Option<u64>) {
    if let Some(s) = seed {
        *rng = ChaCha8Rng::seed_from_u64(s);
    }
}

/// Checks `action` against `space`, naming both on failure.
pub(crate) fn check_action(space: &Space, action: &Action) -> Result<(), EnvError> {
    if space.contains(action) {
        Ok(())
    } else {
        Err(EnvError::InvalidAction {
            action: action.clone(),
            space: space.describe(),
        })
    }
}

/// Checks that a physical state has `n` finite entries.
pub(crate) fn check_state(env: &str, state: &[f64], n: usize, names: &str) -> Result<(), EnvError> {
    if state.len() != n {
        return Err(EnvError::InvalidState(format!(
            "{env} expects {n} values ({names}), got {}",
            state.len()
        )));
    }
    if let Some(v) = state.iter().find(|v| !v.is_finite()) {
        return Err(EnvError::InvalidState(format!(
            "{env} state values must be finite, got {v}"
        )));
    }
    Ok(())
}

/// Errors if any observation value is not finite (so a diverging
/// simulation reports itself instead of feeding NaN to a learner).
pub(crate) fn check_finite(env: &str, obs: &[f32], reward: f64) -> Result<(), EnvError> {
    if obs.iter().any(|v| !v.is_finite()) || !reward.is_finite() {
        return Err(EnvError::NonFinite(format!(
            "{env}: observation {obs:?}, reward {reward}"
        )));
    }
    Ok(())
}

/// `x ** 2` as Python floats and NumPy `float64` scalars compute it: C's
/// `pow(x, 2.0)`, which glibc does not always round like `x * x` (e.g.
/// x = −0.5561531986757551: pow gives …739, x·x gives …7393). The exponent
/// is hidden from the optimiser, which would otherwise rewrite the call as
/// a multiplication.
pub(crate) fn pow2(x: f64) -> f64 {
    x.powf(std::hint::black_box(2.0))
}

/// `x ** 2` for a NumPy `float32` scalar: C's `powf(x, 2.0f)`.
pub(crate) fn pow2_f32(x: f32) -> f32 {
    x.powf(std::hint::black_box(2.0f32))
}
