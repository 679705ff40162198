//! PlaNet's side of [`Trainer`]: the run's agent with its one environment,
//! one logged "update" per episode, loading a checkpoint and replaying the
//! action log to bring a fresh environment to where the run left it.

use std::path::Path;

use nsrl_agents::checkpoint::ExtraTensor;
use nsrl_agents::planet::Planet;
use nsrl_agents::AgentError;
use nsrl_envs::{Action, Env};

use super::{push_recent, Agent, TrainSpec, Trainer};
use crate::error::Result;
use crate::methods::planet::metric_values;
use crate::run::folder::EpisodeRow;

/// A PlaNet run's agent and its environment.
pub(super) struct PlanetRun {
    pub(super) agent: Planet,
    env: Box<dyn Env>,
    /// The env's id, seed and whether it has been reset (for the replay).
    env_id: String,
    seed: u64,
}

impl PlanetRun {
    /// The agent and env a spec describes.
    pub(super) fn new(spec: &TrainSpec) -> Result<Self> {
        let env = nsrl_envs::make(&spec.env, spec.seed)?;
        let agent = Planet::new(
            spec.planet_config(),
            env.observation_space(),
            env.action_space(),
            spec.seed,
        )?;
        Ok(PlanetRun {
            agent,
            env,
            env_id: spec.env.clone(),
            seed: spec.seed,
        })
    }

    /// Brings a fresh env to the state the saved run left its env in: reset
    /// with the seed, then each logged action repeated `action_repeat`
    /// times or until the episode ends (the next action then starts a new
    /// episode), as [`Planet::collect`] stepped them. The last frame reached
    /// must equal the newest stored episode's last frame.
    pub(super) fn replay(&mut self, actions: &[f32]) -> Result<()> {
        let mut env = nsrl_envs::make(&self.env_id, self.seed)?;
        let a = self.agent.model().action_dim();
        let repeat = self.agent.config().action_repeat;
        let mut need_reset = true;
        let mut first = true;
        let mut last = None;
        for act in actions.chunks(a) {
            if need_reset {
                env.reset(if first { Some(self.seed) } else { None })?;
                first = false;
                need_reset = false;
            }
            for _ in 0..repeat {
                let s = env.step(&Action::Continuous(act.to_vec()))?;
                let done = s.terminated || s.truncated;
                last = Some(s.obs);
                if done {
                    need_reset = true;
                    break;
                }
            }
        }
        let stored = self.agent.buffer().episodes.last();
        if let (Some(obs), Some(ep)) = (last, stored) {
            let q = self.agent.buffer().quantise(&obs);
            if !ep.observations.ends_with(&q) || !need_reset {
                return Err(AgentError::Checkpoint(
                    "replaying the logged actions did not reproduce the saved observations (is the environment deterministic?)".into(),
                )
                .into());
            }
        }
        self.env = env;
        Ok(())
    }
}

/// Loads a PlaNet run's checkpoint (its config must equal the spec's).
pub(super) fn load(
    spec: &TrainSpec,
    path: &Path,
) -> Result<(Agent, serde_json::Value, Vec<ExtraTensor>)> {
    let (agent, extra, tensors) = Planet::load(path)?;
    if agent.config() != &spec.planet_config() {
        return Err(AgentError::Checkpoint(
            "the checkpoint's config differs from config.toml".into(),
        )
        .into());
    }
    let mut run = PlanetRun::new(spec)?;
    run.agent = agent;
    Ok((Agent::Planet(Box::new(run)), extra, tensors))
}

impl Trainer {
    /// One PlaNet "update": one episode of [`Planet::train_episode`], its
    /// episode row and one `updates.csv` row with its mean losses.
    pub(super) fn planet_step(&mut self) -> Result<()> {
        let Agent::Planet(run) = &mut self.agent else {
            unreachable!("a PlaNet run")
        };
        let st = run.agent.train_episode(run.env.as_mut())?;
        // The stage of the episode just played (the next reset moves it on).
        let stage = run.env.stage();
        // The episode just collected is the replay's newest: its actions
        // go to the log that a resume replays.
        if let Some(ep) = run.agent.buffer().episodes.last() {
            self.actions.extend_from_slice(&ep.actions);
        }
        let update = self.updates + 1;
        let row = EpisodeRow {
            episode: run.agent.episodes() - 1,
            env_step: run.agent.env_steps(),
            update,
            stage,
            ret: st.ret,
            length: st.env_steps,
        };
        self.logs.episode(&row)?;
        push_recent(&mut self.recent, st.ret);
        let metrics = metric_values(st.losses);
        if st.losses.is_some() {
            self.last_planet = st.losses;
        }
        let (steps, episodes) = (run.agent.env_steps(), run.agent.episodes());
        self.end_update(update, steps, episodes, &metrics)
    }
}
