//! The [`Env`] trait with Gymnasium semantics, actions, step results and
//! hidden parameters.
//!
//! Contract (as Gymnasium's): `reset` must be called before the first `step`;
//! after a step that returns `terminated` or `truncated`, the episode is over
//! and `step` returns [`EnvError::NeedsReset`] until `reset` is called again.
//! Misuse is an error, never a panic.

use serde::{Deserialize, Serialize};

use crate::schedule::{Schedule, SharedCounter};
use crate::space::Space;

/// An action: an integer for `Discrete`, floats for `Box`, integers for
/// `MultiDiscrete`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Action {
    /// An element of a `Discrete` space.
    Discrete(i64),
    /// An element of a `Box` space (flat).
    Continuous(Vec<f32>),
    /// An element of a `MultiDiscrete` space.
    MultiDiscrete(Vec<u64>),
}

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
    /// The hidden schedule, when the environment has one (ground truth for
    /// the runner's log and the evaluator; learners must not read it).
    fn schedule(&self) -> Option<&Schedule> {
        None
    }
    /// The change points of the hidden schedule, in its unit (empty when the
    /// environment is stationary).
    fn change_points(&self) -> Vec<u64> {
        self.schedule()
            .map(|s| s.change_points.clone())
            .unwrap_or_default()
    }
    /// How many episodes have been started (calls to `reset`), when a
    /// schedule wrapper counts them; `None` otherwise.
    fn episodes_started(&self) -> Option<u64> {
        None
    }
    /// The time limit applied by a `TimeLimit` wrapper, if any.
    fn max_episode_steps(&self) -> Option<u64> {
        None
    }
    /// Makes the schedule wrapper (if any) count change points on `counter`,
    /// shared with other environments; returns whether there was a schedule.
    fn share_schedule_counter(&mut self, counter: &SharedCounter) -> bool {
        let _ = counter;
        false
    }
}

impl<E: Env + ?Sized> Env for Box<E> {
    fn id(&self) -> &str {
        (**self).id()
    }
    fn observation_space(&self) -> &Space {
        (**self).observation_space()
    }
    fn action_space(&self) -> &Space {
        (**self).action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
        (**self).reset(seed)
    }
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        (**self).step(action)
    }
    fn hidden_params(&self) -> Vec<HiddenParam> {
        (**self).hidden_params()
    }
    fn set_param(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        (**self).set_param(name, value)
    }
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        (**self).set_state(state)
    }
    fn stage(&self) -> usize {
        (**self).stage()
    }
    fn schedule(&self) -> Option<&Schedule> {
        (**self).schedule()
    }
    fn change_points(&self) -> Vec<u64> {
        (**self).change_points()
    }
    fn episodes_started(&self) -> Option<u64> {
        (**self).episodes_started()
    }
    fn max_episode_steps(&self) -> Option<u64> {
        (**self).max_episode_steps()
    }
    fn share_schedule_counter(&mut self, counter: &SharedCounter) -> bool {
        (**self).share_schedule_counter(counter)
    }
}
