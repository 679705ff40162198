//! Acrobot-v1 exactly as Gymnasium 1.2.2's `AcrobotEnv` ("book" dynamics
//! of Sutton and Barto, fourth-order Runge–Kutta over `dt = 0.2`, angles
//! wrapped to [−π, π], velocities bounded by 4π and 9π, reward −1 per step
//! and 0 on the terminating step, termination when the tip rises above the
//! bar: `−cos θ1 − cos(θ1 + θ2) > 1`). The 500-step limit is the registry's.
//!
//! Hidden parameters: `link_length_1`, `link_mass_1`, `link_mass_2`,
//! `link_com_pos_1`, `link_com_pos_2`, `link_moi` (Gymnasium's class
//! constants), `gravity` (Gymnasium hard-codes 9.8 inside `_dsdt`) and `dt`.
//! Gymnasium rounds the random initial state to `f32`; so does this.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

use super::{assign_state, discrete_action, finish_step, pow2, reseed};
use crate::env::{Action, Env, EnvError, HiddenParam, Info, Phase, Step};
use crate::params::{check_param, hidden_params, ParamSpec};
use crate::space::Space;

/// The hidden parameters of Acrobot, in the order of [`Acrobot::param_values`].
pub const PARAMS: [ParamSpec; 8] = [
    ParamSpec {
        name: "link_length_1",
        min: 0.01,
        max: 10.0,
        doc: "length of link 1, m (1.0)",
    },
    ParamSpec {
        name: "link_mass_1",
        min: 0.01,
        max: 100.0,
        doc: "mass of link 1, kg (1.0)",
    },
    ParamSpec {
        name: "link_mass_2",
        min: 0.01,
        max: 100.0,
        doc: "mass of link 2, kg (1.0)",
    },
    ParamSpec {
        name: "link_com_pos_1",
        min: 0.0,
        max: 10.0,
        doc: "centre of mass of link 1, m (0.5)",
    },
    ParamSpec {
        name: "link_com_pos_2",
        min: 0.0,
        max: 10.0,
        doc: "centre of mass of link 2, m (0.5)",
    },
    ParamSpec {
        name: "link_moi",
        min: 0.01,
        max: 100.0,
        doc: "moment of inertia of both links (1.0)",
    },
    ParamSpec {
        name: "gravity",
        min: 0.0,
        max: 100.0,
        doc: "gravitational acceleration, m/s^2 (9.8)",
    },
    ParamSpec {
        name: "dt",
        min: 0.001,
        max: 1.0,
        doc: "seconds per step (0.2)",
    },
];

/// Bound on the angular velocity of link 1 (4π).
pub const MAX_VEL_1: f64 = 4.0 * PI;
/// Bound on the angular velocity of link 2 (9π).
pub const MAX_VEL_2: f64 = 9.0 * PI;
const AVAIL_TORQUE: [f64; 3] = [-1.0, 0.0, 1.0];

/// The Acrobot environment (unwrapped: no time limit).
#[derive(Debug, Clone)]
pub struct Acrobot {
    p: [f64; 8],
    /// `(lc1**2, l1**2, lc2**2)` as Python computes them (C `pow`),
    /// recomputed when a parameter changes.
    squares: [f64; 3],
    state: [f64; 4],
    rng: ChaCha8Rng,
    phase: Phase,
    observation_space: Space,
    action_space: Space,
}

impl Acrobot {
    /// An Acrobot with Gymnasium's constants; `seed` seeds the RNG.
    pub fn new(seed: u64) -> Self {
        let high = [1.0, 1.0, 1.0, 1.0, MAX_VEL_1 as f32, MAX_VEL_2 as f32];
        Acrobot {
            p: [1.0, 1.0, 1.0, 0.5, 0.5, 1.0, 9.8, 0.2],
            squares: [0.25, 1.0, 0.25],
            state: [0.0; 4],
            rng: ChaCha8Rng::seed_from_u64(seed),
            phase: Phase::NotReset,
            observation_space: Space::box1(high.iter().map(|h| -h).collect(), high.to_vec()),
            action_space: Space::discrete(3),
        }
    }

    /// Current values of the hidden parameters, in the order of [`PARAMS`].
    pub fn param_values(&self) -> [f64; 8] {
        self.p
    }

    /// The physical state `(theta1, theta2, dtheta1, dtheta2)`.
    pub fn state(&self) -> [f64; 4] {
        self.state
    }

    /// Gymnasium's `_dsdt` (book version), same operation order, `**2` as `pow`.
    fn dsdt(&self, s: &[f64; 5]) -> [f64; 5] {
        let [l1, m1, m2, lc1, lc2, moi, g, _] = self.p;
        let [lc1_sq, l1_sq, lc2_sq] = self.squares;
        let (i1, i2) = (moi, moi);
        let a = s[4];
        let (theta1, theta2, dtheta1, dtheta2) = (s[0], s[1], s[2], s[3]);
        let d1 = m1 * lc1_sq + m2 * (l1_sq + lc2_sq + 2.0 * l1 * lc2 * theta2.cos()) + i1 + i2;
        let d2 = m2 * (lc2_sq + l1 * lc2 * theta2.cos()) + i2;
        let phi2 = m2 * lc2 * g * (theta1 + theta2 - PI / 2.0).cos();
        let phi1 = -m2 * l1 * lc2 * pow2(dtheta2) * theta2.sin()
            - 2.0 * m2 * l1 * lc2 * dtheta2 * dtheta1 * theta2.sin()
            + (m1 * lc1 + m2 * l1) * g * (theta1 - PI / 2.0).cos()
            + phi2;
        let ddtheta2 = (a + d2 / d1 * phi1 - m2 * l1 * lc2 * pow2(dtheta1) * theta2.sin() - phi2)
            / (m2 * lc2_sq + i2 - pow2(d2) / d1);
        let ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
        [dtheta1, dtheta2, ddtheta1, ddtheta2, 0.0]
    }

    /// Gymnasium's `rk4` over `[0, dt]` (one step), same operation order.
    fn rk4(&self, y0: [f64; 5]) -> [f64; 4] {
        let dt = self.p[7];
        let dt2 = dt / 2.0;
        let add = |y: &[f64; 5], k: &[f64; 5], h: f64| -> [f64; 5] {
            std::array::from_fn(|j| y[j] + h * k[j])
        };
        let k1 = self.dsdt(&y0);
        let k2 = self.dsdt(&add(&y0, &k1, dt2));
        let k3 = self.dsdt(&add(&y0, &k2, dt2));
        let k4 = self.dsdt(&add(&y0, &k3, dt));
        let h = dt / 6.0;
        std::array::from_fn(|j| y0[j] + h * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]))
    }

    fn obs(&self) -> Vec<f32> {
        let s = &self.state;
        vec![
            s[0].cos() as f32,
            s[0].sin() as f32,
            s[1].cos() as f32,
            s[1].sin() as f32,
            s[2] as f32,
            s[3] as f32,
        ]
    }
}

/// Gymnasium's `wrap`: shifts `x` by whole periods into `[m, big_m]`.
fn wrap(mut x: f64, m: f64, big_m: f64) -> f64 {
    let diff = big_m - m;
    while x > big_m {
        x -= diff;
    }
    while x < m {
        x += diff;
    }
    x
}

impl Env for Acrobot {
    fn id(&self) -> &str {
        "acrobot"
    }
    fn observation_space(&self) -> &Space {
        &self.observation_space
    }
    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
        reseed(&mut self.rng, seed);
        for v in self.state.iter_mut() {
            // Gymnasium: uniform(-0.1, 0.1).astype(np.float32).
            *v = self.rng.random_range(-0.1f64..0.1) as f32 as f64;
        }
        self.phase = Phase::Running;
        Ok((self.obs(), Info::default()))
    }

    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        self.phase.check_step()?;
        let a = discrete_action(&self.action_space, action)? as usize;
        let s = self.state;
        let mut ns = self.rk4([s[0], s[1], s[2], s[3], AVAIL_TORQUE[a]]);
        ns[0] = wrap(ns[0], -PI, PI);
        ns[1] = wrap(ns[1], -PI, PI);
        ns[2] = ns[2].clamp(-MAX_VEL_1, MAX_VEL_1);
        ns[3] = ns[3].clamp(-MAX_VEL_2, MAX_VEL_2);
        self.state = ns;
        let terminated = -ns[0].cos() - (ns[1] + ns[0]).cos() > 1.0;
        let reward = if terminated { 0.0 } else { -1.0 };
        let obs = self.obs();
        finish_step("acrobot", &mut self.phase, obs, reward, terminated)
    }

    fn hidden_params(&self) -> Vec<HiddenParam> {
        hidden_params(&PARAMS, &self.p)
    }

    fn set_param(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        let i = check_param("acrobot", &PARAMS, name, value)?;
        self.p[i] = value;
        self.squares = [pow2(self.p[3]), pow2(self.p[0]), pow2(self.p[4])];
        Ok(())
    }

    /// `state = [theta1, theta2, dtheta1, dtheta2]` (kept in `f64`, as
    /// Gymnasium keeps an assigned `float64` state).
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        let names = "theta1, theta2, dtheta1, dtheta2";
        assign_state("acrobot", names, &mut self.state, &mut self.phase, state)?;
        Ok(self.obs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_and_rest_state() {
        assert!((wrap(4.0, -PI, PI) - (4.0 - 2.0 * PI)).abs() < 1e-15);
        assert_eq!(wrap(-1.0, -PI, PI), -1.0);
        // Hanging straight down at rest with no torque is an equilibrium:
        // every derivative is zero (cos(-pi/2) terms are ~6e-17).
        let env = Acrobot::new(0);
        let d = env.dsdt(&[0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(d.iter().all(|v| v.abs() < 1e-14), "{d:?}");
    }
}
