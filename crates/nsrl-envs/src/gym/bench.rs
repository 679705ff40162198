//! The bridge's throughput against the pure Python loop, for
//! `nsrl bench env --env gym:<ID>` (and the bridged presets).
//!
//! Three measurements on the same environment: Gymnasium's own loop
//! (`env.step(env.action_space.sample())` inside a worker, no bridge), one
//! [`GymEnv`] stepped from Rust (one round trip per step), and a
//! [`GymVectorEnv`] with several sub-envs per worker and one worker per core
//! (one round trip per worker per batch). The per-step overhead is
//! `1 / bridged − 1 / python` seconds.

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::{config_of, GymEnv, GymVectorEnv};
use crate::env::{Action, Env, EnvError};
use crate::vector::VectorEnv;

/// The result of [`bench()`].
#[derive(Debug, Clone, Serialize)]
pub struct BridgeBench {
    /// Environment id.
    pub env: String,
    /// Steps per measurement.
    pub steps: u64,
    /// Gymnasium's own loop in the worker, no bridge (steps/s).
    pub python_loop_steps_per_s: f64,
    /// One bridged env, one request per step (steps/s).
    pub single_steps_per_s: f64,
    /// Bridge overhead per step of the single env, microseconds.
    pub single_overhead_us_per_step: f64,
    /// Sub-environments of the vector measurement.
    pub vector_num_envs: usize,
    /// Worker processes of the vector measurement.
    pub vector_num_workers: usize,
    /// The vector env's total steps per second.
    pub vector_steps_per_s: f64,
}

/// Benchmarks a bridged id, or returns `Ok(None)` when `id` is not bridged.
/// Uses `num_envs` sub-envs over `min(num_envs, cores)` workers.
pub fn bench(id: &str, steps: u64, num_envs: usize) -> Result<Option<BridgeBench>, EnvError> {
    let Some((cfg, _)) = config_of(id)? else {
        return Ok(None);
    };
    if steps == 0 || num_envs == 0 {
        return Err(EnvError::Config(format!(
            "bench needs steps >= 1 and num_envs >= 1, got {steps} and {num_envs}"
        )));
    }
    let mut env = GymEnv::new(&cfg, 0)?;
    let python = env.python_loop_steps_per_s(steps, 0)?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let actions: Vec<Action> = (0..4096)
        .map(|_| env.action_space().sample(&mut rng))
        .collect();
    env.reset(Some(0))?;
    let t0 = Instant::now();
    for i in 0..steps as usize {
        let s = env.step(&actions[i % actions.len()])?;
        if s.terminated || s.truncated {
            env.reset(None)?;
        }
    }
    let single = steps as f64 / t0.elapsed().as_secs_f64();
    drop(env);

    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let workers = num_envs.min(cores);
    let mut v = GymVectorEnv::new(&cfg, None, num_envs, workers, 0)?;
    v.reset(Some(0))?;
    let batches: Vec<Vec<Action>> = (0..64)
        .map(|_| {
            (0..num_envs)
                .map(|_| v.single_action_space().sample(&mut rng))
                .collect()
        })
        .collect();
    let rounds = (steps / num_envs as u64).max(1);
    let t0 = Instant::now();
    for i in 0..rounds as usize {
        v.step(&batches[i % batches.len()])?;
    }
    let vector = (rounds * num_envs as u64) as f64 / t0.elapsed().as_secs_f64();
    Ok(Some(BridgeBench {
        env: id.to_string(),
        steps,
        python_loop_steps_per_s: python.round(),
        single_steps_per_s: single.round(),
        single_overhead_us_per_step: ((1.0 / single - 1.0 / python) * 1e6 * 100.0).round() / 100.0,
        vector_num_envs: num_envs,
        vector_num_workers: workers,
        vector_steps_per_s: vector.round(),
    }))
}
