//! Pendulum-v1 exactly as Gymnasium 1.2.2's `PendulumEnv`: torque in
//! [−2, 2], cost `θ̂² + 0.1·θ̇² + 0.001·u²` (θ̂ the angle normalised to
//! [−π, π)), θ̇ clipped to ±8, semi-implicit Euler with `dt = 0.05`; never
//! terminates. The 200-step limit is the registry's.
//!
//! Gymnasium keeps the torque `u` as `float32`, so NumPy 2 evaluates
//! `0.001·u²` and `3/(m·l²)·u` in `f32`, and squares with C's `pow`; this
//! environment does the same, so rewards match Gymnasium's bit for bit.
//!
//! Hidden parameters: `gravity` (Gymnasium's `g`, 10), `mass` (`m`, 1),
//! `length` (`l`, 1) and `dt` (0.05).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

use super::{assign_state, continuous_action, finish_step, pow2, pow2_f32, reseed};
use crate::env::{Action, Env, EnvError, HiddenParam, Info, Phase, Step};
use crate::params::{check_param, hidden_params, ParamSpec};
use crate::space::Space;

/// The hidden parameters, in the order of [`Pendulum::param_values`].
pub const PARAMS: [ParamSpec; 4] = [
    ParamSpec {
        name: "gravity",
        min: 0.0,
        max: 100.0,
        doc: "gravitational acceleration, m/s^2 (10.0)",
    },
    ParamSpec {
        name: "mass",
        min: 0.01,
        max: 100.0,
        doc: "pendulum mass, kg (1.0)",
    },
    ParamSpec {
        name: "length",
        min: 0.01,
        max: 100.0,
        doc: "pendulum length, m (1.0)",
    },
    ParamSpec {
        name: "dt",
        min: 0.001,
        max: 1.0,
        doc: "seconds per step (0.05)",
    },
];

const MAX_SPEED: f64 = 8.0;
const MAX_TORQUE: f32 = 2.0;

/// The Pendulum environment (unwrapped: no time limit).
#[derive(Debug, Clone)]
pub struct Pendulum {
    p: [f64; 4],
    state: [f64; 2],
    rng: ChaCha8Rng,
    phase: Phase,
    observation_space: Space,
    action_space: Space,
}

/// Gymnasium's `angle_normalize`: `((x + π) mod 2π) − π`, with Python's
/// (NumPy's) floor-modulo, which `rem_euclid` equals for a positive divisor.
fn angle_normalize(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

impl Pendulum {
    /// A Pendulum with Gymnasium's constants; `seed` seeds the RNG.
    pub fn new(seed: u64) -> Self {
        Pendulum {
            p: [10.0, 1.0, 1.0, 0.05],
            state: [0.0; 2],
            rng: ChaCha8Rng::seed_from_u64(seed),
            phase: Phase::NotReset,
            observation_space: Space::box1(
                vec![-1.0, -1.0, -MAX_SPEED as f32],
                vec![1.0, 1.0, MAX_SPEED as f32],
            ),
            action_space: Space::box1(vec![-MAX_TORQUE], vec![MAX_TORQUE]),
        }
    }
    /// Current values of the hidden parameters, in the order of [`PARAMS`].
    pub fn param_values(&self) -> [f64; 4] {
        self.p
    }
    /// The physical state `(theta, theta_dot)`.
    pub fn state(&self) -> [f64; 2] {
        self.state
    }
    fn obs(&self) -> Vec<f32> {
        let [th, thdot] = self.state;
        vec![th.cos() as f32, th.sin() as f32, thdot as f32]
    }
}

impl Env for Pendulum {
    fn id(&self) -> &str {
        "pendulum"
    }
    fn observation_space(&self) -> &Space {
        &self.observation_space
    }
    fn action_space(&self) -> &Space {
        &self.action_space
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
        reseed(&mut self.rng, seed);
        self.state = [
            self.rng.random_range(-PI..PI),
            self.rng.random_range(-1.0..1.0),
        ];
        self.phase = Phase::Running;
        Ok((self.obs(), Info::default()))
    }
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        self.phase.check_step()?;
        let u: f32 = continuous_action(&self.action_space, action)?;
        let [g, m, l, dt] = self.p;
        let [th, thdot] = self.state;
        let an = angle_normalize(th);
        let costs = pow2(an) + 0.1 * pow2(thdot) + (0.001f32 * pow2_f32(u)) as f64;
        let torque_term = (3.0 / (m * pow2(l))) as f32 * u;
        let newthdot = thdot + (3.0 * g / (2.0 * l) * th.sin() + torque_term as f64) * dt;
        let newthdot = newthdot.clamp(-MAX_SPEED, MAX_SPEED);
        let newth = th + newthdot * dt;
        self.state = [newth, newthdot];
        let obs = self.obs();
        finish_step("pendulum", &mut self.phase, obs, -costs, false)
    }
    fn hidden_params(&self) -> Vec<HiddenParam> {
        hidden_params(&PARAMS, &self.p)
    }
    fn set_param(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        let i = check_param("pendulum", &PARAMS, name, value)?;
        self.p[i] = value;
        Ok(())
    }
    /// `state = [theta, theta_dot]`.
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        let names = "theta, theta_dot";
        assign_state("pendulum", names, &mut self.state, &mut self.phase, state)?;
        Ok(self.obs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angle_normalize_matches_python_modulo() {
        // Python: (3*pi + pi) % (2*pi) - pi == -pi; (-0.5 + pi) % (2*pi) - pi == -0.5.
        assert!((angle_normalize(3.0 * PI) + PI).abs() < 1e-12);
        assert!((angle_normalize(-0.5) + 0.5).abs() < 1e-15);
    }

    #[test]
    fn upright_at_rest_costs_nothing() {
        let mut env = Pendulum::new(0);
        env.set_state(&[0.0, 0.0]).unwrap();
        let s = env.step(&Action::Continuous(vec![0.0])).unwrap();
        assert_eq!((s.reward, s.obs.clone()), (0.0, vec![1.0, 0.0, 0.0]));
    }
}
