//! MountainCarContinuous-v0 exactly as Gymnasium 1.2.2's
//! `Continuous_MountainCarEnv`: a force in [−1, 1], reward
//! `−0.1·a² (+100 on reaching position ≥ 0.45 with velocity ≥ 0)`. The
//! 999-step limit is the registry's.
//!
//! Gymnasium mixes dtypes here and NumPy 2 (NEP 50) keeps `float32` where a
//! `float32` meets a Python float: the action term `force · power − 0.0025 ·
//! cos(3·position)` is evaluated in `f32`, and after the first step the state
//! itself is stored as `float32`, so later steps run in `f32` (with `cos` in
//! `f64`). This environment reproduces those roundings, so its trajectories
//! match Gymnasium's to the last bit in our tests rather than drifting by an
//! ulp per step.
//!
//! Hidden parameters: `power` (0.0015) and `gravity` (the 0.0025 constant
//! Gymnasium writes inline). The bounds and the observation space are
//! MountainCar-v0's (Gymnasium repeats the same constants in both classes).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::mountain_car::{self, MAX_POSITION, MAX_SPEED, MIN_POSITION};
use super::{assign_state, continuous_action, finish_step, pow2, reseed};
use crate::env::{Action, Env, EnvError, HiddenParam, Info, Phase, Step};
use crate::params::{check_param, hidden_params, ParamSpec};
use crate::space::Space;

/// The hidden parameters, in the order of [`ContinuousMountainCar::param_values`].
pub const PARAMS: [ParamSpec; 2] = [
    ParamSpec {
        name: "power",
        min: 0.0,
        max: 0.01,
        doc: "acceleration per unit force (0.0015)",
    },
    ParamSpec {
        name: "gravity",
        min: 0.0,
        max: 0.01,
        doc: "gravity term of the slope (0.0025)",
    },
];

const ID: &str = "mountaincar-continuous";
/// Goal position (MountainCar-v0's is 0.5).
const GOAL_POSITION: f64 = 0.45;

/// The continuous MountainCar environment (unwrapped: no time limit).
#[derive(Debug, Clone)]
pub struct ContinuousMountainCar {
    p: [f64; 2],
    state: [f64; 2],
    /// Whether Gymnasium would hold the state as `float32` (after a step)
    /// rather than `float64` (after reset or an assigned state).
    state_is_f32: bool,
    rng: ChaCha8Rng,
    phase: Phase,
    observation_space: Space,
    action_space: Space,
}

impl ContinuousMountainCar {
    /// A continuous MountainCar with Gymnasium's constants; `seed` seeds the RNG.
    pub fn new(seed: u64) -> Self {
        ContinuousMountainCar {
            p: [0.0015, 0.0025],
            state: [0.0; 2],
            state_is_f32: false,
            rng: ChaCha8Rng::seed_from_u64(seed),
            phase: Phase::NotReset,
            observation_space: mountain_car::observation_space(),
            action_space: Space::box1(vec![-1.0], vec![1.0]),
        }
    }
    /// Current values of the hidden parameters, in the order of [`PARAMS`].
    pub fn param_values(&self) -> [f64; 2] {
        self.p
    }
    /// The physical state `(position, velocity)`.
    pub fn state(&self) -> [f64; 2] {
        self.state
    }
    fn obs(&self) -> Vec<f32> {
        self.state.iter().map(|&v| v as f32).collect()
    }

    /// The `float64` path: the state as reset (or assigned) left it.
    fn step_f64(&self, force_term: f32) -> (f64, f64) {
        let [mut position, mut velocity] = self.state;
        let slope = (self.p[1] * (3.0 * position).cos()) as f32;
        velocity += (force_term - slope) as f64;
        velocity = velocity.clamp(-MAX_SPEED, MAX_SPEED);
        position += velocity;
        position = position.clamp(MIN_POSITION, MAX_POSITION);
        if position == MIN_POSITION && velocity < 0.0 {
            velocity = 0.0;
        }
        (position, velocity)
    }

    /// The `float32` path: every Python float meeting the state is rounded
    /// to `f32` first (NEP 50), comparisons included.
    fn step_f32(&self, force_term: f32) -> (f64, f64) {
        let mut position = self.state[0] as f32;
        let mut velocity = self.state[1] as f32;
        let slope = (self.p[1] * ((3.0f32 * position) as f64).cos()) as f32;
        velocity += force_term - slope;
        velocity = velocity.clamp(-(MAX_SPEED as f32), MAX_SPEED as f32);
        position += velocity;
        position = position.clamp(MIN_POSITION as f32, MAX_POSITION as f32);
        if position == MIN_POSITION as f32 && velocity < 0.0 {
            velocity = 0.0;
        }
        (position as f64, velocity as f64)
    }
}

impl Env for ContinuousMountainCar {
    fn id(&self) -> &str {
        ID
    }
    fn observation_space(&self) -> &Space {
        &self.observation_space
    }
    fn action_space(&self) -> &Space {
        &self.action_space
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
        reseed(&mut self.rng, seed);
        self.state = [self.rng.random_range(-0.6..-0.4), 0.0];
        self.state_is_f32 = false;
        self.phase = Phase::Running;
        Ok((self.obs(), Info::default()))
    }
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        self.phase.check_step()?;
        let a = continuous_action(&self.action_space, action)?;
        // In the space, Gymnasium's min/max clamp leaves `a` unchanged.
        let force_term = a * self.p[0] as f32;
        let (position, velocity) = if self.state_is_f32 {
            self.step_f32(force_term)
        } else {
            self.step_f64(force_term)
        };
        let terminated = if self.state_is_f32 {
            position as f32 >= GOAL_POSITION as f32 && velocity >= 0.0
        } else {
            position >= GOAL_POSITION && velocity >= 0.0
        };
        let mut reward = if terminated { 100.0 } else { 0.0 };
        reward -= pow2(a as f64) * 0.1; // math.pow(action[0], 2) * 0.1

        // Gymnasium stores `np.array([position, velocity], dtype=np.float32)`.
        self.state = [position as f32 as f64, velocity as f32 as f64];
        self.state_is_f32 = true;
        let obs = self.obs();
        finish_step(ID, &mut self.phase, obs, reward, terminated)
    }
    fn hidden_params(&self) -> Vec<HiddenParam> {
        hidden_params(&PARAMS, &self.p)
    }
    fn set_param(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        let i = check_param(ID, &PARAMS, name, value)?;
        self.p[i] = value;
        Ok(())
    }
    /// `state = [position, velocity]` (held as `float64`, as an assigned
    /// NumPy array of Python floats is).
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        let names = "position, velocity";
        assign_state(ID, names, &mut self.state, &mut self.phase, state)?;
        self.state_is_f32 = false;
        Ok(self.obs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reward_is_minus_a_tenth_of_the_squared_action() {
        let mut env = ContinuousMountainCar::new(0);
        env.set_state(&[-0.5, 0.0]).unwrap();
        let s = env.step(&Action::Continuous(vec![0.5])).unwrap();
        // Hand calculation: -(0.5^2) * 0.1 = -0.025.
        assert_eq!(s.reward, -0.025);
        assert!(env.step(&Action::Continuous(vec![1.5])).is_err());
    }
}
