//! Vectorized environments: [`VectorEnv`] (object-safe, so worker-backed
//! environments can implement it too) and [`SyncVectorEnv`], which steps
//! `n` environments one after the other in this thread.
//!
//! # Autoreset: same-step, as Stable-Baselines3's `VecEnv`
//!
//! When sub-environment `i`'s episode ends on a step (terminated or
//! truncated), the vector env resets it immediately (`reset(None)`, which
//! continues its RNG stream) and that same [`VecStep`] carries:
//!
//! * `obs[i]`: the **first observation of the next episode**;
//! * `final_obs[i] = Some(last observation of the finished episode)` (use it
//!   to bootstrap a truncated episode's value);
//! * `reward[i]`, `terminated[i]`, `truncated[i]`: those of the finished step;
//! * `episode[i] = Some(EpisodeEnd { ret, length, stage })`: the finished
//!   episode's return, length and hidden stage (ground truth, for logs).
//!
//! On other steps `final_obs[i]` and `episode[i]` are `None`. The caller
//! never calls `reset` on a sub-environment itself. `reset(Some(seed))`
//! seeds sub-environment `i` with `seed + i`.
//!
//! Each sub-environment of a scheduled id keeps its own schedule counter by
//! default: with `n` copies of `cartpole-ns`, copy `i` changes at *its own*
//! episodes 500 and 1000 (about `500·n` episodes in all).
//! [`SyncVectorEnv::share_schedule`] makes them count together instead (the
//! change comes at the 500th episode started by any copy; each copy switches
//! at its next reset).
//!
//! [`SyncVectorEnv::make`] and [`SyncVectorEnv::make_with`] (copies of a
//! registry id) are defined in [`crate::registry`], which sits above this
//! module.
//!
//! ```
//! use nsrl_envs::{vector::{SyncVectorEnv, VectorEnv}, Action};
//! let mut v = SyncVectorEnv::make("cartpole", 2, 0).unwrap();
//! let obs = v.reset(Some(7)).unwrap();
//! assert_eq!(obs.len(), 2);
//! let mut finished = 0;
//! for _ in 0..200 {
//!     let s = v.step(&[Action::Discrete(0), Action::Discrete(1)]).unwrap();
//!     finished += s.episode.iter().flatten().count();
//! }
//! assert!(finished > 0); // always pushing one way ends episodes quickly
//! ```

use crate::counter::SharedCounter;
use crate::env::{Action, Env, EnvError, Info};
use crate::space::Space;

/// A finished episode, reported on the step that ends it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeEnd {
    /// Undiscounted return.
    pub ret: f64,
    /// Number of steps.
    pub length: u64,
    /// Hidden stage the episode ran under (at its last step).
    pub stage: usize,
}

/// The result of one [`VectorEnv::step`]; entry `i` belongs to
/// sub-environment `i`. See the module docs for the autoreset rule.
#[derive(Debug, Clone, PartialEq)]
pub struct VecStep {
    /// Next observations (the next episode's first one where an episode ended).
    pub obs: Vec<Vec<f32>>,
    /// Rewards.
    pub reward: Vec<f64>,
    /// Terminal states of the MDP.
    pub terminated: Vec<bool>,
    /// Time-limit truncations.
    pub truncated: Vec<bool>,
    /// The true last observation, where an episode ended on this step.
    pub final_obs: Vec<Option<Vec<f32>>>,
    /// The finished episode's statistics, where an episode ended.
    pub episode: Vec<Option<EpisodeEnd>>,
    /// The info of each step (of the finished step, where an episode ended).
    pub info: Vec<Info>,
}

/// A batch of environments stepped together, with same-step autoreset.
pub trait VectorEnv: Send {
    /// Number of sub-environments.
    fn num_envs(&self) -> usize;
    /// The observation space of one sub-environment.
    fn single_observation_space(&self) -> &Space;
    /// The action space of one sub-environment.
    fn single_action_space(&self) -> &Space;
    /// Resets every sub-environment (`Some(seed)`: sub-environment `i` gets
    /// `seed + i`) and returns their first observations.
    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<Vec<f32>>, EnvError>;
    /// Steps every sub-environment with its action (`actions.len() ==
    /// num_envs()`), autoresetting those whose episode ends.
    fn step(&mut self, actions: &[Action]) -> Result<VecStep, EnvError>;
    /// The hidden stage in force in each sub-environment (ground truth).
    fn stages(&self) -> Vec<usize>;
}

/// Steps its environments sequentially in the calling thread.
pub struct SyncVectorEnv {
    envs: Vec<Box<dyn Env>>,
    returns: Vec<f64>,
    lengths: Vec<u64>,
    started: bool,
}

impl SyncVectorEnv {
    /// Wraps `envs` (at least one; all with the same spaces).
    pub fn new(envs: Vec<Box<dyn Env>>) -> Result<Self, EnvError> {
        let first = envs.first().ok_or_else(|| {
            EnvError::Config("a vector env needs at least one environment".into())
        })?;
        for e in &envs[1..] {
            if e.observation_space() != first.observation_space()
                || e.action_space() != first.action_space()
            {
                return Err(EnvError::Config(format!(
                    "vector env: '{}' and '{}' have different spaces",
                    first.id(),
                    e.id()
                )));
            }
        }
        let n = envs.len();
        Ok(SyncVectorEnv {
            envs,
            returns: vec![0.0; n],
            lengths: vec![0; n],
            started: false,
        })
    }

    /// The sub-environments (for ground truth and hidden parameters).
    pub fn envs(&self) -> &[Box<dyn Env>] {
        &self.envs
    }

    /// Makes every sub-environment's schedule count on one shared counter,
    /// so change points count the episodes (or steps) of all of them
    /// together (see [`SharedCounter`]). Call it before the first `reset`;
    /// every sub-environment must have a schedule (otherwise nothing is
    /// changed).
    pub fn share_schedule(&mut self) -> Result<SharedCounter, EnvError> {
        if self.started {
            return Err(EnvError::Config(
                "share_schedule must be called before the vector env's first reset".into(),
            ));
        }
        let no_schedule = |i: usize, e: &dyn Env| {
            EnvError::Config(format!(
                "sub-environment {i} ('{}') has no schedule to share",
                e.id()
            ))
        };
        if let Some(i) = self.envs.iter().position(|e| !has_schedule(e.as_ref())) {
            return Err(no_schedule(i, self.envs[i].as_ref()));
        }
        let counter = SharedCounter::new();
        for (i, e) in self.envs.iter_mut().enumerate() {
            if !e.share_schedule_counter(&counter) {
                return Err(no_schedule(i, e.as_ref()));
            }
        }
        Ok(counter)
    }

    /// [`share_schedule`](Self::share_schedule) when the sub-environments
    /// have a schedule (returns `None` and changes nothing when they have
    /// none). Experiments and `nsrl train` call this, so that a change point
    /// at episode 500 means the 500th episode of the whole vector env, with
    /// any number of sub-environments, as it does with one.
    pub fn share_schedule_if_scheduled(&mut self) -> Result<Option<SharedCounter>, EnvError> {
        if !self.envs.iter().any(|e| has_schedule(e.as_ref())) {
            return Ok(None);
        }
        self.share_schedule().map(Some)
    }
}

/// Whether `env` has a schedule (its schedule counts the episodes started).
fn has_schedule(env: &dyn Env) -> bool {
    env.episodes_started().is_some()
}

impl VectorEnv for SyncVectorEnv {
    fn num_envs(&self) -> usize {
        self.envs.len()
    }
    fn single_observation_space(&self) -> &Space {
        self.envs[0].observation_space()
    }
    fn single_action_space(&self) -> &Space {
        self.envs[0].action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<Vec<f32>>, EnvError> {
        let mut out = Vec::with_capacity(self.envs.len());
        for (i, e) in self.envs.iter_mut().enumerate() {
            out.push(e.reset(seed.map(|s| s.wrapping_add(i as u64)))?.0);
        }
        self.returns.iter_mut().for_each(|r| *r = 0.0);
        self.lengths.iter_mut().for_each(|l| *l = 0);
        self.started = true;
        Ok(out)
    }
    fn step(&mut self, actions: &[Action]) -> Result<VecStep, EnvError> {
        if !self.started {
            return Err(EnvError::NotReset);
        }
        let n = self.envs.len();
        if actions.len() != n {
            return Err(EnvError::Config(format!(
                "vector env step needs {n} actions, got {}",
                actions.len()
            )));
        }
        let mut out = VecStep {
            obs: Vec::with_capacity(n),
            reward: Vec::with_capacity(n),
            terminated: Vec::with_capacity(n),
            truncated: Vec::with_capacity(n),
            final_obs: Vec::with_capacity(n),
            episode: Vec::with_capacity(n),
            info: Vec::with_capacity(n),
        };
        for (i, (e, a)) in self.envs.iter_mut().zip(actions).enumerate() {
            let s = e.step(a)?;
            self.returns[i] += s.reward;
            self.lengths[i] += 1;
            out.reward.push(s.reward);
            out.terminated.push(s.terminated);
            out.truncated.push(s.truncated);
            if s.terminated || s.truncated {
                out.episode.push(Some(EpisodeEnd {
                    ret: self.returns[i],
                    length: self.lengths[i],
                    stage: s.info.stage,
                }));
                self.returns[i] = 0.0;
                self.lengths[i] = 0;
                out.final_obs.push(Some(s.obs));
                out.obs.push(e.reset(None)?.0);
            } else {
                out.episode.push(None);
                out.final_obs.push(None);
                out.obs.push(s.obs);
            }
            out.info.push(s.info);
        }
        Ok(out)
    }
    fn stages(&self) -> Vec<usize> {
        self.envs.iter().map(|e| e.stage()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn autoreset_reports_final_obs_and_next_first_obs() {
        // One sub-env with a 3-step limit: step 3 truncates and autoresets.
        let ov = crate::registry::EnvOverrides {
            max_episode_steps: Some(3),
            ..Default::default()
        };
        let env = crate::registry::make_with("cartpole", 0, &ov).unwrap();
        let mut v = SyncVectorEnv::new(vec![env]).unwrap();
        v.reset(Some(5)).unwrap();
        let a = [Action::Discrete(0)];
        v.step(&a).unwrap();
        v.step(&a).unwrap();
        let s = v.step(&a).unwrap();
        assert!(s.truncated[0] && !s.terminated[0]);
        assert_eq!(
            s.episode[0],
            Some(EpisodeEnd {
                ret: 3.0,
                length: 3,
                stage: 0
            })
        );
        let last = s.final_obs[0].clone().unwrap();
        // The new episode's first observation is a fresh reset state in (-0.05, 0.05).
        assert!(s.obs[0].iter().all(|x| x.abs() < 0.05));
        assert_ne!(last, s.obs[0]);
        assert!(v.step(&a).unwrap().episode[0].is_none());
    }

    #[test]
    fn reset_seeds_sub_env_i_with_seed_plus_i() {
        let mut v = SyncVectorEnv::make("cartpole", 3, 0).unwrap();
        let obs = v.reset(Some(10)).unwrap();
        let mut single = crate::registry::make("cartpole", 99).unwrap();
        for (i, o) in obs.iter().enumerate() {
            assert_eq!(&single.reset(Some(10 + i as u64)).unwrap().0, o);
        }
        assert!(v.step(&[Action::Discrete(0)]).is_err());
    }

    /// CartPole overrides whose gravity changes from 9.8 to 20 at episode `at`.
    fn gravity_change_at(at: u64) -> crate::registry::EnvOverrides {
        serde_json::from_str(&format!(
            r#"{{"schedule": {{"stages": [{{"gravity": 9.8}}, {{"gravity": 20.0}}], "change_points": [{at}]}}}}"#
        ))
        .unwrap()
    }

    #[test]
    fn finished_episode_reports_its_own_stage_across_a_change() {
        // Change at episode 2: episodes 0 and 1 run under stage 0, and the
        // autoreset that starts episode 2 switches to stage 1 on the same step.
        let mut v = SyncVectorEnv::make_with("cartpole", 1, 0, &gravity_change_at(2)).unwrap();
        v.reset(Some(0)).unwrap();
        let mut ends = vec![];
        while ends.len() < 3 {
            let s = v.step(&[Action::Discrete(0)]).unwrap();
            if let Some(e) = s.episode[0] {
                ends.push((e.stage, v.stages()[0]));
            }
        }
        // (stage of the finished episode, stage in force after the autoreset)
        assert_eq!(ends, vec![(0, 0), (0, 1), (1, 1)]);
    }

    #[test]
    fn a_shared_schedule_counts_the_episodes_of_all_sub_envs() {
        // Change at episode 4 counted over both copies: exactly the 4
        // episodes started first (2 by the initial reset, 2 autoresets) run
        // under stage 0, every later one under stage 1.
        let mut v = SyncVectorEnv::make_with("cartpole", 2, 0, &gravity_change_at(4)).unwrap();
        let counter = v.share_schedule().unwrap();
        v.reset(Some(0)).unwrap();
        assert!(v.share_schedule().is_err());
        let mut stages = vec![];
        while stages.len() < 12 {
            let s = v.step(&[Action::Discrete(0), Action::Discrete(1)]).unwrap();
            stages.extend(s.episode.iter().flatten().map(|e| e.stage));
        }
        assert_eq!(stages.iter().filter(|&&s| s == 0).count(), 4, "{stages:?}");
        assert_eq!(v.stages(), vec![1, 1]);
        // Episodes started = 2 (initial) + one autoreset per finished episode.
        assert_eq!(counter.get(), 2 + stages.len() as u64);
        let mut plain = SyncVectorEnv::make("cartpole", 1, 0).unwrap();
        assert!(plain.share_schedule().is_err());
        assert!(plain.share_schedule_if_scheduled().unwrap().is_none());
        let mut ns = SyncVectorEnv::make("cartpole-ns", 3, 0).unwrap();
        assert!(ns.share_schedule_if_scheduled().unwrap().is_some());
    }
}
