//! Actor–critic networks: an MLP actor with a categorical head (`Discrete`
//! actions) or a diagonal Gaussian head (`Box` actions, state-independent
//! `log_std` as in SB3/CleanRL), and a separate MLP critic.
//!
//! Parameters live in one flat vector described by a [`ParamLayout`]
//! (see [`crate::layout`]). Two forward paths exist:
//!
//! * [`ActorCritic::evaluate`] builds the candle graph (for the loss and its
//!   gradient by candle's autodiff);
//! * [`ActorCritic::act`] / [`ActorCritic::value`] compute one observation
//!   with plain `f32` loops, used while collecting rollouts. This fast path is
//!   hand-written because candle's per-op overhead (≈ 4 µs per batch-1 forward
//!   with 6 ops, DESIGN.md) would dominate the rollout; a test checks it
//!   against the candle forward.
//!
//! Initialisation follows SB3/CleanRL: orthogonal weights with gain √2 for
//! hidden layers, 0.01 for the policy output and 1 for the value output,
//! zero biases, `log_std = log_std_init`.
//!
//! Files: `config.rs` ([`NetConfig`]), `action.rs` ([`ActionKind`] and the
//! distribution heads), `encoder.rs` (the optional image encoder), this file
//! (the network: layout, initialisation, forward paths).

mod action;
mod config;
mod encoder;
mod fixed;
#[cfg(test)]
mod tests;

pub use action::ActionKind;
pub use config::{Activation, EncoderKind, NetConfig};
pub use fixed::FixedEncoder;

use candle_core::{DType, Device, Tensor, Var};
use nsrl_envs::Space;
use rand::Rng;

use crate::error::{AgentError, Result};
use crate::init::orthogonal;
use crate::layout::{NetPart, ParamKind, ParamLayout};
use encoder::EncoderNet;

/// The candle graph outputs of [`ActorCritic::evaluate`] (each of shape `[B]`).
#[derive(Debug, Clone)]
pub struct Evaluated {
    /// Log-probability of the given actions.
    pub log_prob: Tensor,
    /// Entropy of the action distribution per state.
    pub entropy: Tensor,
    /// Critic value per state.
    pub value: Tensor,
}

/// What [`ActorCritic::act_batch`] returns, one entry per observation.
#[derive(Debug, Clone, PartialEq)]
pub struct ActBatch {
    /// Stored actions (index for a categorical, unclipped sample for a Gaussian).
    pub actions: Vec<Vec<f32>>,
    /// Their log-probabilities.
    pub log_probs: Vec<f32>,
    /// Critic values of the observations.
    pub values: Vec<f32>,
}

/// An actor–critic network over a flat parameter vector.
#[derive(Debug, Clone)]
pub struct ActorCritic {
    obs_dim: usize,
    action: ActionKind,
    cfg: NetConfig,
    layout: ParamLayout,
    actor: Vec<(usize, usize)>,
    critic: Vec<(usize, usize)>,
    log_std: Option<usize>,
    encoder: Option<EncoderNet>,
    device: Device,
}

/// Dot product with eight independent accumulators, so the compiler can
/// vectorise it (a plain `zip().sum()` of `f32` is a serial chain of adds:
/// about 12 µs per CartPole forward instead of ~1 µs). Deterministic: the
/// summation order is fixed.
#[inline]
fn dot8(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

impl ActorCritic {
    /// Builds the network for the given spaces (observations: a `Box`).
    pub fn new(cfg: &NetConfig, obs_space: &Space, act_space: &Space) -> Result<Self> {
        cfg.check("net.")?;
        let obs_dim = match obs_space {
            Space::Box { low, .. } if !low.is_empty() => low.len(),
            other => {
                return Err(AgentError::UnsupportedSpace(format!(
                    "observation space {}; allowed: a non-empty Box",
                    other.describe()
                )))
            }
        };
        let action = ActionKind::from_space(act_space)?;
        let mut layout = ParamLayout::default();
        let mut encoder = None;
        let mut torso_dim = obs_dim;
        if cfg.encoder == EncoderKind::Thesis {
            encoder = Some(EncoderNet::new(
                obs_space,
                cfg.encoder_features,
                &mut layout,
            )?);
            torso_dim = cfg.encoder_features;
        }
        let build = |part: NetPart, out_dim: usize, layout: &mut ParamLayout| {
            let prefix = match part {
                NetPart::Actor => "actor",
                NetPart::Critic => "critic",
            };
            let mut dims = vec![torso_dim];
            dims.extend(&cfg.hidden_sizes);
            dims.push(out_dim);
            (0..dims.len() - 1)
                .map(|l| {
                    let w = layout.push(
                        format!("{prefix}.{l}.weight"),
                        vec![dims[l + 1], dims[l]],
                        part,
                        ParamKind::Weight,
                        l,
                    );
                    let b = layout.push(
                        format!("{prefix}.{l}.bias"),
                        vec![dims[l + 1]],
                        part,
                        ParamKind::Bias,
                        l,
                    );
                    (w, b)
                })
                .collect::<Vec<_>>()
        };
        let actor = build(NetPart::Actor, action.output_dim(), &mut layout);
        let log_std = match &action {
            ActionKind::Gaussian { dim, .. } => Some(layout.push(
                "actor.log_std".into(),
                vec![*dim],
                NetPart::Actor,
                ParamKind::LogStd,
                0,
            )),
            ActionKind::Categorical { .. } => None,
        };
        let critic = build(NetPart::Critic, 1, &mut layout);
        Ok(ActorCritic {
            obs_dim,
            action,
            cfg: cfg.clone(),
            layout,
            actor,
            critic,
            log_std,
            encoder,
            device: Device::Cpu,
        })
    }

    /// Whether the network has an image encoder (then only the candle
    /// engine computes its gradients).
    pub fn has_encoder(&self) -> bool {
        self.encoder.is_some()
    }

    /// The image encoder as plain numbers, if the network has one.
    pub(crate) fn encoder_spec(&self) -> Option<encoder::EncoderSpec> {
        self.encoder.as_ref().map(EncoderNet::spec)
    }

    /// The flat parameter layout.
    pub fn layout(&self) -> &ParamLayout {
        &self.layout
    }

    /// `(weight, bias)` layout-entry indices of the actor's linear layers.
    pub(crate) fn actor_layers(&self) -> &[(usize, usize)] {
        &self.actor
    }

    /// `(weight, bias)` layout-entry indices of the critic's linear layers.
    pub(crate) fn critic_layers(&self) -> &[(usize, usize)] {
        &self.critic
    }

    /// Layout-entry index of the Gaussian `log_std`.
    pub(crate) fn log_std_entry(&self) -> Option<usize> {
        self.log_std
    }

    /// The hidden-layer activation.
    pub fn activation(&self) -> Activation {
        self.cfg.activation
    }

    /// Observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// The action distribution kind.
    pub fn action_kind(&self) -> &ActionKind {
        &self.action
    }

    /// The candle device (CPU).
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Fresh initial parameters drawn from `rng`.
    pub fn init_params<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f32> {
        let mut theta = vec![0f32; self.layout.len()];
        let n_actor = self.actor.len();
        let n_critic = self.critic.len();
        for (part, layers, n) in [
            (NetPart::Actor, &self.actor, n_actor),
            (NetPart::Critic, &self.critic, n_critic),
        ] {
            for (l, &(wi, bi)) in layers.iter().enumerate() {
                let we = &self.layout.entries[wi];
                let (rows, cols) = (we.shape[0], we.shape[1]);
                if self.cfg.ortho_init {
                    let gain = if l + 1 < n {
                        2f64.sqrt()
                    } else if part == NetPart::Actor {
                        0.01
                    } else {
                        1.0
                    };
                    let w = orthogonal(rows, cols, gain, rng);
                    we.slice_mut(&mut theta).copy_from_slice(&w);
                } else {
                    let bound = 1.0 / (cols as f32).sqrt();
                    for v in we.slice_mut(&mut theta) {
                        *v = rng.random_range(-bound..bound);
                    }
                    for v in self.layout.entries[bi].slice_mut(&mut theta) {
                        *v = rng.random_range(-bound..bound);
                    }
                }
            }
        }
        if let Some(i) = self.log_std {
            self.layout.entries[i]
                .slice_mut(&mut theta)
                .fill(self.cfg.log_std_init);
        }
        if let Some(e) = &self.encoder {
            e.init_params(&self.layout, &mut theta, rng);
        }
        theta
    }

    fn mlp_plain(&self, theta: &[f32], layers: &[(usize, usize)], x: &[f32]) -> Vec<f32> {
        let mut cur = x.to_vec();
        for (l, &(wi, bi)) in layers.iter().enumerate() {
            let we = &self.layout.entries[wi];
            let w = we.slice(theta);
            let b = self.layout.entries[bi].slice(theta);
            let (out, inp) = (we.shape[0], we.shape[1]);
            let last = l + 1 == layers.len();
            let next: Vec<f32> = (0..out)
                .map(|o| {
                    let row = &w[o * inp..(o + 1) * inp];
                    let s = b[o] + dot8(row, &cur);
                    if last {
                        s
                    } else {
                        self.cfg.activation.apply_f32(s)
                    }
                })
                .collect();
            cur = next;
        }
        cur
    }

    /// The critic's value of one observation (plain `f32` path for MLPs).
    ///
    /// With an encoder this goes through the candle forward of
    /// [`ActorCritic::value_batch`]: the plain path has no encoder, and fed
    /// raw pixels its first critic layer silently read only the first
    /// `encoder_features` of them (`Ppo::collect` bootstraps the rollout's
    /// last values with this function).
    ///
    /// # Panics
    /// With an encoder, if the candle forward fails (an `obs` of the wrong
    /// length).
    pub fn value(&self, theta: &[f32], obs: &[f32]) -> f32 {
        if self.encoder.is_some() {
            return self
                .value_batch(theta, obs, 1)
                .expect("the encoder's value of one observation")[0];
        }
        self.mlp_plain(theta, &self.critic, obs)[0]
    }

    /// The actor's raw output for one observation: logits (categorical) or
    /// the mean (Gaussian).
    pub fn actor_output(&self, theta: &[f32], obs: &[f32]) -> Vec<f32> {
        self.mlp_plain(theta, &self.actor, obs)
    }

    /// Samples an action for one observation (or takes the mode when
    /// `deterministic`); returns `(stored action, log-prob)`.
    /// (MLP networks only: plain `f32` path; see [`ActorCritic::act_batch`].)
    pub fn act<R: Rng + ?Sized>(
        &self,
        theta: &[f32],
        obs: &[f32],
        deterministic: bool,
        rng: &mut R,
    ) -> (Vec<f32>, f32) {
        let out = self.actor_output(theta, obs);
        self.sample(theta, &out, deterministic, rng)
    }

    /// Actions, log-probabilities and values for `n` observations
    /// (`obs`: `[n · obs_dim]`): the plain path for MLPs (same numbers and
    /// RNG draws as [`ActorCritic::act`] per observation), candle for
    /// networks with an encoder.
    pub fn act_batch<R: Rng + ?Sized>(
        &self,
        theta: &[f32],
        obs: &[f32],
        n: usize,
        deterministic: bool,
        rng: &mut R,
    ) -> Result<ActBatch> {
        let od = self.obs_dim;
        let (mut acts, mut logps, mut values) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        if self.encoder.is_none() {
            for o in obs.chunks_exact(od).take(n) {
                let (a, lp) = self.act(theta, o, deterministic, rng);
                acts.push(a);
                logps.push(lp);
                values.push(self.value(theta, o));
            }
        } else {
            let vars = self.vars(theta)?;
            let feats = self.torso(&self.obs_tensor(obs, n)?)?;
            let out = self.mlp(&vars, &self.actor, &feats)?.to_vec2::<f32>()?;
            values = self
                .mlp(&vars, &self.critic, &feats)?
                .squeeze(1)?
                .to_vec1::<f32>()?;
            for row in &out {
                let (a, lp) = self.sample(theta, row, deterministic, rng);
                acts.push(a);
                logps.push(lp);
            }
        }
        Ok(ActBatch {
            actions: acts,
            log_probs: logps,
            values,
        })
    }

    /// Critic values of `n` observations (`[n · obs_dim]`).
    pub fn value_batch(&self, theta: &[f32], obs: &[f32], n: usize) -> Result<Vec<f32>> {
        if self.encoder.is_none() {
            return Ok(obs
                .chunks_exact(self.obs_dim)
                .take(n)
                .map(|o| self.value(theta, o))
                .collect());
        }
        let vars = self.vars(theta)?;
        let feats = self.torso(&self.obs_tensor(obs, n)?)?;
        Ok(self
            .mlp(&vars, &self.critic, &feats)?
            .squeeze(1)?
            .to_vec1::<f32>()?)
    }

    /// Samples (or takes the mode of) the action distribution with raw actor
    /// output `out`; returns `(stored action, log-prob)`.
    fn sample<R: Rng + ?Sized>(
        &self,
        theta: &[f32],
        out: &[f32],
        deterministic: bool,
        rng: &mut R,
    ) -> (Vec<f32>, f32) {
        let log_std = self.log_std.map(|i| self.layout.entries[i].slice(theta));
        self.action.sample(out, log_std, deterministic, rng)
    }

    /// Candle variables for every entry of `theta` (in layout order).
    ///
    /// With an encoder, its entries are the encoder's own variables, set to
    /// `theta`'s values (so build one graph at a time from one network).
    pub fn vars(&self, theta: &[f32]) -> Result<Vec<Var>> {
        let mut vars = self
            .layout
            .entries
            .iter()
            .map(|e| {
                Ok(Var::from_slice(
                    e.slice(theta),
                    e.shape.as_slice(),
                    &self.device,
                )?)
            })
            .collect::<Result<Vec<_>>>()?;
        if let Some(enc) = &self.encoder {
            enc.load(&mut vars)?;
        }
        Ok(vars)
    }

    /// The features the actor and critic MLPs read: the observations
    /// themselves, or the encoder's activated output (`[B, features]`).
    /// Call after [`ActorCritic::vars`] (which loads the encoder's weights).
    pub fn torso(&self, obs: &Tensor) -> Result<Tensor> {
        match &self.encoder {
            None => Ok(obs.clone()),
            Some(e) => e.forward(obs, self.cfg.activation),
        }
    }

    fn mlp(&self, vars: &[Var], layers: &[(usize, usize)], x: &Tensor) -> Result<Tensor> {
        let mut h = x.clone();
        for (l, &(wi, bi)) in layers.iter().enumerate() {
            h = h
                .matmul(&vars[wi].as_tensor().t()?)?
                .broadcast_add(vars[bi].as_tensor())?;
            if l + 1 < layers.len() {
                h = self.cfg.activation.apply(&h)?;
            }
        }
        Ok(h)
    }

    /// The actor's raw output `[B, out]` (logits or Gaussian mean) as a
    /// candle graph, for adapters that add loss terms on the policy.
    pub fn actor_forward(&self, vars: &[Var], obs: &Tensor) -> Result<Tensor> {
        self.mlp(vars, &self.actor, &self.torso(obs)?)
    }

    /// The critic's values `[B]` as a candle graph.
    pub fn critic_forward(&self, vars: &[Var], obs: &Tensor) -> Result<Tensor> {
        let feats = self.critic_feats(&self.torso(obs)?);
        Ok(self.mlp(vars, &self.critic, &feats)?.squeeze(1)?)
    }

    /// The torso features as the critic sees them (detached when the critic
    /// must not train the encoder).
    fn critic_feats(&self, feats: &Tensor) -> Tensor {
        if self.encoder.is_some() && !self.cfg.critic_trains_encoder {
            feats.detach()
        } else {
            feats.clone()
        }
    }

    /// Log-probabilities, entropies and values of a batch as a candle graph.
    ///
    /// `obs`: `[B, obs_dim]` f32. `actions`: `[B, 1]` u32 indices for a
    /// categorical, `[B, dim]` f32 for a Gaussian.
    pub fn evaluate(&self, vars: &[Var], obs: &Tensor, actions: &Tensor) -> Result<Evaluated> {
        let feats = self.torso(obs)?;
        let out = self.mlp(vars, &self.actor, &feats)?;
        let log_std = self.log_std.map(|i| vars[i].as_tensor());
        let (log_prob, entropy) =
            self.action
                .log_prob_entropy(&out, log_std, actions, obs.dim(0)?)?;
        let value = self
            .mlp(vars, &self.critic, &self.critic_feats(&feats))?
            .squeeze(1)?;
        Ok(Evaluated {
            log_prob,
            entropy,
            value,
        })
    }

    /// The actions of a batch as the tensor [`ActorCritic::evaluate`] expects.
    pub fn actions_tensor(&self, actions: &[f32], batch: usize) -> Result<Tensor> {
        Ok(match &self.action {
            ActionKind::Categorical { .. } => {
                let idx: Vec<u32> = actions.iter().map(|&a| a as u32).collect();
                Tensor::from_vec(idx, (batch, 1), &self.device)?
            }
            ActionKind::Gaussian { dim, .. } => {
                Tensor::from_slice(actions, (batch, *dim), &self.device)?
            }
        })
    }

    /// Observations as a `[B, obs_dim]` tensor.
    pub fn obs_tensor(&self, obs: &[f32], batch: usize) -> Result<Tensor> {
        Ok(Tensor::from_slice(
            obs,
            (batch, self.obs_dim),
            &self.device,
        )?)
    }

    /// Flattens candle gradients of `vars` into one vector in layout order
    /// (zeros for a variable the loss does not depend on).
    pub fn flat_grad(
        &self,
        vars: &[Var],
        grads: &candle_core::backprop::GradStore,
    ) -> Result<Vec<f32>> {
        let mut g = vec![0f32; self.layout.len()];
        for (e, v) in self.layout.entries.iter().zip(vars) {
            if let Some(t) = grads.get(v.as_tensor()) {
                let vals = t.flatten_all()?.to_dtype(DType::F32)?.to_vec1::<f32>()?;
                e.slice_mut(&mut g).copy_from_slice(&vals);
            }
        }
        Ok(g)
    }
}
