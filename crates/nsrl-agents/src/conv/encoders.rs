//! The image networks of the thesis, built from nsrl's convolution layers:
//! the ViZDoom policy encoder (§3.4.1/§4.4.1, SPEC.md §1) and PlaNet's
//! observation encoder and decoder (§6.3, Table 6.1; SOURCES.md "PlaNet").

use super::layers::{Conv2d, Conv2dConfig, ConvImpl, ConvTranspose2d, ConvTranspose2dConfig};
use super::Activation;
use candle_core::{bail, Module, Result, Tensor};
use candle_nn::{linear, Linear, VarBuilder};

/// Reshapes a flat `(b, c·h·w)` observation batch to `(b, c, h, w)`; leaves a
/// 4-d batch as it is.
fn as_images(x: &Tensor, (c, h, w): (usize, usize, usize)) -> Result<Tensor> {
    match x.rank() {
        4 => Ok(x.clone()),
        2 if x.dim(1)? == c * h * w => x.reshape((x.dim(0)?, c, h, w)),
        _ => bail!(
            "image encoder: expected (b, {c}, {h}, {w}) or (b, {}) input, got {:?}",
            c * h * w,
            x.dims()
        ),
    }
}

/// The thesis's ViZDoom encoder: four 3×3 convolutions with 16 maps, stride 2
/// and ReLU, then one linear layer to `out_dim` (no activation after it, so the
/// output can be logits or features).
///
/// The thesis gives kernel, maps and activation but not the padding; nsrl uses
/// padding 1 ("same"-style, as in the universe-starter-agent ViZDoom nets), so
/// a 1×64×80 frame goes 32×40 → 16×20 → 8×10 → 4×5, i.e. 320 features into the
/// linear layer. Variables: `conv1`..`conv4`, `head` (each with `weight`,
/// `bias`). Accepts `(b, c, h, w)` or flat `(b, c·h·w)` input in c-h-w order
/// (nsrl's envs give images as h×w×c: permute them first, as the pixel PPO
/// test does; with one channel the two orders agree).
#[derive(Clone, Debug)]
pub struct ThesisEncoder {
    convs: Vec<Conv2d>,
    head: Linear,
    in_shape: (usize, usize, usize),
    features: usize,
}

impl ThesisEncoder {
    /// Number of conv layers (thesis: 4).
    pub const LAYERS: usize = 4;
    /// Feature maps per conv layer (thesis: 16).
    pub const MAPS: usize = 16;

    /// Builds the encoder for images of shape `in_shape = (c, h, w)`.
    pub fn new(vb: VarBuilder, in_shape: (usize, usize, usize), out_dim: usize) -> Result<Self> {
        let (c, mut h, mut w) = in_shape;
        if c == 0 || h == 0 || w == 0 || out_dim == 0 {
            bail!("ThesisEncoder: in_shape {in_shape:?} and out_dim {out_dim} must be positive");
        }
        let cfg = Conv2dConfig {
            stride: 2,
            padding: 1,
            bias: true,
        };
        let mut convs = Vec::with_capacity(Self::LAYERS);
        let mut ch = c;
        for i in 0..Self::LAYERS {
            convs.push(Conv2d::new(
                vb.pp(format!("conv{}", i + 1)),
                ch,
                Self::MAPS,
                3,
                cfg,
            )?);
            ch = Self::MAPS;
            h = (h + 2 - 3) / 2 + 1;
            w = (w + 2 - 3) / 2 + 1;
        }
        let features = ch * h * w;
        let head = linear(features, out_dim, vb.pp("head"))?;
        Ok(Self {
            convs,
            head,
            in_shape,
            features,
        })
    }

    /// The same encoder running on the given convolution implementation.
    pub fn with_impl(mut self, imp: ConvImpl) -> Self {
        self.convs = self.convs.into_iter().map(|c| c.with_impl(imp)).collect();
        self
    }

    /// Size of the flattened conv output fed to the linear head.
    pub fn conv_features(&self) -> usize {
        self.features
    }

    /// The expected image shape `(c, h, w)`.
    pub fn in_shape(&self) -> (usize, usize, usize) {
        self.in_shape
    }
}

impl Module for ThesisEncoder {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = as_images(x, self.in_shape)?;
        for conv in &self.convs {
            h = conv.forward_act(&h, Activation::Relu)?;
        }
        self.head.forward(&h.flatten_from(1)?)
    }
}

/// PlaNet's observation encoder: convolutions 32-64-128-256, kernel 4, stride
/// 2, no padding, ReLU after each, flattened (a 3×64×64 image gives
/// 256×2×2 = 1024 features, PlaNet's embedding; no linear layer, as in
/// Kaixhin/PlaNet when the embedding size is 1024). Variables `conv1`..`conv4`.
///
/// [`PlanetEncoder::with_depth`] scales the channels (`depth` × 1-2-4-8, as
/// Dreamer's `cnn_depth`) and takes 32×32 images too: nsrl's quick-run
/// geometry, which drops the first layer (32 → 15 → 6 → 2 with `depth` ×
/// 2-4-8, so the embedding is `depth`·8·2·2 either way, 1024 at depth 32).
#[derive(Clone, Debug)]
pub struct PlanetEncoder {
    convs: Vec<Conv2d>,
    in_shape: (usize, usize, usize),
    out_dim: usize,
}

impl PlanetEncoder {
    /// Channels of the four conv layers.
    pub const CHANNELS: [usize; 4] = [32, 64, 128, 256];

    /// Builds the encoder for images of shape `in_shape = (c, h, w)` (PlaNet:
    /// 3×64×64); `h` and `w` must be at least 46 so the last layer has output.
    pub fn new(vb: VarBuilder, in_shape: (usize, usize, usize)) -> Result<Self> {
        Self::build(vb, in_shape, &Self::CHANNELS)
    }

    /// PlaNet's encoder with `depth` × (1, 2, 4, 8) channels for a
    /// `c`×64×64 image, or `depth` × (2, 4, 8) for a `c`×32×32 one
    /// (variables `conv1`.. in both).
    pub fn with_depth(
        vb: VarBuilder,
        in_shape: (usize, usize, usize),
        depth: usize,
    ) -> Result<Self> {
        let chans: Vec<usize> = match (in_shape.1, in_shape.2) {
            (64, 64) => [1, 2, 4, 8].iter().map(|m| m * depth).collect(),
            (32, 32) => [2, 4, 8].iter().map(|m| m * depth).collect(),
            _ => bail!("PlanetEncoder: images must be 64×64 or 32×32, got {in_shape:?}"),
        };
        if depth == 0 {
            bail!("PlanetEncoder: depth must be positive");
        }
        Self::build(vb, in_shape, &chans)
    }

    fn build(vb: VarBuilder, in_shape: (usize, usize, usize), chans: &[usize]) -> Result<Self> {
        let (mut ch, mut h, mut w) = in_shape;
        let cfg = Conv2dConfig {
            stride: 2,
            padding: 0,
            bias: true,
        };
        let mut convs = Vec::with_capacity(chans.len());
        for (i, &out) in chans.iter().enumerate() {
            if h < 4 || w < 4 || ch == 0 {
                bail!(
                    "PlanetEncoder: input {in_shape:?} is too small for {} stride-2 k4 convs",
                    chans.len()
                );
            }
            convs.push(Conv2d::new(
                vb.pp(format!("conv{}", i + 1)),
                ch,
                out,
                4,
                cfg,
            )?);
            ch = out;
            h = (h - 4) / 2 + 1;
            w = (w - 4) / 2 + 1;
        }
        Ok(Self {
            convs,
            in_shape,
            out_dim: ch * h * w,
        })
    }

    /// The same encoder running on the given convolution implementation.
    pub fn with_impl(mut self, imp: ConvImpl) -> Self {
        self.convs = self.convs.into_iter().map(|c| c.with_impl(imp)).collect();
        self
    }

    /// Size of the embedding (1024 for 3×64×64 input).
    pub fn out_dim(&self) -> usize {
        self.out_dim
    }
}

impl Module for PlanetEncoder {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = as_images(x, self.in_shape)?;
        for conv in &self.convs {
            h = conv.forward_act(&h, Activation::Relu)?;
        }
        h.flatten_from(1)
    }
}

/// PlaNet's observation decoder: a linear layer `in_dim → 1024` (no
/// activation), reshaped to 1024×1×1, then transposed convolutions
/// 128-64-32-`out_channels` with kernels 5, 5, 6, 6, stride 2, ReLU between
/// them and none after the last: 1×1 → 5×5 → 13×13 → 30×30 → 64×64.
/// Variables `fc`, `deconv1`..`deconv4`.
///
/// [`PlanetDecoder::with_depth`] scales the widths (dense `depth`·32,
/// transposed convolutions `depth` × 4-2-1) and makes 32×32 images too
/// (`depth` × 2-1 then `out_channels`, kernels 5, 6, 6: 1 → 5 → 14 → 32).
#[derive(Clone, Debug)]
pub struct PlanetDecoder {
    fc: Linear,
    deconvs: Vec<ConvTranspose2d>,
    embed: usize,
}

impl PlanetDecoder {
    /// Width of the dense layer (PlaNet's embedding size).
    pub const EMBED: usize = 1024;

    /// Builds the decoder from `in_dim` latent features (PlaNet: belief 200 +
    /// state 30) to `out_channels` × 64 × 64 images.
    pub fn new(vb: VarBuilder, in_dim: usize, out_channels: usize) -> Result<Self> {
        Self::with_depth(vb, in_dim, out_channels, 32, 64)
    }

    /// PlaNet's decoder with widths scaled by `depth` (32: PlaNet's), making
    /// `out_channels` × `size` × `size` images (`size` 64 or 32).
    pub fn with_depth(
        vb: VarBuilder,
        in_dim: usize,
        out_channels: usize,
        depth: usize,
        size: usize,
    ) -> Result<Self> {
        if in_dim == 0 || out_channels == 0 || depth == 0 {
            bail!(
                "PlanetDecoder: in_dim {in_dim}, out_channels {out_channels} and depth {depth} must be positive"
            );
        }
        let embed = 32 * depth;
        let (chans, kernels): (Vec<usize>, Vec<usize>) = match size {
            64 => (
                vec![embed, 4 * depth, 2 * depth, depth, out_channels],
                vec![5, 5, 6, 6],
            ),
            32 => (vec![embed, 2 * depth, depth, out_channels], vec![5, 6, 6]),
            _ => bail!("PlanetDecoder: images must be 64×64 or 32×32, got size {size}"),
        };
        let fc = linear(in_dim, embed, vb.pp("fc"))?;
        let cfg = ConvTranspose2dConfig {
            stride: 2,
            padding: 0,
            output_padding: 0,
            bias: true,
        };
        let mut deconvs = Vec::with_capacity(kernels.len());
        for (i, &k) in kernels.iter().enumerate() {
            let vbi = vb.pp(format!("deconv{}", i + 1));
            deconvs.push(ConvTranspose2d::new(vbi, chans[i], chans[i + 1], k, cfg)?);
        }
        Ok(Self { fc, deconvs, embed })
    }

    /// The same decoder running on the given convolution implementation.
    pub fn with_impl(mut self, imp: ConvImpl) -> Self {
        self.deconvs = self.deconvs.into_iter().map(|c| c.with_impl(imp)).collect();
        self
    }
}

impl Module for PlanetDecoder {
    fn forward(&self, z: &Tensor) -> Result<Tensor> {
        let b = z.dim(0)?;
        let mut h = self.fc.forward(z)?.reshape((b, self.embed, 1, 1))?;
        let last = self.deconvs.len() - 1;
        for (i, d) in self.deconvs.iter().enumerate() {
            let act = if i < last {
                Activation::Relu
            } else {
                Activation::Identity
            };
            h = d.forward_act(&h, act)?;
        }
        Ok(h)
    }
}
