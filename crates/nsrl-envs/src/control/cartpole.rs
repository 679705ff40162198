//! [`DmcCartpole`]: dm_control's `cartpole-balance` and `cartpole-swingup`
//! as native nsrl environments, observed through the native renderer
//! (`H × W × 3` RGB in `[0, 1]`, 64 × 64 by default) or, for tests and
//! state-based learners, through dm_control's 5-d state observation.
//!
//! * Physics: [`super::physics`] (MuJoCo's RK4 step of the XML's model,
//!   one physics step of 0.01 s per environment step: dm_control's
//!   `n_sub_steps = 1`; the learner applies any action repeat).
//! * Reward: [`super::reward`] (the smooth reward of both tasks), computed
//!   after the step from the new state and the applied control.
//! * Initial states, as `Balance.initialize_episode`: **balance** draws
//!   `x ~ U(−0.1, 0.1)`, `θ ~ U(−0.034, 0.034)`; **swingup** draws
//!   `x = 0.01·N(0, 1)`, `θ = π + 0.01·N(0, 1)` (pole down); both then draw
//!   `(ẋ, θ̇) = 0.01·N(0, 1)` each. The draws come from the environment's
//!   seeded `ChaCha8Rng` (not NumPy's stream): the same seed gives the same
//!   episode bit for bit.
//! * The environment never terminates; dm_control's 10 s limit (1000 steps)
//!   is the registry's `TimeLimit` (truncation, as dm_control's
//!   `discount = 1` at the time limit).
//! * Actions: `Box [−1, 1]^1` (the motor's control).
//! * State observation: `(x, cos θ, sin θ, ẋ, θ̇)`, dm_control's `position`
//!   followed by `velocity`.
//!
//! Hidden parameters ([`PARAMS`]): the colours `skybox_r/g/b` and
//! `self_r/g/b` (dm_control's `self` material of cart and pole) in
//! `[0, 255]`, and the physical `pole_mass`, `pole_length`, `cart_mass` and
//! `gravity` (derived inertias are recomputed when they change).
//!
//! ```
//! use nsrl_envs::control::{DmcCartpole, ObsKind, Task};
//! use nsrl_envs::{Action, Env};
//! let mut env = DmcCartpole::new(Task::Swingup, ObsKind::pixels(32, 32).unwrap(), 0);
//! let (obs, _) = env.reset(Some(1)).unwrap();
//! assert_eq!(obs.len(), 32 * 32 * 3);
//! env.set_param("skybox_r", 26.0).unwrap();
//! let step = env.step(&Action::Continuous(vec![0.5])).unwrap();
//! assert!(step.reward >= 0.0 && step.reward <= 1.0);
//! ```

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::physics::{CartpoleModel, Physics};
use super::render::{Pose, Renderer, SceneColors};
use super::reward::smooth_reward;
use crate::classic::{assign_state, continuous_action, finish_step, reseed};
use crate::env::{Action, Env, EnvError, HiddenParam, Info, Phase, Step};
use crate::params::{check_param, hidden_params, ParamSpec};
use crate::space::Space;

/// dm_control's default episode length: 10 s of 0.01 s steps.
pub const EPISODE_STEPS: u64 = 1000;

/// The hidden parameters, in the order of [`DmcCartpole::param_values`].
pub const PARAMS: [ParamSpec; 10] = [
    ParamSpec {
        name: "skybox_r",
        min: 0.0,
        max: 255.0,
        doc: "skybox (background) red, 0-255 (102)",
    },
    ParamSpec {
        name: "skybox_g",
        min: 0.0,
        max: 255.0,
        doc: "skybox (background) green, 0-255 (153)",
    },
    ParamSpec {
        name: "skybox_b",
        min: 0.0,
        max: 255.0,
        doc: "skybox (background) blue, 0-255 (204)",
    },
    ParamSpec {
        name: "self_r",
        min: 0.0,
        max: 255.0,
        doc: "cart and pole ('self' material) red, 0-255 (178.5 = 0.7 * 255)",
    },
    ParamSpec {
        name: "self_g",
        min: 0.0,
        max: 255.0,
        doc: "cart and pole ('self' material) green, 0-255 (127.5 = 0.5 * 255)",
    },
    ParamSpec {
        name: "self_b",
        min: 0.0,
        max: 255.0,
        doc: "cart and pole ('self' material) blue, 0-255 (76.5 = 0.3 * 255)",
    },
    ParamSpec {
        name: "pole_mass",
        min: 0.001,
        max: 10.0,
        doc: "pole mass, kg (0.1)",
    },
    ParamSpec {
        name: "pole_length",
        min: 0.1,
        max: 3.0,
        doc: "pole length (capsule segment), m (1.0)",
    },
    ParamSpec {
        name: "cart_mass",
        min: 0.01,
        max: 100.0,
        doc: "cart mass, kg (1.0)",
    },
    ParamSpec {
        name: "gravity",
        min: 0.0,
        max: 100.0,
        doc: "gravitational acceleration, m/s^2 (9.81)",
    },
];

/// Which dm_control task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    /// `cartpole-balance`: start near upright, keep the pole up.
    Balance,
    /// `cartpole-swingup`: start hanging down, swing up and balance.
    Swingup,
}

impl Task {
    /// `balance` or `swingup`.
    pub fn name(self) -> &'static str {
        match self {
            Task::Balance => "balance",
            Task::Swingup => "swingup",
        }
    }
}

/// What the agent observes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObsKind {
    /// RGB frames of the `fixed` camera from [`Renderer`].
    Pixels(Renderer),
    /// dm_control's state: `(x, cos θ, sin θ, ẋ, θ̇)`.
    State,
}

impl ObsKind {
    /// RGB frames of `height × width` (each side in 16..=512).
    pub fn pixels(height: usize, width: usize) -> Result<Self, EnvError> {
        Renderer::new(height, width)
            .map(ObsKind::Pixels)
            .ok_or_else(|| {
                EnvError::Config(format!(
                    "dmc-cartpole: image size {height}x{width}; each side must be in {}..={}",
                    Renderer::MIN_SIZE,
                    Renderer::MAX_SIZE
                ))
            })
    }
}

/// dm_control's cartpole (unwrapped: no time limit; see the module docs).
#[derive(Debug, Clone)]
pub struct DmcCartpole {
    id: String,
    task: Task,
    obs_kind: ObsKind,
    physics: Physics,
    colors: SceneColors,
    rng: ChaCha8Rng,
    phase: Phase,
    observation_space: Space,
    action_space: Space,
}

impl DmcCartpole {
    /// The `task` observed through `obs`; `seed` seeds the RNG used by a
    /// first `reset(None)`. The id is `dmc-cartpole-<task>`.
    pub fn new(task: Task, obs: ObsKind, seed: u64) -> Self {
        let observation_space = match obs {
            ObsKind::Pixels(r) => Space::box_uniform(0.0, 1.0, vec![r.height(), r.width(), 3]),
            ObsKind::State => Space::box1(vec![f32::NEG_INFINITY; 5], vec![f32::INFINITY; 5]),
        };
        DmcCartpole {
            id: format!("dmc-cartpole-{}", task.name()),
            task,
            obs_kind: obs,
            physics: Physics::default(),
            colors: SceneColors::default(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            phase: Phase::NotReset,
            observation_space,
            action_space: Space::box1(vec![-1.0], vec![1.0]),
        }
    }

    /// The same environment reporting `id` (the registry's name for it).
    pub fn with_id(mut self, id: &str) -> Self {
        self.id = id.to_string();
        self
    }

    /// The task.
    pub fn task(&self) -> Task {
        self.task
    }

    /// The simulated physics (state and model).
    pub fn physics(&self) -> &Physics {
        &self.physics
    }

    /// The scene colours currently drawn.
    pub fn colors(&self) -> &SceneColors {
        &self.colors
    }

    /// Current values of the hidden parameters, in the order of [`PARAMS`].
    pub fn param_values(&self) -> [f64; 10] {
        let (s, b, m) = (self.colors.skybox, self.colors.body, self.physics.model());
        [
            s[0],
            s[1],
            s[2],
            b[0],
            b[1],
            b[2],
            m.pole_mass,
            m.pole_length,
            m.cart_mass,
            m.gravity,
        ]
    }

    /// The frame of the current state in the current colours (whatever
    /// the observation kind; `renderer` gives the size).
    pub fn render(&self, renderer: &Renderer) -> Vec<f32> {
        renderer.render(&self.pose(), &self.colors)
    }

    fn pose(&self) -> Pose {
        Pose {
            x: self.physics.qpos[0],
            theta: self.physics.qpos[1],
            pole_length: self.physics.model().pole_length,
        }
    }

    fn obs(&self) -> Vec<f32> {
        match &self.obs_kind {
            ObsKind::Pixels(r) => self.render(r),
            ObsKind::State => {
                let [x, c, s] = self.physics.bounded_position();
                let [xd, td] = self.physics.qvel;
                [x, c, s, xd, td].iter().map(|&v| v as f32).collect()
            }
        }
    }
}

impl Env for DmcCartpole {
    fn id(&self) -> &str {
        &self.id
    }
    fn observation_space(&self) -> &Space {
        &self.observation_space
    }
    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
        reseed(&mut self.rng, seed);
        let normal = |rng: &mut ChaCha8Rng| -> f64 { rng.sample(StandardNormal) };
        let qpos = match self.task {
            Task::Balance => {
                let x = self.rng.random_range(-0.1..0.1);
                [x, self.rng.random_range(-0.034..0.034)]
            }
            Task::Swingup => {
                let x = 0.01 * normal(&mut self.rng);
                [x, std::f64::consts::PI + 0.01 * normal(&mut self.rng)]
            }
        };
        let v0 = 0.01 * normal(&mut self.rng);
        let v1 = 0.01 * normal(&mut self.rng);
        self.physics.qpos = qpos;
        self.physics.qvel = [v0, v1];
        self.phase = Phase::Running;
        Ok((self.obs(), Info::default()))
    }

    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        self.phase.check_step()?;
        let u = continuous_action(&self.action_space, action)? as f64;
        self.physics.step(u);
        let [x, cos_theta, _] = self.physics.bounded_position();
        let reward = smooth_reward(x, cos_theta, self.physics.qvel[1], u);
        let obs = self.obs();
        finish_step(&self.id, &mut self.phase, obs, reward, false)
    }

    fn hidden_params(&self) -> Vec<HiddenParam> {
        hidden_params(&PARAMS, &self.param_values())
    }

    fn set_param(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        let i = check_param(&self.id, &PARAMS, name, value)?;
        let mut model: CartpoleModel = *self.physics.model();
        match i {
            0..=2 => self.colors.skybox[i] = value,
            3..=5 => self.colors.body[i - 3] = value,
            6 => model.pole_mass = value,
            7 => model.pole_length = value,
            8 => model.cart_mass = value,
            _ => model.gravity = value,
        }
        if i >= 6 {
            self.physics.set_model(model);
        }
        Ok(())
    }

    /// `state = [x, θ, ẋ, θ̇]` (dm_control's `qpos` then `qvel`); starts an
    /// episode there (no `reset` needed first).
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        let mut s = [0.0; 4];
        assign_state(
            &self.id,
            "x, theta, x_dot, theta_dot",
            &mut s,
            &mut self.phase,
            state,
        )?;
        self.physics.qpos = [s[0], s[1]];
        self.physics.qvel = [s[2], s[3]];
        Ok(self.obs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_states_follow_the_task() {
        let mut b = DmcCartpole::new(Task::Balance, ObsKind::State, 0);
        let mut s = DmcCartpole::new(Task::Swingup, ObsKind::State, 0);
        for seed in 0..200 {
            b.reset(Some(seed)).unwrap();
            let [x, th] = b.physics().qpos;
            assert!(x.abs() < 0.1 && th.abs() < 0.034, "{x} {th}");
            s.reset(Some(seed)).unwrap();
            let [x, th] = s.physics().qpos;
            assert!(x.abs() < 0.06 && (th - std::f64::consts::PI).abs() < 0.06);
            assert!(s.physics().qvel.iter().all(|v| v.abs() < 0.06));
        }
    }

    #[test]
    fn initial_state_spreads_match_dm_control() {
        // Over n = 4000 resets: swingup's θ − π and both velocities have
        // std 0.01 (within 5 %: the std of a sample std is 1.1 % here);
        // balance's x is U(−0.1, 0.1), std 0.1/√3, and θ reaches near ±0.034.
        let n = 4000;
        let sd = |v: &[f64]| {
            let m = v.iter().sum::<f64>() / v.len() as f64;
            (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
        };
        let mut s = DmcCartpole::new(Task::Swingup, ObsKind::State, 5);
        let mut b = DmcCartpole::new(Task::Balance, ObsKind::State, 5);
        let (mut th, mut vx, mut bx, mut bth) = (vec![], vec![], vec![], vec![]);
        for _ in 0..n {
            s.reset(None).unwrap();
            th.push(s.physics().qpos[1] - std::f64::consts::PI);
            vx.push(s.physics().qvel[0]);
            b.reset(None).unwrap();
            bx.push(b.physics().qpos[0]);
            bth.push(b.physics().qpos[1]);
        }
        assert!((sd(&th) / 0.01 - 1.0).abs() < 0.05, "{}", sd(&th));
        assert!((sd(&vx) / 0.01 - 1.0).abs() < 0.05, "{}", sd(&vx));
        assert!((sd(&bx) / (0.1 / 3f64.sqrt()) - 1.0).abs() < 0.05);
        assert!(bth.iter().fold(0f64, |m, v| m.max(v.abs())) > 0.033);
    }

    #[test]
    fn physical_params_reach_the_model() {
        let mut e = DmcCartpole::new(Task::Balance, ObsKind::State, 0);
        e.set_param("pole_mass", 0.5).unwrap();
        e.set_param("pole_length", 2.0).unwrap();
        let d = e.physics().derived();
        assert_eq!(d.b, 0.5 * 1.0);
        assert_eq!(d.m11, 1.5);
        assert_eq!(e.param_values()[6..8], [0.5, 2.0]);
    }
}
