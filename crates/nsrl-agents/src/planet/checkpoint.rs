//! PlaNet checkpoints: one safetensors file with the world model's
//! variables (`model.<name>`), Adam's moments (`adam.m`, `adam.v`), the
//! replay's episodes (`buffer.observations` as `U8`, `buffer.actions`,
//! `buffer.rewards`, episodes concatenated), and in the metadata (JSON
//! under `nsrl.planet`) the config, the spaces, the seed, the RNG state,
//! Adam's step count, the episode lengths and the counters; the caller's
//! JSON under `nsrl.extra` and its tensors as `extra.<name>`. Written to `<path>.tmp` and renamed.
//!
//! A checkpoint is taken between episodes (the filter's belief is reset
//! at every episode start, so it holds no state then); a loaded agent
//! continues bit for bit as the saved one would have (tested below).

use std::path::Path;

use candle_core::{Device, Tensor};
use safetensors::tensor::Dtype;
use serde::{Deserialize, Serialize};

use super::buffer::Episode;
use super::{Planet, PlanetConfig};
use crate::checkpoint::{
    bytes, ck, extra_named, extra_tensors, floats, read_file, space_from_toml, space_toml,
    write_typed, ExtraTensor, ReadFile, RngState, TypedBytes, FORMAT,
};
use crate::error::{AgentError, Result};

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanetState {
    format: u32,
    config: PlanetConfig,
    /// TOML (JSON has no infinity).
    obs_space: String,
    /// TOML.
    act_space: String,
    seed: u64,
    rng: RngState,
    reset_seeded: bool,
    adam_t: u64,
    /// Agent steps of each stored episode, oldest first.
    episode_steps: Vec<usize>,
    env_steps: u64,
    episodes: u64,
    updates: u64,
}

impl Planet {
    /// Saves the agent with the caller's `extra` JSON and tensors (stored
    /// as `extra.<name>`) to `path` atomically; refused in the middle of an
    /// episode.
    pub fn save(
        &self,
        path: &Path,
        extra: &serde_json::Value,
        tensors: &[ExtraTensor],
    ) -> Result<()> {
        if self.buffer.current.is_some() {
            return Err(ck("planet: a checkpoint is taken between episodes"));
        }
        let mut named: Vec<TypedBytes> = Vec::new();
        for (name, v) in self.model.vars() {
            let t = v.as_tensor();
            named.push((
                format!("model.{name}"),
                Dtype::F32,
                t.dims().to_vec(),
                bytes(&t.flatten_all()?.to_vec1::<f32>()?),
            ));
        }
        let n = self.adam.m.len();
        named.push(("adam.m".into(), Dtype::F32, vec![n], bytes(&self.adam.m)));
        named.push(("adam.v".into(), Dtype::F32, vec![n], bytes(&self.adam.v)));
        let eps = &self.buffer.episodes;
        let obs: Vec<u8> = eps
            .iter()
            .flat_map(|e| e.observations.iter().copied())
            .collect();
        let actions: Vec<f32> = eps.iter().flat_map(|e| e.actions.iter().copied()).collect();
        let rewards: Vec<f32> = eps.iter().flat_map(|e| e.rewards.iter().copied()).collect();
        named.push((
            "buffer.observations".into(),
            Dtype::U8,
            vec![obs.len()],
            obs,
        ));
        named.push((
            "buffer.actions".into(),
            Dtype::F32,
            vec![actions.len()],
            bytes(&actions),
        ));
        named.push((
            "buffer.rewards".into(),
            Dtype::F32,
            vec![rewards.len()],
            bytes(&rewards),
        ));
        for (name, shape, b) in extra_named(tensors)? {
            named.push((name, Dtype::F32, shape, b));
        }
        let state = PlanetState {
            format: FORMAT,
            config: self.cfg.clone(),
            obs_space: space_toml(&self.obs_space)?,
            act_space: space_toml(&self.act_space)?,
            seed: self.seed,
            rng: RngState::of(&self.rng),
            reset_seeded: self.reset_seeded,
            adam_t: self.adam.t,
            episode_steps: eps.iter().map(Episode::steps).collect(),
            env_steps: self.env_steps,
            episodes: self.episodes,
            updates: self.updates,
        };
        write_typed(path, named, "nsrl.planet", &state, extra)
    }

    /// Loads an agent saved by [`Planet::save`]; returns it with the
    /// caller's JSON and tensors.
    pub fn load(path: &Path) -> Result<(Planet, serde_json::Value, Vec<ExtraTensor>)> {
        let raw = std::fs::read(path).map_err(|e| AgentError::io(path, e))?;
        let ReadFile { st, state, extra } = read_file::<PlanetState>(&raw, path, "nsrl.planet")?;
        let state: PlanetState = state;
        let obs_space = space_from_toml(&state.obs_space)?;
        let act_space = space_from_toml(&state.act_space)?;
        let mut agent = Planet::new(state.config, &obs_space, &act_space, state.seed)?;
        let get = |name: &str, dtype: Dtype, want: usize| -> Result<Vec<u8>> {
            let t = st
                .tensor(name)
                .map_err(|_| ck(format!("tensor {name} missing")))?;
            let width = if dtype == Dtype::U8 { 1 } else { 4 };
            if t.dtype() != dtype || t.data().len() != want * width {
                return Err(ck(format!("tensor {name} has the wrong type or size")));
            }
            Ok(t.data().to_vec())
        };
        for (name, v) in agent.model.vars() {
            let vals = floats(&get(&format!("model.{name}"), Dtype::F32, v.elem_count())?);
            v.set(&Tensor::from_vec(vals, v.shape(), &Device::Cpu)?)?;
        }
        let n = agent.adam.m.len();
        agent.adam.m = floats(&get("adam.m", Dtype::F32, n)?);
        agent.adam.v = floats(&get("adam.v", Dtype::F32, n)?);
        agent.adam.t = state.adam_t;
        let (c, h, w) = agent.model.image();
        let frame = c * h * w;
        let a = agent.model.action_dim();
        let steps: usize = state.episode_steps.iter().sum();
        let frames = steps + state.episode_steps.len();
        let obs = get("buffer.observations", Dtype::U8, frames * frame)?;
        let actions = floats(&get("buffer.actions", Dtype::F32, steps * a)?);
        let rewards = floats(&get("buffer.rewards", Dtype::F32, steps)?);
        let (mut fo, mut so) = (0, 0);
        for &k in &state.episode_steps {
            agent.buffer.episodes.push(Episode {
                observations: obs[fo * frame..(fo + k + 1) * frame].to_vec(),
                actions: actions[so * a..(so + k) * a].to_vec(),
                rewards: rewards[so..so + k].to_vec(),
            });
            fo += k + 1;
            so += k;
        }
        agent.rng = state.rng.rng()?;
        agent.reset_seeded = state.reset_seeded;
        agent.env_steps = state.env_steps;
        agent.episodes = state.episodes;
        agent.updates = state.updates;
        let extras = extra_tensors(&st)?;
        Ok((agent, extra, extras))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planet::ActMode;
    use nsrl_envs::{make, Env};

    fn tiny() -> PlanetConfig {
        PlanetConfig {
            belief_size: 8,
            state_size: 4,
            hidden_size: 8,
            cnn_depth: 1,
            reward_layers: 1,
            reward_units: 8,
            batch_size: 2,
            chunk_size: 4,
            seed_episodes: 1,
            updates_per_episode: 2,
            action_repeat: 50,
            planning_horizon: 3,
            optimisation_iters: 2,
            candidates: 8,
            top_candidates: 2,
            ..PlanetConfig::planet()
        }
    }

    #[test]
    fn a_loaded_agent_continues_bit_for_bit() {
        // 1000-step episodes at action repeat 50: 20 agent steps each.
        let env = || make("dmc-cartpole-balance-32", 3).unwrap();
        let mut e1 = env();
        let (o, a) = (e1.observation_space().clone(), e1.action_space().clone());
        let mut agent = Planet::new(tiny(), &o, &a, 5).unwrap();
        for _ in 0..2 {
            agent.train_episode(e1.as_mut()).unwrap();
        }
        let dir = std::env::temp_dir().join(format!("nsrl-planet-ck-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("state.safetensors");
        agent
            .save(
                &path,
                &serde_json::json!({"note": "two episodes"}),
                &[("log".into(), vec![2], vec![1.5, -2.0])],
            )
            .unwrap();
        let (mut loaded, extra, tensors) = Planet::load(&path).unwrap();
        assert_eq!(extra["note"], "two episodes");
        assert_eq!(tensors, vec![("log".to_string(), vec![2], vec![1.5, -2.0])]);
        assert_eq!(loaded.buffer, agent.buffer);
        // The env continues from the same point: replay it in a copy.
        let mut e2 = env();
        let mut probe = Planet::new(tiny(), &o, &a, 5).unwrap();
        for _ in 0..2 {
            probe.train_episode(e2.as_mut()).unwrap();
        }
        let next = agent.train_episode(e1.as_mut()).unwrap();
        let again = loaded.train_episode(e2.as_mut()).unwrap();
        assert_eq!(
            next, again,
            "the loaded agent's next episode is the saved one's"
        );
        assert_eq!(agent.buffer, loaded.buffer);
        assert_eq!(
            agent.act(&vec![0.5; o.flat_dim()], ActMode::Plan).unwrap(),
            loaded.act(&vec![0.5; o.flat_dim()], ActMode::Plan).unwrap()
        );
        // Mid-episode saves are refused; a truncated file names the problem.
        agent.buffer.start(&vec![0.0; o.flat_dim()]);
        assert!(agent.save(&path, &serde_json::Value::Null, &[]).is_err());
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let e = Planet::load(&path).err().unwrap().to_string();
        assert!(e.contains("checkpoint"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
