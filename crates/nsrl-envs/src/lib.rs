//! # nsrl-envs
//!
//! Environments for nsrl with [Gymnasium](https://gymnasium.farama.org) semantics:
//! the [`Env`] trait (`reset(seed) -> (obs, info)`, `step(action) -> Step`),
//! observation and action [`Space`]s, native classic-control environments with
//! Gymnasium's exact dynamics, the non-stationary schedule wrapper that changes
//! hidden physical parameters at change points the agent never sees, the
//! registry of environment ids, the env checker and the Gymnasium bridge.
//!
//! Observations are flat `Vec<f32>` in row-major order of the observation
//! space's shape (images: `H × W × C`, values as stored by the environment).
#![warn(missing_docs)]

pub mod checker;
pub mod classic;
pub mod env;
pub mod gym;
pub mod params;
pub mod registry;
pub mod schedule;
pub mod space;
pub mod vector;
pub mod wrappers;

pub use env::{Action, Env, EnvError, HiddenParam, Info, Step};
pub use registry::{make, make_with, EnvInfo, EnvOverrides};
pub use schedule::{Schedule, ScheduledEnv, Stage, Unit};
pub use space::Space;
pub use vector::{EpisodeEnd, SyncVectorEnv, VecStep, VectorEnv};
