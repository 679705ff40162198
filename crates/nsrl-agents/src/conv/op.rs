//! The candle custom op that runs the im2col kernels of
//! [`kernels`](super::kernels) inside candle's autograd.
//!
//! One op type covers the three linear maps of a convolution: the forward
//! product, its input gradient (which is also a transposed convolution's
//! forward) and its weight gradient. Each is bilinear in its two arguments, and
//! the derivative of each is again one of the three, so `bwd` closes over the
//! set and gradients of any order work:
//!
//! | op | result | d / d arg1 | d / d arg2 |
//! |---|---|---|---|
//! | `Fwd(x, w)` | `y` | `BwdInput(g, w)` | `BwdWeight(x, g)` |
//! | `BwdInput(gy, w)` | `gx` | `Fwd(g, w)` | `BwdWeight(g, gy)` |
//! | `BwdWeight(x, gy)` | `gw` | `BwdInput(gy, g)` | `Fwd(x, g)` |
//!
//! (`g` is the incoming gradient of the op's result.)

use super::kernels::{conv_bwd_input, conv_bwd_weight, conv_fwd, Elem, Geom};
use candle_core::backend::BackendStorage;
use candle_core::{bail, CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};

/// Which of the three convolution products an op computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    /// `(x, w) → y`.
    Fwd,
    /// `(gy, w) → gx`.
    BwdInput,
    /// `(x, gy) → gw`.
    BwdWeight,
}

/// A convolution product with fixed geometry, as a candle [`CustomOp2`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct ConvOp {
    /// The product computed.
    pub kind: Kind,
    /// Image, kernel and grid geometry.
    pub geom: Geom,
}

impl ConvOp {
    /// Applies the op to two tensors (made contiguous first), with autograd.
    pub fn apply(self, a: &Tensor, b: &Tensor) -> Result<Tensor> {
        a.contiguous()?.apply_op2(&b.contiguous()?, self)
    }

    fn with(self, kind: Kind) -> Self {
        Self { kind, ..self }
    }

    /// Runs the product on contiguous slices, returning the result and its shape.
    pub fn run<T: Elem>(
        &self,
        a: &[T],
        la: &Layout,
        b: &[T],
        lb: &Layout,
    ) -> Result<(Vec<T>, Shape)> {
        let a = contiguous_slice(a, la)?;
        let b = contiguous_slice(b, lb)?;
        let g = &self.geom;
        let (da, db) = (la.dims(), lb.dims());
        if da.len() != 4 || db.len() != 4 {
            bail!("nsrl conv op: expected 4-d arguments, got {da:?} and {db:?}");
        }
        Ok(match self.kind {
            Kind::Fwd => {
                let (batch, o) = (da[0], db[0]);
                let y = conv_fwd(a, b, batch, o, g);
                (y, Shape::from((batch, o, g.oh, g.ow)))
            }
            Kind::BwdInput => {
                let (batch, o) = (da[0], db[0]);
                let gx = conv_bwd_input(a, b, batch, o, g);
                (gx, Shape::from((batch, g.c, g.h, g.w)))
            }
            Kind::BwdWeight => {
                let (batch, o) = (da[0], db[1]);
                let gw = conv_bwd_weight(a, b, batch, o, g);
                (gw, Shape::from((o, g.c, g.kh, g.kw)))
            }
        })
    }
}

/// The contiguous slice a layout describes (the op's callers make arguments
/// contiguous, so anything else is a bug worth an error, not a copy).
pub(crate) fn contiguous_slice<'a, T>(s: &'a [T], l: &Layout) -> Result<&'a [T]> {
    match l.contiguous_offsets() {
        Some((start, end)) => Ok(&s[start..end]),
        None => bail!("nsrl conv op: argument is not contiguous ({l:?})"),
    }
}

impl CustomOp2 for ConvOp {
    fn name(&self) -> &'static str {
        match self.kind {
            Kind::Fwd => "nsrl-conv2d",
            Kind::BwdInput => "nsrl-conv2d-bwd-input",
            Kind::BwdWeight => "nsrl-conv2d-bwd-weight",
        }
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        match (s1, s2) {
            (CpuStorage::F32(a), CpuStorage::F32(b)) => {
                let (v, s) = self.run(a, l1, b, l2)?;
                Ok((CpuStorage::F32(v), s))
            }
            (CpuStorage::F64(a), CpuStorage::F64(b)) => {
                let (v, s) = self.run(a, l1, b, l2)?;
                Ok((CpuStorage::F64(v), s))
            }
            _ => bail!(
                "nsrl conv op: arguments must both be f32 or both f64, got {:?} and {:?}",
                s1.dtype(),
                s2.dtype()
            ),
        }
    }

    fn bwd(
        &self,
        arg1: &Tensor,
        arg2: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        // Only differentiate with respect to arguments that need it (an input
        // image usually does not; candle asks for both).
        let (need1, need2) = (arg1.track_op(), arg2.track_op());
        let (k1, k2) = match self.kind {
            Kind::Fwd => (Kind::BwdInput, Kind::BwdWeight),
            Kind::BwdInput => (Kind::Fwd, Kind::BwdWeight),
            Kind::BwdWeight => (Kind::BwdInput, Kind::Fwd),
        };
        let (a1, b1, a2, b2) = match self.kind {
            Kind::Fwd => (grad, arg2, arg1, grad),
            Kind::BwdInput => (grad, arg2, grad, arg1),
            Kind::BwdWeight => (arg2, grad, arg1, grad),
        };
        let g1 = if need1 {
            Some(self.with(k1).apply(a1, b1)?)
        } else {
            None
        };
        let g2 = if need2 {
            Some(self.with(k2).apply(a2, b2)?)
        } else {
            None
        };
        Ok((g1, g2))
    }
}
