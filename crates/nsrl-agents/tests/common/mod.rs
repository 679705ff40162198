//! A toy environment with known rewards for the GAE and gradient tests.
#![allow(dead_code)]

use nsrl_envs::{Action, Env, EnvError, Info, Space, Step};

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
