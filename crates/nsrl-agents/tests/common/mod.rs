//! Shared test helpers: a learner on a registered env, and toy environments
//! with known rewards for the GAE, gradient and pixel tests.
#![allow(dead_code)]

use nsrl_agents::rollout::Rollout;
use nsrl_agents::{Ppo, PpoConfig};
use nsrl_envs::{Action, Env, EnvError, Info, Space, Step, SyncVectorEnv, VectorEnv};

/// A PPO learner for `cfg` on `cfg.n_envs` copies of the registered env
/// `env`; the envs and the learner are both seeded with `seed`.
pub fn ppo_on(env: &str, cfg: PpoConfig, seed: u64) -> (Ppo, SyncVectorEnv) {
    let envs = SyncVectorEnv::make(env, cfg.n_envs, seed).unwrap();
    let (o, a) = (
        envs.single_observation_space().clone(),
        envs.single_action_space().clone(),
    );
    (Ppo::new(cfg, &o, &a, seed).unwrap(), envs)
}

/// A fresh CartPole learner (seed 3, one thread) and its first rollout.
pub fn cartpole_rollout(cfg: PpoConfig) -> (Ppo, Rollout) {
    nsrl_agents::single_threaded();
    let (mut ppo, mut envs) = ppo_on("cartpole", cfg, 3);
    let r = ppo.collect(&mut envs).unwrap();
    (ppo, r)
}

/// Observation `[t / 10]`, reward `t + 1` at step `t` of an episode; the
/// episode ends after `len` steps, by termination or by truncation.
pub struct CountEnv {
    pub len: u64,
    pub truncate: bool,
    t: u64,
    obs_space: Space,
    act_space: Space,
}

impl CountEnv {
    pub fn new(len: u64, truncate: bool, act_space: Space) -> Self {
        CountEnv {
            len,
            truncate,
            t: 0,
            obs_space: Space::box1(vec![-10.0], vec![10.0]),
            act_space,
        }
    }
}

impl Env for CountEnv {
    fn id(&self) -> &str {
        "count"
    }
    fn observation_space(&self) -> &Space {
        &self.obs_space
    }
    fn action_space(&self) -> &Space {
        &self.act_space
    }
    fn reset(&mut self, _seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
        self.t = 0;
        Ok((vec![0.0], Info::default()))
    }
    fn step(&mut self, _a: &Action) -> Result<Step, EnvError> {
        let reward = (self.t + 1) as f64;
        self.t += 1;
        let end = self.t >= self.len;
        Ok(Step {
            obs: vec![self.t as f32 / 10.0],
            reward,
            terminated: end && !self.truncate,
            truncated: end && self.truncate,
            info: Info::default(),
        })
    }
}

/// A `size × size × 1` image whose left or right half (drawn at random each
/// step) is bright (1.0; the other half 0.0) with one extra bright pixel at
/// a random place; action 0 (left) or 1 (right) earns 1 when it names the
/// bright half, 0 otherwise. Episodes last 10 steps, so a
/// random policy averages 5 and a perfect one 10.
pub struct SideEnv {
    size: usize,
    side: usize,
    t: u64,
    rng: rand_chacha::ChaCha8Rng,
    obs_space: Space,
    act_space: Space,
}

impl SideEnv {
    pub fn new(size: usize, seed: u64) -> Self {
        use rand::SeedableRng;
        SideEnv {
            size,
            side: 0,
            t: 0,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed),
            obs_space: Space::box_uniform(0.0, 1.0, vec![size, size, 1]),
            act_space: Space::discrete(2),
        }
    }

    fn draw(&mut self) -> Vec<f32> {
        use rand::Rng;
        self.side = self.rng.random_range(0..2);
        let half = self.size / 2;
        let row = self.rng.random_range(0..self.size);
        let mut img = vec![0f32; self.size * self.size];
        for r in 0..self.size {
            for c in self.side * half..(self.side + 1) * half {
                img[r * self.size + c] = 1.0;
            }
        }
        img[row * self.size + self.rng.random_range(0..self.size)] = 1.0;
        img
    }
}

impl Env for SideEnv {
    fn id(&self) -> &str {
        "side"
    }
    fn observation_space(&self) -> &Space {
        &self.obs_space
    }
    fn action_space(&self) -> &Space {
        &self.act_space
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
        use rand::SeedableRng;
        if let Some(s) = seed {
            self.rng = rand_chacha::ChaCha8Rng::seed_from_u64(s);
        }
        self.t = 0;
        Ok((self.draw(), Info::default()))
    }
    fn step(&mut self, a: &Action) -> Result<Step, EnvError> {
        let reward = match a {
            Action::Discrete(i) if *i as usize == self.side => 1.0,
            _ => 0.0,
        };
        self.t += 1;
        Ok(Step {
            obs: self.draw(),
            reward,
            terminated: false,
            truncated: self.t >= 10,
            info: Info::default(),
        })
    }
}
