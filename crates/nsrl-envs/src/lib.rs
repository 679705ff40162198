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
//!
//! ```
//! use nsrl_envs::{registry, Action, Env};
//! // Table 3.1's CartPole: hidden (gravity, masspole, force_mag) change at
//! // episodes 500 and 1000; the agent sees only the 4 state variables.
//! let mut env = registry::make("cartpole-ns", 0).unwrap();
//! let (obs, info) = env.reset(Some(42)).unwrap();
//! assert_eq!((obs.len(), info.stage), (4, 0));
//! let step = env.step(&Action::Discrete(1)).unwrap();
//! assert_eq!(step.reward, 1.0);
//! assert_eq!(env.change_points(), vec![500, 1000]); // ground truth, for the runner
//! ```
//!
//! Modules: [`env`](mod@env) (the trait), [`space`], [`counter`] (the
//! shared schedule counter), [`classic`] (native environments),
//! [`control`] (native dm_control cartpole with pixels), [`params`]
//! (hidden-parameter tables), [`schedule`] (the hidden schedule and its
//! wrapper), [`wrappers`] (`TimeLimit`, `EpisodeStatistics`), [`vector`]
//! (vector envs, same-step autoreset), [`registry`] (ids and presets),
//! [`checker`] (`check_env`), [`pixels`] (CartPole rendered to frames),
//! [`gym`] (the Gymnasium bridge).
//!
//! # Module layering
//!
//! Modules depend one way only, each on modules listed before it (unit
//! tests may use any module):
//!
//! 1. [`space`] (with [`Action`]) and [`counter`] use no other module;
//! 2. [`env`](mod@env) uses `space`, `counter`;
//! 3. [`params`] uses `env`;
//! 4. [`classic`] uses `env`, `params`, `space`; [`control`] uses
//!    `classic` (its step helpers), `env`, `params`, `space`; [`wrappers`], [`pixels`]
//!    and [`checker`] use `env`, `space`; [`vector`] uses `env`, `space`,
//!    `counter`;
//! 5. [`schedule`] uses `env`, `params`, `counter`;
//! 6. [`gym`] uses `env`, `params`, `schedule`, `space`, `vector`;
//! 7. [`registry`] uses `classic`, `control`, `env`, `gym`, `schedule`, `space`,
//!    `vector`, `wrappers` (and defines [`SyncVectorEnv::make`] and
//!    [`SyncVectorEnv::make_with`]).
//!
//! The ground truth of a schedule reaches `dyn Env` users through plain
//! types only ([`Env::stage`], [`Env::change_points`],
//! [`Env::episodes_started`]); the [`Schedule`] itself comes from
//! [`ScheduledEnv::schedule`] or [`registry::schedule_of`].
#![warn(missing_docs)]

pub mod checker;
pub mod classic;
pub mod control;
pub mod counter;
pub mod env;
pub mod gym;
pub mod params;
pub mod pixels;
pub mod registry;
pub mod schedule;
pub mod space;
pub mod vector;
pub mod wrappers;

pub use counter::SharedCounter;
pub use env::{Action, Env, EnvError, HiddenParam, Info, Step};
pub use registry::{make, make_with, EnvInfo, EnvOverrides};
pub use schedule::{Schedule, ScheduledEnv, Stage, Unit};
pub use space::Space;
pub use vector::{EpisodeEnd, SyncVectorEnv, VecStep, VectorEnv};
