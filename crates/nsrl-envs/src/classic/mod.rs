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

use crate::env::{Action, EnvError, Info, Phase, Step};
use crate::space::Space;

/// Reseeds `rng` when a seed is given (Gymnasium's `reset(seed=...)`).
pub(crate) fn reseed(rng: &mut ChaCha8Rng, seed: Option<u64>) {
    if let Some(s) = seed {
        *rng = ChaCha8Rng::seed_from_u64(s);
    }
}

/// Checks a step's action against the `Discrete` action space `space` and
/// returns it.
pub(crate) fn discrete_action(space: &Space, action: &Action) -> Result<i64, EnvError> {
    match action {
        Action::Discrete(a) if space.contains(action) => Ok(*a),
        _ => Err(EnvError::invalid_action(action, space)),
    }
}

/// Checks a step's action against the one-element `Box` action space
/// `space` and returns its value.
pub(crate) fn continuous_action(space: &Space, action: &Action) -> Result<f32, EnvError> {
    match action {
        Action::Continuous(v) if v.len() == 1 && space.contains(action) => Ok(v[0]),
        _ => Err(EnvError::invalid_action(action, space)),
    }
}

/// Ends a step the way every classic environment does: the episode is
/// over when `terminated` (these environments never truncate themselves),
/// and a non-finite observation or reward is an error.
pub(crate) fn finish_step(
    env: &str,
    phase: &mut Phase,
    obs: Vec<f32>,
    reward: f64,
    terminated: bool,
) -> Result<Step, EnvError> {
    if terminated {
        *phase = Phase::Done;
    }
    check_finite(env, &obs, reward)?;
    Ok(Step {
        obs,
        reward,
        terminated,
        truncated: false,
        info: Info::default(),
    })
}

/// Sets the physical state `state` to `values` (after [`check_state`] with
/// the state's size and the names of its entries) and starts an episode
/// there: no `reset` is needed first.
pub(crate) fn assign_state<const N: usize>(
    env: &str,
    names: &str,
    state: &mut [f64; N],
    phase: &mut Phase,
    values: &[f64],
) -> Result<(), EnvError> {
    check_state(env, values, N, names)?;
    state.copy_from_slice(values);
    *phase = Phase::Running;
    Ok(())
}

/// Checks that a physical state has `n` finite entries.
fn check_state(env: &str, state: &[f64], n: usize, names: &str) -> Result<(), EnvError> {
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
fn check_finite(env: &str, obs: &[f32], reward: f64) -> Result<(), EnvError> {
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
