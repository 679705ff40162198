//! Fast, correct 2-D convolutions for CPU training, and the image encoders
//! and decoder of the thesis built from them.
//!
//! # Why nsrl carries its own convolution
//!
//! candle 0.11.1 (the newest release on crates.io when this was written)
//! has two problems for pixel-based RL on CPU:
//!
//! * **Speed.** Its CPU `conv2d` and `conv_transpose2d` are direct loop
//!   kernels (no im2col, no gemm), and its backward runs the input gradient
//!   as a transposed convolution and the weight gradient as a dilated
//!   convolution whose "kernel" is the whole output gradient, both direct.
//!   The thesis's 4-layer encoder (3×3, 16 maps, stride 2, input 1×64×80,
//!   batch 64) took about 171 ms per forward + backward + Adam step with one
//!   thread, against 20 ms for PyTorch (issue 7; `nsrl bench conv` measures
//!   both implementations).
//! * **Strided shapes.** Its `Conv2D` backward (`backprop.rs`) derives the
//!   `output_padding` of the input gradient from the *height* only and uses
//!   it for the width too, so a stride-2 convolution whose height and width
//!   leave different remainders fails in `backward` with a shape mismatch:
//!   checked on 0.11.1, 6×7 (kernel 3, padding 0), 61×80 and 33×34 (kernel 7,
//!   padding 3) fail ("shape mismatch in add, lhs: [2, 3, 6, 7], rhs: [2, 3,
//!   6, 8]"), while 60×80 and 64×80 work. candle issue #1212 (closed) reports
//!   the same symptom. The upstream fix is to compute `output_padding` per
//!   dimension; candle's `conv_transpose2d` takes one value for both, so the
//!   fix also needs a per-dimension `output_padding` there.
//!
//! Here every product is an im2col + `gemm` (the same `gemm` crate candle
//! uses for its matmul): forward `y = W · im2col(x)`, input gradient
//! `gx = col2im(Wᵀ · gy)`, weight gradient `gW = gy · im2col(x)ᵀ`. The three
//! products form one candle [`CustomOp2`](candle_core::CustomOp2) whose
//! backward is again one of the three (`op.rs`), so shapes come from the
//! forward geometry and cannot drift, whatever the input size, stride,
//! padding, kernel or batch. A layer (`act(conv(x) + b)`) is one fused op
//! (`fused.rs`): bias and ReLU are applied in place, their backward is one
//! pass, and a convolution keeps its im2col matrices for the weight gradient.
//! The ops use only candle's public custom-op API and `gemm`, so they could
//! be offered upstream as candle's CPU convolution.
//!
//! On non-CPU devices [`conv2d`] and [`conv_transpose2d`] fall back to
//! candle's own kernels, including its backward and therefore its
//! strided-shape bug (not tested here: no GPU).
//!
//! # Example
//!
//! ```
//! use candle_core::{DType, Device, Module, Tensor};
//! use candle_nn::{VarBuilder, VarMap};
//! use nsrl_agents::conv::ThesisEncoder;
//!
//! let map = VarMap::new();
//! let vb = VarBuilder::from_varmap(&map, DType::F32, &Device::Cpu);
//! let enc = ThesisEncoder::new(vb, (1, 64, 80), 32).unwrap();
//! let x = Tensor::zeros((2, 1, 64, 80), DType::F32, &Device::Cpu).unwrap();
//! assert_eq!(enc.forward(&x).unwrap().dims(), &[2, 32]);
//! ```

mod encoders;
mod fused;
mod init;
pub(crate) mod kernels;
mod layers;
mod op;

pub use encoders::{PlanetDecoder, PlanetEncoder, ThesisEncoder};
pub use fused::Activation;
pub use init::seeded_var_builder;
pub use layers::{Conv2d, Conv2dConfig, ConvImpl, ConvTranspose2d, ConvTranspose2dConfig};

use candle_core::{bail, Result, Tensor};
use fused::LayerOp;
use kernels::Geom;
use op::{ConvOp, Kind};

/// Output size of a convolution along one axis (PyTorch's formula, dilation 1).
fn conv_out(size: usize, k: usize, stride: usize, pad: usize) -> Option<usize> {
    (size + 2 * pad).checked_sub(k).map(|d| d / stride + 1)
}

/// 2-D convolution `x (b, c, h, w)` ⋆ `w (o, c, kh, kw)` + `bias (o)`, with
/// PyTorch's `conv2d` semantics (dilation 1, groups 1): the output is
/// `(b, o, ⌊(h + 2p − kh)/s⌋ + 1, ⌊(w + 2p − kw)/s⌋ + 1)`.
///
/// On CPU (f32 or f64) this runs nsrl's im2col op with its exact backward; on
/// other devices it calls candle's own `conv2d`.
pub fn conv2d(
    x: &Tensor,
    w: &Tensor,
    bias: Option<&Tensor>,
    stride: usize,
    padding: usize,
) -> Result<Tensor> {
    conv2d_act(x, w, bias, stride, padding, Activation::Identity)
}

/// [`conv2d`] followed by an activation, fused into one op on CPU (the bias
/// and ReLU are applied in place, and their backward costs one pass).
pub fn conv2d_act(
    x: &Tensor,
    w: &Tensor,
    bias: Option<&Tensor>,
    stride: usize,
    padding: usize,
    act: Activation,
) -> Result<Tensor> {
    let (_, c, h, wd) = x.dims4()?;
    let (o, c2, kh, kw) = w.dims4()?;
    check_channels_and_stride("conv2d", c, c2, stride)?;
    let (Some(oh), Some(ow)) = (
        conv_out(h, kh, stride, padding),
        conv_out(wd, kw, stride, padding),
    ) else {
        bail!(
            "conv2d: kernel {kh}×{kw} is larger than the padded input {h}×{wd} (padding {padding})"
        );
    };
    if x.device().is_cpu() {
        let geom = Geom {
            c,
            h,
            w: wd,
            kh,
            kw,
            stride,
            pad: padding,
            oh,
            ow,
        };
        let conv = ConvOp {
            kind: Kind::Fwd,
            geom,
        };
        // Keep the im2col matrices for the weight gradient when one will be
        // asked for (the weight is a variable or depends on one).
        LayerOp::new(conv, act, w.track_op()).apply(x, w, &bias_or_zeros(bias, o, x)?)
    } else {
        activate(add_bias(x.conv2d(w, padding, stride, 1, 1)?, bias, o)?, act)
    }
}

/// 2-D transposed convolution `x (b, c_in, h, w)` with `w (c_in, c_out, kh,
/// kw)` + `bias (c_out)`, with PyTorch's `conv_transpose2d` semantics
/// (dilation 1, groups 1): the output is `(b, c_out, (h − 1)·s − 2p + kh + op,
/// (w − 1)·s − 2p + kw + op)` where `op` is `output_padding` (`< stride`).
///
/// It is the adjoint of [`conv2d`] and runs on the same op on CPU; on other
/// devices it calls candle's own `conv_transpose2d`.
pub fn conv_transpose2d(
    x: &Tensor,
    w: &Tensor,
    bias: Option<&Tensor>,
    stride: usize,
    padding: usize,
    output_padding: usize,
) -> Result<Tensor> {
    conv_transpose2d_act(
        x,
        w,
        bias,
        stride,
        padding,
        output_padding,
        Activation::Identity,
    )
}

/// [`conv_transpose2d`] followed by an activation, fused into one op on CPU.
pub fn conv_transpose2d_act(
    x: &Tensor,
    w: &Tensor,
    bias: Option<&Tensor>,
    stride: usize,
    padding: usize,
    output_padding: usize,
    act: Activation,
) -> Result<Tensor> {
    let (_, c_in, h, wd) = x.dims4()?;
    let (c_in2, c_out, kh, kw) = w.dims4()?;
    check_channels_and_stride("conv_transpose2d", c_in, c_in2, stride)?;
    if output_padding >= stride {
        bail!("conv_transpose2d: output_padding must be below the stride {stride}, got {output_padding}");
    }
    let out = |n: usize, k: usize| ((n - 1) * stride + k + output_padding).checked_sub(2 * padding);
    let (Some(oh), Some(ow)) = (out(h, kh), out(wd, kw)) else {
        bail!("conv_transpose2d: padding {padding} leaves no output for input {h}×{wd}, kernel {kh}×{kw}");
    };
    if oh == 0 || ow == 0 || h == 0 || wd == 0 {
        bail!("conv_transpose2d: empty input or output ({h}×{wd} → {oh}×{ow})");
    }
    if x.device().is_cpu() {
        // The transposed convolution is the input gradient of the convolution
        // that maps the (c_out, oh, ow) output image onto the (h, w) grid.
        let geom = Geom {
            c: c_out,
            h: oh,
            w: ow,
            kh,
            kw,
            stride,
            pad: padding,
            oh: h,
            ow: wd,
        };
        let conv = ConvOp {
            kind: Kind::BwdInput,
            geom,
        };
        LayerOp::new(conv, act, false).apply(x, w, &bias_or_zeros(bias, c_out, x)?)
    } else {
        let y = x.conv_transpose2d(w, padding, output_padding, stride, 1)?;
        activate(add_bias(y, bias, c_out)?, act)
    }
}

/// Checks that the input's and the weight's channel counts agree and that the
/// stride is at least 1 (`op` names the function in the error).
fn check_channels_and_stride(op: &str, c: usize, c_weight: usize, stride: usize) -> Result<()> {
    if c != c_weight {
        bail!("{op}: input has {c} channels but the weight expects {c_weight}");
    }
    if stride == 0 {
        bail!("{op}: stride must be at least 1, got 0");
    }
    Ok(())
}

/// Checks a bias has shape `(o)`.
fn check_bias(bias: &Tensor, o: usize) -> Result<()> {
    if bias.dims() != [o] {
        bail!("conv: bias must have shape [{o}], got {:?}", bias.dims());
    }
    Ok(())
}

/// The bias, or zeros (untracked, so no gradient is computed for them).
fn bias_or_zeros(bias: Option<&Tensor>, o: usize, like: &Tensor) -> Result<Tensor> {
    match bias {
        Some(b) => check_bias(b, o).map(|_| b.clone()),
        None => Tensor::zeros(o, like.dtype(), like.device()),
    }
}

/// Adds a per-channel bias `(o)` to a `(b, o, h, w)` tensor with candle's ops.
fn add_bias(y: Tensor, bias: Option<&Tensor>, o: usize) -> Result<Tensor> {
    match bias {
        None => Ok(y),
        Some(b) => {
            check_bias(b, o)?;
            y.broadcast_add(&b.reshape((1, o, 1, 1))?)
        }
    }
}

/// Applies an activation with candle's ops.
fn activate(y: Tensor, act: Activation) -> Result<Tensor> {
    match act {
        Activation::Identity => Ok(y),
        Activation::Relu => y.relu(),
    }
}
