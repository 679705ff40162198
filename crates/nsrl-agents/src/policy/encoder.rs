//! The image encoder in front of the actor and critic MLPs: a
//! [`ThesisEncoder`] whose candle variables mirror entries of the network's
//! flat layout (named `encoder.*`), so the flat vector stays the one source
//! of the parameters.
//!
//! Byte images (a `Box` with every bound 0 … 255, as Gymnasium's
//! image spaces and ViZDoom's screens) are divided by 255 before the first
//! convolution, as SB3's image policies do (`normalize_images`); without it
//! the first layers' activations are in the hundreds and the initial policy
//! is already nearly deterministic. Other boxes (nsrl's pixel CartPole is
//! in [0, 1]) go in as they are.

use candle_core::{DType, Device, Module, Tensor, Var};
use nsrl_envs::Space;
use rand::Rng;

use super::config::Activation;
use crate::conv::ThesisEncoder;
use crate::error::{AgentError, Result};
use crate::layout::{NetPart, ParamKind, ParamLayout};

/// An image encoder whose candle variables mirror layout entries.
#[derive(Debug)]
pub(super) struct EncoderNet {
    enc: ThesisEncoder,
    /// `(layout entry, the encoder's own variable)` in layout order.
    vars: Vec<(usize, Var)>,
    /// Observation shape `(h, w, c)` as the env stores it.
    hwc: (usize, usize, usize),
    /// Width of the encoder's output.
    features: usize,
    /// Input scale: 1/255 for byte images, else 1.
    scale: f64,
}

/// The encoder as plain numbers ([`EncoderNet::spec`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct EncoderSpec {
    /// Observation shape `(h, w, c)` as the env stores it.
    pub hwc: (usize, usize, usize),
    /// Input scale (1/255 for byte images, else 1).
    pub scale: f64,
    /// Layout entries: `conv1.bias, conv1.weight, …, head.bias, head.weight`.
    pub entries: Vec<usize>,
}

/// Whether `space` is a byte image: a box whose bounds are all 0 and 255.
fn is_byte_image(space: &Space) -> bool {
    matches!(space, Space::Box { low, high, .. }
        if !low.is_empty() && low.iter().all(|&l| l == 0.0) && high.iter().all(|&h| h == 255.0))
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
            scale: self.scale,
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

impl EncoderNet {
    /// Builds the encoder for `H × W × C` observations (`obs_space`) with a
    /// linear head of width `features`, appending its entries to `layout`.
    pub(super) fn new(
        obs_space: &Space,
        features: usize,
        layout: &mut ParamLayout,
    ) -> Result<Self> {
        let hwc = match obs_space.shape().as_slice() {
            &[h, w, c] if h > 0 && w > 0 && c > 0 => (h, w, c),
            other => {
                return Err(AgentError::UnsupportedSpace(format!(
                    "the thesis encoder needs an H x W x C Box observation space, \
                     got shape {other:?}"
                )))
            }
        };
        let (enc, named) = thesis_encoder(0, hwc, features)?;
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
        Ok(EncoderNet {
            enc,
            vars,
            hwc,
            features,
            scale: if is_byte_image(obs_space) {
                1.0 / 255.0
            } else {
                1.0
            },
        })
    }

    /// What the hand-written f64 passes ([`crate::dnn2gp`]) need: the
    /// image shape `(h, w, c)`, the input scale and the layout entries in
    /// the order `conv1.bias, conv1.weight, …, conv4.weight, head.bias,
    /// head.weight`.
    pub(super) fn spec(&self) -> EncoderSpec {
        EncoderSpec {
            hwc: self.hwc,
            scale: self.scale,
            entries: self.vars.iter().map(|(i, _)| *i).collect(),
        }
    }

    /// Loads the encoder's entries of `vars` (layout order) into its own
    /// variables and puts those in their place.
    pub(super) fn load(&self, vars: &mut [Var]) -> Result<()> {
        for (i, var) in &self.vars {
            var.set(vars[*i].as_tensor())?;
            vars[*i] = var.clone();
        }
        Ok(())
    }

    /// The activated features `act(enc(x))` (`[B, features]`) of a batch of
    /// flat `H · W · C` observations (`[B, H·W·C]`).
    pub(super) fn forward(&self, obs: &Tensor, act: Activation) -> Result<Tensor> {
        let (h, w, c) = self.hwc;
        let b = obs.dim(0)?;
        let mut x = obs
            .reshape((b, h, w, c))?
            .permute((0, 3, 1, 2))?
            .contiguous()?;
        if self.scale != 1.0 {
            x = (x * self.scale)?;
        }
        Ok(act.apply(&self.enc.forward(&x)?)?)
    }

    /// Writes a fresh initialisation of the encoder's entries into `theta`,
    /// seeded from `rng` (one draw).
    pub(super) fn init_params<R: Rng + ?Sized>(
        &self,
        layout: &ParamLayout,
        theta: &mut [f32],
        rng: &mut R,
    ) {
        // The conv engineer's seeded initialisation (PyTorch's defaults),
        // seeded from this RNG.
        let seed: u64 = rng.random();
        let (_, named) = thesis_encoder(seed, self.hwc, self.features)
            .expect("an encoder that was built once builds again");
        for ((i, _), (_, var)) in self.vars.iter().zip(named) {
            let v = var
                .as_tensor()
                .flatten_all()
                .and_then(|t| t.to_vec1::<f32>())
                .expect("f32 encoder variables");
            layout.entries[*i].slice_mut(theta).copy_from_slice(&v);
        }
    }
}
