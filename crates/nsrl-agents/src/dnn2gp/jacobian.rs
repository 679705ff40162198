//! Per-sample Jacobians of a categorical policy's logits with respect to
//! the actor's parameters, in `f64`, by a hand-written backward pass: the
//! MLP layers by their outer products, the thesis encoder's convolutions
//! through nsrl's im2col kernels ([`crate::conv`]) — input gradients for
//! all (sample, class) pairs in one batched product per layer, weight
//! gradients one pair at a time (a batched weight gradient sums over the
//! batch, and DNN2GP needs every sample's own).
//!
//! Hand-written because candle's autodiff gives one gradient per backward
//! pass, i.e. B·D passes per batch with candle's per-op overhead each
//! (the issue measured 3.6 ms against 0.4 ms hand-written for a 4.6 k
//! parameter MLP), and candle has no per-sample (vmap-style) gradients.
//! The forward pass is exact `f64` (`tanh`, not the learner's fast `f32`
//! approximation), so the result matches an autodiff reference in `f64`.

use crate::conv::kernels::{conv_bwd_input, conv_bwd_weight, conv_fwd, Geom};
use crate::error::{AgentError, Result};
use crate::layout::NetPart;
use crate::policy::{ActionKind, Activation, ActorCritic};

/// One linear layer: `out = W·in + b`, `W` is `rows × cols`; offsets are
/// into the actor's parameter range.
#[derive(Debug, Clone, Copy)]
struct Linear {
    w: usize,
    b: usize,
    rows: usize,
    cols: usize,
}

/// One convolution of the encoder (3×3, 16 maps, stride 2, padding 1).
#[derive(Debug, Clone, Copy)]
struct Conv {
    w: usize,
    b: usize,
    maps: usize,
    geom: Geom,
}

/// The encoder's pieces.
#[derive(Debug, Clone)]
struct Encoder {
    hwc: (usize, usize, usize),
    scale: f64,
    convs: Vec<Conv>,
    head: Linear,
}

/// What the backward pass needs of a network, read once from its layout.
#[derive(Debug, Clone)]
pub(super) struct Plan {
    /// The actor's range of the flat parameter vector.
    pub range: std::ops::Range<usize>,
    /// Observation length.
    pub obs_dim: usize,
    /// Actions (logits).
    pub classes: usize,
    act: Activation,
    mlp: Vec<Linear>,
    enc: Option<Encoder>,
}

impl Plan {
    /// Reads the plan of `net`'s actor (categorical actions only).
    pub fn new(net: &ActorCritic) -> Result<Self> {
        let classes = match net.action_kind() {
            ActionKind::Categorical { n, .. } => *n,
            ActionKind::Gaussian { .. } => {
                return Err(AgentError::UnsupportedSpace(
                    "DNN2GP is defined here for categorical policies (Discrete actions); \
                     this policy is Gaussian"
                        .into(),
                ))
            }
        };
        let layout = net.layout();
        let range = layout.part_range(NetPart::Actor);
        let rel = |i: usize| layout.entries[i].offset - range.start;
        let linear = |(wi, bi): (usize, usize)| {
            let s = &layout.entries[wi].shape;
            Linear {
                w: rel(wi),
                b: rel(bi),
                rows: s[0],
                cols: s[1],
            }
        };
        let mlp = net.actor_layers().iter().copied().map(linear).collect();
        let enc = net.encoder_spec().map(|spec| {
            let (h, w, c) = spec.hwc;
            let (mut ch, mut hh, mut ww) = (c, h, w);
            let mut convs = Vec::new();
            for k in 0..spec.entries.len() / 2 - 1 {
                let (bi, wi) = (spec.entries[2 * k], spec.entries[2 * k + 1]);
                let shape = &layout.entries[wi].shape;
                let (oh, ow) = ((hh + 2 - 3) / 2 + 1, (ww + 2 - 3) / 2 + 1);
                let geom = Geom {
                    c: ch,
                    h: hh,
                    w: ww,
                    kh: shape[2],
                    kw: shape[3],
                    stride: 2,
                    pad: 1,
                    oh,
                    ow,
                };
                convs.push(Conv {
                    w: rel(wi),
                    b: rel(bi),
                    maps: shape[0],
                    geom,
                });
                (ch, hh, ww) = (shape[0], oh, ow);
            }
            let n = spec.entries.len();
            let head = linear((spec.entries[n - 1], spec.entries[n - 2]));
            Encoder {
                hwc: spec.hwc,
                scale: spec.scale,
                convs,
                head,
            }
        });
        Ok(Plan {
            range,
            obs_dim: net.obs_dim(),
            classes,
            act: net.activation(),
            mlp,
            enc,
        })
    }

    /// Parameters of the actor (columns of a Jacobian).
    pub fn params(&self) -> usize {
        self.range.len()
    }

    /// Logits `[B·D]` and Jacobians `[B·D·P]` (row `(i·D + d)` is
    /// ∂logit_d(x_i)/∂w) of `batch` observations `obs` at parameters `theta`.
    pub fn jacobians(
        &self,
        theta: &[f32],
        obs: &[f32],
        batch: usize,
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        if obs.len() != batch * self.obs_dim {
            return Err(AgentError::Length {
                what: "DNN2GP observations".into(),
                expected: batch * self.obs_dim,
                got: obs.len(),
            });
        }
        let w: Vec<f64> = theta
            .get(self.range.clone())
            .ok_or_else(|| AgentError::Length {
                what: "DNN2GP parameters".into(),
                expected: self.range.end,
                got: theta.len(),
            })?
            .iter()
            .map(|&v| f64::from(v))
            .collect();
        let (p, d) = (self.params(), self.classes);
        let mut jac = vec![0f64; batch * d * p];
        // The encoder's forward, kept for its backward.
        let enc_fwd = self
            .enc
            .as_ref()
            .map(|e| encoder_forward(e, &w, obs, batch));
        let mut logits = vec![0f64; batch * d];
        // g_in[(i·D + k)·F ..]: ∂logit_k/∂(MLP input) per pair, for the encoder.
        let n_in = self.mlp[0].cols;
        let mut g_in = vec![
            0f64;
            if self.enc.is_some() {
                batch * d * n_in
            } else {
                0
            }
        ];
        for i in 0..batch {
            let x: Vec<f64> = match &enc_fwd {
                Some(f) => f.feats[i * n_in..(i + 1) * n_in]
                    .iter()
                    .map(|&z| self.act.apply_f64(z))
                    .collect(),
                None => obs[i * self.obs_dim..(i + 1) * self.obs_dim]
                    .iter()
                    .map(|&v| f64::from(v))
                    .collect(),
            };
            // hs[l] is layer l's input; hs[L] the logits.
            let mut hs = vec![x];
            for (l, lin) in self.mlp.iter().enumerate() {
                let last = l + 1 == self.mlp.len();
                let inp = &hs[l];
                let out: Vec<f64> = (0..lin.rows)
                    .map(|r| {
                        let row = &w[lin.w + r * lin.cols..][..lin.cols];
                        let z = w[lin.b + r] + row.iter().zip(inp).map(|(a, b)| a * b).sum::<f64>();
                        if last {
                            z
                        } else {
                            self.act.apply_f64(z)
                        }
                    })
                    .collect();
                hs.push(out);
            }
            logits[i * d..(i + 1) * d].copy_from_slice(&hs[self.mlp.len()]);
            for k in 0..d {
                let row = &mut jac[(i * d + k) * p..(i * d + k + 1) * p];
                let mut delta = vec![0f64; d];
                delta[k] = 1.0;
                for l in (0..self.mlp.len()).rev() {
                    let lin = self.mlp[l];
                    let inp = &hs[l];
                    for (r, &dr) in delta.iter().enumerate() {
                        if dr == 0.0 {
                            continue;
                        }
                        row[lin.b + r] = dr;
                        for (g, &a) in row[lin.w + r * lin.cols..][..lin.cols].iter_mut().zip(inp) {
                            *g = dr * a;
                        }
                    }
                    let back: Vec<f64> = (0..lin.cols)
                        .map(|c| {
                            (0..lin.rows)
                                .map(|r| w[lin.w + r * lin.cols + c] * delta[r])
                                .sum::<f64>()
                        })
                        .collect();
                    if l > 0 {
                        delta = back
                            .iter()
                            .zip(inp)
                            .map(|(g, &h)| g * self.act.deriv_from_output_f64(h))
                            .collect();
                    } else if self.enc.is_some() {
                        g_in[(i * d + k) * n_in..][..n_in].copy_from_slice(&back);
                    }
                }
            }
        }
        if let (Some(e), Some(f)) = (&self.enc, &enc_fwd) {
            encoder_backward(e, self.act, &w, f, &g_in, batch, d, &mut jac, p);
        }
        Ok((logits, jac))
    }
}

/// The encoder's activations for a batch.
struct EncoderForward {
    /// Post-ReLU activations per layer, `acts[0]` the (scaled) input, all
    /// `(batch, c, h, w)`.
    acts: Vec<Vec<f64>>,
    /// The head's outputs `head(flat)` before the activation, `(batch, F)`.
    feats: Vec<f64>,
}

fn encoder_forward(e: &Encoder, w: &[f64], obs: &[f32], batch: usize) -> EncoderForward {
    let (h, wd, c) = e.hwc;
    let mut x = vec![0f64; batch * c * h * wd];
    for b in 0..batch {
        for y in 0..h {
            for xx in 0..wd {
                for ch in 0..c {
                    x[((b * c + ch) * h + y) * wd + xx] =
                        f64::from(obs[b * h * wd * c + (y * wd + xx) * c + ch]) * e.scale;
                }
            }
        }
    }
    let mut acts = vec![x];
    for cv in &e.convs {
        let g = &cv.geom;
        let wt = &w[cv.w..cv.w + cv.maps * g.ckk()];
        let mut y = conv_fwd(acts.last().expect("the input"), wt, batch, cv.maps, g);
        let l = g.grid();
        for (n, chunk) in y.chunks_mut(l).enumerate() {
            let bias = w[cv.b + n % cv.maps];
            for v in chunk {
                *v = (*v + bias).max(0.0);
            }
        }
        acts.push(y);
    }
    let (hd, flat) = (e.head, acts.last().expect("conv output"));
    let mut feats = vec![0f64; batch * hd.rows];
    for b in 0..batch {
        let inp = &flat[b * hd.cols..(b + 1) * hd.cols];
        for r in 0..hd.rows {
            let row = &w[hd.w + r * hd.cols..][..hd.cols];
            feats[b * hd.rows + r] =
                w[hd.b + r] + row.iter().zip(inp).map(|(a, b)| a * b).sum::<f64>();
        }
    }
    EncoderForward { acts, feats }
}

/// Fills the encoder's columns of every Jacobian row from `g_in`, the
/// gradient of each (sample, class) logit at the MLP's input.
#[allow(clippy::too_many_arguments)]
fn encoder_backward(
    e: &Encoder,
    act: Activation,
    w: &[f64],
    f: &EncoderForward,
    g_in: &[f64],
    batch: usize,
    d: usize,
    jac: &mut [f64],
    p: usize,
) {
    let hd = e.head;
    let pairs = batch * d;
    let flat = f.acts.last().expect("conv output");
    // The activation after the head, then the head's own gradients.
    let mut g_flat = vec![0f64; pairs * hd.cols];
    for q in 0..pairs {
        let i = q / d;
        let row = &mut jac[q * p..(q + 1) * p];
        let inp = &flat[i * hd.cols..(i + 1) * hd.cols];
        for r in 0..hd.rows {
            let h = act.apply_f64(f.feats[i * hd.rows + r]);
            let gf = g_in[q * hd.rows + r] * act.deriv_from_output_f64(h);
            row[hd.b + r] = gf;
            if gf == 0.0 {
                continue;
            }
            for (g, &a) in row[hd.w + r * hd.cols..][..hd.cols].iter_mut().zip(inp) {
                *g = gf * a;
            }
            let wr = &w[hd.w + r * hd.cols..][..hd.cols];
            for (g, &wv) in g_flat[q * hd.cols..(q + 1) * hd.cols].iter_mut().zip(wr) {
                *g += gf * wv;
            }
        }
    }
    // Down the convolutions: g holds ∂logit/∂(post-ReLU output) per pair.
    let mut g = g_flat;
    for (l, cv) in e.convs.iter().enumerate().rev() {
        let geom = &cv.geom;
        let out = &f.acts[l + 1];
        let inp = &f.acts[l];
        let (lo, li) = (cv.maps * geom.grid(), geom.c * geom.hw());
        for q in 0..pairs {
            let i = q / d;
            let gz = &mut g[q * lo..(q + 1) * lo];
            for (v, &a) in gz.iter_mut().zip(&out[i * lo..(i + 1) * lo]) {
                if a <= 0.0 {
                    *v = 0.0;
                }
            }
            let row = &mut jac[q * p..(q + 1) * p];
            for m in 0..cv.maps {
                row[cv.b + m] = gz[m * geom.grid()..(m + 1) * geom.grid()].iter().sum();
            }
            let gw = conv_bwd_weight(&inp[i * li..(i + 1) * li], gz, 1, cv.maps, geom);
            row[cv.w..cv.w + gw.len()].copy_from_slice(&gw);
        }
        if l > 0 {
            let wt = &w[cv.w..cv.w + cv.maps * geom.ckk()];
            g = conv_bwd_input(&g, wt, pairs, cv.maps, geom);
        }
    }
}
