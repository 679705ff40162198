//! Pixel observations: the thesis's conv encoder ([`ThesisEncoder`]: 4 conv
//! 3×3, 16 maps, stride 2, ReLU, linear head) in front of SAC's MLPs,
//! followed by the MLPs' activation.
//!
//! As SB3's `CnnPolicy` for SAC (`share_features_extractor = False`), the
//! actor and the critics have separate encoders: the actor's is trained by
//! the actor loss, the critics' (one encoder shared by both Q heads) by the
//! critic loss, and the target critics have their own, Polyak-averaged
//! copy. The actor loss does not train the critics' encoder (SB3 computes a
//! gradient there but steps only the actor's optimizer).
//!
//! The encoder runs as a candle graph (nsrl's im2col + gemm convolutions,
//! [`crate::conv`]); the MLPs run by hand ([`super::mlp`]). Their meeting
//! point: the MLP's backward returns `∂L/∂features`, and candle backpropagates
//! `Σ features ⊙ ∂L/∂features` through the encoder, which has exactly the
//! encoder's parameter gradient.

use candle_core::{DType, Device, Module, Tensor, Var};

use crate::conv::{seeded_var_builder, ThesisEncoder};
use crate::error::Result;
use crate::policy::Activation;

/// A conv encoder whose parameters are candle variables, read and written
/// as one flat vector (the variables sorted by name: `conv1.bias`,
/// `conv1.weight`, …, `head.weight`).
#[derive(Debug)]
pub struct PixelEncoder {
    enc: ThesisEncoder,
    vars: Vec<Var>,
    hwc: (usize, usize, usize),
    features: usize,
    act: Activation,
}

impl Clone for PixelEncoder {
    /// A clone gets its own candle variables (a derived clone would share
    /// them, and two learners would overwrite each other's weights).
    fn clone(&self) -> Self {
        let c = PixelEncoder::new(self.hwc, self.features, self.act, 0)
            .expect("an encoder that was built once builds again");
        c.set_params(&self.params())
            .expect("same shapes, same lengths");
        c
    }
}

impl PixelEncoder {
    /// An encoder for `H × W × C` observations with `features` outputs,
    /// initialised as PyTorch's defaults from `seed` (the conv module's
    /// [`seeded_var_builder`]).
    pub fn new(
        hwc: (usize, usize, usize),
        features: usize,
        act: Activation,
        seed: u64,
    ) -> Result<Self> {
        let (map, vb) = seeded_var_builder(seed, DType::F32, &Device::Cpu);
        let enc = ThesisEncoder::new(vb, (hwc.2, hwc.0, hwc.1), features)?;
        let data = map.data().lock().expect("the var map is not poisoned");
        let mut named: Vec<(String, Var)> =
            data.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        named.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(PixelEncoder {
            enc,
            vars: named.into_iter().map(|(_, v)| v).collect(),
            hwc,
            features,
            act,
        })
    }

    /// Output width.
    pub fn features(&self) -> usize {
        self.features
    }

    /// The parameters as one flat vector.
    pub fn params(&self) -> Vec<f32> {
        let mut out = Vec::new();
        for v in &self.vars {
            out.extend(
                v.as_tensor()
                    .flatten_all()
                    .and_then(|t| t.to_vec1::<f32>())
                    .expect("f32 encoder variables"),
            );
        }
        out
    }

    /// Sets the parameters from a flat vector (the order of
    /// [`PixelEncoder::params`]).
    pub fn set_params(&self, p: &[f32]) -> Result<()> {
        let mut off = 0;
        for v in &self.vars {
            let n = v.as_tensor().elem_count();
            let t = Tensor::from_slice(&p[off..off + n], v.as_tensor().dims(), &Device::Cpu)?;
            v.set(&t)?;
            off += n;
        }
        Ok(())
    }

    /// The activated features `act(enc(x))` (`[b, features]`) of `b` flat
    /// `H · W · C` observations, as a candle graph.
    pub fn forward(&self, obs: &[f32], b: usize) -> Result<Tensor> {
        let (h, w, c) = self.hwc;
        let x = Tensor::from_slice(obs, (b, h, w, c), &Device::Cpu)?
            .permute((0, 3, 1, 2))?
            .contiguous()?;
        let y = self.enc.forward(&x)?;
        Ok(match self.act {
            Activation::Relu => y.relu()?,
            Activation::Tanh => crate::fast_tanh::tanh_tensor(&y)?,
        })
    }

    /// The gradient of `Σ feats ⊙ d_feats` with respect to the parameters
    /// (flat, the order of [`PixelEncoder::params`]), where `feats` came from
    /// [`PixelEncoder::forward`] and `d_feats` is `∂L/∂feats`.
    pub fn backward(&self, feats: &Tensor, d_feats: Vec<f32>) -> Result<Vec<f32>> {
        let g = Tensor::from_vec(d_feats, feats.dims(), &Device::Cpu)?;
        let grads = (feats * g)?.sum_all()?.backward()?;
        let mut out = Vec::new();
        for v in &self.vars {
            match grads.get(v.as_tensor()) {
                Some(t) => out.extend(t.flatten_all()?.to_vec1::<f32>()?),
                None => out.extend(std::iter::repeat_n(0.0, v.as_tensor().elem_count())),
            }
        }
        Ok(out)
    }
}

/// Flattens a `[b, f]` feature tensor.
pub(crate) fn to_vec(t: &Tensor) -> Vec<f32> {
    t.flatten_all()
        .and_then(|t| t.to_vec1::<f32>())
        .expect("f32 features")
}
