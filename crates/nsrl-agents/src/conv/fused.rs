//! A whole conv layer as one candle op: `act(conv(x, w) + b)` for a
//! convolution or a transposed convolution, with `act` the identity or ReLU.
//!
//! Why fused: on CPU, candle's own bias add and ReLU cost more than the
//! convolution itself at these sizes. Its bias backward reduces over dims
//! (0, 2, 3) with a strided reduction (21 ms for a 64×16×32×40 gradient), and
//! its ReLU backward allocates four full-size tensors (zeros, mask, cast,
//! product). Here the bias and ReLU are applied in place on the convolution's
//! output, and the backward masks the gradient once ([`ReluMask`]) and sums the
//! bias gradient over the contiguous axis.

use super::kernels::{conv_bwd_weight_cols, conv_fwd_keep, Elem, KeptCols};
use super::op::{contiguous_slice, ConvOp, Kind};
use candle_core::backend::BackendStorage;
use candle_core::{bail, CpuStorage, CustomOp2, CustomOp3, Layout, Result, Shape, Tensor};
use std::sync::{Arc, Mutex};

/// The slot where a layer's forward pass leaves its im2col matrices for the
/// weight gradient (taken, so a second backward recomputes them).
type ColsSlot = Arc<Mutex<Option<KeptCols>>>;

/// The activation applied after a fused layer's bias.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Activation {
    /// No activation.
    #[default]
    Identity,
    /// `max(0, ·)`.
    Relu,
}

/// `act(P(x, w) + b)` where `P` is [`Kind::Fwd`] (a convolution) or
/// [`Kind::BwdInput`] (a transposed convolution).
#[derive(Clone, Debug)]
pub(crate) struct LayerOp {
    /// The product and its geometry.
    pub conv: ConvOp,
    /// The activation.
    pub act: Activation,
    /// Where a convolution keeps its im2col matrices for the backward pass
    /// (`None`: recompute them there).
    keep: Option<ColsSlot>,
}

impl LayerOp {
    /// A layer; `keep_cols` keeps a convolution's im2col matrices from the
    /// forward pass for the weight gradient (memory `c·kh·kw · b·oh·ow`
    /// values, held until the graph is dropped; worth it when a backward
    /// pass follows).
    pub fn new(conv: ConvOp, act: Activation, keep_cols: bool) -> Self {
        let keep = (keep_cols && conv.kind == Kind::Fwd).then(|| Arc::new(Mutex::new(None)));
        Self { conv, act, keep }
    }

    /// Applies the layer (arguments made contiguous first), with autograd.
    pub fn apply(self, x: &Tensor, w: &Tensor, b: &Tensor) -> Result<Tensor> {
        x.contiguous()?
            .apply_op3(&w.contiguous()?, &b.contiguous()?, self)
    }

    fn run<T: Elem + PartialOrd>(
        &self,
        (x, lx): (&[T], &Layout),
        (w, lw): (&[T], &Layout),
        (b, lb): (&[T], &Layout),
    ) -> Result<(Vec<T>, Shape)> {
        let (mut y, shape) = match &self.keep {
            Some(slot) => {
                let x = contiguous_slice(x, lx)?;
                let w = contiguous_slice(w, lw)?;
                let (batch, o, g) = (lx.dims()[0], lw.dims()[0], &self.conv.geom);
                let (y, cols) = conv_fwd_keep(x, w, batch, o, g, true);
                *slot.lock().expect("kept cols poisoned") = cols.map(T::keep);
                (y, Shape::from((batch, o, g.oh, g.ow)))
            }
            None => self.conv.run(x, lx, w, lw)?,
        };
        let b = contiguous_slice(b, lb)?;
        let d = shape.dims();
        if lb.dims() != [d[1]] {
            bail!(
                "nsrl conv layer: bias shape {:?} does not match {} channels",
                lb.dims(),
                d[1]
            );
        }
        let l = (d[2] * d[3]).max(1);
        let zero = T::default();
        for (i, chunk) in y.chunks_mut(l).enumerate() {
            let v = b[i % d[1]];
            match self.act {
                Activation::Identity => chunk.iter_mut().for_each(|o| *o += v),
                Activation::Relu => chunk.iter_mut().for_each(|o| {
                    *o += v;
                    if *o < zero {
                        *o = zero;
                    }
                }),
            }
        }
        Ok((y, shape))
    }
}

impl CustomOp3 for LayerOp {
    fn name(&self) -> &'static str {
        match self.conv.kind {
            Kind::BwdInput => "nsrl-conv-transpose2d-layer",
            _ => "nsrl-conv2d-layer",
        }
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        match (s1, s2, s3) {
            (CpuStorage::F32(x), CpuStorage::F32(w), CpuStorage::F32(b)) => {
                let (v, s) = self.run((x, l1), (w, l2), (b, l3))?;
                Ok((CpuStorage::F32(v), s))
            }
            (CpuStorage::F64(x), CpuStorage::F64(w), CpuStorage::F64(b)) => {
                let (v, s) = self.run((x, l1), (w, l2), (b, l3))?;
                Ok((CpuStorage::F64(v), s))
            }
            _ => bail!(
                "nsrl conv layer: arguments must all be f32 or all f64, got {:?}, {:?}, {:?}",
                s1.dtype(),
                s2.dtype(),
                s3.dtype()
            ),
        }
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        b: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        // Gradient at the pre-activation: ReLU passes it where the output is
        // positive (PyTorch's convention: zero gradient at 0).
        let gz = match self.act {
            Activation::Identity => grad.contiguous()?,
            Activation::Relu => grad.contiguous()?.apply_op2(&res.contiguous()?, ReluMask)?,
        };
        let c = self.conv;
        let with = |kind| ConvOp { kind, ..c };
        let (gx, gw) = match c.kind {
            // y = Fwd(x, w): gx = BwdInput(gz, w), gw = BwdWeight(x, gz).
            Kind::Fwd => {
                let slot = self.keep.as_ref();
                let kept = slot.and_then(|s| s.lock().expect("kept cols poisoned").take());
                let gw = match (w.track_op(), kept) {
                    (false, _) => None,
                    (true, Some(cols)) => {
                        let op = KeptWeightGrad {
                            conv: with(Kind::BwdWeight),
                            cols: Arc::new(cols),
                        };
                        Some(x.contiguous()?.apply_op2(&gz, op)?)
                    }
                    (true, None) => Some(with(Kind::BwdWeight).apply(x, &gz)?),
                };
                let gx = x
                    .track_op()
                    .then(|| with(Kind::BwdInput).apply(&gz, w))
                    .transpose()?;
                (gx, gw)
            }
            // y = BwdInput(x, w): gx = Fwd(gz, w), gw = BwdWeight(gz, x).
            Kind::BwdInput if x.track_op() && w.track_op() => {
                // Both need im2col(gz): compute it once, in gx's product, and
                // keep it for gw's.
                let fwd = LayerOp::new(with(Kind::Fwd), Activation::Identity, true);
                let no_bias = Tensor::zeros(x.dim(1)?, gz.dtype(), gz.device())?;
                let gx = fwd.clone().apply(&gz, w, &no_bias)?;
                let slot = fwd.keep.as_ref();
                let kept = slot.and_then(|s| s.lock().expect("kept cols poisoned").take());
                let gw = match kept {
                    Some(cols) => {
                        let op = KeptWeightGrad {
                            conv: with(Kind::BwdWeight),
                            cols: Arc::new(cols),
                        };
                        gz.apply_op2(&x.contiguous()?, op)?
                    }
                    None => with(Kind::BwdWeight).apply(&gz, x)?,
                };
                (Some(gx), Some(gw))
            }
            Kind::BwdInput => (
                x.track_op()
                    .then(|| with(Kind::Fwd).apply(&gz, w))
                    .transpose()?,
                w.track_op()
                    .then(|| with(Kind::BwdWeight).apply(&gz, x))
                    .transpose()?,
            ),
            Kind::BwdWeight => bail!("nsrl conv layer: a weight-gradient product is not a layer"),
        };
        let gb = if b.track_op() {
            let (n, o, h, wd) = gz.dims4()?;
            Some(gz.reshape((n, o, h * wd))?.sum(2)?.sum(0)?)
        } else {
            None
        };
        Ok((gx, gw, gb))
    }
}

/// The weight gradient `BwdWeight(x, gy)` computed from im2col matrices kept
/// by the forward pass (same result as [`ConvOp`] with [`Kind::BwdWeight`],
/// whose backward it reuses).
#[derive(Clone, Debug)]
struct KeptWeightGrad {
    conv: ConvOp,
    cols: Arc<KeptCols>,
}

impl KeptWeightGrad {
    fn run<T: Elem>(&self, lx: &Layout, gy: &[T], lg: &Layout) -> Result<(Vec<T>, Shape)> {
        let Some(cols) = T::kept(&self.cols) else {
            bail!("nsrl conv layer: kept im2col matrices have another dtype");
        };
        let gy = contiguous_slice(gy, lg)?;
        let (batch, o, g) = (lx.dims()[0], lg.dims()[1], &self.conv.geom);
        let gw = conv_bwd_weight_cols(cols, gy, batch, o, g);
        Ok((gw, Shape::from((o, g.c, g.kh, g.kw))))
    }
}

impl CustomOp2 for KeptWeightGrad {
    fn name(&self) -> &'static str {
        "nsrl-conv2d-bwd-weight-kept"
    }

    fn cpu_fwd(
        &self,
        _s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        match s2 {
            CpuStorage::F32(gy) => self.run(l1, gy, l2).map(|(v, s)| (CpuStorage::F32(v), s)),
            CpuStorage::F64(gy) => self.run(l1, gy, l2).map(|(v, s)| (CpuStorage::F64(v), s)),
            _ => bail!(
                "nsrl conv layer: gradient must be f32 or f64, got {:?}",
                s2.dtype()
            ),
        }
    }

    fn bwd(
        &self,
        x: &Tensor,
        gy: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        self.conv.bwd(x, gy, res, grad)
    }
}

/// `g · [y > 0]`: the ReLU backward, from the gradient `g` and the ReLU's
/// output `y`, in one pass.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ReluMask;

impl ReluMask {
    fn run<T: Elem + PartialOrd>(g: &[T], lg: &Layout, y: &[T], ly: &Layout) -> Result<Vec<T>> {
        let g = contiguous_slice(g, lg)?;
        let y = contiguous_slice(y, ly)?;
        if lg.dims() != ly.dims() {
            bail!(
                "nsrl relu mask: shapes {:?} and {:?} differ",
                lg.dims(),
                ly.dims()
            );
        }
        let zero = T::default();
        Ok(g.iter()
            .zip(y)
            .map(|(&g, &y)| if y > zero { g } else { zero })
            .collect())
    }
}

impl CustomOp2 for ReluMask {
    fn name(&self) -> &'static str {
        "nsrl-relu-mask"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let shape = l1.shape().clone();
        match (s1, s2) {
            (CpuStorage::F32(g), CpuStorage::F32(y)) => {
                Ok((CpuStorage::F32(Self::run(g, l1, y, l2)?), shape))
            }
            (CpuStorage::F64(g), CpuStorage::F64(y)) => {
                Ok((CpuStorage::F64(Self::run(g, l1, y, l2)?), shape))
            }
            _ => bail!("nsrl relu mask: arguments must both be f32 or both f64"),
        }
    }

    fn bwd(
        &self,
        _g: &Tensor,
        y: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        // Linear in g with the same mask; the mask is piecewise constant in y.
        Ok((
            Some(grad.contiguous()?.apply_op2(&y.contiguous()?, ReluMask)?),
            None,
        ))
    }
}
