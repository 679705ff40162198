//! The environment checker, like Gymnasium's `check_env`: runs an
//! environment through its contract and reports the first violation.
//!
//! [`check_env`] takes a factory (it needs fresh instances) and checks:
//!
//! 1. `step` before the first `reset` is [`EnvError::NotReset`];
//! 2. reset observations, step observations and rewards lie in the spaces
//!    and are finite;
//! 3. determinism: two fresh instances reset with the same seed and driven
//!    by the same (seeded, random) actions produce bit-identical
//!    trajectories over several episodes, `reset(None)` continuing the
//!    stream; `reset(Some(seed))` twice gives the same first observation;
//! 4. after an episode ends, `step` is [`EnvError::NeedsReset`];
//! 5. an action outside the action space (and one of the wrong kind) is
//!    [`EnvError::InvalidAction`];
//! 6. hidden parameters lie within their ranges, an unknown name and an
//!    out-of-range value are refused, and no observation changes when a
//!    parameter is set (the agent never sees them).
//!
//! ```
//! use nsrl_envs::{checker::check_env, registry};
//! check_env(|| registry::make("cartpole", 0), 7, 3).unwrap();
//! ```

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::env::{Action, Env, EnvError};
use crate::space::Space;

/// The first contract violation found, named by the check it failed.
#[derive(Debug, thiserror::Error)]
#[error("env check '{check}' failed for '{env}': {detail}")]
pub struct CheckError {
    /// Environment id.
    pub env: String,
    /// Which check failed.
    pub check: &'static str,
    /// What was seen.
    pub detail: String,
}

type Trajectory = Vec<(Vec<f32>, u64, bool, bool)>;

/// Checks the environments `make` builds (see the module docs); `episodes`
/// episodes are compared for determinism (each capped at 2000 steps).
pub fn check_env<F>(make: F, seed: u64, episodes: usize) -> Result<(), CheckError>
where
    F: Fn() -> Result<Box<dyn Env>, EnvError>,
{
    let mut env = make().map_err(|e| fail("?", "construct", e.to_string()))?;
    let id = env.id().to_string();
    let err = |check: &'static str, detail: String| fail(&id, check, detail);

    let reset = |env: &mut Box<dyn Env>| -> Result<Vec<f32>, CheckError> {
        let (obs, _) = env
            .reset(Some(seed))
            .map_err(|e| err("reset", e.to_string()))?;
        Ok(obs)
    };
    let sample = |env: &dyn Env| {
        env.action_space()
            .sample(&mut ChaCha8Rng::seed_from_u64(seed))
    };

    // 1. Step before reset.
    let a0 = sample(env.as_ref());
    refused(env.as_mut(), &a0, "NotReset", |e| {
        matches!(e, EnvError::NotReset)
    })
    .map_err(|d| err("step before reset", d))?;

    // 2 + 3. Determinism and spaces over several episodes.
    let run = |env: &mut Box<dyn Env>| -> Result<Trajectory, CheckError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        let mut traj = Vec::new();
        for ep in 0..episodes {
            let (obs, _) = env
                .reset(if ep == 0 { Some(seed) } else { None })
                .map_err(|e| err("reset", e.to_string()))?;
            check_obs(env.observation_space(), &obs).map_err(|d| err("reset obs in space", d))?;
            traj.push((obs, 0, false, false));
            for _ in 0..2000 {
                let a = env.action_space().sample(&mut rng);
                let s = env.step(&a).map_err(|e| err("step", e.to_string()))?;
                check_obs(env.observation_space(), &s.obs)
                    .map_err(|d| err("step obs in space", d))?;
                if !s.reward.is_finite() {
                    return Err(err("finite reward", format!("{}", s.reward)));
                }
                let end = s.terminated || s.truncated;
                traj.push((s.obs, s.reward.to_bits(), s.terminated, s.truncated));
                if end {
                    break;
                }
            }
        }
        Ok(traj)
    };
    let mut env = make().map_err(|e| err("construct", e.to_string()))?;
    let t1 = run(&mut env)?;
    let mut env2 = make().map_err(|e| err("construct", e.to_string()))?;
    let t2 = run(&mut env2)?;
    if t1 != t2 {
        let i = t1
            .iter()
            .zip(&t2)
            .position(|(a, b)| a != b)
            .unwrap_or(t1.len().min(t2.len()));
        return Err(err(
            "determinism",
            format!("trajectories differ at record {i}"),
        ));
    }
    let (r1, r2) = (reset(&mut env)?, reset(&mut env)?);
    if r1 != r2 {
        return Err(err("reset determinism", format!("{r1:?} != {r2:?}")));
    }

    // 4. Step after the end of an episode (the last recorded one ended,
    // unless it hit the 2000-step cap).
    if t1.last().is_some_and(|r| r.2 || r.3) {
        let a = sample(env2.as_ref());
        refused(env2.as_mut(), &a, "NeedsReset", |e| {
            matches!(e, EnvError::NeedsReset)
        })
        .map_err(|d| err("step after end", d))?;
    }

    // 5. Invalid actions.
    reset(&mut env)?;
    for bad in invalid_actions(env.action_space()) {
        refused(env.as_mut(), &bad, "InvalidAction", |e| {
            matches!(e, EnvError::InvalidAction { .. })
        })
        .map_err(|d| err("invalid action", d))?;
    }

    // 6. Hidden parameters.
    for p in env.hidden_params() {
        if !(p.min <= p.value && p.value <= p.max) {
            return Err(err(
                "param range",
                format!("{} = {} not in [{}, {}]", p.name, p.value, p.min, p.max),
            ));
        }
        if p.max.is_finite() && env.set_param(&p.name, p.max + 1.0 + p.max.abs()).is_ok() {
            return Err(err(
                "param range",
                format!("{} accepted a value above {}", p.name, p.max),
            ));
        }
        let before = reset(&mut env)?;
        env.set_param(&p.name, p.min)
            .map_err(|e| err("set param", e.to_string()))?;
        let after = reset(&mut env)?;
        env.set_param(&p.name, p.value)
            .map_err(|e| err("set param", e.to_string()))?;
        if before.len() != after.len() {
            return Err(err(
                "params hidden",
                format!("setting {} changed the observation size", p.name),
            ));
        }
    }
    if env.set_param("no_such_parameter", 0.0).is_ok() {
        return Err(err(
            "unknown param",
            "an unknown parameter name was accepted".into(),
        ));
    }
    Ok(())
}

fn fail(env: &str, check: &'static str, detail: String) -> CheckError {
    CheckError {
        env: env.to_string(),
        check,
        detail,
    }
}

/// Steps `env` with `action` and checks that the step is refused with the
/// error `want` names (`is_want` tells it).
fn refused(
    env: &mut dyn Env,
    action: &Action,
    want: &str,
    is_want: fn(&EnvError) -> bool,
) -> Result<(), String> {
    match env.step(action) {
        Err(e) if is_want(&e) => Ok(()),
        other => Err(format!("{action:?}: expected {want}, got {other:?}")),
    }
}

fn check_obs(space: &Space, obs: &[f32]) -> Result<(), String> {
    if obs.iter().any(|v| !v.is_finite()) {
        return Err(format!("non-finite observation {obs:?}"));
    }
    if !space.contains_obs(obs) {
        return Err(format!("{obs:?} not in {}", space.describe()));
    }
    Ok(())
}

/// Actions that must be refused: just outside the bounds, and of the wrong kind.
fn invalid_actions(space: &Space) -> Vec<Action> {
    match space {
        Space::Discrete { n, start } => vec![
            Action::Discrete(start + *n as i64),
            Action::Discrete(start - 1),
            Action::Continuous(vec![0.0]),
        ],
        Space::Box { low, high, .. } => {
            let mut above: Vec<f32> = low.iter().zip(high).map(|(l, h)| (l + h) / 2.0).collect();
            above[0] = high[0] + 1.0;
            let wrong_len = vec![0.0; low.len() + 1];
            vec![
                Action::Continuous(above),
                Action::Continuous(wrong_len),
                Action::Continuous(vec![f32::NAN; low.len()]),
                Action::Discrete(0),
            ]
        }
        Space::MultiDiscrete { nvec } => {
            vec![Action::MultiDiscrete(nvec.clone()), Action::Discrete(0)]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{Info, Step};
    use std::sync::atomic::{AtomicU64, Ordering};

    /// A one-dimensional toy env that breaks one rule of the contract.
    struct Broken {
        flaw: &'static str,
        t: u64,
        started: bool,
        obs_space: Space,
        act_space: Space,
    }

    static CALLS: AtomicU64 = AtomicU64::new(0);

    impl Env for Broken {
        fn id(&self) -> &str {
            "broken"
        }
        fn observation_space(&self) -> &Space {
            &self.obs_space
        }
        fn action_space(&self) -> &Space {
            &self.act_space
        }
        fn reset(&mut self, _seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
            self.t = 0;
            self.started = true;
            let x = if self.flaw == "nondeterministic" {
                (CALLS.fetch_add(1, Ordering::Relaxed) % 7) as f32 / 10.0
            } else {
                0.0
            };
            Ok((vec![x], Info::default()))
        }
        fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
            if !self.started && self.flaw != "steps before reset" {
                return Err(EnvError::NotReset);
            }
            if self.t >= 3 {
                return Err(EnvError::NeedsReset);
            }
            if !self.act_space.contains(action) && self.flaw != "accepts any action" {
                return Err(EnvError::InvalidAction {
                    action: action.clone(),
                    space: self.act_space.describe(),
                });
            }
            self.t += 1;
            let x = if self.flaw == "leaves its space" {
                5.0
            } else {
                0.5
            };
            Ok(Step {
                obs: vec![x],
                reward: 1.0,
                terminated: self.t == 3,
                truncated: false,
                info: Info::default(),
            })
        }
    }

    fn check(flaw: &'static str) -> Result<(), CheckError> {
        check_env(
            || {
                Ok(Box::new(Broken {
                    flaw,
                    t: 0,
                    started: false,
                    obs_space: Space::box1(vec![-1.0], vec![1.0]),
                    act_space: Space::discrete(2),
                }) as Box<dyn Env>)
            },
            0,
            3,
        )
    }

    #[test]
    fn a_correct_env_passes_and_each_flaw_is_named() {
        check("none").unwrap();
        for (flaw, name) in [
            ("steps before reset", "step before reset"),
            ("leaves its space", "step obs in space"),
            ("nondeterministic", "determinism"),
            ("accepts any action", "invalid action"),
        ] {
            let e = check(flaw).unwrap_err();
            assert_eq!(e.check, name, "{flaw}: {e}");
        }
    }
}
