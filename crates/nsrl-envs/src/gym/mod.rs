//! The Gymnasium bridge: `gym:<ID>[?k=v&...]` environments served by Python
//! worker processes, and the bridged presets (`lunarlander-ns`, ...).
//!
//! # Design
//!
//! nsrl starts `python3 -m nsrl_gym.worker` processes (the package lives in
//! the repository's `python/` folder) and talks to each over its stdin and
//! stdout with a compact framed binary protocol (defined in
//! `python/nsrl_gym/worker.py`). Subprocesses rather than PyO3 because:
//! the Rust build stays free of a Python link dependency (nsrl builds and
//! runs its native environments on machines without Python); several
//! workers step in parallel on separate cores without sharing one GIL; and a
//! worker that crashes or hangs is a process nsrl can detect within a
//! timeout and kill, with its last stderr line in the error, instead of
//! taking nsrl down with it.
//!
//! Gymnasium's semantics are kept exactly: `terminated` versus `truncated`
//! as Gymnasium returns them; sub-environment `i` of a vector env is seeded
//! with `seed + i`; `Discrete`, `Box`, `MultiDiscrete` and `MultiBinary`
//! spaces map to nsrl's spaces (`MultiBinary` as `MultiDiscrete` of 2s), and
//! `Dict`/`Tuple` observations are flattened exactly as
//! `gymnasium.spaces.flatten` does; `uint8` observations (images, `H×W×C`)
//! travel as raw bytes, one per element, never as Python objects.
//!
//! Hidden parameters of a bridged env are the numeric attributes of the
//! unwrapped Gymnasium env (`env.unwrapped.gravity`); after a change the
//! worker runs a per-class recompute step for derived values (CartPole's
//! `total_mass` and `polemass_length`, LunarLander's world gravity). So a
//! [`crate::env::Env::set_param`] from a schedule makes any Gymnasium env
//! non-stationary.
//!
//! # What is here
//!
//! * [`make`] / [`make_vector`]: a `gym:` id or a bridged preset as one
//!   [`GymEnv`] (an [`Env`]) or a [`GymVectorEnv`] (several envs per worker,
//!   several workers, stepped in parallel; a [`VectorEnv`]).
//! * [`make_vector_with`]: the same with an experiment's overrides and one
//!   schedule counter over all sub-envs, bit-identical to sequential
//!   `registry::make_with` copies (what `nsrl run` steps).
//! * `gym:<ID>?k=v&...`: keyword arguments for `gymnasium.make` (values read
//!   as JSON where they parse); `gym:module:Id` imports `module` first
//!   (Gymnasium's own syntax); ids starting with `MiniGrid-`, `BabyAI-` or
//!   `Vizdoom` import `minigrid` / `vizdoom` automatically.
//! * [`presets`]: `lunarlander-ns`, `minigrid-ns`, `vizdoom-ns` and Chapter 4's `vizdoom-health-ns`, `-corridor-ns`, `-defend-ns`.
//! * [`bench()`]: the bridge's steps per second against the pure Python loop
//!   (`nsrl bench env --env gym:CartPole-v1`).
//!
//! Environment variables: `NSRL_PYTHON` (interpreter, default `python3`),
//! `NSRL_GYM_PYTHONPATH` (folder with `nsrl_gym`, default the repository's
//! `python/`, resolved at compile time), `NSRL_GYM_TIMEOUT` (seconds a
//! worker may take to answer, default 30).
//!
//! # Example
//!
//! Needs `python3` with `python/requirements.txt` installed:
//!
//! ```
//! use nsrl_envs::{Action, Env};
//! let mut env = nsrl_envs::gym::make("gym:CartPole-v1", 0).unwrap().unwrap();
//! let (obs, _) = env.reset(Some(42)).unwrap();
//! assert_eq!(obs.len(), 4);
//! // Gymnasium's first CartPole-v1 observation after reset(seed=42)
//! // (tests/data/gym_bridge_reference.json).
//! assert_eq!(obs[0], 0.027_395_604);
//! let step = env.step(&Action::Discrete(1)).unwrap();
//! assert!(!step.terminated && !step.truncated);
//! env.set_param("gravity", 20.0).unwrap(); // a hidden parameter
//! assert!(nsrl_envs::gym::make("cartpole", 0).unwrap().is_none()); // not bridged
//! ```

mod bench;
mod config;
mod env;
pub mod presets;
mod protocol;
mod vector;
mod worker;

pub use bench::{bench, BridgeBench};
pub use config::{GymConfig, DEFAULT_PYTHON_PATH, DEFAULT_TIMEOUT_S};
pub use env::GymEnv;
pub use presets::{preset, PRESETS};
pub use vector::GymVectorEnv;

use crate::env::{Env, EnvError};
use crate::schedule::{Schedule, ScheduledEnv};
use crate::vector::VectorEnv;

/// The prefix of bridged Gymnasium ids.
pub const PREFIX: &str = "gym:";

/// Makes a bridged environment, or returns `Ok(None)` when `id` is not a
/// bridged id (neither `gym:...` nor a bridged preset).
pub fn make(id: &str, seed: u64) -> Result<Option<Box<dyn Env>>, EnvError> {
    let Some((cfg, schedule)) = config_of(id)? else {
        return Ok(None);
    };
    let env = GymEnv::new(&cfg, seed)?;
    Ok(Some(match schedule {
        Some(s) => {
            let name = id.split('?').next().unwrap_or(id);
            Box::new(ScheduledEnv::new(env, s)?.with_id(name))
        }
        None => Box::new(env),
    }))
}

/// The Gymnasium configuration and (for presets) the schedule of a bridged
/// id, or `None` when `id` is not bridged.
pub fn config_of(id: &str) -> Result<Option<(GymConfig, Option<Schedule>)>, EnvError> {
    if let Some(spec) = id.strip_prefix(PREFIX) {
        return Ok(Some((GymConfig::parse(spec)?, None)));
    }
    Ok(preset(id)?.map(|(c, s)| (c, Some(s))))
}

/// Makes `num_envs` copies of a bridged id in `num_workers` worker processes
/// as one [`VectorEnv`] (sub-env `i` seeded with `seed + i`; a preset's
/// schedule applies to each sub-env by its own episode count), or returns
/// `Ok(None)` when `id` is not bridged.
pub fn make_vector(
    id: &str,
    num_envs: usize,
    num_workers: usize,
    seed: u64,
) -> Result<Option<Box<dyn VectorEnv>>, EnvError> {
    let Some((cfg, schedule)) = config_of(id)? else {
        return Ok(None);
    };
    Ok(Some(Box::new(GymVectorEnv::new(
        &cfg,
        schedule,
        num_envs,
        num_workers,
        seed,
    )?)))
}

/// Makes `num_envs` copies of a bridged id with an experiment's overrides
/// in `num_workers` worker processes, as one [`GymVectorEnv`] whose copies
/// step in parallel and whose schedule counts the episodes of all copies
/// together: the same observations, rewards, episode ends and stages, bit
/// for bit, as a [`crate::vector::SyncVectorEnv`] of
/// [`crate::registry::make_with`] copies (copy `i` with seed `seed + i`)
/// after [`crate::vector::SyncVectorEnv::share_schedule_if_scheduled`].
///
/// Returns `Ok(None)` when `id` is not bridged, or when the overrides ask
/// for what the workers cannot give exactly (a schedule counted in steps):
/// make those copies one by one with `make_with` instead.
pub fn make_vector_with(
    id: &str,
    num_envs: usize,
    num_workers: usize,
    seed: u64,
    overrides: &crate::registry::EnvOverrides,
) -> Result<Option<GymVectorEnv>, EnvError> {
    // Checks the id and the overrides before any worker starts.
    let schedule = crate::registry::schedule_of(id, overrides)?;
    let Some((cfg, _)) = config_of(id)? else {
        return Ok(None);
    };
    if schedule
        .as_ref()
        .is_some_and(|s| s.unit != crate::schedule::Unit::Episodes)
    {
        return Ok(None);
    }
    let shared = schedule.is_some();
    let mut v = GymVectorEnv::new(&cfg, schedule, num_envs, num_workers, seed)?;
    if let Some(m) = overrides.max_episode_steps {
        v.set_time_limit(m)?;
    }
    if shared {
        v.share_schedule()?;
    }
    for (k, &value) in &overrides.params {
        v.set_param_all(k, value)?;
    }
    Ok(Some(v))
}

/// The bridged preset ids with a one-line description each.
pub fn preset_ids() -> Vec<(&'static str, &'static str)> {
    PRESETS.to_vec()
}
