//! MountainCar-v0 exactly as Gymnasium 1.2.2's `MountainCarEnv`
//! (Moore 1990 / Sutton and Barto): three actions (push left, none, right),
//! reward −1 per step, termination at position ≥ 0.5 with velocity ≥ 0.
//! The 200-step limit is the registry's.
//!
//! Hidden parameters: `force` (0.001) and `gravity` (0.0025).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{assign_state, discrete_action, finish_step, reseed};
use crate::env::{Action, Env, EnvError, HiddenParam, Info, Phase, Step};
use crate::params::{check_param, hidden_params, ParamSpec};
use crate::space::Space;

/// The hidden parameters of MountainCar, in the order of [`MountainCar::param_values`].
pub const PARAMS: [ParamSpec; 2] = [
    ParamSpec {
        name: "force",
        min: 0.0,
        max: 0.01,
        doc: "acceleration per push (0.001)",
    },
    ParamSpec {
        name: "gravity",
        min: 0.0,
        max: 0.01,
        doc: "gravity term of the slope (0.0025)",
    },
];

/// Leftmost position.
pub const MIN_POSITION: f64 = -1.2;
/// Rightmost position.
pub const MAX_POSITION: f64 = 0.6;
/// Speed bound.
pub const MAX_SPEED: f64 = 0.07;
/// Goal position.
pub const GOAL_POSITION: f64 = 0.5;

/// `(position, velocity)` within their bounds: the observation space of
/// both MountainCar environments.
pub(crate) fn observation_space() -> Space {
    Space::box1(
        vec![MIN_POSITION as f32, -MAX_SPEED as f32],
        vec![MAX_POSITION as f32, MAX_SPEED as f32],
    )
}

/// The MountainCar environment (unwrapped: no time limit).
#[derive(Debug, Clone)]
pub struct MountainCar {
    p: [f64; 2],
    state: [f64; 2],
    rng: ChaCha8Rng,
    phase: Phase,
    observation_space: Space,
    action_space: Space,
}

impl MountainCar {
    /// A MountainCar with Gymnasium's constants; `seed` seeds the RNG.
    pub fn new(seed: u64) -> Self {
        MountainCar {
            p: [0.001, 0.0025],
            state: [0.0; 2],
            rng: ChaCha8Rng::seed_from_u64(seed),
            phase: Phase::NotReset,
            observation_space: observation_space(),
            action_space: Space::discrete(3),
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
}

impl Env for MountainCar {
    fn id(&self) -> &str {
        "mountaincar"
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
        self.phase = Phase::Running;
        Ok((self.obs(), Info::default()))
    }
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        self.phase.check_step()?;
        let a = discrete_action(&self.action_space, action)?;
        let [force, gravity] = self.p;
        let [mut position, mut velocity] = self.state;
        velocity += (a - 1) as f64 * force + (3.0 * position).cos() * -gravity;
        velocity = velocity.clamp(-MAX_SPEED, MAX_SPEED);
        position += velocity;
        position = position.clamp(MIN_POSITION, MAX_POSITION);
        if position == MIN_POSITION && velocity < 0.0 {
            velocity = 0.0;
        }
        let terminated = position >= GOAL_POSITION && velocity >= 0.0;
        self.state = [position, velocity];
        let obs = self.obs();
        finish_step("mountaincar", &mut self.phase, obs, -1.0, terminated)
    }
    fn hidden_params(&self) -> Vec<HiddenParam> {
        hidden_params(&PARAMS, &self.p)
    }
    fn set_param(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        let i = check_param("mountaincar", &PARAMS, name, value)?;
        self.p[i] = value;
        Ok(())
    }
    /// `state = [position, velocity]`.
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        let names = "position, velocity";
        assign_state(
            "mountaincar",
            names,
            &mut self.state,
            &mut self.phase,
            state,
        )?;
        Ok(self.obs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn left_wall_stops_the_car() {
        // At the left wall moving left, the position clips to -1.2 and the
        // velocity is zeroed (Gymnasium's inelastic wall).
        let mut env = MountainCar::new(0);
        env.set_state(&[-1.19, -0.05]).unwrap();
        let s = env.step(&Action::Discrete(0)).unwrap();
        assert_eq!(env.state(), [MIN_POSITION, 0.0]);
        assert_eq!((s.reward, s.terminated), (-1.0, false));
    }
}
