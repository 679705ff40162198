//! The hidden non-stationary schedule: stages of hidden-parameter values and
//! the change points between them, and the [`ScheduledEnv`] wrapper that
//! applies them.
//!
//! A [`Schedule`] with `n` stages has `n − 1` strictly increasing change
//! points, counted in [`Unit::Episodes`] (episodes started, i.e. calls to
//! `reset`) or [`Unit::Steps`] (environment steps over the whole run). Stage
//! `k` is in force from change point `k − 1` on:
//!
//! * **episodes**: episode `e` (0-based) runs under stage `#{c ∈ change_points : c ≤ e}`;
//!   the change applies at the `reset` that starts episode `c`, so the
//!   episode lengths never matter;
//! * **steps**: step `t` of the run (0-based, across episodes) runs under
//!   stage `#{c : c ≤ t}`; a change can fall in the middle of an episode.
//!
//! Parameters persist across `reset`; a stage only sets the parameters it
//! names, so values set on the base environment (e.g. a transition-noise
//! level) persist through every stage that does not name them. The stage
//! index is ground truth for the runner (`Env::stage`, `Info::stage`,
//! `Env::change_points`); it never enters the observation.
//!
//! This module sits above [`crate::env`]: it implements the trait's
//! plain-typed ground-truth queries; the [`Schedule`] itself is reached
//! through [`ScheduledEnv::schedule`] (or, for a registry id,
//! [`crate::registry::schedule_of`]), never through `dyn Env`.
//!
//! In an experiment TOML a schedule reads:
//!
//! ```toml
//! unit = "episodes"
//! change_points = [500, 1000]
//! total = 1500
//! stages = [
//!   { gravity = 9.8, masspole = 0.1, force_mag = 10.0 },
//!   { gravity = 20.0, masspole = 10.0, force_mag = 10.0 },
//!   { gravity = 9.8, masspole = 0.1, force_mag = 30.0 },
//! ]
//! ```
//!
//! ```
//! use nsrl_envs::{classic::CartPole, schedule::{Schedule, ScheduledEnv}, Env};
//! let s: Schedule = serde_json::from_str(
//!     r#"{"stages":[{"gravity":9.8},{"gravity":20.0}],"change_points":[2]}"#).unwrap();
//! let mut env = ScheduledEnv::new(CartPole::new(0), s).unwrap();
//! for e in 0..4 {
//!     env.reset(None).unwrap();
//!     assert_eq!(env.stage(), if e < 2 { 0 } else { 1 });
//! }
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::counter::SharedCounter;
use crate::env::{forward_env, Action, Env, EnvError, HiddenParam, Info, Step};
use crate::params::check_param;

/// What change points count.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Unit {
    /// Episodes started (resets); the change applies at a reset.
    #[default]
    Episodes,
    /// Environment steps over the whole run; the change applies before a step.
    Steps,
}

impl std::fmt::Display for Unit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Unit::Episodes => "episodes",
            Unit::Steps => "steps",
        })
    }
}

/// One stage: hidden-parameter name → value (a TOML/JSON map).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Stage {
    /// Parameter values this stage sets.
    pub params: BTreeMap<String, f64>,
}

impl Stage {
    /// A stage from `(name, value)` pairs.
    pub fn new(pairs: &[(&str, f64)]) -> Self {
        Stage {
            params: pairs.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
        }
    }
}

/// Stages of hidden parameters and the change points between them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schedule {
    /// The stages, in order; stage 0 is in force from the start.
    pub stages: Vec<Stage>,
    /// `stages.len() − 1` strictly increasing positive change points.
    #[serde(default)]
    pub change_points: Vec<u64>,
    /// What the change points count (default: episodes).
    #[serde(default)]
    pub unit: Unit,
    /// The run length the schedule is designed for, in `unit` (e.g. 1500
    /// episodes for Table 3.1); informational for the runner.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub total: Option<u64>,
}

impl Schedule {
    /// A schedule counted in episodes.
    pub fn episodes(stages: Vec<Stage>, change_points: Vec<u64>, total: Option<u64>) -> Self {
        Schedule {
            stages,
            change_points,
            unit: Unit::Episodes,
            total,
        }
    }

    /// Checks the shape of the schedule: at least one stage, one change point
    /// fewer than stages, change points positive and strictly increasing,
    /// values finite, `total` beyond the last change point.
    pub fn check(&self) -> Result<(), EnvError> {
        let bad = |m: String| Err(EnvError::Config(m));
        if self.stages.is_empty() {
            return bad("schedule.stages must hold at least one stage".into());
        }
        if self.change_points.len() + 1 != self.stages.len() {
            return bad(format!(
                "schedule.change_points must hold stages - 1 = {} values, got {}",
                self.stages.len() - 1,
                self.change_points.len()
            ));
        }
        let mut prev = 0u64;
        for (i, &c) in self.change_points.iter().enumerate() {
            if c == 0 || (i > 0 && c <= prev) {
                return bad(format!(
                    "schedule.change_points must be positive and strictly increasing, got {:?}",
                    self.change_points
                ));
            }
            prev = c;
        }
        for (k, st) in self.stages.iter().enumerate() {
            for (name, v) in &st.params {
                if !v.is_finite() {
                    return bad(format!(
                        "schedule.stages[{k}].{name} must be finite, got {v}"
                    ));
                }
            }
        }
        if let (Some(t), Some(&last)) = (self.total, self.change_points.last()) {
            if t <= last {
                return bad(format!(
                    "schedule.total ({t}) must exceed the last change point ({last})"
                ));
            }
        }
        Ok(())
    }

    /// Checks every stage's names and values against `env`'s hidden
    /// parameters (the error lists the allowed names and ranges).
    pub fn check_for(&self, env: &dyn Env) -> Result<(), EnvError> {
        self.check_against(env.id(), &env.hidden_params())
    }

    /// [`check`](Self::check), then every stage's names and values against
    /// the hidden parameters `params` of the environment `env` (an id, for
    /// the error message).
    pub fn check_against(&self, env: &str, params: &[HiddenParam]) -> Result<(), EnvError> {
        self.check()?;
        for st in &self.stages {
            for (name, &v) in &st.params {
                check_param(env, params, name, v)?;
            }
        }
        Ok(())
    }

    /// The stage in force at `counter` (episode index or step index, 0-based).
    pub fn stage_at(&self, counter: u64) -> usize {
        self.change_points
            .iter()
            .take_while(|&&c| c <= counter)
            .count()
    }

    /// Equal-length stages following `pattern` (stage indices into
    /// `stages`), `per_stage` episodes each; e.g. §3.4.4's {1,2,1,2,1} is
    /// `pattern = [0, 1, 0, 1, 0]`.
    pub fn from_pattern(
        stages: &[Stage],
        pattern: &[usize],
        per_stage: u64,
    ) -> Result<Self, EnvError> {
        let picked = pattern
            .iter()
            .map(|&i| {
                stages.get(i).cloned().ok_or_else(|| {
                    EnvError::Config(format!(
                        "schedule pattern index {i} is out of range (0..{})",
                        stages.len()
                    ))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let s = Schedule::episodes(
            picked,
            (1..pattern.len() as u64).map(|k| k * per_stage).collect(),
            Some(pattern.len() as u64 * per_stage),
        );
        s.check()?;
        Ok(s)
    }
}

/// Applies a [`Schedule`] to an environment: stage `k`'s parameters from
/// change point `k − 1` on. See the [module docs](self).
///
/// A `set_param` on the wrapper sets the parameter now; it persists until
/// a stage that names it comes into force. `episodes_started` counts this
/// environment's own episodes, also under a shared counter.
#[derive(Debug, Clone)]
pub struct ScheduledEnv<E> {
    inner: E,
    id: String,
    schedule: Schedule,
    stage: usize,
    episodes_started: u64,
    steps: u64,
    shared: Option<SharedCounter>,
}

impl<E: Env> ScheduledEnv<E> {
    /// Wraps `inner`, checking the schedule against its hidden parameters,
    /// and applies stage 0 now.
    pub fn new(inner: E, schedule: Schedule) -> Result<Self, EnvError> {
        schedule.check_for(&inner)?;
        let id = inner.id().to_string();
        let mut env = ScheduledEnv {
            inner,
            id,
            schedule,
            stage: 0,
            episodes_started: 0,
            steps: 0,
            shared: None,
        };
        env.apply(0)?;
        Ok(env)
    }

    /// Renames the environment (a preset's id, e.g. `cartpole-ns`).
    pub fn with_id(mut self, id: &str) -> Self {
        self.id = id.to_string();
        self
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.inner
    }

    /// Environment steps taken so far over the whole run.
    pub fn steps_taken(&self) -> u64 {
        self.steps
    }

    /// The schedule this wrapper applies.
    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }

    /// Applies the stage in force at `index` (episodes or steps counted so
    /// far, by this environment or by the shared counter) when it is not
    /// the current one.
    fn enter_stage_at(&mut self, index: u64) -> Result<(), EnvError> {
        let target = self.schedule.stage_at(index);
        if target == self.stage {
            return Ok(());
        }
        self.apply(target)
    }

    fn apply(&mut self, stage: usize) -> Result<(), EnvError> {
        for (name, &v) in &self.schedule.stages[stage].params {
            self.inner.set_param(name, v)?;
        }
        self.stage = stage;
        Ok(())
    }
}

impl<E: Env> Env for ScheduledEnv<E> {
    forward_env!(inner => observation_space, action_space, hidden_params, set_param,
        set_state, max_episode_steps);
    fn id(&self) -> &str {
        &self.id
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
        if self.schedule.unit == Unit::Episodes {
            let index = self
                .shared
                .as_ref()
                .map_or(self.episodes_started, SharedCounter::next);
            self.enter_stage_at(index)?;
        }
        let (obs, mut info) = self.inner.reset(seed)?;
        self.episodes_started += 1;
        info.stage = self.stage;
        Ok((obs, info))
    }
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        if self.schedule.unit == Unit::Steps {
            let index = self.shared.as_ref().map_or(self.steps, SharedCounter::get);
            self.enter_stage_at(index)?;
        }
        let mut s = self.inner.step(action)?;
        self.steps += 1;
        if let (Some(c), Unit::Steps) = (&self.shared, self.schedule.unit) {
            c.next();
        }
        s.info.stage = self.stage;
        Ok(s)
    }
    fn stage(&self) -> usize {
        self.stage
    }
    fn change_points(&self) -> Vec<u64> {
        self.schedule.change_points.clone()
    }
    fn episodes_started(&self) -> Option<u64> {
        Some(self.episodes_started)
    }
    fn share_schedule_counter(&mut self, counter: &SharedCounter) -> bool {
        self.shared = Some(counter.clone());
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classic::CartPole;

    fn two_stage(unit: Unit) -> Schedule {
        Schedule {
            stages: vec![
                Stage::new(&[("gravity", 9.8)]),
                Stage::new(&[("gravity", 20.0)]),
            ],
            change_points: vec![3],
            unit,
            total: None,
        }
    }

    fn gravity(env: &dyn Env) -> f64 {
        env.hidden_params()
            .iter()
            .find(|p| p.name == "gravity")
            .unwrap()
            .value
    }

    #[test]
    fn check_rejects_bad_shapes() {
        let mut s = two_stage(Unit::Episodes);
        s.change_points = vec![];
        assert!(s
            .check()
            .unwrap_err()
            .to_string()
            .contains("stages - 1 = 1"));
        s.change_points = vec![0];
        assert!(s.check().is_err());
        let mut s = two_stage(Unit::Episodes);
        s.total = Some(3);
        assert!(s.check().is_err());
        let mut s = two_stage(Unit::Episodes);
        s.stages[1] = Stage::new(&[("gravty", 1.0)]);
        let e = ScheduledEnv::new(CartPole::new(0), s)
            .unwrap_err()
            .to_string();
        assert!(e.contains("gravity [0, 100]"), "{e}");
        let mut s = two_stage(Unit::Episodes);
        s.stages[1] = Stage::new(&[("gravity", 1000.0)]);
        assert!(ScheduledEnv::new(CartPole::new(0), s).is_err());
    }

    #[test]
    fn unknown_toml_fields_are_rejected() {
        let e = serde_json::from_str::<Schedule>(r#"{"stages":[{}],"change_point":[]}"#);
        assert!(e.is_err());
        let s: Schedule =
            serde_json::from_str(r#"{"stages":[{"gravity":1}],"unit":"steps"}"#).unwrap();
        assert_eq!(s.unit, Unit::Steps);
    }

    #[test]
    fn step_schedule_changes_mid_episode_at_the_step() {
        let mut env = ScheduledEnv::new(CartPole::new(0), two_stage(Unit::Steps)).unwrap();
        env.reset(Some(1)).unwrap();
        let mut stages = vec![];
        for _ in 0..5 {
            stages.push(env.step(&Action::Discrete(0)).unwrap().info.stage);
        }
        // Steps 0, 1, 2 under stage 0; step 3 (the change point) and later under stage 1.
        assert_eq!(stages, vec![0, 0, 0, 1, 1]);
        assert_eq!(gravity(&env), 20.0);
    }

    #[test]
    fn episode_schedule_persists_across_resets_and_keeps_other_params() {
        let mut env = ScheduledEnv::new(CartPole::new(0), two_stage(Unit::Episodes)).unwrap();
        env.set_param("velocity_noise_std", 0.01).unwrap();
        for e in 0..6u64 {
            let (_, info) = env.reset(None).unwrap();
            assert_eq!(info.stage, usize::from(e >= 3));
            assert_eq!(gravity(&env), if e >= 3 { 20.0 } else { 9.8 });
        }
        let noise = env
            .hidden_params()
            .into_iter()
            .find(|p| p.name == "velocity_noise_std");
        assert_eq!(noise.unwrap().value, 0.01);
        assert_eq!(env.episodes_started(), Some(6));
    }
}
