//! # nsrl-methods
//!
//! Methods for non-stationary RL and the experiments that compare them.
//!
//! A **method** is what a run of an experiment drives: usually a learner
//! (PPO; TRPO and BGPG next) plus a change detector plus an adapter, wired
//! by one generic loop ([`gradient`]); a method that is not a policy
//! gradient (SAC, PlaNet + CEM) implements [`Method`] itself. Every method
//! lives in one folder under [`methods`]: its options (its own
//! `[method.<name>]` table of the experiment file, checked by itself), its
//! detector, its adapter, its presets and the thesis's numbers for it. The
//! [`registry`] holds one line per method.
//!
//! The **runner** ([`run`]) owns the environments, the run folders, resume,
//! progress and scoring, and drives one `dyn Method` per run;
//! [`experiment`] runs methods × seeds of an [`ExperimentConfig`] and writes
//! the summary and report ([`nsrl_eval::summary`]); [`backend`] runs the
//! same runs as a Slurm job array instead.
//!
//! Layers, one way: `nsrl` (command line) → `nsrl-methods` → `nsrl-agents`
//! / `nsrl-detect` / `nsrl-envs` / `nsrl-eval`. Inside this crate:
//! [`config`] ← [`presets`] ← [`method`] ← [`gradient`] ← [`methods`] ←
//! [`registry`] ← [`run`] ← [`experiment`] (and [`train`], on [`run`]'s
//! folder format).
//!
//! `docs/adding-a-method.md` walks through adding a method, on a real small
//! one.
//!
//! ```no_run
//! use nsrl_methods::{experiment, registry::Registry};
//! let reg = Registry::builtin();
//! let mut cfg = reg.preset("chapter3-cartpole").unwrap().experiments.remove(0);
//! cfg.seeds = 1;
//! cfg.episodes = 100;
//! let s = experiment::run_experiment(&reg, &cfg, std::path::Path::new("runs/demo"), 2, &nsrl_methods::run::NoProgress).unwrap();
//! println!("{}", s.methods[0].f1.mean);
//! ```
#![warn(missing_docs)]

pub mod backend;
pub mod config;
pub mod episodes;
pub mod error;
pub mod experiment;
pub mod gradient;
pub mod method;
pub mod methods;
pub mod presets;
pub mod registry;
pub mod run;
pub mod suite;
pub mod thesis;
pub mod train;

pub use config::ExperimentConfig;
pub use error::ExperimentError;
pub use method::{Method, MethodDef, RunContext, StepReport};
