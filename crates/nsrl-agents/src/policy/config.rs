//! The network's configuration: hidden sizes, activation, initialisation and
//! the optional image encoder ([`NetConfig`]), with its range checks.

use candle_core::Tensor;
use serde::{Deserialize, Serialize};

use crate::error::{AgentError, Result};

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

    /// The activation in exact `f64` (DNN2GP's Jacobians).
    pub(crate) fn apply_f64(self, z: f64) -> f64 {
        match self {
            Activation::Tanh => z.tanh(),
            Activation::Relu => z.max(0.0),
        }
    }

    /// [`Activation::deriv_from_output`] in `f64`.
    pub(crate) fn deriv_from_output_f64(self, h: f64) -> f64 {
        match self {
            Activation::Tanh => 1.0 - h * h,
            Activation::Relu => {
                if h > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }

    /// `d act(z) / dz` through the activation's output `h = act(z)` (the
    /// hand-written backward passes: fused PPO, TRPO, SAC).
    #[inline]
    pub(crate) fn deriv_from_output(self, h: f32) -> f32 {
        match self {
            Activation::Tanh => 1.0 - h * h,
            Activation::Relu => {
                if h > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }

    pub(super) fn apply(self, x: &Tensor) -> candle_core::Result<Tensor> {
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
