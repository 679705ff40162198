//! The registry of environment ids: native classic-control environments
//! (with their Gymnasium time limits), the non-stationary CartPole presets
//! of the thesis, and the Gymnasium-bridged ids (asked first, through
//! [`crate::gym::make`]). [`schedule_of`] tells the hidden schedule an id
//! is made with, without making it; [`SyncVectorEnv::make`] and
//! [`SyncVectorEnv::make_with`] (copies of an id) are defined here too,
//! so that [`crate::vector`] does not depend on the registry.
//!
//! | id | what |
//! |---|---|
//! | `cartpole` | CartPole-v1, stationary (500-step limit) |
//! | `cartpole-ns` | Table 3.1: (gravity, masspole, force_mag) = (9.8, 0.1, 10) → (20, 10, 10) → (9.8, 0.1, 30), changes at episodes 500 and 1000 of 1500 |
//! | `cartpole-ns-3` | §3.4.4 pattern {1,2,3}: 3 stages of 500 episodes (the same as `cartpole-ns`) |
//! | `cartpole-ns-5` | pattern {1,2,1,2,1}: 5 stages of 300 episodes (changes every 300 of 1500) |
//! | `cartpole-ns-10` | pattern {3,2,1,3,2,3,1,3,1,2}: 10 stages of 150 episodes (changes every 150 of 1500) |
//! | `acrobot` | Acrobot-v1 (500-step limit) |
//! | `mountaincar` | MountainCar-v0 (200-step limit) |
//! | `mountaincar-continuous` | MountainCarContinuous-v0 (999-step limit) |
//! | `pendulum` | Pendulum-v1 (200-step limit) |
//! | `dmc-cartpole-balance`, `dmc-cartpole-swingup` | dm_control cartpole (native [`crate::control`]), 64×64×3 pixels, stationary (1000-step limit) |
//! | `dmc-cartpole-balance-ns`, `dmc-cartpole-swingup-ns` | the same with the skybox RGB (102,153,204) → (26,26,26) at episode 100 of 200 (balance) / 150 of 300 (swingup) |
//! | `…-32` of the four above | the same at 32×32×3 pixels |
//! | `dmc-cartpole-balance-state`, `dmc-cartpole-swingup-state` | stationary, dm_control's 5-d state observation instead of pixels |
//!
//! The `-ns` change points put the one change in the middle of training
//! (§6.4: "a change point is set at the middle stage of training"), after
//! PlaNet has converged on the first stage: Table 6.3 gives PlaNet/LLCD
//! 4.8·10⁴ steps to converge on balance and 1.2·10⁵ on swingup, i.e. 48 and
//! 120 episodes of 1000 environment steps, so the first stage lasts 100
//! (balance) and 150 (swingup) episodes and the preset total is twice that.
//! Image size is chosen by the id (`-32`); [`EnvOverrides`] has no image
//! size.
//!
//! The change-frequency presets keep the thesis's 1500-episode budget and
//! split it into equal stages, so more change points mean shorter stages
//! (the thesis: "the obtained reward will decrease for any method if the
//! environment changes frequently"); §3.4.4 does not state the spacing.
//!
//! ```
//! use nsrl_envs::{registry, Env};
//! let env = registry::make("cartpole-ns", 0).unwrap();
//! assert_eq!(env.change_points(), vec![500, 1000]);
//! assert!(registry::make("cartpol", 0).err().unwrap().to_string().contains("cartpole-ns"));
//! let schedule = registry::schedule_of("cartpole-ns", &Default::default()).unwrap();
//! assert_eq!(schedule.unwrap().change_points, env.change_points());
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::classic::{Acrobot, CartPole, ContinuousMountainCar, MountainCar, Pendulum};
use crate::control::cartpole::EPISODE_STEPS;
use crate::control::{DmcCartpole, ObsKind, Task};
use crate::env::{Env, EnvError, HiddenParam};
use crate::schedule::{Schedule, ScheduledEnv, Stage};
use crate::space::Space;
use crate::vector::SyncVectorEnv;
use crate::wrappers::TimeLimit;

/// The native ids with a one-line description each.
pub const NATIVE_IDS: [(&str, &str); 19] = [
    ("cartpole", "CartPole-v1 (Gymnasium dynamics), stationary"),
    (
        "cartpole-ns",
        "CartPole, Table 3.1: (gravity, masspole, force_mag) (9.8,0.1,10) -> (20,10,10) -> (9.8,0.1,30) at episodes 500, 1000 of 1500",
    ),
    ("cartpole-ns-3", "CartPole, stage pattern {1,2,3}, 500 episodes per stage (= cartpole-ns)"),
    ("cartpole-ns-5", "CartPole, stage pattern {1,2,1,2,1}, 300 episodes per stage (1500)"),
    (
        "cartpole-ns-10",
        "CartPole, stage pattern {3,2,1,3,2,3,1,3,1,2}, 150 episodes per stage (1500)",
    ),
    ("acrobot", "Acrobot-v1 (Gymnasium dynamics, rk4, book version)"),
    ("mountaincar", "MountainCar-v0 (Gymnasium dynamics)"),
    ("mountaincar-continuous", "MountainCarContinuous-v0 (Gymnasium dynamics)"),
    ("pendulum", "Pendulum-v1 (Gymnasium dynamics)"),
    (
        "dmc-cartpole-balance",
        "dm_control cartpole-balance (native MuJoCo-equivalent physics), 64x64x3 pixels, stationary",
    ),
    (
        "dmc-cartpole-swingup",
        "dm_control cartpole-swingup (native MuJoCo-equivalent physics), 64x64x3 pixels, stationary",
    ),
    (
        "dmc-cartpole-balance-ns",
        "dm_control cartpole-balance, 64x64x3 pixels, skybox RGB (102,153,204) -> (26,26,26) at episode 100 of 200",
    ),
    (
        "dmc-cartpole-swingup-ns",
        "dm_control cartpole-swingup, 64x64x3 pixels, skybox RGB (102,153,204) -> (26,26,26) at episode 150 of 300",
    ),
    ("dmc-cartpole-balance-32", "dmc-cartpole-balance at 32x32x3 pixels"),
    ("dmc-cartpole-swingup-32", "dmc-cartpole-swingup at 32x32x3 pixels"),
    ("dmc-cartpole-balance-ns-32", "dmc-cartpole-balance-ns at 32x32x3 pixels"),
    ("dmc-cartpole-swingup-ns-32", "dmc-cartpole-swingup-ns at 32x32x3 pixels"),
    (
        "dmc-cartpole-balance-state",
        "dm_control cartpole-balance, 5-d state observation (x, cos, sin, x_dot, theta_dot), stationary",
    ),
    (
        "dmc-cartpole-swingup-state",
        "dm_control cartpole-swingup, 5-d state observation (x, cos, sin, x_dot, theta_dot), stationary",
    ),
];

/// The skybox colours of the `dmc-cartpole-*-ns` presets: dm_control's
/// (102, 153, 204), then the darkest level of Fig. 6.11, (26, 26, 26).
pub fn skybox_stages() -> [Stage; 2] {
    let st = |r, g, b| Stage::new(&[("skybox_r", r), ("skybox_g", g), ("skybox_b", b)]);
    [st(102.0, 153.0, 204.0), st(26.0, 26.0, 26.0)]
}

/// How a `dmc-cartpole-*` id is made: the task, the observation (`None`
/// for state, else the image side) and, for `-ns`, `(change point, total)`
/// in episodes.
type DmcConfig = (Task, Option<usize>, Option<(u64, u64)>);

/// The configuration of a `dmc-cartpole-*` id (`None` for other ids).
fn dmc_config(id: &str) -> Option<DmcConfig> {
    let rest = id.strip_prefix("dmc-cartpole-")?;
    let (task, rest) = if let Some(r) = rest.strip_prefix("balance") {
        (Task::Balance, r)
    } else {
        (Task::Swingup, rest.strip_prefix("swingup")?)
    };
    let change = match task {
        Task::Balance => (100, 200),
        Task::Swingup => (150, 300),
    };
    Some(match rest {
        "" => (task, Some(64), None),
        "-ns" => (task, Some(64), Some(change)),
        "-32" => (task, Some(32), None),
        "-ns-32" => (task, Some(32), Some(change)),
        "-state" => (task, None, None),
        _ => return None,
    })
}

/// The three stages of Table 3.1 for CartPole: (gravity, masspole, force_mag).
pub fn cartpole_stages() -> [Stage; 3] {
    let st = |g, m, f| Stage::new(&[("gravity", g), ("masspole", m), ("force_mag", f)]);
    [st(9.8, 0.1, 10.0), st(20.0, 10.0, 10.0), st(9.8, 0.1, 30.0)]
}

/// The preset schedule of a native id, if it has one.
pub fn preset_schedule(id: &str) -> Option<Schedule> {
    let stages = cartpole_stages();
    // Patterns of §3.4.4, 1-based stage numbers converted to indices.
    let (pattern, per_stage): (&[usize], u64) = match id {
        "cartpole-ns" | "cartpole-ns-3" => (&[0, 1, 2], 500),
        "cartpole-ns-5" => (&[0, 1, 0, 1, 0], 300),
        "cartpole-ns-10" => (&[2, 1, 0, 2, 1, 2, 0, 2, 0, 1], 150),
        _ => {
            let (_, _, change) = dmc_config(id)?;
            let (at, total) = change?;
            return Some(Schedule::episodes(
                skybox_stages().to_vec(),
                vec![at],
                Some(total),
            ));
        }
    };
    Schedule::from_pattern(&stages, pattern, per_stage).ok()
}

/// What an experiment file may change about a registered id.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvOverrides {
    /// Hidden-parameter values set when the environment is made (after stage
    /// 0 is applied). They persist across stages, except that a stage naming
    /// the same parameter replaces it from its change point on.
    #[serde(default)]
    pub params: BTreeMap<String, f64>,
    /// A schedule replacing the id's preset (or added to a stationary id).
    #[serde(default)]
    pub schedule: Option<Schedule>,
    /// A time limit replacing the id's own (≥ 1).
    #[serde(default)]
    pub max_episode_steps: Option<u64>,
}

impl EnvOverrides {
    /// Checks the values that can be checked without an environment (the
    /// schedule's shape, the time limit); names and ranges are checked by
    /// [`make_with`].
    pub fn check(&self) -> Result<(), EnvError> {
        if let Some(s) = &self.schedule {
            s.check()?;
        }
        if self.max_episode_steps == Some(0) {
            return Err(EnvError::Config(
                "max_episode_steps must be >= 1, got 0".into(),
            ));
        }
        if let Some((k, v)) = self.params.iter().find(|(_, v)| !v.is_finite()) {
            return Err(EnvError::Config(format!(
                "params.{k} must be finite, got {v}"
            )));
        }
        Ok(())
    }
}

/// Everything `nsrl env list` shows about an id.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvInfo {
    /// The id.
    pub id: String,
    /// One-line description.
    pub description: String,
    /// Observation space (`None` for bridged presets, known only once made).
    pub observation_space: Option<Space>,
    /// Action space (`None` for bridged presets, known only once made).
    pub action_space: Option<Space>,
    /// Hidden parameters with their defaults and ranges.
    pub hidden_params: Vec<HiddenParam>,
    /// Time limit.
    pub max_episode_steps: Option<u64>,
    /// The preset schedule, if any.
    pub schedule: Option<Schedule>,
    /// Whether the id is served by the Gymnasium bridge.
    pub bridged: bool,
}

/// All known ids: native first, then the bridged presets.
pub fn ids() -> Vec<String> {
    NATIVE_IDS
        .iter()
        .map(|(id, _)| id.to_string())
        .chain(
            crate::gym::preset_ids()
                .into_iter()
                .map(|(id, _)| id.to_string()),
        )
        .collect()
}

fn unknown(id: &str) -> EnvError {
    EnvError::UnknownEnv {
        id: id.to_string(),
        known: format!("{}, or gym:<GymnasiumId>", ids().join(", ")),
    }
}

/// The native environment inside its time limit (Gymnasium's, unless
/// `limit` replaces it). Concrete `TimeLimit<Env>` types, so the wrapper's
/// step inlines the environment's.
fn native(id: &str, seed: u64, limit: Option<u64>) -> Option<Box<dyn Env>> {
    let lim = |default: u64| limit.unwrap_or(default);
    Some(match id {
        "cartpole" | "cartpole-ns" | "cartpole-ns-3" | "cartpole-ns-5" | "cartpole-ns-10" => {
            Box::new(TimeLimit::new(CartPole::new(seed), lim(500)))
        }
        "acrobot" => Box::new(TimeLimit::new(Acrobot::new(seed), lim(500))),
        "mountaincar" => Box::new(TimeLimit::new(MountainCar::new(seed), lim(200))),
        "mountaincar-continuous" => {
            Box::new(TimeLimit::new(ContinuousMountainCar::new(seed), lim(999)))
        }
        "pendulum" => Box::new(TimeLimit::new(Pendulum::new(seed), lim(200))),
        _ => {
            let (task, side, _) = dmc_config(id)?;
            let obs = match side {
                Some(s) => ObsKind::pixels(s, s).expect("registered image sizes are valid"),
                None => ObsKind::State,
            };
            let env = DmcCartpole::new(task, obs, seed).with_id(id);
            Box::new(TimeLimit::new(env, lim(EPISODE_STEPS)))
        }
    })
}

/// Makes the environment `id`; `seed` seeds its RNG (used by a first
/// `reset(None)`). Unknown ids list the known ones.
pub fn make(id: &str, seed: u64) -> Result<Box<dyn Env>, EnvError> {
    make_with(id, seed, &EnvOverrides::default())
}

/// The hidden schedule that [`make_with`] gives `id` with `overrides` (the
/// override's, else the id's preset; `None` for a stationary id), found
/// without making the environment (no Gymnasium worker is started). Errors
/// as `make_with` does for an unknown id, invalid overrides, or a schedule
/// given to a bridged preset that has its own.
pub fn schedule_of(id: &str, overrides: &EnvOverrides) -> Result<Option<Schedule>, EnvError> {
    overrides.check()?;
    let preset = match crate::gym::config_of(id)? {
        Some((_, Some(_))) if overrides.schedule.is_some() => {
            return Err(EnvError::Config(format!(
                "'{id}' is a preset with its own schedule; to give a schedule, use its \
                 base Gymnasium id (gym:<GymnasiumId>) instead"
            )))
        }
        Some((_, bridged)) => bridged,
        None if NATIVE_IDS.iter().any(|(n, _)| *n == id) => preset_schedule(id),
        None => return Err(unknown(id)),
    };
    Ok(overrides.schedule.clone().or(preset))
}

/// A fixed parameter value of an experiment's overrides that a stage of
/// its schedule sets again.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplacedParam {
    /// The parameter's name.
    pub param: String,
    /// The first stage (index, ≥ 1) that names it.
    pub stage: usize,
    /// That stage's change point.
    pub at: u64,
    /// What the change point counts.
    pub unit: crate::schedule::Unit,
}

/// The fixed parameter values of `overrides` that a later stage of `id`'s
/// schedule replaces, in parameter order: such a `params` value holds only
/// until that change point, so an experiment meant to be stationary at it
/// is not.
pub fn replaced_params(id: &str, overrides: &EnvOverrides) -> Result<Vec<ReplacedParam>, EnvError> {
    let Some(s) = schedule_of(id, overrides)? else {
        return Ok(Vec::new());
    };
    Ok(overrides
        .params
        .keys()
        .filter_map(|k| {
            (1..s.stages.len())
                .find(|&i| s.stages[i].params.contains_key(k))
                .map(|i| ReplacedParam {
                    param: k.clone(),
                    stage: i,
                    at: s.change_points[i - 1],
                    unit: s.unit,
                })
        })
        .collect())
}

/// Makes `id` with an experiment's overrides: its own schedule, fixed
/// parameter values, time limit.
pub fn make_with(id: &str, seed: u64, overrides: &EnvOverrides) -> Result<Box<dyn Env>, EnvError> {
    // Checks the id and the overrides before any worker starts.
    let schedule = schedule_of(id, overrides)?;
    let (mut env, added): (Box<dyn Env>, Option<Schedule>) =
        if let Some(env) = crate::gym::make(id, seed)? {
            // A bridged preset's own schedule is inside `env` already, under
            // the time limit; only an overriding schedule is added on top.
            let env = match overrides.max_episode_steps {
                Some(m) => Box::new(TimeLimit::new(env, m)) as Box<dyn Env>,
                None => env,
            };
            (env, overrides.schedule.clone())
        } else {
            let env = native(id, seed, overrides.max_episode_steps).ok_or_else(|| unknown(id))?;
            (env, schedule)
        };
    if let Some(s) = added {
        env = Box::new(ScheduledEnv::new(env, s)?.with_id(id));
    }
    for (k, &v) in &overrides.params {
        env.set_param(k, v)?;
    }
    Ok(env)
}

impl SyncVectorEnv {
    /// `n` copies of registry id `id`, copy `i` made with seed `seed + i`.
    pub fn make(id: &str, n: usize, seed: u64) -> Result<Self, EnvError> {
        Self::make_with(id, n, seed, &EnvOverrides::default())
    }

    /// `n` copies of `id` with an experiment's overrides (each copy has its
    /// own schedule counter), copy `i` made with seed `seed + i`.
    pub fn make_with(
        id: &str,
        n: usize,
        seed: u64,
        overrides: &EnvOverrides,
    ) -> Result<Self, EnvError> {
        if n == 0 {
            return Err(EnvError::Config("num_envs must be >= 1, got 0".into()));
        }
        let envs = (0..n as u64)
            .map(|i| make_with(id, seed.wrapping_add(i), overrides))
            .collect::<Result<Vec<_>, _>>()?;
        Self::new(envs)
    }
}

/// Describes every native id and every bridged preset (bridged presets are
/// not started, so their spaces are unknown here; their schedules are
/// known).
pub fn list() -> Vec<EnvInfo> {
    let mut out: Vec<EnvInfo> = NATIVE_IDS
        .iter()
        .map(|(id, desc)| {
            let env = make(id, 0).expect("every native id is constructible");
            EnvInfo {
                id: id.to_string(),
                description: desc.to_string(),
                observation_space: Some(env.observation_space().clone()),
                action_space: Some(env.action_space().clone()),
                hidden_params: env.hidden_params(),
                max_episode_steps: env.max_episode_steps(),
                schedule: preset_schedule(id),
                bridged: false,
            }
        })
        .collect();
    out.extend(
        crate::gym::preset_ids()
            .into_iter()
            .map(|(id, desc)| EnvInfo {
                id: id.to_string(),
                description: desc.to_string(),
                observation_space: None,
                action_space: None,
                hidden_params: Vec::new(),
                max_episode_steps: None,
                schedule: schedule_of(id, &EnvOverrides::default()).ok().flatten(),
                bridged: true,
            }),
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_have_the_documented_change_points() {
        let cp = |id| make(id, 0).unwrap().change_points();
        assert_eq!(cp("cartpole-ns"), vec![500, 1000]);
        assert_eq!(cp("cartpole-ns-3"), vec![500, 1000]);
        assert_eq!(cp("cartpole-ns-5"), vec![300, 600, 900, 1200]);
        assert_eq!(
            cp("cartpole-ns-10"),
            (1..10).map(|k| 150 * k).collect::<Vec<_>>()
        );
        assert!(cp("cartpole").is_empty());
        let s = preset_schedule("cartpole-ns-10").unwrap();
        // Pattern {3,2,1,...}: the first stage is Table 3.1's stage 3 (force 30).
        assert_eq!(s.stages[0].params["force_mag"], 30.0);
        assert_eq!(s.total, Some(1500));
    }

    #[test]
    fn unknown_ids_and_params_are_explained() {
        let e = make("nope", 0).err().unwrap().to_string();
        assert!(
            e.contains("cartpole, cartpole-ns") && e.contains("pendulum"),
            "{e}"
        );
        let ov = EnvOverrides {
            params: [("gravity".to_string(), -1.0)].into(),
            ..Default::default()
        };
        assert!(make_with("cartpole", 0, &ov)
            .err()
            .unwrap()
            .to_string()
            .contains("[0, 100]"));
    }

    #[test]
    fn overrides_replace_limit_and_schedule() {
        let ov: EnvOverrides = toml_like(
            r#"{"max_episode_steps": 7, "params": {"velocity_noise_std": 0.05},
                "schedule": {"stages": [{"gravity": 9.8}, {"gravity": 15.0}], "change_points": [4]}}"#,
        );
        let env = make_with("cartpole", 0, &ov).unwrap();
        assert_eq!(env.max_episode_steps(), Some(7));
        assert_eq!(env.change_points(), vec![4]);
        assert_eq!(env.id(), "cartpole");
    }

    #[test]
    fn schedule_of_names_the_schedule_make_with_applies() {
        let none = EnvOverrides::default();
        let preset = schedule_of("cartpole-ns-5", &none).unwrap().unwrap();
        assert_eq!(preset.change_points, vec![300, 600, 900, 1200]);
        assert_eq!(schedule_of("pendulum", &none).unwrap(), None);
        let ov = toml_like(
            r#"{"schedule": {"stages": [{"gravity": 9.8}, {"gravity": 15.0}], "change_points": [4]}}"#,
        );
        let own = schedule_of("cartpole-ns", &ov).unwrap().unwrap();
        assert_eq!(
            own.change_points,
            make_with("cartpole-ns", 0, &ov).unwrap().change_points()
        );
        assert!(matches!(
            schedule_of("nope", &none),
            Err(EnvError::UnknownEnv { .. })
        ));
        // Bridged presets: known without starting a worker, and a second
        // schedule is refused before one would start.
        let lunar = schedule_of("lunarlander-ns", &none).unwrap().unwrap();
        assert_eq!(lunar.change_points, vec![500, 1000]);
        let e = make_with("lunarlander-ns", 0, &ov)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("its own schedule"), "{e}");
        let bridged = list().into_iter().find(|i| i.id == "lunarlander-ns");
        assert_eq!(bridged.unwrap().schedule, Some(lunar));
    }

    fn toml_like(json: &str) -> EnvOverrides {
        serde_json::from_str(json).unwrap()
    }

    #[test]
    fn overrides_a_stage_replaces_are_named() {
        // Every stage of cartpole-ns sets gravity, masspole and force_mag
        // (Table 3.1; changes at episodes 500 and 1000); tau is in none.
        let ov = EnvOverrides {
            params: [("gravity".to_string(), 5.0), ("tau".to_string(), 0.01)].into(),
            ..Default::default()
        };
        assert_eq!(
            replaced_params("cartpole-ns", &ov).unwrap(),
            vec![ReplacedParam {
                param: "gravity".into(),
                stage: 1,
                at: 500,
                unit: crate::schedule::Unit::Episodes
            }]
        );
        assert!(replaced_params("cartpole", &ov).unwrap().is_empty());
    }

    #[test]
    fn list_covers_every_native_id() {
        let l = list();
        for (id, _) in NATIVE_IDS {
            let info = l.iter().find(|i| i.id == id).unwrap();
            assert!(
                info.observation_space.is_some() && !info.hidden_params.is_empty(),
                "{id}"
            );
        }
    }
}
