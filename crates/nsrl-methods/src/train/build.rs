//! Building a run's learner and environments from its spec, and bringing a
//! fresh vector env back to where a PPO or SAC run left it on resume.

use nsrl_agents::ppo::{LrHorizon, Ppo};
use nsrl_agents::sac::Sac;
use nsrl_agents::AgentError;
use nsrl_envs::{SyncVectorEnv, VectorEnv};

use super::{Agent, PlanetRun, TrainSpec};
use crate::error::Result;

/// The learner and vector env a spec describes. Bridged (Gymnasium) ids get
/// a worker-backed vector env with up to two Python workers, so the
/// environments step on the second core while the learner uses the first
/// (a preset's schedule then applies to each sub-env by its own episode
/// count); native ids step in-process, their schedules counting the episodes
/// of all sub-envs together.
pub fn build(spec: &TrainSpec) -> Result<(Ppo, Box<dyn VectorEnv>)> {
    match build_agent(spec)? {
        (Agent::Ppo(p), Some(envs)) => Ok((*p, envs)),
        _ => {
            Err(AgentError::config("algo", &spec.algo, "ppo (train::build builds PPO runs)").into())
        }
    }
}

/// The learner (PPO, SAC or PlaNet) and the vector env a spec describes
/// (see [`build`]; `None` for PlaNet, whose run holds its one env).
pub(super) fn build_agent(spec: &TrainSpec) -> Result<(Agent, Option<Box<dyn VectorEnv>>)> {
    if spec.algo == "planet" {
        return Ok((Agent::Planet(Box::new(PlanetRun::new(spec)?)), None));
    }
    let n = spec.n_envs();
    let envs: Box<dyn VectorEnv> =
        match nsrl_envs::gym::make_vector(&spec.env, n, n.min(2), spec.seed)? {
            Some(v) => v,
            None => {
                let mut v = SyncVectorEnv::make(&spec.env, n, spec.seed)?;
                v.share_schedule_if_scheduled()?;
                Box::new(v)
            }
        };
    let obs = envs.single_observation_space().clone();
    let act = envs.single_action_space().clone();
    if spec.algo == "sac" {
        let sac = Sac::new(spec.sac_config(), &obs, &act, spec.seed)?;
        return Ok((Agent::Sac(Box::new(sac)), Some(envs)));
    }
    let mut ppo = Ppo::new(spec.ppo.clone(), &obs, &act, spec.seed)?;
    ppo.set_lr_horizon(if spec.steps > 0 {
        LrHorizon::Steps(spec.steps)
    } else {
        LrHorizon::Episodes(spec.episodes)
    });
    Ok((Agent::Ppo(Box::new(ppo)), Some(envs)))
}

/// Brings a fresh vector env to the state the learner left its envs in, by
/// resetting it with the learner's seed and replaying `actions`
/// (`[steps, n_envs · act_dim]`, stored actions).
pub(super) fn replay(agent: &Agent, envs: &mut dyn VectorEnv, actions: &[f32]) -> Result<()> {
    let (want, seed, ad) = match agent {
        Agent::Ppo(p) => (
            p.current_obs().map(|o| o.to_vec()),
            p.env_seed(),
            p.net().action_kind().stored_dim(),
        ),
        Agent::Sac(s) => (s.current_obs(), s.seed(), s.stored_action_dim()),
        Agent::Planet(_) => return Ok(()),
    };
    let Some(want) = want else {
        return Ok(());
    };
    let to_env = |a: &[f32]| match agent {
        Agent::Ppo(p) => p.net().action_kind().to_env_action(a),
        Agent::Sac(s) => s.env_action(a),
        Agent::Planet(_) => unreachable!("returned above"),
    };
    let n = envs.num_envs();
    let mut obs = envs.reset(Some(seed))?;
    for step in actions.chunks(n * ad) {
        let acts: Vec<_> = step.chunks(ad).map(to_env).collect();
        obs = envs.step(&acts)?.obs;
    }
    let got: Vec<f32> = obs.concat();
    if got.len() != want.len()
        || got
            .iter()
            .zip(&want)
            .any(|(a, b)| a.to_bits() != b.to_bits())
    {
        return Err(AgentError::Checkpoint(
            "replaying the logged actions did not reproduce the saved observations (is the environment deterministic?)".into(),
        )
        .into());
    }
    Ok(())
}
