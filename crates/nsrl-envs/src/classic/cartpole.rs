//! CartPole-v1 (Barto, Sutton and Anderson 1983) exactly as Gymnasium 1.2.2's
//! `CartPoleEnv`: Euler integration with `tau = 0.02`, termination when the
//! pole leaves ±12° or the cart leaves ±2.4 m, reward 1 on every step
//! including the terminating one. The 500-step limit of CartPole-v1 is the
//! registry's `TimeLimit`.
//!
//! Hidden parameters: `gravity`, `masscart`, `masspole`, `length` (half the
//! pole's length), `force_mag`, `tau`, and nsrl's own `velocity_noise_std`
//! (default 0: Gaussian noise of that standard deviation, drawn from the
//! environment's seeded RNG, is added to `x_dot` and `theta_dot` after each
//! step, for the "noisy transitions" experiments). Unlike Gymnasium, the
//! derived `total_mass` and `polemass_length` are recomputed whenever a
//! parameter changes.
//!
//! ```
//! use nsrl_envs::{classic::CartPole, Action, Env};
//! let mut env = CartPole::new(0);
//! env.reset(Some(42)).unwrap();
//! env.set_param("gravity", 20.0).unwrap();
//! let step = env.step(&Action::Discrete(1)).unwrap();
//! assert_eq!(step.reward, 1.0);
//! ```

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::{assign_state, finish_step, reseed};
use crate::env::{Action, Env, EnvError, HiddenParam, Info, Phase, Step};
use crate::params::{check_param, hidden_params, ParamSpec};
use crate::space::Space;

/// The hidden parameters of CartPole, in the order of [`CartPole::param_values`].
pub const PARAMS: [ParamSpec; 7] = [
    ParamSpec {
        name: "gravity",
        min: 0.0,
        max: 100.0,
        doc: "gravitational acceleration, m/s^2 (9.8)",
    },
    ParamSpec {
        name: "masscart",
        min: 0.01,
        max: 100.0,
        doc: "cart mass, kg (1.0)",
    },
    ParamSpec {
        name: "masspole",
        min: 0.001,
        max: 100.0,
        doc: "pole mass, kg (0.1)",
    },
    ParamSpec {
        name: "length",
        min: 0.01,
        max: 10.0,
        doc: "half the pole's length, m (0.5)",
    },
    ParamSpec {
        name: "force_mag",
        min: 0.0,
        max: 1000.0,
        doc: "push force, N (10.0)",
    },
    ParamSpec {
        name: "tau",
        min: 0.0001,
        max: 0.1,
        doc: "seconds per step (0.02)",
    },
    ParamSpec {
        name: "velocity_noise_std",
        min: 0.0,
        max: 10.0,
        doc: "std of Gaussian noise added to x_dot and theta_dot after each step (0)",
    },
];

/// Pole angle at which the episode terminates: 12° in radians, computed as
/// Gymnasium does (`12 * 2 * pi / 360`).
pub const THETA_THRESHOLD: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
/// Cart position at which the episode terminates, m.
pub const X_THRESHOLD: f64 = 2.4;

/// The CartPole environment (unwrapped: no time limit).
#[derive(Debug, Clone)]
pub struct CartPole {
    gravity: f64,
    masscart: f64,
    masspole: f64,
    length: f64,
    force_mag: f64,
    tau: f64,
    velocity_noise_std: f64,
    total_mass: f64,
    polemass_length: f64,
    state: [f64; 4],
    rng: ChaCha8Rng,
    phase: Phase,
    observation_space: Space,
    action_space: Space,
}

impl CartPole {
    /// A CartPole with Gymnasium's default constants; `seed` seeds the RNG
    /// used by a first `reset(None)`.
    pub fn new(seed: u64) -> Self {
        let high = [
            (X_THRESHOLD * 2.0) as f32,
            f32::INFINITY,
            (THETA_THRESHOLD * 2.0) as f32,
            f32::INFINITY,
        ];
        let mut env = CartPole {
            gravity: 9.8,
            masscart: 1.0,
            masspole: 0.1,
            length: 0.5,
            force_mag: 10.0,
            tau: 0.02,
            velocity_noise_std: 0.0,
            total_mass: 0.0,
            polemass_length: 0.0,
            state: [0.0; 4],
            rng: ChaCha8Rng::seed_from_u64(seed),
            phase: Phase::NotReset,
            observation_space: Space::box1(high.iter().map(|h| -h).collect(), high.to_vec()),
            action_space: Space::discrete(2),
        };
        env.recompute();
        env
    }

    /// Current values of the hidden parameters, in the order of [`PARAMS`].
    pub fn param_values(&self) -> [f64; 7] {
        [
            self.gravity,
            self.masscart,
            self.masspole,
            self.length,
            self.force_mag,
            self.tau,
            self.velocity_noise_std,
        ]
    }

    /// The physical state `(x, x_dot, theta, theta_dot)`.
    pub fn state(&self) -> [f64; 4] {
        self.state
    }

    /// Recomputes the derived quantities (Gymnasium computes them once, in
    /// `__init__`, and never again).
    fn recompute(&mut self) {
        self.total_mass = self.masspole + self.masscart;
        self.polemass_length = self.masspole * self.length;
    }

    fn obs(&self) -> Vec<f32> {
        self.state.iter().map(|&v| v as f32).collect()
    }
}

impl Env for CartPole {
    fn id(&self) -> &str {
        "cartpole"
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
            *v = self.rng.random_range(-0.05..0.05);
        }
        self.phase = Phase::Running;
        Ok((self.obs(), Info::default()))
    }

    #[inline]
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        self.phase.check_step()?;
        let force = match action {
            Action::Discrete(1) => self.force_mag,
            Action::Discrete(0) => -self.force_mag,
            other => return Err(EnvError::invalid_action(other, &self.action_space)),
        };
        let [mut x, mut x_dot, mut theta, mut theta_dot] = self.state;
        let costheta = theta.cos();
        let sintheta = theta.sin();
        // Same operation order as Gymnasium's `step`.
        let temp =
            (force + self.polemass_length * (theta_dot * theta_dot) * sintheta) / self.total_mass;
        let thetaacc = (self.gravity * sintheta - costheta * temp)
            / (self.length * (4.0 / 3.0 - self.masspole * (costheta * costheta) / self.total_mass));
        let xacc = temp - self.polemass_length * thetaacc * costheta / self.total_mass;
        x += self.tau * x_dot;
        x_dot += self.tau * xacc;
        theta += self.tau * theta_dot;
        theta_dot += self.tau * thetaacc;
        if self.velocity_noise_std > 0.0 {
            let n1: f64 = self.rng.sample(StandardNormal);
            let n2: f64 = self.rng.sample(StandardNormal);
            x_dot += self.velocity_noise_std * n1;
            theta_dot += self.velocity_noise_std * n2;
        }
        self.state = [x, x_dot, theta, theta_dot];
        let terminated = !(-X_THRESHOLD..=X_THRESHOLD).contains(&x)
            || !(-THETA_THRESHOLD..=THETA_THRESHOLD).contains(&theta);
        let obs = self.obs();
        finish_step("cartpole", &mut self.phase, obs, 1.0, terminated)
    }

    fn hidden_params(&self) -> Vec<HiddenParam> {
        hidden_params(&PARAMS, &self.param_values())
    }

    fn set_param(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        let i = check_param("cartpole", &PARAMS, name, value)?;
        match i {
            0 => self.gravity = value,
            1 => self.masscart = value,
            2 => self.masspole = value,
            3 => self.length = value,
            4 => self.force_mag = value,
            5 => self.tau = value,
            _ => self.velocity_noise_std = value,
        }
        self.recompute();
        Ok(())
    }

    /// `state = [x, x_dot, theta, theta_dot]`; starts an episode there (no
    /// `reset` needed first).
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        let names = "x, x_dot, theta, theta_dot";
        assign_state("cartpole", names, &mut self.state, &mut self.phase, state)?;
        Ok(self.obs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_quantities_follow_parameter_changes() {
        let mut env = CartPole::new(0);
        env.set_param("masspole", 10.0).unwrap();
        // Hand calculation: total_mass = 10 + 1, polemass_length = 10 * 0.5.
        assert_eq!(env.total_mass, 11.0);
        assert_eq!(env.polemass_length, 5.0);
        env.set_param("length", 1.0).unwrap();
        assert_eq!(env.polemass_length, 10.0);
    }

    #[test]
    fn one_step_by_hand() {
        // From the upright rest state, pushing right with force 10:
        // temp = 10 / 1.1, thetaacc = -cos(0) * temp / (0.5 * (4/3 - 0.1/1.1)),
        // xacc = temp - 0.05 * thetaacc / 1.1; x_dot' = 0.02 * xacc.
        let mut env = CartPole::new(0);
        env.set_state(&[0.0, 0.0, 0.0, 0.0]).unwrap();
        let s = env.step(&Action::Discrete(1)).unwrap();
        let temp = 10.0 / 1.1;
        let thetaacc = -temp / (0.5 * (4.0 / 3.0 - 0.1 / 1.1));
        let xacc = temp - 0.05 * thetaacc / 1.1;
        assert_eq!(env.state(), [0.0, 0.02 * xacc, 0.0, 0.02 * thetaacc]);
        assert_eq!(s.obs[1], (0.02 * xacc) as f32);
    }

    #[test]
    fn noise_is_seeded_and_off_by_default() {
        let run = |noise: f64, seed: u64| {
            let mut env = CartPole::new(0);
            env.set_param("velocity_noise_std", noise).unwrap();
            env.reset(Some(seed)).unwrap();
            env.step(&Action::Discrete(0)).unwrap().obs
        };
        assert_eq!(run(0.05, 3), run(0.05, 3));
        assert_ne!(run(0.05, 3), run(0.0, 3));
        // With noise 0 the step is the noiseless Euler step from the reset state.
        let mut a = CartPole::new(0);
        a.reset(Some(3)).unwrap();
        let s0 = a.state();
        let mut b = CartPole::new(0);
        b.set_state(&s0).unwrap();
        assert_eq!(
            a.step(&Action::Discrete(0)).unwrap().obs,
            b.step(&Action::Discrete(0)).unwrap().obs
        );
    }

    #[test]
    fn velocity_noise_has_the_configured_spread() {
        // From a fixed state, the noisy x_dot minus the noiseless one is
        // N(0, sigma^2): over n = 20000 steps the sample mean lies within
        // 4 sigma / sqrt(n) of 0 and the sample std within 3 % of sigma
        // (the std of a sample std is about sigma / sqrt(2n) = 0.5 % here).
        let sigma = 0.05;
        let start = [0.0, 0.1, 0.02, -0.1];
        let mut clean = CartPole::new(0);
        clean.set_state(&start).unwrap();
        let want = clean.step(&Action::Discrete(1)).unwrap().obs[1] as f64;
        let mut env = CartPole::new(7);
        env.set_param("velocity_noise_std", sigma).unwrap();
        let n = 20000;
        let d: Vec<f64> = (0..n)
            .map(|_| {
                env.set_state(&start).unwrap();
                env.step(&Action::Discrete(1)).unwrap();
                env.state()[1] - want
            })
            .collect();
        let mean = d.iter().sum::<f64>() / n as f64;
        let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        assert!(mean.abs() < 4.0 * sigma / (n as f64).sqrt(), "mean {mean}");
        assert!((sd / sigma - 1.0).abs() < 0.03, "sd {sd}");
    }
}
