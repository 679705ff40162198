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

use std::path::Path;

use safetensors::tensor::Dtype;
use serde::{Deserialize, Serialize};

use super::{Sac, SacConfig};
use crate::adam::Adam;
use crate::checkpoint::{
    bytes, ck, extra_tensors, floats, read_file, space_from_toml, space_toml, write_file,
    ExtraTensor, NamedBytes, ReadFile, RngState, FORMAT,
};
use crate::error::{AgentError, Result};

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
        let mut shaped: Vec<NamedBytes> = named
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
        write_file(path, shaped, tensors, "nsrl.sac", &state, extra)
    }

    /// Loads a learner saved by [`Sac::save`]; returns it with the caller's
    /// JSON and tensors.
    pub fn load(path: &Path) -> Result<(Sac, serde_json::Value, Vec<ExtraTensor>)> {
        let raw = std::fs::read(path).map_err(|e| AgentError::io(path, e))?;
        let ReadFile { st, state, extra } = read_file::<SacState>(&raw, path, "nsrl.sac")?;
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
        let extras = extra_tensors(&st)?;
        Ok((sac, extra, extras))
    }
}
