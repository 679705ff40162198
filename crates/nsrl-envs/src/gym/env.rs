//! [`GymEnv`]: one Gymnasium environment in its own worker process, behind
//! nsrl's [`Env`] trait.

use super::config::GymConfig;
use super::protocol::{self, op, MadeInfo, ObsDtype, Reader};
use super::worker::Worker;
use crate::env::{check_action, Action, Env, EnvError, HiddenParam, Info, Phase, Step};
use crate::params::check_param;
use crate::space::Space;

/// A Gymnasium environment served by a Python worker.
///
/// Seeding: the seed given to [`GymEnv::new`] is passed to the first
/// `reset(None)` (so a fresh environment is deterministic, as nsrl's native
/// ones are); `reset(Some(s))` calls Gymnasium's `reset(seed=s)`; later
/// `reset(None)` calls continue Gymnasium's own RNG stream.
pub struct GymEnv {
    id: String,
    worker: Worker,
    made: MadeInfo,
    obs_len: usize,
    pending_seed: Option<u64>,
    phase: Phase,
    buf: Vec<u8>,
}

impl GymEnv {
    /// Starts a worker and makes the environment `cfg` describes.
    pub fn new(cfg: &GymConfig, seed: u64) -> Result<Self, EnvError> {
        cfg.check()?;
        let mut worker = Worker::spawn(cfg, format!("gym worker for '{}'", cfg.id))?;
        let made = make_in(&mut worker, cfg, 1)?;
        Ok(GymEnv {
            id: format!("gym:{}", cfg.id),
            obs_len: made.obs_space.flat_dim(),
            worker,
            made,
            pending_seed: Some(seed),
            phase: Phase::NotReset,
            buf: Vec::with_capacity(64),
        })
    }

    /// The worker's process id (tests use it to kill the worker).
    pub fn worker_pid(&self) -> u32 {
        self.worker.pid()
    }

    /// The last line the worker wrote to stderr.
    pub fn worker_last_stderr(&self) -> String {
        self.worker.last_stderr()
    }

    /// Times the pure-Python loop (`env.step(env.action_space.sample())`,
    /// resetting at episode ends) on a fresh copy of this environment inside
    /// the worker; returns steps per second.
    pub fn python_loop_steps_per_s(&mut self, steps: u64, seed: u64) -> Result<f64, EnvError> {
        let body = serde_json::json!({"steps": steps, "seed": seed}).to_string();
        let a = self.worker.request(op::BENCH, body.as_bytes(), b'b')?;
        let v: serde_json::Value = serde_json::from_slice(&a[1..])
            .map_err(|e| EnvError::Bridge(format!("malformed bench answer: {e}")))?;
        v.get("steps_per_s")
            .and_then(serde_json::Value::as_f64)
            .ok_or_else(|| EnvError::Bridge("bench answer without steps_per_s".into()))
    }
}

/// Sends `MAKE` for `n` copies and decodes the answer.
pub(crate) fn make_in(
    worker: &mut Worker,
    cfg: &GymConfig,
    n: usize,
) -> Result<MadeInfo, EnvError> {
    let body = serde_json::json!({"id": cfg.id, "kwargs": cfg.kwargs, "num_envs": n}).to_string();
    let a = worker.request(op::MAKE, body.as_bytes(), b'O')?;
    let v: serde_json::Value = serde_json::from_slice(&a[1..])
        .map_err(|e| EnvError::Bridge(format!("malformed make answer: {e}")))?;
    protocol::made_from_json(&v)
}

/// Sends `SET_ATTR` (for `env`, or all envs of the worker) and returns the
/// value now stored.
pub(crate) fn set_attr_in(
    worker: &mut Worker,
    env: Option<usize>,
    name: &str,
    value: f64,
) -> Result<f64, EnvError> {
    let body = serde_json::json!({"env": env, "name": name, "value": value}).to_string();
    let a = worker.request(op::SET_ATTR, body.as_bytes(), b'a')?;
    let v: serde_json::Value = serde_json::from_slice(&a[1..])
        .map_err(|e| EnvError::Bridge(format!("malformed set_attr answer: {e}")))?;
    v.get("value")
        .and_then(serde_json::Value::as_f64)
        .ok_or_else(|| EnvError::Bridge("set_attr answer without value".into()))
}

fn check_finite(obs: &[f32], reward: f64, dtype: ObsDtype) -> Result<(), EnvError> {
    if !reward.is_finite() {
        return Err(EnvError::NonFinite(format!("reward {reward}")));
    }
    if dtype == ObsDtype::F32 && obs.iter().any(|x| x.is_nan()) {
        return Err(EnvError::NonFinite("NaN in the observation".into()));
    }
    Ok(())
}

impl Env for GymEnv {
    fn id(&self) -> &str {
        &self.id
    }

    fn observation_space(&self) -> &Space {
        &self.made.obs_space
    }

    fn action_space(&self) -> &Space {
        &self.made.act_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
        let seed = seed.or(self.pending_seed.take());
        self.pending_seed = None;
        self.buf.clear();
        self.buf.extend_from_slice(&1u32.to_le_bytes());
        self.buf.extend_from_slice(&0u32.to_le_bytes());
        self.buf.push(seed.is_some() as u8);
        self.buf.extend_from_slice(&seed.unwrap_or(0).to_le_bytes());
        let body = std::mem::take(&mut self.buf);
        let a = self.worker.request(op::RESET, &body, b'r');
        self.buf = body;
        let a = a?;
        let mut r = Reader::new(&a, 1);
        let mut obs = Vec::with_capacity(self.obs_len);
        r.obs(self.made.obs_dtype, self.obs_len, &mut obs)?;
        let info = Info {
            extra: r.extras()?,
            ..Info::default()
        };
        self.phase = Phase::Running;
        Ok((obs, info))
    }

    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        self.phase.check_step()?;
        check_action(&self.made.act_space, action)?;
        self.buf.clear();
        self.buf.extend_from_slice(&1u32.to_le_bytes());
        self.buf.extend_from_slice(&0u32.to_le_bytes());
        self.buf.push(0); // no autoreset
        protocol::put_action(&mut self.buf, action);
        let body = std::mem::take(&mut self.buf);
        let a = self.worker.request(op::STEP, &body, b's');
        self.buf = body;
        let a = a?;
        let mut r = Reader::new(&a, 1);
        let reward = r.f64()?;
        let terminated = r.u8()? != 0;
        let truncated = r.u8()? != 0;
        let _reset_done = r.u8()?;
        let mut obs = Vec::with_capacity(self.obs_len);
        r.obs(self.made.obs_dtype, self.obs_len, &mut obs)?;
        let extra = r.extras()?;
        check_finite(&obs, reward, self.made.obs_dtype)?;
        if terminated || truncated {
            self.phase = Phase::Done;
        }
        Ok(Step {
            obs,
            reward,
            terminated,
            truncated,
            info: Info {
                extra,
                ..Info::default()
            },
        })
    }

    fn hidden_params(&self) -> Vec<HiddenParam> {
        self.made.params.clone()
    }

    fn set_param(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        let i = check_param(&self.id, &self.made.params, name, value)?;
        let stored = set_attr_in(&mut self.worker, Some(0), name, value)?;
        self.made.params[i].value = stored;
        Ok(())
    }

    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        let Some(dim) = self.made.state_dim else {
            return Err(EnvError::Unsupported(format!(
                "environment '{}' has no settable physical state",
                self.id
            )));
        };
        if state.len() != dim || state.iter().any(|x| !x.is_finite()) {
            return Err(EnvError::InvalidState(format!(
                "'{}' needs {dim} finite values, got {state:?}",
                self.id
            )));
        }
        if self.phase == Phase::NotReset {
            // As the native envs: a state may be set before the first reset.
            self.reset(None)?;
        }
        let body = serde_json::json!({"env": 0, "state": state}).to_string();
        let a = self.worker.request(op::SET_STATE, body.as_bytes(), b't')?;
        let mut obs = Vec::with_capacity(self.obs_len);
        Reader::new(&a, 1).obs(self.made.obs_dtype, self.obs_len, &mut obs)?;
        self.phase = Phase::Running;
        Ok(obs)
    }

    fn max_episode_steps(&self) -> Option<u64> {
        self.made.max_episode_steps
    }
}
