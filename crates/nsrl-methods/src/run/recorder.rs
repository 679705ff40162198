//! The vector env a method steps: the experiment's env with a record of
//! every finished episode and of the env steps taken, so the runner's logs
//! and budget never depend on what a method says about itself.

use nsrl_envs::vector::{EpisodeEnd, VecStep, VectorEnv};
use nsrl_envs::{Action, EnvError, Space};

/// A finished episode with the run's env steps when it finished.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Finished {
    /// Its statistics.
    pub end: EpisodeEnd,
    /// Env steps of the run (all sub-environments) at its end.
    pub env_step: u64,
}

/// Wraps a vector env and records what happens in it.
pub struct Recorder<'a> {
    inner: &'a mut dyn VectorEnv,
    env_steps: u64,
    finished: Vec<Finished>,
}

impl<'a> Recorder<'a> {
    /// Starts recording `inner`.
    pub fn new(inner: &'a mut dyn VectorEnv) -> Self {
        Self {
            inner,
            env_steps: 0,
            finished: Vec::new(),
        }
    }

    /// Env steps so far (summed over sub-environments).
    pub fn env_steps(&self) -> u64 {
        self.env_steps
    }

    /// The episodes finished since the last call, in the order they ended
    /// (step by step, sub-environment by sub-environment).
    pub fn drain(&mut self) -> Vec<Finished> {
        std::mem::take(&mut self.finished)
    }
}

impl VectorEnv for Recorder<'_> {
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }
    fn single_observation_space(&self) -> &Space {
        self.inner.single_observation_space()
    }
    fn single_action_space(&self) -> &Space {
        self.inner.single_action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<Vec<f32>>, EnvError> {
        self.inner.reset(seed)
    }
    fn step(&mut self, actions: &[Action]) -> Result<VecStep, EnvError> {
        let s = self.inner.step(actions)?;
        self.env_steps += actions.len() as u64;
        for end in s.episode.iter().flatten() {
            self.finished.push(Finished {
                end: *end,
                env_step: self.env_steps,
            });
        }
        Ok(s)
    }
    fn stages(&self) -> Vec<usize> {
        self.inner.stages()
    }
}
