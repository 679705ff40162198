//! SAC checkpoints: one safetensors file with every parameter (actor,
//! critics, targets, encoders, `log α`), every Adam moment, the replay
//! buffer and the current observations as raw `f32` tensors, and (in the
//! header's metadata, as JSON) the config, the spaces, both RNG states, the
//! Adam step counts and the counters. A loaded learner continues bit for
//! bit as the saved one would have (tested in `tests/sac_checkpoint.rs`).
//!
//! Tensor names: `params.{actor,critic,target,log_alpha}`,
//! `params.encoder.{actor,critic,target}`, `adam.<net>.{m,v}` for
//! `<net>` in `actor`, `critic`, `alpha`, `encoder.actor`,
//! `encoder.critic`, `buffer.{obs,actions,rewards,next_obs,dones}`,
//! `learner.obs`, `extra.<caller name>`. Metadata keys: `nsrl.sac` and
//! `nsrl.extra` (caller JSON). Written to `<path>.tmp` and renamed.
//!
//! The buffer makes the file large on big buffers (about
//! `(2 · obs_dim + act_dim + 2) · 4` bytes per transition: 36 MB for a full
//! 10⁶-transition Pendulum buffer, far more for pixels).

use std::collections::HashMap;
use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use safetensors::tensor::{Dtype, TensorView};
use serde::{Deserialize, Serialize};

use super::{Sac, SacConfig};
use crate::adam::Adam;
use crate::checkpoint::{ExtraTensor, FORMAT};
use crate::error::{AgentError, Result};
use nsrl_envs::Space;

#[derive(Serialize, Deserialize)]
struct RngState {
    seed: Vec<u8>,
    stream: u64,
    /// A `u128` as decimal text (JSON numbers are `f64`).
    word_pos: String,
}

impl RngState {
    fn of(r: &ChaCha8Rng) -> Self {
        RngState {
            seed: r.get_seed().to_vec(),
            stream: r.get_stream(),
            word_pos: r.get_word_pos().to_string(),
        }
    }

    fn rng(&self) -> Result<ChaCha8Rng> {
        let seed: [u8; 32] = self
            .seed
            .as_slice()
            .try_into()
            .map_err(|_| ck("an RNG seed must have 32 bytes"))?;
        let mut r = ChaCha8Rng::from_seed(seed);
        r.set_stream(self.stream);
        r.set_word_pos(self.word_pos.parse::<u128>().map_err(ck)?);
        Ok(r)
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SacState {
    format: u32,
    config: SacConfig,
    /// TOML (JSON has no infinity, and box bounds may be infinite).
    obs_space: String,
    /// TOML.
    act_space: String,
    seed: u64,
    rng: RngState,
    sample_rng: RngState,
    /// Adam step counts: actor, critic, alpha, actor encoder, critic encoder.
    adam_t: Vec<u64>,
    buffer_pos: usize,
    buffer_len: usize,
    /// Number of envs whose current observation is in `learner.obs` (0:
    /// none, the next step resets).
    n_obs: usize,
    env_steps: u64,
    vec_steps: u64,
    episodes: u64,
    grad_steps: u64,
}

#[derive(Serialize, Deserialize)]
struct SpaceDoc {
    space: Space,
}

fn space_toml(s: &Space) -> Result<String> {
    toml::to_string(&SpaceDoc { space: s.clone() }).map_err(ck)
}

fn space_from_toml(s: &str) -> Result<Space> {
    Ok(toml::from_str::<SpaceDoc>(s).map_err(ck)?.space)
}

fn ck<E: std::fmt::Display>(e: E) -> AgentError {
    AgentError::Checkpoint(e.to_string())
}

fn bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn floats(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

impl Sac {
    /// Saves the learner (and the caller's `extra` JSON and tensors) to
    /// `path` atomically.
    pub fn save(
        &self,
        path: &Path,
        extra: &serde_json::Value,
        tensors: &[ExtraTensor],
    ) -> Result<()> {
        let mut adams: Vec<(&str, &Adam)> =
            vec![("actor", &self.actor_opt), ("critic", &self.critic_opt)];
        if let Some(a) = &self.alpha_opt {
            adams.push(("alpha", a));
        }
        let mut named: Vec<(String, Vec<f32>)> = vec![
            ("params.actor".into(), self.actor_p.clone()),
            ("params.critic".into(), self.critic_p.clone()),
            ("params.target".into(), self.target_p.clone()),
            ("params.log_alpha".into(), vec![self.log_alpha]),
        ];
        if let Some(e) = &self.encoders {
            named.push(("params.encoder.actor".into(), e.actor.params()));
            named.push(("params.encoder.critic".into(), e.critic.params()));
            named.push(("params.encoder.target".into(), e.target.params()));
            adams.push(("encoder.actor", &e.actor_opt));
            adams.push(("encoder.critic", &e.critic_opt));
        }
        let adam_t = adams.iter().map(|(_, a)| a.t).collect();
        for (n, a) in &adams {
            named.push((format!("adam.{n}.m"), a.m.clone()));
            named.push((format!("adam.{n}.v"), a.v.clone()));
        }
        let mut shaped: Vec<(String, Vec<usize>, Vec<u8>)> = named
            .into_iter()
            .map(|(n, v)| (n, vec![v.len()], bytes(&v)))
            .collect();
        let buf = &self.buffer;
        let (od, ad, len) = (buf.obs_dim, buf.act_dim, buf.len);
        for (n, v, w) in [
            ("obs", &buf.obs, od),
            ("actions", &buf.actions, ad),
            ("rewards", &buf.rewards, 1),
            ("next_obs", &buf.next_obs, od),
            ("dones", &buf.dones, 1),
        ] {
            shaped.push((format!("buffer.{n}"), vec![len, w], bytes(v)));
        }
        let n_obs = self.obs.as_ref().map_or(0, |o| o.len());
        if let Some(o) = &self.obs {
            let flat: Vec<f32> = o.iter().flatten().copied().collect();
            shaped.push((
                "learner.obs".into(),
                vec![n_obs, self.obs_dim],
                bytes(&flat),
            ));
        }
        for (name, shape, v) in tensors {
            if shape.iter().product::<usize>() != v.len() {
                return Err(AgentError::Length {
                    what: format!("extra tensor {name}"),
                    expected: shape.iter().product(),
                    got: v.len(),
                });
            }
            shaped.push((format!("extra.{name}"), shape.clone(), bytes(v)));
        }
        let state = SacState {
            format: FORMAT,
            config: self.cfg.clone(),
            obs_space: space_toml(&self.obs_space)?,
            act_space: space_toml(&self.act_space)?,
            seed: self.seed,
            rng: RngState::of(&self.rng),
            sample_rng: RngState::of(&self.sample_rng),
            adam_t,
            buffer_pos: buf.pos,
            buffer_len: len,
            n_obs,
            env_steps: self.env_steps,
            vec_steps: self.vec_steps,
            episodes: self.episodes,
            grad_steps: self.grad_steps,
        };
        let views = shaped
            .iter()
            .map(|(n, s, b)| {
                Ok((
                    n.clone(),
                    TensorView::new(Dtype::F32, s.clone(), b).map_err(ck)?,
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        let mut meta = HashMap::new();
        meta.insert(
            "nsrl.sac".to_string(),
            serde_json::to_string(&state).map_err(ck)?,
        );
        meta.insert("nsrl.extra".to_string(), extra.to_string());
        let tmp = path.with_extension("tmp");
        safetensors::serialize_to_file(views, Some(meta), &tmp).map_err(ck)?;
        std::fs::rename(&tmp, path).map_err(|e| AgentError::io(path, e))?;
        Ok(())
    }

    /// Loads a learner saved by [`Sac::save`]; returns it with the caller's
    /// JSON and tensors.
    pub fn load(path: &Path) -> Result<(Sac, serde_json::Value, Vec<ExtraTensor>)> {
        let raw = std::fs::read(path).map_err(|e| AgentError::io(path, e))?;
        let st = safetensors::SafeTensors::deserialize(&raw).map_err(ck)?;
        let (_, md) = safetensors::SafeTensors::read_metadata(&raw).map_err(ck)?;
        let meta = md.metadata().clone().unwrap_or_default();
        let state: SacState = serde_json::from_str(
            meta.get("nsrl.sac")
                .ok_or_else(|| ck(format!("{} has no nsrl.sac metadata", path.display())))?,
        )
        .map_err(ck)?;
        if state.format != FORMAT {
            return Err(ck(format!(
                "format {} (this build reads {FORMAT})",
                state.format
            )));
        }
        let extra: serde_json::Value = match meta.get("nsrl.extra") {
            Some(s) => serde_json::from_str(s).map_err(ck)?,
            None => serde_json::Value::Null,
        };
        let obs_space = space_from_toml(&state.obs_space)?;
        let act_space = space_from_toml(&state.act_space)?;
        let mut sac = Sac::new(state.config, &obs_space, &act_space, state.seed)?;
        let get = |name: &str, want: usize| -> Result<Vec<f32>> {
            let t = st
                .tensor(name)
                .map_err(|_| ck(format!("tensor {name} missing")))?;
            let v = floats(t.data());
            if t.dtype() != Dtype::F32 || v.len() != want {
                return Err(ck(format!(
                    "tensor {name} has {} values, expected {want}",
                    v.len()
                )));
            }
            Ok(v)
        };
        sac.actor_p = get("params.actor", sac.actor_p.len())?;
        sac.critic_p = get("params.critic", sac.critic_p.len())?;
        sac.target_p = get("params.target", sac.target_p.len())?;
        sac.log_alpha = get("params.log_alpha", 1)?[0];
        let mut ts = state.adam_t.iter().copied();
        let mut load_adam = |name: &str, a: &mut Adam| -> Result<()> {
            let n = a.m.len();
            a.m = get(&format!("adam.{name}.m"), n)?;
            a.v = get(&format!("adam.{name}.v"), n)?;
            a.t = ts.next().ok_or_else(|| ck("too few Adam step counts"))?;
            Ok(())
        };
        load_adam("actor", &mut sac.actor_opt)?;
        load_adam("critic", &mut sac.critic_opt)?;
        if let Some(a) = sac.alpha_opt.as_mut() {
            load_adam("alpha", a)?;
        }
        if let Some(e) = sac.encoders.as_mut() {
            for (name, enc) in [
                ("actor", &e.actor),
                ("critic", &e.critic),
                ("target", &e.target),
            ] {
                let n = enc.params().len();
                enc.set_params(&get(&format!("params.encoder.{name}"), n)?)?;
            }
            load_adam("encoder.actor", &mut e.actor_opt)?;
            load_adam("encoder.critic", &mut e.critic_opt)?;
        }
        let b = &mut sac.buffer;
        let (od, ad, len) = (b.obs_dim, b.act_dim, state.buffer_len);
        if len > b.capacity || state.buffer_pos >= b.capacity.max(1) {
            return Err(ck("buffer position or length beyond its capacity"));
        }
        b.obs = get("buffer.obs", len * od)?;
        b.actions = get("buffer.actions", len * ad)?;
        b.rewards = get("buffer.rewards", len)?;
        b.next_obs = get("buffer.next_obs", len * od)?;
        b.dones = get("buffer.dones", len)?;
        b.len = len;
        b.pos = state.buffer_pos;
        sac.obs = if state.n_obs == 0 {
            None
        } else {
            let flat = get("learner.obs", state.n_obs * sac.obs_dim)?;
            Some(flat.chunks_exact(sac.obs_dim).map(|r| r.to_vec()).collect())
        };
        sac.rng = state.rng.rng()?;
        sac.sample_rng = state.sample_rng.rng()?;
        sac.env_steps = state.env_steps;
        sac.vec_steps = state.vec_steps;
        sac.episodes = state.episodes;
        sac.grad_steps = state.grad_steps;
        let mut names: Vec<String> = st
            .names()
            .into_iter()
            .filter(|n| n.starts_with("extra."))
            .map(|s| s.to_string())
            .collect();
        names.sort();
        let mut extras = Vec::new();
        for n in names {
            let t = st.tensor(&n).map_err(ck)?;
            extras.push((
                n["extra.".len()..].to_string(),
                t.shape().to_vec(),
                floats(t.data()),
            ));
        }
        Ok((sac, extra, extras))
    }
}
