//! Checkpoints: one safetensors file holding the weights, Adam's moments,
//! any caller tensors, and (in the header's metadata, as JSON) the resolved
//! config, the spaces, the RNG state, Adam's step count and the learner's
//! counters and current observations. Loading it gives a learner that
//! continues bit for bit as the saved one would have.
//!
//! Tensor names: `params.<layout name>`, `adam.m.<name>`, `adam.v.<name>`,
//! `learner.obs`, `learner.ep_states.<env>`, `extra.<caller name>`. Metadata keys: `nsrl.ppo` (learner state) and
//! `nsrl.extra` (caller JSON). Files are written to `<path>.tmp` and renamed,
//! so a crash never leaves a half-written checkpoint.

use std::collections::HashMap;
use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use safetensors::tensor::{Dtype, TensorView};
use serde::{Deserialize, Serialize};

use crate::adam::Adam;
use crate::error::{AgentError, Result};
use crate::ppo::{LrHorizon, Ppo, PpoConfig};
use nsrl_envs::Space;

/// Format version written into every checkpoint.
pub const FORMAT: u32 = 1;

/// A caller's tensor stored beside the learner: `(name, shape, values)`.
pub type ExtraTensor = (String, Vec<usize>, Vec<f32>);

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PpoState {
    format: u32,
    config: PpoConfig,
    /// TOML (JSON has no infinity, and box bounds may be infinite).
    obs_space: String,
    /// TOML.
    act_space: String,
    seed: u64,
    reinits: u64,
    rng_seed: Vec<u8>,
    rng_stream: u64,
    rng_word_pos: String,
    adam_t: u64,
    adam_beta1: f64,
    adam_beta2: f64,
    adam_eps: f64,
    horizon: Option<LrHorizon>,
    /// Whether tensor `learner.obs` (the current observations) exists.
    has_obs: bool,
    record_states: bool,
    /// Number of `learner.ep_states.<i>` tensors (per-env episode states).
    n_ep_states: usize,
    env_steps: u64,
    episodes: u64,
    updates: u64,
    opt_steps: u64,
}

/// `f32`s as little-endian bytes (a safetensors F32 tensor's data).
pub(crate) fn bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The inverse of [`bytes`].
pub(crate) fn floats(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

#[derive(Serialize, Deserialize)]
struct SpaceDoc {
    space: Space,
}

/// A space as TOML (JSON has no infinity; box bounds may be infinite).
pub(crate) fn space_toml(s: &Space) -> Result<String> {
    toml::to_string(&SpaceDoc { space: s.clone() }).map_err(ck)
}

/// The inverse of [`space_toml`].
pub(crate) fn space_from_toml(s: &str) -> Result<Space> {
    Ok(toml::from_str::<SpaceDoc>(s).map_err(ck)?.space)
}

/// A checkpoint error from any message.
pub(crate) fn ck<E: std::fmt::Display>(e: E) -> AgentError {
    AgentError::Checkpoint(e.to_string())
}

/// A ChaCha8 generator's full state (seed, stream, word position), so a
/// loaded learner draws the numbers the saved one would have.
#[derive(Serialize, Deserialize)]
pub(crate) struct RngState {
    seed: Vec<u8>,
    stream: u64,
    /// A `u128` as decimal text (JSON numbers are `f64`).
    word_pos: String,
}

impl RngState {
    /// The state of `r`.
    pub(crate) fn of(r: &ChaCha8Rng) -> Self {
        RngState {
            seed: r.get_seed().to_vec(),
            stream: r.get_stream(),
            word_pos: r.get_word_pos().to_string(),
        }
    }

    /// A generator in this state.
    pub(crate) fn rng(&self) -> Result<ChaCha8Rng> {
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

/// A tensor to write: `(name, shape, little-endian f32 bytes)`.
pub(crate) type NamedBytes = (String, Vec<usize>, Vec<u8>);

/// Writes a learner's checkpoint to `path` atomically (`<path>.tmp`, then
/// renamed): its tensors `named`, the caller's `tensors` as `extra.<name>`,
/// and in the header's metadata the learner's `state` as JSON under `key`
/// and the caller's `extra` JSON under `nsrl.extra`.
pub(crate) fn write_file<S: Serialize>(
    path: &Path,
    mut named: Vec<NamedBytes>,
    tensors: &[ExtraTensor],
    key: &str,
    state: &S,
    extra: &serde_json::Value,
) -> Result<()> {
    named.extend(extra_named(tensors)?);
    let typed = named
        .into_iter()
        .map(|(n, s, b)| (n, Dtype::F32, s, b))
        .collect();
    write_typed(path, typed, key, state, extra)
}

/// The caller's tensors as `extra.<name>` tensors to write (each checked
/// against its shape).
pub(crate) fn extra_named(tensors: &[ExtraTensor]) -> Result<Vec<NamedBytes>> {
    tensors
        .iter()
        .map(|(name, shape, v)| {
            if shape.iter().product::<usize>() != v.len() {
                return Err(AgentError::Length {
                    what: format!("extra tensor {name}"),
                    expected: shape.iter().product(),
                    got: v.len(),
                });
            }
            Ok((format!("extra.{name}"), shape.clone(), bytes(v)))
        })
        .collect()
}

/// A tensor of any dtype to write: `(name, dtype, shape, little-endian bytes)`.
pub(crate) type TypedBytes = (String, Dtype, Vec<usize>, Vec<u8>);

/// [`write_file`] for tensors of any dtype (PlaNet's replay stores its
/// quantised frames as `U8`), without caller tensors.
pub(crate) fn write_typed<S: Serialize>(
    path: &Path,
    named: Vec<TypedBytes>,
    key: &str,
    state: &S,
    extra: &serde_json::Value,
) -> Result<()> {
    let views = named
        .iter()
        .map(|(n, d, s, b)| Ok((n.clone(), TensorView::new(*d, s.clone(), b).map_err(ck)?)))
        .collect::<Result<Vec<_>>>()?;
    let mut meta = HashMap::new();
    meta.insert(key.to_string(), serde_json::to_string(state).map_err(ck)?);
    meta.insert("nsrl.extra".to_string(), extra.to_string());
    let tmp = path.with_extension("tmp");
    safetensors::serialize_to_file(views, Some(meta), &tmp).map_err(ck)?;
    std::fs::rename(&tmp, path).map_err(|e| AgentError::io(path, e))?;
    Ok(())
}

/// A checkpoint file read by [`read_file`]: its tensors, the learner's
/// state and the caller's JSON.
pub(crate) struct ReadFile<'a, S> {
    /// The tensors.
    pub st: safetensors::SafeTensors<'a>,
    /// The learner's state (metadata under the learner's key).
    pub state: S,
    /// The caller's JSON (`Null` when absent).
    pub extra: serde_json::Value,
}

/// Reads the checkpoint bytes `raw` (of `path`, for messages) written by
/// [`write_file`] with `key`; refuses another [`FORMAT`].
pub(crate) fn read_file<'a, S: serde::de::DeserializeOwned>(
    raw: &'a [u8],
    path: &Path,
    key: &str,
) -> Result<ReadFile<'a, S>> {
    #[derive(Deserialize)]
    struct Format {
        format: u32,
    }
    let st = safetensors::SafeTensors::deserialize(raw).map_err(ck)?;
    let (_, md) = safetensors::SafeTensors::read_metadata(raw).map_err(ck)?;
    let meta = md.metadata().clone().unwrap_or_default();
    let json = meta
        .get(key)
        .ok_or_else(|| ck(format!("{} has no {key} metadata", path.display())))?;
    let format = serde_json::from_str::<Format>(json).map_err(ck)?.format;
    if format != FORMAT {
        return Err(ck(format!("format {format} (this build reads {FORMAT})")));
    }
    let state = serde_json::from_str(json).map_err(ck)?;
    let extra = match meta.get("nsrl.extra") {
        Some(s) => serde_json::from_str(s).map_err(ck)?,
        None => serde_json::Value::Null,
    };
    Ok(ReadFile { st, state, extra })
}

/// The caller's tensors of a checkpoint (`extra.<name>`), sorted by name.
pub(crate) fn extra_tensors(st: &safetensors::SafeTensors<'_>) -> Result<Vec<ExtraTensor>> {
    let mut names: Vec<String> = st
        .names()
        .into_iter()
        .filter(|n| n.starts_with("extra."))
        .map(|s| s.to_string())
        .collect();
    names.sort();
    names
        .into_iter()
        .map(|n| {
            let t = st.tensor(&n).map_err(ck)?;
            Ok((
                n["extra.".len()..].to_string(),
                t.shape().to_vec(),
                floats(t.data()),
            ))
        })
        .collect()
}

impl Ppo {
    /// Saves the learner (and the caller's `extra` JSON and tensors) to
    /// `path` atomically.
    pub fn save(
        &self,
        path: &Path,
        extra: &serde_json::Value,
        tensors: &[ExtraTensor],
    ) -> Result<()> {
        let state = PpoState {
            format: FORMAT,
            config: self.cfg.clone(),
            obs_space: space_toml(&self.obs_space)?,
            act_space: space_toml(&self.act_space)?,
            seed: self.seed,
            reinits: self.reinits,
            rng_seed: self.rng.get_seed().to_vec(),
            rng_stream: self.rng.get_stream(),
            rng_word_pos: self.rng.get_word_pos().to_string(),
            adam_t: self.adam.t,
            adam_beta1: self.adam.beta1,
            adam_beta2: self.adam.beta2,
            adam_eps: self.adam.eps,
            horizon: self.horizon,
            has_obs: self.obs.is_some(),
            record_states: self.record_states,
            n_ep_states: self.ep_states.len(),
            env_steps: self.env_steps,
            episodes: self.episodes,
            updates: self.updates,
            opt_steps: self.opt_steps,
        };
        let mut named: Vec<NamedBytes> = Vec::new();
        for e in &self.layout().entries {
            named.push((
                format!("params.{}", e.name),
                e.shape.clone(),
                bytes(e.slice(&self.theta)),
            ));
            named.push((
                format!("adam.m.{}", e.name),
                e.shape.clone(),
                bytes(e.slice(&self.adam.m)),
            ));
            named.push((
                format!("adam.v.{}", e.name),
                e.shape.clone(),
                bytes(e.slice(&self.adam.v)),
            ));
        }
        // Observations as raw f32 bytes (JSON would round-trip them through
        // decimal text; the resume check compares them bit for bit).
        if let Some(o) = &self.obs {
            named.push(("learner.obs".into(), vec![o.len()], bytes(o)));
        }
        for (i, st) in self.ep_states.iter().enumerate() {
            named.push((format!("learner.ep_states.{i}"), vec![st.len()], bytes(st)));
        }
        write_file(path, named, tensors, "nsrl.ppo", &state, extra)
    }

    /// Loads a learner saved by [`Ppo::save`]; returns it with the caller's
    /// JSON and tensors.
    pub fn load(path: &Path) -> Result<(Ppo, serde_json::Value, Vec<ExtraTensor>)> {
        let buf = std::fs::read(path).map_err(|e| AgentError::io(path, e))?;
        let ReadFile { st, state, extra } = read_file::<PpoState>(&buf, path, "nsrl.ppo")?;
        let obs_space = space_from_toml(&state.obs_space)?;
        let act_space = space_from_toml(&state.act_space)?;
        let mut ppo = Ppo::new(state.config, &obs_space, &act_space, state.seed)?;
        let layout = ppo.layout().clone();
        let mut adam = Adam::new(layout.len(), state.adam_eps);
        adam.t = state.adam_t;
        adam.beta1 = state.adam_beta1;
        adam.beta2 = state.adam_beta2;
        for e in &layout.entries {
            for (prefix, dst) in [
                ("params.", &mut ppo.theta),
                ("adam.m.", &mut adam.m),
                ("adam.v.", &mut adam.v),
            ] {
                let name = format!("{prefix}{}", e.name);
                let t = st
                    .tensor(&name)
                    .map_err(|_| ck(format!("tensor {name} missing")))?;
                if t.shape() != e.shape.as_slice() || t.dtype() != Dtype::F32 {
                    return Err(ck(format!(
                        "tensor {name} has shape {:?}, expected {:?}",
                        t.shape(),
                        e.shape
                    )));
                }
                e.slice_mut(dst).copy_from_slice(&floats(t.data()));
            }
        }
        ppo.adam = adam;
        let seed: [u8; 32] = state
            .rng_seed
            .as_slice()
            .try_into()
            .map_err(|_| ck("rng_seed must have 32 bytes"))?;
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(state.rng_stream);
        rng.set_word_pos(state.rng_word_pos.parse::<u128>().map_err(ck)?);
        ppo.rng = rng;
        ppo.reinits = state.reinits;
        ppo.horizon = state.horizon;
        let raw = |name: &str| -> Result<Vec<f32>> {
            let t = st
                .tensor(name)
                .map_err(|_| ck(format!("tensor {name} missing")))?;
            Ok(floats(t.data()))
        };
        ppo.obs = if state.has_obs {
            Some(raw("learner.obs")?)
        } else {
            None
        };
        ppo.record_states = state.record_states;
        ppo.ep_states = (0..state.n_ep_states)
            .map(|i| raw(&format!("learner.ep_states.{i}")))
            .collect::<Result<_>>()?;
        ppo.env_steps = state.env_steps;
        ppo.episodes = state.episodes;
        ppo.updates = state.updates;
        ppo.opt_steps = state.opt_steps;
        let tensors = extra_tensors(&st)?;
        Ok((ppo, extra, tensors))
    }
}
