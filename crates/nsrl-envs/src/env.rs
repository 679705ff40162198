//! The [`Env`] trait with Gymnasium semantics, step results, hidden
//! parameters and errors ([`Action`] is defined in [`crate::space`] and
//! re-exported here).
//!
//! Contract (as Gymnasium's): `reset` must be called before the first `step`;
//! after a step that returns `terminated` or `truncated`, the episode is over
//! and `step` returns [`EnvError::NeedsReset`] until `reset` is called again.
//! Misuse is an error, never a panic.
//!
//! # Ground truth
//!
//! The trait's ground-truth queries are expressed in plain types only
//! ([`Env::stage`], [`Env::change_points`], [`Env::episodes_started`],
//! [`Env::max_episode_steps`]), plus [`Env::share_schedule_counter`], which
//! takes a [`SharedCounter`] from its own small module. So this module
//! depends on [`crate::space`] and [`crate::counter`] only, and the schedule
//! ([`crate::schedule`]) sits above it: a [`ScheduledEnv`] answers the
//! queries, every wrapper forwards them. The [`Schedule`] itself is not on
//! the trait: [`ScheduledEnv::schedule`] gives it for a concrete wrapper and
//! [`crate::registry::schedule_of`] the one a registry id is made with.
//!
//! Wrappers forward the methods they do not change with the crate-internal
//! `forward_env!` macro defined here (one place that spells out every
//! method's signature).
//!
//! [`ScheduledEnv`]: crate::schedule::ScheduledEnv
//! [`ScheduledEnv::schedule`]: crate::schedule::ScheduledEnv::schedule
//! [`Schedule`]: crate::schedule::Schedule

use serde::{Deserialize, Serialize};

use crate::counter::SharedCounter;
pub use crate::space::Action;
use crate::space::Space;

/// Extra information returned by `reset` and `step` (Gymnasium's `info`).
///
/// `stage` is the index of the hidden schedule stage that produced this step.
/// It is ground truth for logging and scoring only: learners must not read it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Info {
    /// Hidden stage index (0 for a stationary environment).
    pub stage: usize,
    /// Episode statistics, set on the step that ends an episode by the
    /// episode-statistics wrapper: `(return, length)`.
    pub episode: Option<(f64, u64)>,
    /// Free-form numeric extras (e.g. Gymnasium info entries from the bridge).
    pub extra: Vec<(String, f64)>,
}

/// The result of one [`Env::step`].
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The next observation (flat).
    pub obs: Vec<f32>,
    /// The reward for this transition.
    pub reward: f64,
    /// The episode reached a terminal state of the MDP (do not bootstrap).
    pub terminated: bool,
    /// The episode was cut off (time limit); bootstrapping is correct.
    pub truncated: bool,
    /// Extra information.
    pub info: Info,
}

/// A hidden physical parameter of an environment: a named constant the
/// schedule may change and the agent never observes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HiddenParam {
    /// Name, e.g. `gravity`.
    pub name: String,
    /// Current value.
    pub value: f64,
    /// Smallest allowed value (inclusive).
    pub min: f64,
    /// Largest allowed value (inclusive).
    pub max: f64,
}

/// Errors from environments. Every variant names its cause.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// `step` was called before the first `reset`.
    #[error("step() called before reset()")]
    NotReset,
    /// `step` was called after the episode ended.
    #[error("step() called after the episode ended (terminated or truncated); call reset() first")]
    NeedsReset,
    /// The action is not an element of the action space.
    #[error("action {action:?} is not in the action space {space}")]
    InvalidAction {
        /// The offending action.
        action: Action,
        /// The action space, described.
        space: String,
    },
    /// An unknown environment id.
    #[error("unknown environment id '{id}'; known ids: {known}")]
    UnknownEnv {
        /// The id asked for.
        id: String,
        /// The known ids, comma-separated.
        known: String,
    },
    /// An unknown hidden-parameter name.
    #[error("environment '{env}' has no parameter '{name}'; allowed: {allowed}")]
    UnknownParam {
        /// Environment id.
        env: String,
        /// The name asked for.
        name: String,
        /// Allowed names with ranges.
        allowed: String,
    },
    /// A hidden-parameter value outside its range (or not finite).
    #[error("parameter '{name}' = {value} is out of range [{min}, {max}]")]
    ParamOutOfRange {
        /// Parameter name.
        name: String,
        /// The value given.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// A physical state of the wrong length or with non-finite values.
    #[error("invalid state: {0}")]
    InvalidState(String),
    /// The environment produced a non-finite observation or reward.
    #[error("environment produced a non-finite value: {0}")]
    NonFinite(String),
    /// An invalid configuration (schedule, wrapper, id arguments).
    #[error("invalid environment configuration: {0}")]
    Config(String),
    /// An operation the environment does not support.
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// A failure of the Gymnasium bridge (worker process, protocol, Python).
    #[error("gymnasium bridge: {0}")]
    Bridge(String),
}

impl EnvError {
    /// The error for an action outside `space`.
    pub(crate) fn invalid_action(action: &Action, space: &Space) -> Self {
        EnvError::InvalidAction {
            action: action.clone(),
            space: space.describe(),
        }
    }
}

/// Checks `action` against `space`, naming both on failure.
pub(crate) fn check_action(space: &Space, action: &Action) -> Result<(), EnvError> {
    if space.contains(action) {
        Ok(())
    } else {
        Err(EnvError::invalid_action(action, space))
    }
}

/// Where an environment is in its episode life cycle (the contract in the
/// module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Phase {
    /// `reset` has never been called.
    NotReset,
    /// An episode is running.
    Running,
    /// The episode ended; `step` needs a `reset` first.
    Done,
}

impl Phase {
    /// Checks that a step is allowed now.
    pub(crate) fn check_step(self) -> Result<(), EnvError> {
        match self {
            Phase::NotReset => Err(EnvError::NotReset),
            Phase::Done => Err(EnvError::NeedsReset),
            Phase::Running => Ok(()),
        }
    }
}

/// An environment with Gymnasium semantics.
///
/// Implementations must be deterministic given the seed passed to `reset`
/// (a `None` seed continues the environment's own RNG stream).
pub trait Env: Send {
    /// The environment id, e.g. `cartpole`.
    fn id(&self) -> &str;
    /// The observation space.
    fn observation_space(&self) -> &Space;
    /// The action space.
    fn action_space(&self) -> &Space;
    /// Starts a new episode. `Some(seed)` reseeds the environment's RNG.
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError>;
    /// Applies an action.
    fn step(&mut self, action: &Action) -> Result<Step, EnvError>;

    /// The hidden parameters with their current values and ranges.
    fn hidden_params(&self) -> Vec<HiddenParam> {
        Vec::new()
    }
    /// Sets a hidden parameter (takes effect from the next step; derived
    /// quantities are recomputed). Checks the name and range.
    fn set_param(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        let _ = value;
        Err(EnvError::UnknownParam {
            env: self.id().to_string(),
            name: name.to_string(),
            allowed: "(none)".to_string(),
        })
    }
    /// Sets the exact physical state (after `reset`), for replaying a
    /// trajectory from a given state. Returns the observation of that state.
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        let _ = state;
        Err(EnvError::Unsupported(format!(
            "environment '{}' cannot be set to a given state",
            self.id()
        )))
    }
    /// The hidden stage index currently in force (ground truth; 0 when the
    /// environment has no schedule).
    fn stage(&self) -> usize {
        0
    }
    /// The change points of the hidden schedule, in its unit (ground truth
    /// for the runner's log and the evaluator, which learners must not
    /// read; empty when the environment is stationary).
    fn change_points(&self) -> Vec<u64> {
        Vec::new()
    }
    /// How many episodes have been started (calls to `reset`), counted by
    /// the environment's schedule: `Some` exactly when the environment has
    /// a schedule, `None` otherwise.
    fn episodes_started(&self) -> Option<u64> {
        None
    }
    /// The time limit applied by a `TimeLimit` wrapper, if any.
    fn max_episode_steps(&self) -> Option<u64> {
        None
    }
    /// Makes the schedule (if any) count change points on `counter`, shared
    /// with other environments; returns whether there was a schedule.
    fn share_schedule_counter(&mut self, counter: &SharedCounter) -> bool {
        let _ = counter;
        false
    }
}

/// Emits, inside an `impl Env for ...` block, methods that forward to the
/// wrapped environment: `forward_env!(inner => id, reset, ...)` forwards to
/// `self.inner`, `forward_env!(deref => ...)` to `**self`. Every [`Env`]
/// method is listed here with its signature; a method added to the trait
/// needs an arm here.
macro_rules! forward_env {
    ($how:ident => $($method:ident),+ $(,)?) => {
        $( $crate::env::forward_env!(@method $how $method); )+
    };
    (@to inner $s:ident) => { $s.inner };
    (@to deref $s:ident) => { (**$s) };
    (@method $how:ident id) => {
        fn id(&self) -> &str {
            $crate::env::forward_env!(@to $how self).id()
        }
    };
    (@method $how:ident observation_space) => {
        fn observation_space(&self) -> &$crate::space::Space {
            $crate::env::forward_env!(@to $how self).observation_space()
        }
    };
    (@method $how:ident action_space) => {
        fn action_space(&self) -> &$crate::space::Space {
            $crate::env::forward_env!(@to $how self).action_space()
        }
    };
    (@method $how:ident reset) => {
        fn reset(
            &mut self,
            seed: Option<u64>,
        ) -> Result<(Vec<f32>, $crate::env::Info), $crate::env::EnvError> {
            $crate::env::forward_env!(@to $how self).reset(seed)
        }
    };
    (@method $how:ident step) => {
        fn step(
            &mut self,
            action: &$crate::space::Action,
        ) -> Result<$crate::env::Step, $crate::env::EnvError> {
            $crate::env::forward_env!(@to $how self).step(action)
        }
    };
    (@method $how:ident hidden_params) => {
        fn hidden_params(&self) -> Vec<$crate::env::HiddenParam> {
            $crate::env::forward_env!(@to $how self).hidden_params()
        }
    };
    (@method $how:ident set_param) => {
        fn set_param(&mut self, name: &str, value: f64) -> Result<(), $crate::env::EnvError> {
            $crate::env::forward_env!(@to $how self).set_param(name, value)
        }
    };
    (@method $how:ident set_state) => {
        fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, $crate::env::EnvError> {
            $crate::env::forward_env!(@to $how self).set_state(state)
        }
    };
    (@method $how:ident stage) => {
        fn stage(&self) -> usize {
            $crate::env::forward_env!(@to $how self).stage()
        }
    };
    (@method $how:ident change_points) => {
        fn change_points(&self) -> Vec<u64> {
            $crate::env::forward_env!(@to $how self).change_points()
        }
    };
    (@method $how:ident episodes_started) => {
        fn episodes_started(&self) -> Option<u64> {
            $crate::env::forward_env!(@to $how self).episodes_started()
        }
    };
    (@method $how:ident max_episode_steps) => {
        fn max_episode_steps(&self) -> Option<u64> {
            $crate::env::forward_env!(@to $how self).max_episode_steps()
        }
    };
    (@method $how:ident share_schedule_counter) => {
        fn share_schedule_counter(&mut self, counter: &$crate::counter::SharedCounter) -> bool {
            $crate::env::forward_env!(@to $how self).share_schedule_counter(counter)
        }
    };
}
pub(crate) use forward_env;

impl<E: Env + ?Sized> Env for Box<E> {
    forward_env!(deref => id, observation_space, action_space, reset, step, hidden_params,
        set_param, set_state, stage, change_points, episodes_started, max_episode_steps,
        share_schedule_counter);
}
