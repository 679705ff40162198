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

use crate::env::{forward_env, Action, Env, EnvError, Info, Step};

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
    forward_env!(inner => id, observation_space, action_space, hidden_params, set_param,
        stage, change_points, episodes_started, max_episode_steps, share_schedule_counter);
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
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        let obs = self.inner.set_state(state)?;
        self.ret = 0.0;
        self.len = 0;
        Ok(obs)
    }
}
