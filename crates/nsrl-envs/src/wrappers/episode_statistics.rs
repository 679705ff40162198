//! [`EpisodeStatistics`]: records the return and length of each episode and
//! reports them in `info.episode` on the step that ends it (Gymnasium's
//! `RecordEpisodeStatistics`). The vector env keeps the same statistics
//! itself, so wrap single environments only.
//!
//! ```
//! use nsrl_envs::{classic::CartPole, wrappers::{EpisodeStatistics, TimeLimit}, Action, Env};
//! let mut env = EpisodeStatistics::new(TimeLimit::new(CartPole::new(0), 2));
//! env.reset(Some(0)).unwrap();
//! assert_eq!(env.step(&Action::Discrete(0)).unwrap().info.episode, None);
//! assert_eq!(env.step(&Action::Discrete(0)).unwrap().info.episode, Some((2.0, 2)));
//! ```

use crate::env::{Action, Env, EnvError, HiddenParam, Info, Step};
use crate::schedule::{Schedule, SharedCounter};
use crate::space::Space;

/// Adds the finished episode's `(return, length)` to `info.episode`.
#[derive(Debug, Clone)]
pub struct EpisodeStatistics<E> {
    inner: E,
    ret: f64,
    len: u64,
    last: Option<(f64, u64)>,
}

impl<E: Env> EpisodeStatistics<E> {
    /// Wraps `inner`.
    pub fn new(inner: E) -> Self {
        EpisodeStatistics {
            inner,
            ret: 0.0,
            len: 0,
            last: None,
        }
    }
    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.inner
    }
    /// `(return, length)` of the last finished episode.
    pub fn last_episode(&self) -> Option<(f64, u64)> {
        self.last
    }
}

impl<E: Env> Env for EpisodeStatistics<E> {
    fn id(&self) -> &str {
        self.inner.id()
    }
    fn observation_space(&self) -> &Space {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &Space {
        self.inner.action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
        let r = self.inner.reset(seed)?;
        self.ret = 0.0;
        self.len = 0;
        Ok(r)
    }
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        let mut s = self.inner.step(action)?;
        self.ret += s.reward;
        self.len += 1;
        if s.terminated || s.truncated {
            s.info.episode = Some((self.ret, self.len));
            self.last = s.info.episode;
        }
        Ok(s)
    }
    fn hidden_params(&self) -> Vec<HiddenParam> {
        self.inner.hidden_params()
    }
    fn set_param(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        self.inner.set_param(name, value)
    }
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        let obs = self.inner.set_state(state)?;
        self.ret = 0.0;
        self.len = 0;
        Ok(obs)
    }
    fn stage(&self) -> usize {
        self.inner.stage()
    }
    fn schedule(&self) -> Option<&Schedule> {
        self.inner.schedule()
    }
    fn change_points(&self) -> Vec<u64> {
        self.inner.change_points()
    }
    fn episodes_started(&self) -> Option<u64> {
        self.inner.episodes_started()
    }
    fn share_schedule_counter(&mut self, counter: &SharedCounter) -> bool {
        self.inner.share_schedule_counter(counter)
    }
    fn max_episode_steps(&self) -> Option<u64> {
        self.inner.max_episode_steps()
    }
}
