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

use candle_core::{DType, Device, Tensor, Var};
use nsrl_envs::{Action, Space};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::conv::ThesisEncoder;
use crate::error::{AgentError, Result};
use crate::init::orthogonal;
use crate::layout::{NetPart, ParamKind, ParamLayout};
use candle_core::Module;

/// Hidden-layer activation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// Hyperbolic tangent (SB3's and CleanRL's default for PPO).
    Tanh,
    /// Rectified linear unit.
    Relu,
}

impl Activation {
    pub(crate) fn apply_f32(self, x: f32) -> f32 {
        match self {
            Activation::Tanh => crate::fast_tanh::tanh(x),
            Activation::Relu => x.max(0.0),
        }
    }

    fn apply(self, x: &Tensor) -> candle_core::Result<Tensor> {
        match self {
            Activation::Tanh => crate::fast_tanh::tanh_tensor(x),
            Activation::Relu => x.relu(),
        }
    }
}

/// Network shape and initialisation (the same hidden sizes for actor and
/// critic; separate networks, as SB3's `MlpPolicy` and CleanRL's PPO).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetConfig {
    /// Hidden layer widths, e.g. `[64, 64]`. Each in 1..=4096, at most 8 layers.
    pub hidden_sizes: Vec<usize>,
    /// Hidden-layer activation.
    pub activation: Activation,
    /// Orthogonal initialisation (otherwise PyTorch's default uniform
    /// `U(−1/√in, 1/√in)` for weights and biases).
    pub ortho_init: bool,
    /// Initial log standard deviation of a Gaussian policy, in [−5, 2].
    pub log_std_init: f32,
    /// Image encoder in front of the actor and critic MLPs (shared by both):
    /// `none`, or `thesis` for [`crate::conv::ThesisEncoder`] (4 conv 3×3,
    /// 16 maps, stride 2, ReLU, linear head), which needs an `H × W × C` Box
    /// observation space. Candle engine only.
    #[serde(default)]
    pub encoder: EncoderKind,
    /// Width of the encoder's linear head (followed by the activation), in
    /// 1..=4096; unused without an encoder.
    #[serde(default = "default_encoder_features")]
    pub encoder_features: usize,
    /// Whether the value loss trains the shared encoder too (true, the usual
    /// shared trunk) or only the critic's own layers (false: the critic
    /// reads detached features; the conv engineer's pixel-CartPole study
    /// found a value-trained trunk can collapse the policy). Unused without
    /// an encoder.
    #[serde(default = "default_true")]
    pub critic_trains_encoder: bool,
}

fn default_true() -> bool {
    true
}

fn default_encoder_features() -> usize {
    64
}

/// Which image encoder a network has.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EncoderKind {
    /// Flat observations straight into the MLPs.
    #[default]
    None,
    /// The thesis's conv encoder ([`crate::conv::ThesisEncoder`]).
    Thesis,
}

impl Default for NetConfig {
    fn default() -> Self {
        NetConfig {
            hidden_sizes: vec![64, 64],
            activation: Activation::Tanh,
            ortho_init: true,
            log_std_init: 0.0,
            encoder: EncoderKind::None,
            encoder_features: 64,
            critic_trains_encoder: true,
        }
    }
}

impl NetConfig {
    /// Checks every field; the error names the field (prefixed by `prefix`).
    pub fn check(&self, prefix: &str) -> Result<()> {
        let min_layers = if self.encoder == EncoderKind::None {
            1
        } else {
            0
        };
        if self.hidden_sizes.len() < min_layers || self.hidden_sizes.len() > 8 {
            return Err(AgentError::config(
                &format!("{prefix}hidden_sizes"),
                format!("{:?}", self.hidden_sizes),
                "1 to 8 layers (0 to 8 with an encoder)",
            ));
        }
        if !(1..=4096).contains(&self.encoder_features) {
            return Err(AgentError::config(
                &format!("{prefix}encoder_features"),
                self.encoder_features,
                "1..=4096",
            ));
        }
        if let Some(w) = self.hidden_sizes.iter().find(|&&w| w == 0 || w > 4096) {
            return Err(AgentError::config(
                &format!("{prefix}hidden_sizes"),
                w,
                "widths in 1..=4096",
            ));
        }
        if !(-5.0..=2.0).contains(&self.log_std_init) {
            return Err(AgentError::config(
                &format!("{prefix}log_std_init"),
                self.log_std_init,
                "[-5, 2]",
            ));
        }
        Ok(())
    }
}

/// The action distribution a policy outputs.
#[derive(Debug, Clone, PartialEq)]
pub enum ActionKind {
    /// Categorical over `n` actions; the env action is `start + index`.
    Categorical {
        /// Number of actions.
        n: usize,
        /// The env's smallest action.
        start: i64,
    },
    /// Diagonal Gaussian; env actions are clipped to `[low, high]`.
    Gaussian {
        /// Action dimension.
        dim: usize,
        /// Lower bounds.
        low: Vec<f32>,
        /// Upper bounds.
        high: Vec<f32>,
    },
}

impl ActionKind {
    /// From an action space (`Discrete` or `Box`).
    pub fn from_space(space: &Space) -> Result<Self> {
        match space {
            Space::Discrete { n, start } if *n >= 1 => Ok(ActionKind::Categorical {
                n: *n as usize,
                start: *start,
            }),
            Space::Box { low, high, .. } if !low.is_empty() => Ok(ActionKind::Gaussian {
                dim: low.len(),
                low: low.clone(),
                high: high.clone(),
            }),
            other => Err(AgentError::UnsupportedSpace(format!(
                "action space {}; allowed: Discrete(n >= 1) or a non-empty Box",
                other.describe()
            ))),
        }
    }

    /// Number of floats one stored action occupies (1 for a categorical).
    pub fn stored_dim(&self) -> usize {
        match self {
            ActionKind::Categorical { .. } => 1,
            ActionKind::Gaussian { dim, .. } => *dim,
        }
    }

    /// Width of the actor's output layer.
    pub fn output_dim(&self) -> usize {
        match self {
            ActionKind::Categorical { n, .. } => *n,
            ActionKind::Gaussian { dim, .. } => *dim,
        }
    }

    /// The env action for a stored action (index for a categorical, clipped
    /// to the bounds for a Gaussian).
    pub fn to_env_action(&self, stored: &[f32]) -> Action {
        match self {
            ActionKind::Categorical { start, .. } => Action::Discrete(start + stored[0] as i64),
            ActionKind::Gaussian { low, high, .. } => Action::Continuous(
                stored
                    .iter()
                    .zip(low.iter().zip(high))
                    .map(|(&a, (&l, &h))| a.clamp(l, h))
                    .collect(),
            ),
        }
    }
}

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

/// An image encoder whose candle variables mirror layout entries.
#[derive(Debug)]
struct EncoderNet {
    enc: ThesisEncoder,
    /// `(layout entry, the encoder's own variable)` in layout order.
    vars: Vec<(usize, Var)>,
    /// Observation shape `(h, w, c)` as the env stores it.
    hwc: (usize, usize, usize),
    /// Width of the encoder's output.
    features: usize,
}

impl Clone for EncoderNet {
    /// A clone gets its own candle variables (a derived clone would share
    /// them, and two learners would overwrite each other's weights).
    fn clone(&self) -> Self {
        let (enc, named) = thesis_encoder(0, self.hwc, self.features)
            .expect("an encoder that was built once builds again");
        let vars = self
            .vars
            .iter()
            .zip(named)
            .map(|((i, _), (_, v))| (*i, v))
            .collect();
        EncoderNet {
            enc,
            vars,
            hwc: self.hwc,
            features: self.features,
        }
    }
}

/// Builds a thesis encoder for `H × W × C` images, its variables named and
/// sorted (`conv1.bias`, `conv1.weight`, …, `head.weight`).
fn thesis_encoder(
    seed: u64,
    hwc: (usize, usize, usize),
    features: usize,
) -> Result<(ThesisEncoder, Vec<(String, Var)>)> {
    let (map, vb) = crate::conv::seeded_var_builder(seed, DType::F32, &Device::Cpu);
    let enc = ThesisEncoder::new(vb, (hwc.2, hwc.0, hwc.1), features)?;
    let data = map.data().lock().expect("the var map is not poisoned");
    let mut vars: Vec<(String, Var)> = data.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    Ok((enc, vars))
}

const HALF_LN_2PI: f32 = 0.918_938_5;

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
            let hwc = match obs_space.shape().as_slice() {
                &[h, w, c] if h > 0 && w > 0 && c > 0 => (h, w, c),
                other => {
                    return Err(AgentError::UnsupportedSpace(format!(
                        "the thesis encoder needs an H x W x C Box observation space, got shape {other:?}"
                    )))
                }
            };
            let (enc, named) = thesis_encoder(0, hwc, cfg.encoder_features)?;
            let vars = named
                .into_iter()
                .map(|(name, var)| {
                    let kind = if name.ends_with("bias") {
                        ParamKind::Bias
                    } else {
                        ParamKind::Weight
                    };
                    let layer = name
                        .trim_start_matches("conv")
                        .split('.')
                        .next()
                        .and_then(|d| d.parse::<usize>().ok())
                        .map_or(ThesisEncoder::LAYERS, |d| d - 1);
                    let shape = var.as_tensor().dims().to_vec();
                    let i = layout.push(
                        format!("encoder.{name}"),
                        shape,
                        NetPart::Actor,
                        kind,
                        layer,
                    );
                    (i, var)
                })
                .collect();
            encoder = Some(EncoderNet {
                enc,
                vars,
                hwc,
                features: cfg.encoder_features,
            });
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
            // The conv engineer's seeded initialisation (PyTorch's defaults),
            // seeded from this RNG.
            let seed: u64 = rng.random();
            let (_, named) = thesis_encoder(seed, e.hwc, self.cfg.encoder_features)
                .expect("an encoder that was built once builds again");
            for ((i, _), (_, var)) in e.vars.iter().zip(named) {
                let v = var
                    .as_tensor()
                    .flatten_all()
                    .and_then(|t| t.to_vec1::<f32>())
                    .expect("f32 encoder variables");
                self.layout.entries[*i]
                    .slice_mut(&mut theta)
                    .copy_from_slice(&v);
            }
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
        match &self.action {
            ActionKind::Categorical { .. } => {
                let m = out.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
                let lse = m + out.iter().map(|&z| (z - m).exp()).sum::<f32>().ln();
                let idx = if deterministic {
                    out.iter()
                        .enumerate()
                        .fold(
                            (0, f32::NEG_INFINITY),
                            |acc, (i, &z)| if z > acc.1 { (i, z) } else { acc },
                        )
                        .0
                } else {
                    let u: f32 = rng.random();
                    let mut c = 0.0;
                    let mut pick = out.len() - 1;
                    for (i, &z) in out.iter().enumerate() {
                        c += (z - lse).exp();
                        if u < c {
                            pick = i;
                            break;
                        }
                    }
                    pick
                };
                (vec![idx as f32], out[idx] - lse)
            }
            ActionKind::Gaussian { .. } => {
                let ls =
                    self.layout.entries[self.log_std.expect("gaussian has log_std")].slice(theta);
                let mut logp = 0.0;
                let a: Vec<f32> = out
                    .iter()
                    .zip(ls)
                    .map(|(&mu, &l)| {
                        let eps: f32 = if deterministic {
                            0.0
                        } else {
                            rng.sample(StandardNormal)
                        };
                        logp += -0.5 * eps * eps - l - HALF_LN_2PI;
                        mu + l.exp() * eps
                    })
                    .collect();
                (a, logp)
            }
        }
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
            for (i, var) in &enc.vars {
                var.set(vars[*i].as_tensor())?;
                vars[*i] = var.clone();
            }
        }
        Ok(vars)
    }

    /// The features the actor and critic MLPs read: the observations
    /// themselves, or the encoder's activated output (`[B, features]`).
    /// Call after [`ActorCritic::vars`] (which loads the encoder's weights).
    pub fn torso(&self, obs: &Tensor) -> Result<Tensor> {
        match &self.encoder {
            None => Ok(obs.clone()),
            Some(e) => {
                let (h, w, c) = e.hwc;
                let b = obs.dim(0)?;
                let x = obs
                    .reshape((b, h, w, c))?
                    .permute((0, 3, 1, 2))?
                    .contiguous()?;
                Ok(self.cfg.activation.apply(&e.enc.forward(&x)?)?)
            }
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
        let (log_prob, entropy) = match &self.action {
            ActionKind::Categorical { .. } => {
                let logp_all = candle_nn::ops::log_softmax(&out, 1)?;
                let log_prob = logp_all.gather(actions, 1)?.squeeze(1)?;
                let entropy = (logp_all.exp()? * &logp_all)?.sum(1)?.neg()?;
                (log_prob, entropy)
            }
            ActionKind::Gaussian { dim, .. } => {
                let ls = vars[self.log_std.expect("gaussian has log_std")].as_tensor();
                let z = actions.broadcast_sub(&out)?.broadcast_div(&ls.exp()?)?;
                let norm = (ls.sum_all()? + (*dim as f64 * HALF_LN_2PI as f64))?;
                let log_prob = (z.sqr()? * -0.5)?.sum(1)?.broadcast_sub(&norm)?;
                let ent_scalar = (ls.sum_all()? + (*dim as f64 * (0.5 + HALF_LN_2PI as f64)))?;
                let b = obs.dim(0)?;
                let entropy = ent_scalar.broadcast_as(b)?;
                (log_prob, entropy)
            }
        };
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn spaces() -> (Space, Space, Space) {
        let obs = Space::box1(vec![-1.0; 3], vec![1.0; 3]);
        (
            obs,
            Space::discrete(4),
            Space::box1(vec![-2.0; 2], vec![2.0; 2]),
        )
    }

    #[test]
    fn plain_forward_matches_candle_forward() {
        let (obs_s, disc, cont) = spaces();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for act_s in [disc, cont] {
            let cfg = NetConfig {
                hidden_sizes: vec![8, 5],
                log_std_init: -0.3,
                ..NetConfig::default()
            };
            let net = ActorCritic::new(&cfg, &obs_s, &act_s).unwrap();
            let mut theta = net.init_params(&mut rng);
            // Perturb so the output layer is not ~0 and biases are not 0.
            for v in theta.iter_mut() {
                *v += rng.random_range(-0.3..0.3);
            }
            let obs = [0.3f32, -0.7, 0.1];
            let (a, logp) = net.act(&theta, &obs, false, &mut rng);
            let vars = net.vars(&theta).unwrap();
            let ev = net
                .evaluate(
                    &vars,
                    &net.obs_tensor(&obs, 1).unwrap(),
                    &net.actions_tensor(&a, 1).unwrap(),
                )
                .unwrap();
            let lp = ev.log_prob.to_vec1::<f32>().unwrap()[0];
            let v = ev.value.to_vec1::<f32>().unwrap()[0];
            assert!((lp - logp).abs() < 1e-5, "{lp} vs {logp}");
            assert!((v - net.value(&theta, &obs)).abs() < 1e-5);
        }
    }

    #[test]
    fn value_of_an_encoder_network_goes_through_the_encoder() {
        let cfg = NetConfig {
            encoder: EncoderKind::Thesis,
            hidden_sizes: vec![],
            ..NetConfig::default()
        };
        let obs_s = Space::box_uniform(0.0, 1.0, vec![16, 16, 2]);
        let net = ActorCritic::new(&cfg, &obs_s, &Space::discrete(2)).unwrap();
        let theta = net.init_params(&mut rand_chacha::ChaCha8Rng::seed_from_u64(0));
        let obs: Vec<f32> = (0..16 * 16 * 2).map(|i| (i % 7) as f32 / 7.0).collect();
        let want = net.value_batch(&theta, &obs, 1).unwrap()[0];
        assert_eq!(net.value(&theta, &obs), want);
    }

    #[test]
    fn gaussian_log_prob_and_entropy_match_closed_form() {
        // N(mu, sigma²) with mu = actor output; hand formula:
        // log p = −½((a−mu)/σ)² − log σ − ½ log 2π, H = ½ + ½ log 2π + log σ.
        let (obs_s, _, cont) = spaces();
        let cfg = NetConfig {
            log_std_init: 0.5,
            ..NetConfig::default()
        };
        let net = ActorCritic::new(&cfg, &obs_s, &cont).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let theta = net.init_params(&mut rng);
        let obs = [0.1f32, 0.2, 0.3];
        let mu = net.actor_output(&theta, &obs);
        let a = [1.0f32, -0.5];
        let vars = net.vars(&theta).unwrap();
        let ev = net
            .evaluate(
                &vars,
                &net.obs_tensor(&obs, 1).unwrap(),
                &net.actions_tensor(&a, 1).unwrap(),
            )
            .unwrap();
        let sigma = 0.5f64.exp();
        let want: f64 = (0..2)
            .map(|i| {
                let z = (a[i] as f64 - mu[i] as f64) / sigma;
                -0.5 * z * z - 0.5 - 0.5 * (2.0 * std::f64::consts::PI).ln()
            })
            .sum();
        let h = 2.0 * (0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln() + 0.5);
        assert!((ev.log_prob.to_vec1::<f32>().unwrap()[0] as f64 - want).abs() < 1e-5);
        assert!((ev.entropy.to_vec1::<f32>().unwrap()[0] as f64 - h).abs() < 1e-5);
    }
}
