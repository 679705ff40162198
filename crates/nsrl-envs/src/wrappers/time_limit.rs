//! [`TimeLimit`]: truncates an episode after `max_episode_steps` steps, as
//! Gymnasium's `TimeLimit` wrapper does (`truncated` is set on the step that
//! reaches the limit, even if that step also terminates).
//!
//! ```
//! use nsrl_envs::{classic::CartPole, wrappers::TimeLimit, Action, Env};
//! let mut env = TimeLimit::new(CartPole::new(0), 3);
//! env.reset(Some(0)).unwrap();
//! env.step(&Action::Discrete(0)).unwrap();
//! env.step(&Action::Discrete(1)).unwrap();
//! assert!(env.step(&Action::Discrete(0)).unwrap().truncated);
//! assert!(env.step(&Action::Discrete(0)).is_err()); // needs a reset now
//! ```

use crate::env::{forward_env, Action, Env, EnvError, Info, Phase, Step};

/// Truncates episodes after a fixed number of steps.
#[derive(Debug, Clone)]
pub struct TimeLimit<E> {
    inner: E,
    max_episode_steps: u64,
    elapsed: u64,
    phase: Phase,
}

impl<E: Env> TimeLimit<E> {
    /// Wraps `inner` with a limit of `max_episode_steps` steps per episode
    /// (at least 1; 0 is raised to 1).
    pub fn new(inner: E, max_episode_steps: u64) -> Self {
        TimeLimit {
            inner,
            max_episode_steps: max_episode_steps.max(1),
            elapsed: 0,
            phase: Phase::NotReset,
        }
    }
    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.inner
    }
    /// The wrapped environment, mutably.
    pub fn inner_mut(&mut self) -> &mut E {
        &mut self.inner
    }
    /// Steps taken in the current episode.
    pub fn elapsed_steps(&self) -> u64 {
        self.elapsed
    }
}

impl<E: Env> Env for TimeLimit<E> {
    forward_env!(inner => id, observation_space, action_space, hidden_params, set_param,
        stage, change_points, episodes_started, share_schedule_counter);
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
        let r = self.inner.reset(seed)?;
        self.elapsed = 0;
        self.phase = Phase::Running;
        Ok(r)
    }
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        self.phase.check_step()?;
        let mut s = self.inner.step(action)?;
        self.elapsed += 1;
        if self.elapsed >= self.max_episode_steps {
            s.truncated = true;
        }
        if s.terminated || s.truncated {
            self.phase = Phase::Done;
        }
        Ok(s)
    }
    /// Sets the state and starts a fresh episode count there.
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        let obs = self.inner.set_state(state)?;
        self.elapsed = 0;
        self.phase = Phase::Running;
        Ok(obs)
    }
    fn max_episode_steps(&self) -> Option<u64> {
        Some(match self.inner.max_episode_steps() {
            Some(m) => m.min(self.max_episode_steps),
            None => self.max_episode_steps,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classic::CartPole;

    #[test]
    fn limit_and_termination_on_the_same_step_set_both_flags() {
        // Gymnasium's TimeLimit sets truncated when the limit is reached even
        // if that step also terminates. From x = 2.39 moving right at 1 m/s,
        // x passes 2.4 on the first step (2.39 + 0.02 * 1.0 = 2.41).
        let mut env = TimeLimit::new(CartPole::new(0), 1);
        assert!(matches!(
            env.step(&Action::Discrete(1)),
            Err(EnvError::NotReset)
        ));
        env.reset(Some(0)).unwrap();
        env.set_state(&[2.39, 1.0, 0.0, 0.0]).unwrap();
        let s = env.step(&Action::Discrete(1)).unwrap();
        assert!(s.terminated && s.truncated);
        assert!(matches!(
            env.step(&Action::Discrete(1)),
            Err(EnvError::NeedsReset)
        ));
        assert_eq!(env.max_episode_steps(), Some(1));
    }
}
