//! `nsrl._nsrl.NativeEnv` and `NativeVectorEnv`: nsrl's native
//! environments (`nsrl env list`: CartPole-NS and the classic-control set)
//! stepped from Python, one at a time or `n` copies per call. The Python
//! package wraps them as Gymnasium environments (`nsrl/…` ids).

use numpy::prelude::*;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use nsrl_envs::registry::NATIVE_IDS;
use nsrl_envs::{Action, Env, EnvOverrides, Info, Space, SyncVectorEnv, VectorEnv};

use crate::convert::value_error;

/// Parses overrides given as JSON text (`EnvOverrides`: `params`,
/// `schedule`, `max_episode_steps`).
fn overrides(json: Option<&str>) -> PyResult<EnvOverrides> {
    let o: EnvOverrides = match json {
        None => EnvOverrides::default(),
        Some(t) => serde_json::from_str(t)
            .map_err(|e| value_error(format!("invalid environment overrides: {e}")))?,
    };
    o.check().map_err(value_error)?;
    Ok(o)
}

/// Refuses ids that are not native (the bridged ones are Gymnasium
/// environments already).
fn native_id(id: &str) -> PyResult<()> {
    if NATIVE_IDS.iter().any(|(n, _)| *n == id) {
        return Ok(());
    }
    let known: Vec<&str> = NATIVE_IDS.iter().map(|(n, _)| *n).collect();
    Err(PyValueError::new_err(format!(
        "unknown native environment id '{id}'; known ids: {} (bridged ids such as gym:<ID> are Gymnasium environments already: use gymnasium.make)",
        known.join(", ")
    )))
}

/// A Python action as an element of `space`.
fn action(space: &Space, a: &Bound<'_, PyAny>) -> PyResult<Action> {
    match space {
        Space::Discrete { .. } => {
            let v = a.extract::<i64>().or_else(|_| {
                // A 0-d or one-element integer array.
                let arr = crate::array::float_array("action", a)?;
                let vals: Vec<f64> = arr
                    .try_readonly()
                    .map_err(crate::convert::value_error)?
                    .as_array()
                    .iter()
                    .copied()
                    .collect();
                match vals.as_slice() {
                    [x] if x.fract() == 0.0 => Ok(*x as i64),
                    _ => Err(PyTypeError::new_err(format!(
                        "action {} is not an integer of the action space {}",
                        a.repr()?,
                        space.describe()
                    ))),
                }
            })?;
            Ok(Action::Discrete(v))
        }
        Space::Box { .. } => {
            let arr = crate::array::float_array("action", a)?;
            let v: Vec<f32> = arr
                .try_readonly()
                .map_err(crate::convert::value_error)?
                .as_array()
                .iter()
                .map(|&x| x as f32)
                .collect();
            Ok(Action::Continuous(v))
        }
        Space::MultiDiscrete { .. } => Ok(Action::MultiDiscrete(a.extract::<Vec<u64>>()?)),
    }
}

/// Gymnasium's `info` dict of an nsrl step: `stage` (ground truth),
/// `episode` (`{"r", "l"}`) where set, and the numeric extras.
fn info_dict<'py>(py: Python<'py>, info: &Info) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("stage", info.stage)?;
    if let Some((r, l)) = info.episode {
        let e = PyDict::new(py);
        e.set_item("r", r)?;
        e.set_item("l", l)?;
        d.set_item("episode", e)?;
    }
    for (k, v) in &info.extra {
        d.set_item(k, v)?;
    }
    Ok(d)
}

/// One native environment.
#[pyclass(name = "NativeEnv", module = "nsrl._nsrl")]
pub struct PyEnv {
    env: std::sync::Mutex<Box<dyn Env>>,
    action_space: Space,
    observation_space: Space,
}

impl PyEnv {
    fn env(&mut self) -> &mut Box<dyn Env> {
        self.env.get_mut().unwrap_or_else(|e| e.into_inner())
    }
    fn with<R>(&self, f: impl FnOnce(&dyn Env) -> R) -> R {
        let g = self.env.lock().unwrap_or_else(|e| e.into_inner());
        f(g.as_ref())
    }
}

#[pymethods]
impl PyEnv {
    /// Makes native environment `id` (`nsrl env list`) with `seed` and
    /// optional overrides (JSON text of `params`, `schedule`,
    /// `max_episode_steps`, as an experiment file's `[env_overrides]`).
    #[new]
    #[pyo3(signature = (id, seed=0, overrides_json=None))]
    fn new(id: &str, seed: u64, overrides_json: Option<&str>) -> PyResult<Self> {
        native_id(id)?;
        let o = overrides(overrides_json)?;
        let env = nsrl_envs::make_with(id, seed, &o).map_err(value_error)?;
        Ok(PyEnv {
            action_space: env.action_space().clone(),
            observation_space: env.observation_space().clone(),
            env: std::sync::Mutex::new(env),
        })
    }

    /// Starts an episode (`seed` reseeds the environment's RNG); returns
    /// `(obs, info)`.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        let (obs, info) = self.env().reset(seed).map_err(value_error)?;
        Ok((PyArray1::from_vec(py, obs), info_dict(py, &info)?))
    }

    /// Applies `action`; returns `(obs, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let a = self::action(&self.action_space, action)?;
        let s = self.env().step(&a).map_err(value_error)?;
        Ok((
            PyArray1::from_vec(py, s.obs),
            s.reward,
            s.terminated,
            s.truncated,
            info_dict(py, &s.info)?,
        ))
    }

    /// Sets the exact physical state (after `reset`); returns its observation.
    fn set_state<'py>(
        &mut self,
        py: Python<'py>,
        state: Vec<f64>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let obs = self.env().set_state(&state).map_err(value_error)?;
        Ok(PyArray1::from_vec(py, obs))
    }

    /// Sets a hidden parameter (checked against its range).
    fn set_param(&mut self, name: &str, value: f64) -> PyResult<()> {
        self.env().set_param(name, value).map_err(value_error)
    }

    /// The hidden parameters: `(name, value, min, max)` each.
    fn hidden_params(&self) -> Vec<(String, f64, f64, f64)> {
        self.with(|e| {
            e.hidden_params()
                .into_iter()
                .map(|p| (p.name, p.value, p.min, p.max))
                .collect()
        })
    }

    /// The id.
    #[getter]
    fn id(&self) -> String {
        self.with(|e| e.id().to_string())
    }

    /// The observation space as JSON text.
    #[getter]
    fn observation_space_json(&self) -> String {
        serde_json::to_string(&self.observation_space).unwrap_or_default()
    }

    /// The action space as JSON text.
    #[getter]
    fn action_space_json(&self) -> String {
        serde_json::to_string(&self.action_space).unwrap_or_default()
    }

    /// The hidden stage in force (ground truth).
    #[getter]
    fn stage(&self) -> usize {
        self.with(|e| e.stage())
    }

    /// The schedule's change points (ground truth; empty when stationary).
    #[getter]
    fn change_points(&self) -> Vec<u64> {
        self.with(|e| e.change_points())
    }

    /// Episodes started, counted by the schedule (None when stationary).
    #[getter]
    fn episodes_started(&self) -> Option<u64> {
        self.with(|e| e.episodes_started())
    }

    /// The time limit.
    #[getter]
    fn max_episode_steps(&self) -> Option<u64> {
        self.with(|e| e.max_episode_steps())
    }
}

/// `n` copies of a native environment stepped in Rust, with same-step
/// autoreset (as SB3's `VecEnv`).
#[pyclass(name = "NativeVectorEnv", module = "nsrl._nsrl")]
pub struct PyVectorEnv {
    env: std::sync::Mutex<SyncVectorEnv>,
    action_space: Space,
    observation_space: Space,
    n: usize,
    obs_dim: usize,
}

impl PyVectorEnv {
    fn env(&mut self) -> &mut SyncVectorEnv {
        self.env.get_mut().unwrap_or_else(|e| e.into_inner())
    }
}

/// Rows of equal length as a 2-D NumPy array.
fn matrix<'py>(
    py: Python<'py>,
    rows: &[Vec<f32>],
    d: usize,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let flat: Vec<f32> = rows.iter().flatten().copied().collect();
    PyArray1::from_vec(py, flat).reshape([rows.len(), d])
}

/// What one vector step returns: observations, rewards, terminated,
/// truncated, the final observations (rows of zeros where no episode
/// ended), the finished episodes' returns (NaN where none), lengths and
/// stages (-1 where none), and each step's stage.
type VecStepTuple<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
);

#[pymethods]
impl PyVectorEnv {
    /// `n` copies of native id `id`, copy `i` seeded `seed + i`; with
    /// `share_schedule` the copies count change points together.
    #[new]
    #[pyo3(signature = (id, n, seed=0, overrides_json=None, share_schedule=false))]
    fn new(
        id: &str,
        n: usize,
        seed: u64,
        overrides_json: Option<&str>,
        share_schedule: bool,
    ) -> PyResult<Self> {
        native_id(id)?;
        if n == 0 || n > 100_000 {
            return Err(PyValueError::new_err(format!(
                "num_envs must be in 1..=100000, got {n}"
            )));
        }
        let o = overrides(overrides_json)?;
        let mut v = SyncVectorEnv::make_with(id, n, seed, &o).map_err(value_error)?;
        if share_schedule {
            v.share_schedule_if_scheduled().map_err(value_error)?;
        }
        let observation_space = v.single_observation_space().clone();
        Ok(PyVectorEnv {
            action_space: v.single_action_space().clone(),
            obs_dim: observation_space.flat_dim(),
            observation_space,
            n,
            env: std::sync::Mutex::new(v),
        })
    }

    /// Resets every copy (`seed`: copy `i` gets `seed + i`); returns the
    /// observations, shape `(n, obs_dim)`.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let obs = self.env().reset(seed).map_err(value_error)?;
        matrix(py, &obs, self.obs_dim)
    }

    /// Steps every copy with its action (`actions`: `n` integers for a
    /// discrete space, `(n, action_dim)` floats for a box).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<VecStepTuple<'py>> {
        let acts: Vec<Action> = match &self.action_space {
            Space::Discrete { .. } => {
                let v = crate::array::view("actions", actions, 1)?;
                let a = v.as_array();
                if a.len() != self.n {
                    return Err(PyValueError::new_err(format!(
                        "actions: expected {} actions, got {}",
                        self.n,
                        a.len()
                    )));
                }
                let mut out = Vec::with_capacity(self.n);
                for &x in a.iter() {
                    if x.fract() != 0.0 || !x.is_finite() {
                        return Err(PyValueError::new_err(format!(
                            "actions: {x} is not an integer of the action space {}",
                            self.action_space.describe()
                        )));
                    }
                    out.push(Action::Discrete(x as i64));
                }
                out
            }
            _ => {
                let v = crate::array::view("actions", actions, 2)?;
                let a = v.as_array();
                let rows: Vec<Vec<f32>> = if a.ndim() == 1 {
                    a.iter().map(|&x| vec![x as f32]).collect()
                } else {
                    a.outer_iter()
                        .map(|r| r.iter().map(|&x| x as f32).collect())
                        .collect()
                };
                if rows.len() != self.n {
                    return Err(PyValueError::new_err(format!(
                        "actions: expected {} rows of actions, got {}",
                        self.n,
                        rows.len()
                    )));
                }
                match &self.action_space {
                    Space::MultiDiscrete { .. } => rows
                        .into_iter()
                        .map(|r| Action::MultiDiscrete(r.iter().map(|&x| x as u64).collect()))
                        .collect(),
                    _ => rows.into_iter().map(Action::Continuous).collect(),
                }
            }
        };
        let d = self.obs_dim;
        let s = self.env().step(&acts).map_err(value_error)?;
        let final_obs: Vec<Vec<f32>> = s
            .final_obs
            .iter()
            .map(|o| o.clone().unwrap_or_else(|| vec![0.0; d]))
            .collect();
        let ret: Vec<f64> = s
            .episode
            .iter()
            .map(|e| e.map_or(f64::NAN, |e| e.ret))
            .collect();
        let len: Vec<i64> = s
            .episode
            .iter()
            .map(|e| e.map_or(-1, |e| e.length as i64))
            .collect();
        let ep_stage: Vec<i64> = s
            .episode
            .iter()
            .map(|e| e.map_or(-1, |e| e.stage as i64))
            .collect();
        let stage: Vec<i64> = s.info.iter().map(|i| i.stage as i64).collect();
        Ok((
            matrix(py, &s.obs, d)?,
            PyArray1::from_vec(py, s.reward),
            PyArray1::from_vec(py, s.terminated),
            PyArray1::from_vec(py, s.truncated),
            matrix(py, &final_obs, d)?,
            PyArray1::from_vec(py, ret),
            PyArray1::from_vec(py, len),
            PyArray1::from_vec(py, ep_stage),
            PyArray1::from_vec(py, stage),
        ))
    }

    /// Number of copies.
    #[getter]
    fn num_envs(&self) -> usize {
        self.n
    }

    /// The observation space of one copy, as JSON text.
    #[getter]
    fn observation_space_json(&self) -> String {
        serde_json::to_string(&self.observation_space).unwrap_or_default()
    }

    /// The action space of one copy, as JSON text.
    #[getter]
    fn action_space_json(&self) -> String {
        serde_json::to_string(&self.action_space).unwrap_or_default()
    }

    /// The hidden stage in force in each copy (ground truth).
    fn stages(&self) -> Vec<usize> {
        self.env.lock().map(|e| e.stages()).unwrap_or_default()
    }
}

/// The native ids with their descriptions.
#[pyfunction]
fn native_env_ids() -> Vec<(&'static str, &'static str)> {
    NATIVE_IDS.to_vec()
}

/// The hidden schedule of native id `id` as JSON text (`null` when
/// stationary): stages, change points, unit.
#[pyfunction]
fn schedule_json(id: &str) -> PyResult<String> {
    native_id(id)?;
    let s = nsrl_envs::registry::schedule_of(id, &EnvOverrides::default()).map_err(value_error)?;
    serde_json::to_string(&s).map_err(value_error)
}

/// Adds this module's items to `m`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEnv>()?;
    m.add_class::<PyVectorEnv>()?;
    m.add_function(wrap_pyfunction!(native_env_ids, m)?)?;
    m.add_function(wrap_pyfunction!(schedule_json, m)?)?;
    Ok(())
}
