//! `Conv2d` and `ConvTranspose2d` layers (weights from a `VarBuilder`, like
//! `candle_nn`'s, with the same parameter names `weight` and `bias`) running
//! on nsrl's convolution op, or on candle's own for comparison.

use super::Activation;
use candle_core::{Module, Result, Tensor};
use candle_nn::{Init, VarBuilder};

/// Which convolution implementation a layer runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ConvImpl {
    /// nsrl's im2col op on CPU, candle's kernels on other devices.
    #[default]
    Auto,
    /// candle's own `conv2d` / `conv_transpose2d` everywhere (the baseline of
    /// `nsrl bench conv`).
    Candle,
}

/// Hyper-parameters of a [`Conv2d`] layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Conv2dConfig {
    /// Stride (both directions), at least 1.
    pub stride: usize,
    /// Zero padding on every side.
    pub padding: usize,
    /// Whether the layer has a bias.
    pub bias: bool,
}

impl Default for Conv2dConfig {
    fn default() -> Self {
        Self {
            stride: 1,
            padding: 0,
            bias: true,
        }
    }
}

/// Hyper-parameters of a [`ConvTranspose2d`] layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvTranspose2dConfig {
    /// Stride (both directions), at least 1.
    pub stride: usize,
    /// Implicit zero padding removed from every side of the output.
    pub padding: usize,
    /// Extra rows/columns added to one side of the output (below `stride`).
    pub output_padding: usize,
    /// Whether the layer has a bias.
    pub bias: bool,
}

impl Default for ConvTranspose2dConfig {
    fn default() -> Self {
        Self {
            stride: 1,
            padding: 0,
            output_padding: 0,
            bias: true,
        }
    }
}

/// PyTorch's default initialisation for conv layers: weights and bias uniform
/// in ±1/√fan_in (kaiming-uniform with a = √5 reduces to this bound).
fn torch_uniform(fan_in: usize) -> Init {
    let bound = 1.0 / (fan_in.max(1) as f64).sqrt();
    Init::Uniform {
        lo: -bound,
        up: bound,
    }
}

/// Creates a layer's `weight` (of `shape`) and, when `bias`, its `bias`
/// `(out_channels)` under `vb`, both with [`torch_uniform`]`(fan_in)`.
fn weight_and_bias(
    vb: &VarBuilder,
    shape: (usize, usize, usize, usize),
    out_channels: usize,
    fan_in: usize,
    bias: bool,
) -> Result<(Tensor, Option<Tensor>)> {
    let init = torch_uniform(fan_in);
    let weight = vb.get_with_hints(shape, "weight", init)?;
    let bias = bias
        .then(|| vb.get_with_hints(out_channels, "bias", init))
        .transpose()?;
    Ok((weight, bias))
}

/// candle's own per-channel bias add (the baseline path).
fn candle_bias(y: Tensor, bias: Option<&Tensor>) -> Result<Tensor> {
    match bias {
        None => Ok(y),
        Some(b) => y.broadcast_add(&b.reshape((1, b.dim(0)?, 1, 1))?),
    }
}

/// What both layer types share, given their name, config type and weight
/// layout: `from_parts`, `with_impl`, the `weight` / `bias` accessors, and
/// [`Module::forward`] as `forward_act` with no activation.
macro_rules! layer_common {
    ($layer:ident, $cfg:ty, $weight_shape:literal) => {
        impl $layer {
            #[doc = concat!("Wraps existing tensors (weight `", $weight_shape, "`, bias `(out)`).")]
            pub fn from_parts(weight: Tensor, bias: Option<Tensor>, cfg: $cfg) -> Self {
                Self {
                    weight,
                    bias,
                    cfg,
                    imp: ConvImpl::Auto,
                }
            }

            /// The same layer running on the given implementation.
            pub fn with_impl(mut self, imp: ConvImpl) -> Self {
                self.imp = imp;
                self
            }

            #[doc = concat!("The weight tensor `", $weight_shape, "`.")]
            pub fn weight(&self) -> &Tensor {
                &self.weight
            }

            /// The bias tensor `(out)`, if any.
            pub fn bias(&self) -> Option<&Tensor> {
                self.bias.as_ref()
            }
        }

        impl Module for $layer {
            fn forward(&self, x: &Tensor) -> Result<Tensor> {
                self.forward_act(x, Activation::Identity)
            }
        }
    };
}

/// A 2-D convolution layer: weight `(out, in, k, k)`, optional bias `(out)`.
#[derive(Clone, Debug)]
pub struct Conv2d {
    weight: Tensor,
    bias: Option<Tensor>,
    cfg: Conv2dConfig,
    imp: ConvImpl,
}

impl Conv2d {
    /// Creates the layer's variables `weight` and `bias` under `vb`, initialised
    /// like PyTorch's `nn.Conv2d` (uniform ±1/√(in·k·k)).
    pub fn new(
        vb: VarBuilder,
        in_channels: usize,
        out_channels: usize,
        kernel: usize,
        cfg: Conv2dConfig,
    ) -> Result<Self> {
        if cfg.stride == 0 {
            candle_core::bail!("Conv2d: stride must be at least 1, got 0");
        }
        let (weight, bias) = weight_and_bias(
            &vb,
            (out_channels, in_channels, kernel, kernel),
            out_channels,
            in_channels * kernel * kernel,
            cfg.bias,
        )?;
        Ok(Self::from_parts(weight, bias, cfg))
    }

    /// `act(conv(x) + bias)`, fused into one op on CPU.
    pub fn forward_act(&self, x: &Tensor, act: Activation) -> Result<Tensor> {
        let Conv2dConfig {
            stride, padding, ..
        } = self.cfg;
        match self.imp {
            ConvImpl::Auto => {
                super::conv2d_act(x, &self.weight, self.bias.as_ref(), stride, padding, act)
            }
            ConvImpl::Candle => {
                let y = x.conv2d(&self.weight, padding, stride, 1, 1)?;
                super::activate(candle_bias(y, self.bias.as_ref())?, act)
            }
        }
    }
}

/// A 2-D transposed convolution layer: weight `(in, out, k, k)` (PyTorch's
/// layout), optional bias `(out)`.
#[derive(Clone, Debug)]
pub struct ConvTranspose2d {
    weight: Tensor,
    bias: Option<Tensor>,
    cfg: ConvTranspose2dConfig,
    imp: ConvImpl,
}

impl ConvTranspose2d {
    /// Creates the layer's variables `weight` and `bias` under `vb`, initialised
    /// like PyTorch's `nn.ConvTranspose2d` (uniform ±1/√(out·k·k), PyTorch's
    /// fan-in for this weight layout).
    pub fn new(
        vb: VarBuilder,
        in_channels: usize,
        out_channels: usize,
        kernel: usize,
        cfg: ConvTranspose2dConfig,
    ) -> Result<Self> {
        if cfg.stride == 0 || cfg.output_padding >= cfg.stride {
            candle_core::bail!(
                "ConvTranspose2d: need stride >= 1 and output_padding < stride, got stride {} output_padding {}",
                cfg.stride,
                cfg.output_padding
            );
        }
        let (weight, bias) = weight_and_bias(
            &vb,
            (in_channels, out_channels, kernel, kernel),
            out_channels,
            out_channels * kernel * kernel,
            cfg.bias,
        )?;
        Ok(Self::from_parts(weight, bias, cfg))
    }

    /// `act(conv_transpose(x) + bias)`, fused into one op on CPU.
    pub fn forward_act(&self, x: &Tensor, act: Activation) -> Result<Tensor> {
        let ConvTranspose2dConfig {
            stride,
            padding,
            output_padding,
            ..
        } = self.cfg;
        let (w, b) = (&self.weight, self.bias.as_ref());
        match self.imp {
            ConvImpl::Auto => {
                super::conv_transpose2d_act(x, w, b, stride, padding, output_padding, act)
            }
            ConvImpl::Candle => {
                let y = x.conv_transpose2d(w, padding, output_padding, stride, 1)?;
                super::activate(candle_bias(y, b)?, act)
            }
        }
    }
}

layer_common!(Conv2d, Conv2dConfig, "(out, in, kh, kw)");
layer_common!(ConvTranspose2d, ConvTranspose2dConfig, "(in, out, kh, kw)");
