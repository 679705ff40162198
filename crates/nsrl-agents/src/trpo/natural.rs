//! The policy-side maths of a TRPO step on one batch, written out by hand
//! for an MLP actor: action distributions, the surrogate
//! `L(θ) = mean(Â · π_θ(a|s) / π_old(a|s))` and its gradient, the mean
//! `KL(π_θ ‖ π_old)`, the Fisher-vector product, and the critic's
//! squared-error gradient.
//!
//! # The Fisher-vector product (why analytic)
//!
//! sb3-contrib multiplies by the Hessian of the mean KL at `θ_old` with a
//! double backward pass. candle's autodiff cannot do that (its backward
//! pass detaches the gradients it builds, so there is no second-order
//! derivative). At `θ = θ_old` that Hessian *is* the Gauss–Newton form
//! `F = (1/B) Σ_i J_iᵀ M_i J_i` exactly: `J_i` is the Jacobian of sample
//! `i`'s distribution parameters (logits, or the Gaussian mean) with respect
//! to the actor's parameters, `M_i` the Hessian of the KL in those
//! parameters, and the term with the network's second derivatives vanishes
//! because `∂KL/∂z = 0` at `z = z_old`. For a categorical with
//! probabilities `p`, `M = diag(p) − p pᵀ`; for a diagonal Gaussian,
//! `M = diag(1/σ²)` on the mean and `2` on each `log σ` (which does not
//! depend on the state, so `J` is the identity there). So `F v` is one
//! forward-mode pass (`J v`, [`PolicyBatch::jvp`]), a per-sample
//! multiplication by `M_i`, and one backward pass (`Jᵀ u`,
//! [`crate::fused::backward`]): about three forward passes, exact up to
//! float rounding, and deterministic. The cost of this choice: the
//! forward-mode pass is written per architecture — here for the MLP, in
//! `encoder.rs` for the thesis's conv encoder in front of it.

use super::encoder::{self, EncForward};
use crate::error::Result;
use crate::fused;
use crate::layout::NetPart;
use crate::policy::{ActionKind, ActorCritic};
use crate::rollout::Minibatch;

/// `½ ln 2π`.
const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;

/// Dot product with eight accumulators (vectorisable; fixed order).
#[inline]
fn dot8(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// Advantages normalised to mean 0 and unbiased standard deviation 1
/// (`(a − mean) / (std + 1e-8)`, as sb3-contrib's TRPO over its whole
/// policy batch); unchanged for a single sample or when `on` is false.
pub(crate) fn normalised(a: &[f32], on: bool) -> Vec<f32> {
    if !on || a.len() < 2 {
        return a.to_vec();
    }
    let n = a.len() as f64;
    let mean = a.iter().map(|&x| x as f64).sum::<f64>() / n;
    let var = a.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let sd = var.sqrt() + 1e-8;
    a.iter().map(|&x| ((x as f64 - mean) / sd) as f32).collect()
}

/// The action distributions of a batch at one parameter vector, with the
/// actor's forward activations kept for backward passes.
pub(crate) struct Dists {
    /// `fused::forward`'s outputs: the input, each hidden layer's
    /// activation, the raw output (logits or mean) `[B, k]`.
    acts: Vec<Vec<f32>>,
    /// The Gaussian's `log σ` (`None` for a categorical).
    log_std: Option<Vec<f32>>,
    /// Categorical: log-softmax of the logits `[B, n]` (f64); else empty.
    logp_all: Vec<f64>,
    /// The encoder's activations (networks with an image encoder).
    enc: Option<EncForward>,
}

impl Dists {
    fn out(&self) -> &[f32] {
        self.acts.last().expect("the actor has an output layer")
    }
}

/// A batch the policy step is evaluated on (the rollout's transitions
/// chosen for the step) with its advantages already normalised.
pub(crate) struct PolicyBatch<'a> {
    net: &'a ActorCritic,
    mb: &'a Minibatch,
    /// Normalised advantages `[B]`.
    pub(crate) adv: Vec<f32>,
    b: usize,
    /// Length of the actor's part of the flat vector (it starts at 0).
    pub(crate) n_actor: usize,
    /// The observations' `(H, W, C)` when the network has an image encoder.
    image: Option<(usize, usize, usize)>,
}

/// The `(H, W, C)` of `obs_space` when `net` has an image encoder (which
/// the network has checked the space for), else `None`.
pub(crate) fn image_shape(
    net: &ActorCritic,
    obs_space: &nsrl_envs::Space,
) -> Option<(usize, usize, usize)> {
    match obs_space.shape().as_slice() {
        &[h, w, c] if net.has_encoder() => Some((h, w, c)),
        _ => None,
    }
}

impl<'a> PolicyBatch<'a> {
    /// The batch `mb` of `net`'s policy (advantages normalised if
    /// `normalize`); `image` from [`image_shape`].
    pub(crate) fn new(
        net: &'a ActorCritic,
        mb: &'a Minibatch,
        normalize: bool,
        image: Option<(usize, usize, usize)>,
    ) -> Self {
        let r = net.layout().part_range(NetPart::Actor);
        debug_assert_eq!(r.start, 0, "the actor comes first in the layout");
        PolicyBatch {
            net,
            mb,
            adv: normalised(&mb.advantages, normalize),
            b: mb.len(),
            n_actor: r.end,
            image,
        }
    }

    /// The distributions at parameters `theta`.
    pub(crate) fn dists(&self, theta: &[f32]) -> Result<Dists> {
        let net = self.net;
        let layout = net.layout();
        let (enc, feats) = match self.image {
            Some(hwc) => {
                let (e, f) = encoder::forward(net, theta, &self.mb.obs, self.b, hwc)?;
                (Some(e), Some(f))
            }
            None => (None, None),
        };
        let acts = fused::forward(
            layout,
            theta,
            net.actor_layers(),
            net.activation(),
            feats.as_deref().unwrap_or(&self.mb.obs),
            self.b,
        );
        let log_std = net
            .log_std_entry()
            .map(|i| layout.entries[i].slice(theta).to_vec());
        let mut logp_all = Vec::new();
        if let ActionKind::Categorical { n, .. } = net.action_kind() {
            let out = acts.last().expect("output layer");
            logp_all.reserve(out.len());
            for row in out.chunks_exact(*n) {
                let m = row.iter().fold(f32::NEG_INFINITY, |a, &z| a.max(z)) as f64;
                let lse = m + row.iter().map(|&z| (z as f64 - m).exp()).sum::<f64>().ln();
                logp_all.extend(row.iter().map(|&z| z as f64 - lse));
            }
        }
        Ok(Dists {
            acts,
            log_std,
            logp_all,
            enc,
        })
    }

    /// Log-probabilities of the batch's actions under `d`.
    pub(crate) fn log_probs(&self, d: &Dists) -> Vec<f64> {
        match self.net.action_kind() {
            ActionKind::Categorical { n, .. } => (0..self.b)
                .map(|s| d.logp_all[s * n + self.mb.actions[s] as usize])
                .collect(),
            ActionKind::Gaussian { dim, .. } => {
                let ls = d.log_std.as_deref().expect("gaussian log_std");
                let out = d.out();
                (0..self.b)
                    .map(|s| {
                        (0..*dim)
                            .map(|j| {
                                let l = ls[j] as f64;
                                let z = (self.mb.actions[s * dim + j] as f64
                                    - out[s * dim + j] as f64)
                                    / l.exp();
                                -0.5 * z * z - l - HALF_LN_2PI
                            })
                            .sum()
                    })
                    .collect()
            }
        }
    }

    /// The probability ratios `π(a|s) / π_old(a|s)` for log-probabilities `lp`.
    pub(crate) fn ratios(&self, lp: &[f64]) -> Vec<f64> {
        lp.iter()
            .zip(&self.mb.old_log_probs)
            .map(|(&l, &o)| (l - o as f64).exp())
            .collect()
    }

    /// The surrogate objective `mean(Â · r)` (to maximise).
    pub(crate) fn surrogate(&self, lp: &[f64]) -> f64 {
        let r = self.ratios(lp);
        r.iter()
            .zip(&self.adv)
            .map(|(&r, &a)| r * a as f64)
            .sum::<f64>()
            / self.b as f64
    }

    /// The mean `KL(new ‖ old)` over the batch.
    pub(crate) fn kl(&self, new: &Dists, old: &Dists) -> f64 {
        let total: f64 = match self.net.action_kind() {
            ActionKind::Categorical { .. } => new
                .logp_all
                .iter()
                .zip(&old.logp_all)
                .map(|(&ln, &lo)| ln.exp() * (ln - lo))
                .sum(),
            ActionKind::Gaussian { dim, .. } => {
                let (lsn, lso) = (
                    new.log_std.as_deref().expect("log_std"),
                    old.log_std.as_deref().expect("log_std"),
                );
                let (mn, mo) = (new.out(), old.out());
                (0..self.b * dim)
                    .map(|i| {
                        let j = i % dim;
                        let (sn, so) = (lsn[j] as f64, lso[j] as f64);
                        let d = mn[i] as f64 - mo[i] as f64;
                        so - sn + ((2.0 * sn).exp() + d * d) / (2.0 * (2.0 * so).exp()) - 0.5
                    })
                    .sum()
            }
        };
        total / self.b as f64
    }

    /// The mean entropy of `d`.
    pub(crate) fn entropy(&self, d: &Dists) -> f64 {
        match self.net.action_kind() {
            ActionKind::Categorical { .. } => {
                -d.logp_all.iter().map(|&l| l.exp() * l).sum::<f64>() / self.b as f64
            }
            ActionKind::Gaussian { .. } => d
                .log_std
                .as_deref()
                .expect("log_std")
                .iter()
                .map(|&l| l as f64 + 0.5 + HALF_LN_2PI)
                .sum(),
        }
    }

    /// The flat gradient (whole layout; the critic's entries 0) of the
    /// policy loss `−mean(Â · r)` at `theta`, whose distributions are `d`
    /// and log-probabilities `lp`.
    pub(crate) fn surrogate_loss_grad(
        &self,
        theta: &[f32],
        d: &Dists,
        lp: &[f64],
    ) -> Result<Vec<f32>> {
        let net = self.net;
        if d.enc.is_some() {
            return encoder::surrogate_loss_grad(net, theta, self.mb, &self.adv);
        }
        let layout = net.layout();
        let r = self.ratios(lp);
        let w: Vec<f64> = r
            .iter()
            .zip(&self.adv)
            .map(|(&r, &a)| a as f64 * r / self.b as f64)
            .collect();
        let k = net.action_kind().output_dim();
        let mut dz = vec![0f32; self.b * k];
        let mut g = vec![0f32; layout.len()];
        match net.action_kind() {
            ActionKind::Categorical { .. } => {
                for s in 0..self.b {
                    let a = self.mb.actions[s] as usize;
                    for j in 0..k {
                        let p = d.logp_all[s * k + j].exp();
                        let onehot = if j == a { 1.0 } else { 0.0 };
                        dz[s * k + j] = (-w[s] * (onehot - p)) as f32;
                    }
                }
            }
            ActionKind::Gaussian { .. } => {
                let ls = d.log_std.as_deref().expect("log_std");
                let out = d.out();
                let mut gls = vec![0f64; k];
                for s in 0..self.b {
                    for j in 0..k {
                        let sd = (ls[j] as f64).exp();
                        let z = (self.mb.actions[s * k + j] as f64 - out[s * k + j] as f64) / sd;
                        dz[s * k + j] = (-w[s] * z / sd) as f32;
                        gls[j] -= w[s] * (z * z - 1.0);
                    }
                }
                let e = &layout.entries[net.log_std_entry().expect("log_std")];
                for (gv, v) in e.slice_mut(&mut g).iter_mut().zip(gls) {
                    *gv = v as f32;
                }
            }
        }
        fused::backward(
            layout,
            theta,
            net.actor_layers(),
            net.activation(),
            &d.acts,
            dz,
            self.b,
            &mut g,
        );
        Ok(g)
    }

    /// `J v`: the directional derivative of the actor's raw output
    /// (`[B, k]`) at `theta` along the whole-layout vector `v`, by
    /// forward-mode differentiation through the MLP.
    pub(crate) fn jvp(&self, theta: &[f32], d: &Dists, v: &[f32]) -> Result<Vec<f32>> {
        let net = self.net;
        let layout = net.layout();
        let layers = net.actor_layers();
        let b = self.b;
        let act = net.activation();
        // The tangent of the MLP's input: 0 for observations, the encoder's
        // (through its activation, by its output `acts[0]`) otherwise.
        let mut dh: Option<Vec<f32>> = match &d.enc {
            None => None,
            Some(e) => {
                let mut df = encoder::jvp(net, theta, e, v)?;
                for (x, &f) in df.iter_mut().zip(&d.acts[0]) {
                    *x *= act.deriv_from_output(f);
                }
                Some(df)
            }
        };
        for (l, &(wi, bi)) in layers.iter().enumerate() {
            let we = &layout.entries[wi];
            let (out, inp) = (we.shape[0], we.shape[1]);
            let (w, dw, db) = (we.slice(theta), we.slice(v), layout.entries[bi].slice(v));
            let x = &d.acts[l];
            let mut dz = vec![0f32; b * out];
            for s in 0..b {
                let xs = &x[s * inp..(s + 1) * inp];
                let hs = dh.as_ref().map(|h| &h[s * inp..(s + 1) * inp]);
                for o in 0..out {
                    let mut z = db[o] + dot8(&dw[o * inp..(o + 1) * inp], xs);
                    if let Some(h) = hs {
                        z += dot8(&w[o * inp..(o + 1) * inp], h);
                    }
                    dz[s * out + o] = z;
                }
            }
            if l + 1 == layers.len() {
                return Ok(dz);
            }
            for (z, &h) in dz.iter_mut().zip(&d.acts[l + 1]) {
                *z *= act.deriv_from_output(h);
            }
            dh = Some(dz);
        }
        unreachable!("an MLP actor has at least one layer")
    }

    /// `F v` for an actor-part vector `v` (length [`PolicyBatch::n_actor`]),
    /// `F` the Hessian of the mean KL at the parameters `theta` whose
    /// distributions are `d` (no damping): see the module docs.
    pub(crate) fn fisher_vector(&self, theta: &[f32], d: &Dists, v: &[f32]) -> Result<Vec<f32>> {
        let net = self.net;
        let layout = net.layout();
        let mut vf = vec![0f32; layout.len()];
        vf[..self.n_actor].copy_from_slice(v);
        let jv = self.jvp(theta, d, &vf)?;
        let k = net.action_kind().output_dim();
        let inv_b = 1.0 / self.b as f64;
        let mut u = vec![0f32; self.b * k];
        match net.action_kind() {
            ActionKind::Categorical { .. } => {
                for s in 0..self.b {
                    let row = &jv[s * k..(s + 1) * k];
                    let p: Vec<f64> = d.logp_all[s * k..(s + 1) * k]
                        .iter()
                        .map(|l| l.exp())
                        .collect();
                    let m: f64 = p.iter().zip(row).map(|(&p, &x)| p * x as f64).sum();
                    for j in 0..k {
                        u[s * k + j] = (p[j] * (row[j] as f64 - m) * inv_b) as f32;
                    }
                }
            }
            ActionKind::Gaussian { .. } => {
                let ls = d.log_std.as_deref().expect("log_std");
                for (i, (uv, &x)) in u.iter_mut().zip(&jv).enumerate() {
                    let var = (2.0 * ls[i % k] as f64).exp();
                    *uv = (x as f64 / var * inv_b) as f32;
                }
            }
        }
        let mut g = if d.enc.is_some() {
            encoder::vjp(net, theta, &self.mb.obs, self.b, u)?
        } else {
            let mut g = vec![0f32; layout.len()];
            fused::backward(
                layout,
                theta,
                net.actor_layers(),
                net.activation(),
                &d.acts,
                u,
                self.b,
                &mut g,
            );
            g
        };
        if let Some(i) = net.log_std_entry() {
            let e = &layout.entries[i];
            for j in e.offset..e.offset + e.len {
                g[j] = 2.0 * vf[j];
            }
        }
        g.truncate(self.n_actor);
        Ok(g)
    }
}

/// The critic's loss `mean((V(s) − R)²)` on `mb` at `theta` and its flat
/// gradient (whole layout; only the critic's entries non-zero).
pub(crate) fn critic_loss_grad(
    net: &ActorCritic,
    theta: &[f32],
    mb: &Minibatch,
) -> Result<(f64, Vec<f32>)> {
    if net.has_encoder() {
        return encoder::critic_loss_grad(net, theta, mb);
    }
    let layout = net.layout();
    let b = mb.len();
    let acts = fused::forward(
        layout,
        theta,
        net.critic_layers(),
        net.activation(),
        &mb.obs,
        b,
    );
    let v = acts.last().expect("critic output");
    let mut loss = 0f64;
    let dz: Vec<f32> = v
        .iter()
        .zip(&mb.returns)
        .map(|(&v, &r)| {
            let e = v as f64 - r as f64;
            loss += e * e;
            (2.0 * e / b as f64) as f32
        })
        .collect();
    let mut g = vec![0f32; layout.len()];
    fused::backward(
        layout,
        theta,
        net.critic_layers(),
        net.activation(),
        &acts,
        dz,
        b,
        &mut g,
    );
    Ok((loss / b as f64, g))
}

/// The critic's mean squared error on `mb` at `theta` (no gradient).
pub(crate) fn critic_loss(net: &ActorCritic, theta: &[f32], mb: &Minibatch) -> Result<f64> {
    if net.has_encoder() {
        let v = net.value_batch(theta, &mb.obs, mb.len())?;
        return Ok(v
            .iter()
            .zip(&mb.returns)
            .map(|(&v, &r)| (v as f64 - r as f64).powi(2))
            .sum::<f64>()
            / mb.len().max(1) as f64);
    }
    let acts = fused::forward(
        net.layout(),
        theta,
        net.critic_layers(),
        net.activation(),
        &mb.obs,
        mb.len(),
    );
    let v = acts.last().expect("critic output");
    Ok(v.iter()
        .zip(&mb.returns)
        .map(|(&v, &r)| (v as f64 - r as f64).powi(2))
        .sum::<f64>()
        / mb.len().max(1) as f64)
}
