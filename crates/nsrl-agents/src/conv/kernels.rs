//! The CPU kernels behind nsrl's convolutions: im2col / col2im and the three
//! matrix products of a 2-D convolution (forward, input gradient, weight
//! gradient), written on plain slices so they can be read (and tested) apart
//! from candle.
//!
//! Notation: an *image* is `(c, h, w)` per sample, the *grid* of output
//! positions is `(oh, ow)`, the kernel is `(kh, kw)`, and grid position
//! `(y, x)` with kernel offset `(i, j)` reads image pixel
//! `(y·stride + i − pad, x·stride + j − pad)` (zero outside the image). That is
//! PyTorch's `conv2d` with dilation 1 and groups 1; `conv_transpose2d` is the
//! adjoint of the same map, so one geometry serves both.
//!
//! Samples are processed in chunks: the im2col matrix of a chunk of samples is
//! `(c·kh·kw, chunk·oh·ow)` so that one `gemm` call covers several small
//! images (the thesis encoder's last layer has only 4×5 positions per sample).

use gemm::{gemm, Parallelism};

/// Element types the kernels run on (f32 for training, f64 for the
/// finite-difference checks).
pub(crate) trait Elem: Copy + Default + std::ops::AddAssign + Send + Sync + 'static {
    /// The multiplicative identity.
    const ONE: Self;
    /// Wraps kept im2col matrices of this type.
    fn keep(v: Vec<Self>) -> KeptCols;
    /// The kept matrices, if they have this type.
    fn kept(k: &KeptCols) -> Option<&[Self]>;
}
impl Elem for f32 {
    const ONE: Self = 1.0;
    fn keep(v: Vec<Self>) -> KeptCols {
        KeptCols::F32(v)
    }
    fn kept(k: &KeptCols) -> Option<&[Self]> {
        match k {
            KeptCols::F32(v) => Some(v),
            KeptCols::F64(_) => None,
        }
    }
}
impl Elem for f64 {
    const ONE: Self = 1.0;
    fn keep(v: Vec<Self>) -> KeptCols {
        KeptCols::F64(v)
    }
    fn kept(k: &KeptCols) -> Option<&[Self]> {
        match k {
            KeptCols::F64(v) => Some(v),
            KeptCols::F32(_) => None,
        }
    }
}

/// im2col matrices a forward pass kept for its weight gradient.
#[derive(Debug)]
pub(crate) enum KeptCols {
    /// f32 matrices.
    F32(Vec<f32>),
    /// f64 matrices.
    F64(Vec<f64>),
}

/// Geometry of one convolution: image `(c, h, w)`, kernel `(kh, kw)`, stride,
/// zero padding and the output grid `(oh, ow)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Geom {
    /// Image channels.
    pub c: usize,
    /// Image height.
    pub h: usize,
    /// Image width.
    pub w: usize,
    /// Kernel height.
    pub kh: usize,
    /// Kernel width.
    pub kw: usize,
    /// Stride (both directions).
    pub stride: usize,
    /// Zero padding (both directions, both sides).
    pub pad: usize,
    /// Output grid height.
    pub oh: usize,
    /// Output grid width.
    pub ow: usize,
}

impl Geom {
    /// Rows of the im2col matrix: `c·kh·kw`.
    pub fn ckk(&self) -> usize {
        self.c * self.kh * self.kw
    }
    /// Grid positions per sample: `oh·ow`.
    pub fn grid(&self) -> usize {
        self.oh * self.ow
    }
    /// Pixels per image channel: `h·w`.
    pub fn hw(&self) -> usize {
        self.h * self.w
    }
    /// Grid columns `x` whose pixel `x·stride + j − pad` lies inside the image
    /// width, as the half-open range `lo..hi` (empty when `lo >= hi`).
    fn valid_cols(&self, j: usize) -> (usize, usize) {
        let lo = if self.pad > j {
            (self.pad - j).div_ceil(self.stride)
        } else {
            0
        };
        let hi = if self.w + self.pad > j {
            ((self.w - 1 + self.pad - j) / self.stride + 1).min(self.ow)
        } else {
            0
        };
        (lo.min(hi), hi)
    }
    /// Samples per chunk: enough that one gemm sees at least ~4096 columns
    /// (fewer, larger products; the benchmarks and tests ran with this).
    fn chunk(&self, batch: usize) -> usize {
        4096usize
            .div_ceil(self.grid().max(1))
            .clamp(1, batch.max(1))
    }
}

/// Threading for gemm, following candle's own setting (`RAYON_NUM_THREADS`).
fn parallelism() -> Parallelism {
    let n = candle_core::utils::get_num_threads();
    if n > 1 {
        Parallelism::Rayon(n)
    } else {
        Parallelism::None
    }
}

/// `dst (m×n) = [dst +] lhs (m×k) · rhs (k×n)`, each operand given by its
/// row and column strides.
#[allow(clippy::too_many_arguments)]
pub(crate) fn matmul<T: Elem>(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [T],
    dst_rs: usize,
    accumulate: bool,
    lhs: &[T],
    (lhs_rs, lhs_cs): (usize, usize),
    rhs: &[T],
    (rhs_rs, rhs_cs): (usize, usize),
) {
    if m == 0 || n == 0 {
        return;
    }
    // Bounds of the strided views, so the unsafe call below stays in bounds.
    assert!(dst.len() >= (m - 1) * dst_rs + n);
    if k > 0 {
        assert!(lhs.len() > (m - 1) * lhs_rs + (k - 1) * lhs_cs);
        assert!(rhs.len() > (k - 1) * rhs_rs + (n - 1) * rhs_cs);
    }
    // SAFETY: the asserts above keep every strided access inside the slices;
    // dst does not alias lhs or rhs (it is a distinct &mut borrow).
    unsafe {
        gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            dst_rs as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_cs as isize,
            lhs_rs as isize,
            rhs.as_ptr(),
            rhs_cs as isize,
            rhs_rs as isize,
            T::ONE,
            T::ONE,
            false,
            false,
            false,
            parallelism(),
        );
    }
}

/// Writes the im2col matrix of samples `b0..b0+nb` of `x` (`(batch, c, h, w)`,
/// contiguous) into `cols` as `(c·kh·kw, nb·oh·ow)`, row-major.
pub(crate) fn im2col<T: Elem>(x: &[T], b0: usize, nb: usize, g: &Geom, cols: &mut [T]) {
    let (hw, l) = (g.hw(), g.grid());
    let nbl = nb * l;
    let zero = T::default();
    for s in 0..nb {
        let xs = &x[(b0 + s) * g.c * hw..][..g.c * hw];
        for c in 0..g.c {
            let xc = &xs[c * hw..][..hw];
            for i in 0..g.kh {
                for j in 0..g.kw {
                    let r = (c * g.kh + i) * g.kw + j;
                    let row = &mut cols[r * nbl + s * l..][..l];
                    let (lo, hi) = g.valid_cols(j);
                    for oy in 0..g.oh {
                        let seg = &mut row[oy * g.ow..][..g.ow];
                        let iy = oy * g.stride + i;
                        if iy < g.pad || iy - g.pad >= g.h || lo >= hi {
                            seg.fill(zero);
                            continue;
                        }
                        let xr = &xc[(iy - g.pad) * g.w..][..g.w];
                        seg[..lo].fill(zero);
                        seg[hi..].fill(zero);
                        if g.stride == 1 {
                            let start = lo + j - g.pad;
                            seg[lo..hi].copy_from_slice(&xr[start..start + hi - lo]);
                        } else {
                            let src = xr[lo * g.stride + j - g.pad..].iter().step_by(g.stride);
                            for (v, s) in seg[lo..hi].iter_mut().zip(src) {
                                *v = *s;
                            }
                        }
                    }
                }
            }
        }
    }
}

/// The adjoint of [`im2col`]: adds the columns `cols` (`(c·kh·kw, nb·oh·ow)`)
/// back onto samples `b0..b0+nb` of the image batch `x`.
pub(crate) fn col2im<T: Elem>(cols: &[T], b0: usize, nb: usize, g: &Geom, x: &mut [T]) {
    let (hw, l) = (g.hw(), g.grid());
    let nbl = nb * l;
    for s in 0..nb {
        let xs = &mut x[(b0 + s) * g.c * hw..][..g.c * hw];
        for c in 0..g.c {
            let xc = &mut xs[c * hw..][..hw];
            for i in 0..g.kh {
                for j in 0..g.kw {
                    let r = (c * g.kh + i) * g.kw + j;
                    let row = &cols[r * nbl + s * l..][..l];
                    let (lo, hi) = g.valid_cols(j);
                    if lo >= hi {
                        continue;
                    }
                    for oy in 0..g.oh {
                        let iy = oy * g.stride + i;
                        if iy < g.pad || iy - g.pad >= g.h {
                            continue;
                        }
                        let seg = &row[oy * g.ow..][..g.ow];
                        let xr = &mut xc[(iy - g.pad) * g.w..][..g.w];
                        if g.stride == 1 {
                            let start = lo + j - g.pad;
                            for (d, v) in xr[start..start + hi - lo].iter_mut().zip(&seg[lo..hi]) {
                                *d += *v;
                            }
                        } else {
                            let dst = xr[lo * g.stride + j - g.pad..].iter_mut().step_by(g.stride);
                            for (d, v) in dst.zip(&seg[lo..hi]) {
                                *d += *v;
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Copies samples `b0..b0+nb` of a `(batch, o, l)` tensor into `(o, nb·l)`.
fn gather<T: Elem>(src: &[T], b0: usize, nb: usize, o: usize, l: usize, dst: &mut [T]) {
    for s in 0..nb {
        for oc in 0..o {
            dst[oc * nb * l + s * l..][..l].copy_from_slice(&src[((b0 + s) * o + oc) * l..][..l]);
        }
    }
}

/// The inverse of [`gather`]: `(o, nb·l)` back into samples of `(batch, o, l)`.
fn scatter<T: Elem>(src: &[T], b0: usize, nb: usize, o: usize, l: usize, dst: &mut [T]) {
    for s in 0..nb {
        for oc in 0..o {
            dst[((b0 + s) * o + oc) * l..][..l].copy_from_slice(&src[oc * nb * l + s * l..][..l]);
        }
    }
}

/// Forward convolution: `x (batch, c, h, w)`, `w (o, c, kh, kw)` →
/// `y (batch, o, oh, ow)` (no bias).
pub(crate) fn conv_fwd<T: Elem>(x: &[T], wt: &[T], batch: usize, o: usize, g: &Geom) -> Vec<T> {
    conv_fwd_keep(x, wt, batch, o, g, false).0
}

/// [`conv_fwd`], optionally keeping the im2col matrices of all chunks
/// (`c·kh·kw · batch·oh·ow` values, chunk after chunk) for
/// [`conv_bwd_weight_cols`], which then needs no second im2col.
pub(crate) fn conv_fwd_keep<T: Elem>(
    x: &[T],
    wt: &[T],
    batch: usize,
    o: usize,
    g: &Geom,
    keep: bool,
) -> (Vec<T>, Option<Vec<T>>) {
    let (ckk, l) = (g.ckk(), g.grid());
    let nb = g.chunk(batch);
    let mut y = vec![T::default(); batch * o * l];
    let mut cols = vec![T::default(); ckk * if keep { batch } else { nb } * l];
    let mut out = vec![T::default(); if nb > 1 { o * nb * l } else { 0 }];
    let mut b0 = 0;
    while b0 < batch {
        let n = nb.min(batch - b0);
        let nl = n * l;
        let c = if keep {
            &mut cols[ckk * b0 * l..][..ckk * nl]
        } else {
            &mut cols[..ckk * nl]
        };
        im2col(x, b0, n, g, c);
        if n == 1 {
            let dst = &mut y[b0 * o * l..][..o * l];
            matmul(o, nl, ckk, dst, nl, false, wt, (ckk, 1), c, (nl, 1));
        } else {
            matmul(o, nl, ckk, &mut out, nl, false, wt, (ckk, 1), c, (nl, 1));
            scatter(&out, b0, n, o, l, &mut y);
        }
        b0 += n;
    }
    (y, keep.then_some(cols))
}

/// Gradient of [`conv_fwd`] with respect to its input: `gy (batch, o, oh, ow)`,
/// `w (o, c, kh, kw)` → `gx (batch, c, h, w)`. This is also the forward pass
/// of a transposed convolution.
pub(crate) fn conv_bwd_input<T: Elem>(
    gy: &[T],
    wt: &[T],
    batch: usize,
    o: usize,
    g: &Geom,
) -> Vec<T> {
    let (ckk, l) = (g.ckk(), g.grid());
    let nb = g.chunk(batch);
    let mut gx = vec![T::default(); batch * g.c * g.hw()];
    let mut dcols = vec![T::default(); ckk * nb * l];
    let mut gyc = vec![T::default(); if nb > 1 { o * nb * l } else { 0 }];
    let mut b0 = 0;
    while b0 < batch {
        let n = nb.min(batch - b0);
        let nl = n * l;
        let rhs: &[T] = if n == 1 {
            &gy[b0 * o * l..][..o * l]
        } else {
            gather(gy, b0, n, o, l, &mut gyc);
            &gyc
        };
        // dcols (ckk × nl) = wᵀ (ckk × o) · gy (o × nl)
        matmul(
            ckk,
            nl,
            o,
            &mut dcols,
            nl,
            false,
            wt,
            (1, ckk),
            rhs,
            (nl, 1),
        );
        col2im(&dcols, b0, n, g, &mut gx);
        b0 += n;
    }
    gx
}

/// Gradient of [`conv_fwd`] with respect to its weight: `x (batch, c, h, w)`,
/// `gy (batch, o, oh, ow)` → `gw (o, c, kh, kw)`.
pub(crate) fn conv_bwd_weight<T: Elem>(
    x: &[T],
    gy: &[T],
    batch: usize,
    o: usize,
    g: &Geom,
) -> Vec<T> {
    bwd_weight_impl(Cols::Image(x), gy, batch, o, g)
}

/// [`conv_bwd_weight`] from the im2col matrices kept by [`conv_fwd_keep`].
pub(crate) fn conv_bwd_weight_cols<T: Elem>(
    cols: &[T],
    gy: &[T],
    batch: usize,
    o: usize,
    g: &Geom,
) -> Vec<T> {
    assert_eq!(cols.len(), g.ckk() * batch * g.grid(), "kept im2col size");
    bwd_weight_impl(Cols::Kept(cols), gy, batch, o, g)
}

/// Where the weight gradient gets its im2col matrices from.
enum Cols<'a, T> {
    /// Recompute them from the input images.
    Image(&'a [T]),
    /// Read them from [`conv_fwd_keep`]'s buffer.
    Kept(&'a [T]),
}

fn bwd_weight_impl<T: Elem>(
    src: Cols<'_, T>,
    gy: &[T],
    batch: usize,
    o: usize,
    g: &Geom,
) -> Vec<T> {
    let (ckk, l) = (g.ckk(), g.grid());
    let nb = g.chunk(batch);
    let mut gw = vec![T::default(); o * ckk];
    let mut buf = vec![
        T::default();
        if matches!(src, Cols::Image(_)) {
            ckk * nb * l
        } else {
            0
        }
    ];
    let mut gyc = vec![T::default(); if nb > 1 { o * nb * l } else { 0 }];
    let mut b0 = 0;
    while b0 < batch {
        let n = nb.min(batch - b0);
        let nl = n * l;
        let cols: &[T] = match src {
            Cols::Image(x) => {
                im2col(x, b0, n, g, &mut buf);
                &buf[..ckk * nl]
            }
            Cols::Kept(all) => &all[ckk * b0 * l..][..ckk * nl],
        };
        let lhs: &[T] = if n == 1 {
            &gy[b0 * o * l..][..o * l]
        } else {
            gather(gy, b0, n, o, l, &mut gyc);
            &gyc
        };
        // gw (o × ckk) += gy (o × nl) · colsᵀ (nl × ckk)
        matmul(o, ckk, nl, &mut gw, ckk, true, lhs, (nl, 1), cols, (1, nl));
        b0 += n;
    }
    gw
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Direct definition of the convolution (six nested loops), the reference
    /// the im2col kernels are checked against.
    fn naive(x: &[f64], w: &[f64], batch: usize, o: usize, g: &Geom) -> Vec<f64> {
        let mut y = vec![0.0; batch * o * g.grid()];
        for b in 0..batch {
            for oc in 0..o {
                for oy in 0..g.oh {
                    for ox in 0..g.ow {
                        let mut acc = 0.0;
                        for c in 0..g.c {
                            for i in 0..g.kh {
                                for j in 0..g.kw {
                                    let iy = (oy * g.stride + i) as isize - g.pad as isize;
                                    let ix = (ox * g.stride + j) as isize - g.pad as isize;
                                    if iy < 0 || ix < 0 || iy >= g.h as isize || ix >= g.w as isize
                                    {
                                        continue;
                                    }
                                    let xv =
                                        x[((b * g.c + c) * g.h + iy as usize) * g.w + ix as usize];
                                    let wv = w[((oc * g.c + c) * g.kh + i) * g.kw + j];
                                    acc += xv * wv;
                                }
                            }
                        }
                        y[((b * o + oc) * g.oh + oy) * g.ow + ox] = acc;
                    }
                }
            }
        }
        y
    }

    fn geom(c: usize, h: usize, w: usize, k: usize, stride: usize, pad: usize) -> Geom {
        Geom {
            c,
            h,
            w,
            kh: k,
            kw: k,
            stride,
            pad,
            oh: (h + 2 * pad - k) / stride + 1,
            ow: (w + 2 * pad - k) / stride + 1,
        }
    }

    fn data(n: usize, seed: u64) -> Vec<f64> {
        // A small LCG is enough for test data here (values in [-1, 1)).
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn forward_matches_the_direct_definition() {
        // Odd sizes, strides 1-3, padding 0-2; one chunk holding the whole
        // batch (37), and chunks of 3 with a remainder of 2 (batch 5, 41×41
        // grid: ⌈4096 / 1681⌉ = 3 samples per chunk).
        for &(b, c, o, h, w, k, s, p) in &[
            (5, 2, 3, 81, 81, 3, 2, 1),
            (1, 1, 1, 7, 7, 3, 2, 0),
            (3, 2, 4, 9, 8, 3, 2, 1),
            (37, 2, 3, 5, 5, 3, 2, 1),
            (2, 3, 2, 11, 10, 4, 3, 2),
            (5, 2, 2, 6, 13, 6, 1, 1),
        ] {
            let g = geom(c, h, w, k, s, p);
            let x = data(b * c * h * w, 1);
            let wt = data(o * c * k * k, 2);
            let ours = conv_fwd(&x, &wt, b, o, &g);
            let want = naive(&x, &wt, b, o, &g);
            for (a, e) in ours.iter().zip(&want) {
                assert!((a - e).abs() < 1e-12, "{a} vs {e} for {g:?}");
            }
        }
    }

    #[test]
    fn backward_kernels_are_adjoints_of_forward() {
        // <conv(x, w), gy> = <x, bwd_input(gy, w)> = <w, bwd_weight(x, gy)>:
        // the defining property of the two gradients (exact up to rounding).
        for &(b, c, o, h, w, k, s, p) in &[
            (5, 2, 2, 81, 80, 3, 2, 1),
            (2, 3, 4, 9, 8, 3, 2, 1),
            (40, 2, 3, 5, 6, 4, 2, 1),
            (1, 1, 2, 13, 12, 5, 2, 0),
        ] {
            let g = geom(c, h, w, k, s, p);
            let x = data(b * c * h * w, 3);
            let wt = data(o * c * k * k, 4);
            let gy = data(b * o * g.grid(), 5);
            let y = conv_fwd(&x, &wt, b, o, &g);
            let gx = conv_bwd_input(&gy, &wt, b, o, &g);
            let gw = conv_bwd_weight(&x, &gy, b, o, &g);
            let (y_kept, cols) = conv_fwd_keep(&x, &wt, b, o, &g, true);
            assert_eq!(y_kept, conv_fwd(&x, &wt, b, o, &g));
            assert_eq!(conv_bwd_weight_cols(&cols.unwrap(), &gy, b, o, &g), gw);
            let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(u, v)| u * v).sum::<f64>();
            let lhs = dot(&y, &gy);
            assert!((lhs - dot(&x, &gx)).abs() < 1e-9 * lhs.abs().max(1.0));
            assert!((lhs - dot(&wt, &gw)).abs() < 1e-9 * lhs.abs().max(1.0));
        }
    }
}
