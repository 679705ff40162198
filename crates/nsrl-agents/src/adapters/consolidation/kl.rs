//! The KL loss of policy consolidation and its gradient:
//!
//! ```text
//! L(θ) = Σ_j w_j · mean_b KL(π_θ(·|s_b) ‖ q_j(·|s_b))
//! ```
//!
//! where each target `q_j` is a fixed distribution per state, given by an
//! old policy's raw actor outputs on the batch (logits of a categorical, the
//! mean of a Gaussian, with that policy's state-independent `log_std`).
//! Only the actor's parameters (and, with an image encoder, the encoder's)
//! get a gradient; the critic's entries are 0.
//!
//! Two engines, as for PPO's loss: a hand-written forward and backward for
//! MLP networks ([`kl_loss_grad`] picks it; the forward and backward of
//! [`crate::fused`], and the analytic KL gradient on the outputs), and
//! candle's autodiff
//! ([`kl_loss_grad_candle`], the reference, and the only one for networks
//! with an image encoder). A test checks the two agree.
//!
//! Gradients on the outputs, per state (`p = softmax(z)`, `q` fixed):
//! categorical `∂KL/∂z_c = p_c (log p_c − log q_c − KL)`; diagonal Gaussian
//! `KL = Σ_d [s'_d − s_d + (e^{2s_d} + (μ_d − μ'_d)²) / (2 e^{2s'_d}) − ½]`,
//! `∂KL/∂μ_d = (μ_d − μ'_d) / e^{2s'_d}`, `∂KL/∂s_d = e^{2s_d} / e^{2s'_d} − 1`
//! (the KL of OpenAI baselines' `DiagGaussianPd.kl`, which the authors'
//! code uses).

use candle_core::{Tensor, D};

use crate::error::{AgentError, Result};
use crate::fused::{backward, forward};
use crate::policy::{ActionKind, ActorCritic};

/// One KL target: an old policy's distributions on the batch, and the
/// weight of its term.
#[derive(Debug, Clone, Copy)]
pub struct KlTarget<'a> {
    /// The term's weight `w_j` (≥ 0).
    pub weight: f64,
    /// The old policy's raw actor outputs `[B · output_dim]` (logits or
    /// Gaussian means), row-major, one row per state of the batch.
    pub outputs: &'a [f32],
    /// The old policy's `log_std` (Gaussian policies; `None` for a
    /// categorical).
    pub log_std: Option<&'a [f32]>,
}

/// What [`kl_loss_grad`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct KlLoss {
    /// `Σ_j w_j · KL_j`.
    pub loss: f64,
    /// `KL_j = mean_b KL(π_θ(·|s_b) ‖ q_j(·|s_b))` per target, unweighted.
    pub kls: Vec<f64>,
    /// `∂loss/∂θ`, flat, in the network's layout.
    pub grad: Vec<f32>,
}

fn check_targets(net: &ActorCritic, b: usize, targets: &[KlTarget<'_>]) -> Result<()> {
    let od = net.action_kind().output_dim();
    for t in targets {
        if t.outputs.len() != b * od {
            return Err(AgentError::Length {
                what: "KL target outputs".into(),
                expected: b * od,
                got: t.outputs.len(),
            });
        }
        if let ActionKind::Gaussian { dim, .. } = net.action_kind() {
            let got = t.log_std.map_or(0, <[f32]>::len);
            if got != *dim {
                return Err(AgentError::Length {
                    what: "KL target log_std".into(),
                    expected: *dim,
                    got,
                });
            }
        }
        if !(t.weight >= 0.0 && t.weight.is_finite()) {
            return Err(AgentError::Hook(format!(
                "KL target weight {} is not a finite number >= 0",
                t.weight
            )));
        }
    }
    Ok(())
}

/// `Σ_j w_j · mean_b KL(π_θ(·|s_b) ‖ q_j(·|s_b))` on the `b` observations
/// `obs` (`[b · obs_dim]`) and its gradient in `theta`: the plain `f32`
/// engine for MLP networks, candle's ([`kl_loss_grad_candle`]) for networks
/// with an image encoder.
pub fn kl_loss_grad(
    net: &ActorCritic,
    theta: &[f32],
    obs: &[f32],
    b: usize,
    targets: &[KlTarget<'_>],
) -> Result<KlLoss> {
    if net.has_encoder() {
        return kl_loss_grad_candle(net, theta, obs, b, targets);
    }
    check_inputs(net, theta, obs, b)?;
    check_targets(net, b, targets)?;
    let layout = net.layout();
    let layers = net.actor_layers();
    let acts = forward(net.layout(), theta, layers, net.activation(), obs, b);
    let out = acts.last().expect("at least one layer");
    let mut grad = vec![0f32; layout.len()];
    let (kls, d_out) = output_kl_grad(net, theta, out, b, targets, &mut grad);
    let loss = kls.iter().zip(targets).map(|(k, t)| k * t.weight).sum();
    backward(
        net.layout(),
        theta,
        layers,
        net.activation(),
        &acts,
        d_out,
        b,
        &mut grad,
    );
    Ok(KlLoss { loss, kls, grad })
}

fn check_inputs(net: &ActorCritic, theta: &[f32], obs: &[f32], b: usize) -> Result<()> {
    if theta.len() != net.layout().len() {
        return Err(AgentError::Length {
            what: "parameter vector".into(),
            expected: net.layout().len(),
            got: theta.len(),
        });
    }
    if b == 0 || obs.len() != b * net.obs_dim() {
        return Err(AgentError::Length {
            what: "KL batch observations".into(),
            expected: b.max(1) * net.obs_dim(),
            got: obs.len(),
        });
    }
    Ok(())
}

/// The per-target mean KLs on the outputs `out` (`[b · od]`) and
/// `∂loss/∂out`; a Gaussian's `log_std` gradient is written into `grad`.
fn output_kl_grad(
    net: &ActorCritic,
    theta: &[f32],
    out: &[f32],
    b: usize,
    targets: &[KlTarget<'_>],
    grad: &mut [f32],
) -> (Vec<f64>, Vec<f32>) {
    let bf = b as f32;
    let mut kls = vec![0f64; targets.len()];
    let mut d_out = vec![0f32; out.len()];
    match net.action_kind() {
        ActionKind::Categorical { n, .. } => {
            let n = *n;
            let mut logp = vec![0f32; n];
            let mut logq = vec![0f32; n];
            for i in 0..b {
                log_softmax(&out[i * n..(i + 1) * n], &mut logp);
                let d = &mut d_out[i * n..(i + 1) * n];
                for (j, t) in targets.iter().enumerate() {
                    log_softmax(&t.outputs[i * n..(i + 1) * n], &mut logq);
                    let kl: f32 = (0..n).map(|c| logp[c].exp() * (logp[c] - logq[c])).sum();
                    kls[j] += kl as f64;
                    let w = t.weight as f32 / bf;
                    for c in 0..n {
                        d[c] += w * logp[c].exp() * (logp[c] - logq[c] - kl);
                    }
                }
            }
        }
        ActionKind::Gaussian { dim, .. } => {
            let dim = *dim;
            let li = net.log_std_entry().expect("a Gaussian policy has log_std");
            let ls = net.layout().entries[li].slice(theta).to_vec();
            let mut g_ls = vec![0f32; dim];
            for (j, t) in targets.iter().enumerate() {
                let lq = t.log_std.expect("checked");
                let w = t.weight as f32;
                let mut kl = 0f64;
                for d in 0..dim {
                    let var_q = (2.0 * lq[d]).exp();
                    let ratio = (2.0 * ls[d]).exp() / var_q;
                    // The mean-independent part, the same for every state.
                    kl += b as f64 * (lq[d] - ls[d] + 0.5 * ratio - 0.5) as f64;
                    g_ls[d] += w * (ratio - 1.0);
                    for i in 0..b {
                        let diff = out[i * dim + d] - t.outputs[i * dim + d];
                        kl += (diff * diff / (2.0 * var_q)) as f64;
                        d_out[i * dim + d] += w / bf * diff / var_q;
                    }
                }
                kls[j] = kl;
            }
            net.layout().entries[li]
                .slice_mut(grad)
                .copy_from_slice(&g_ls);
        }
    }
    for k in &mut kls {
        *k /= b as f64;
    }
    (kls, d_out)
}

/// `out = z − logsumexp(z)`.
fn log_softmax(z: &[f32], out: &mut [f32]) {
    let m = z.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
    let lse = m + z.iter().map(|&v| (v - m).exp()).sum::<f32>().ln();
    for (o, &v) in out.iter_mut().zip(z) {
        *o = v - lse;
    }
}

/// The same loss and gradient by candle's autodiff (the reference; any
/// network, image encoders included).
pub fn kl_loss_grad_candle(
    net: &ActorCritic,
    theta: &[f32],
    obs: &[f32],
    b: usize,
    targets: &[KlTarget<'_>],
) -> Result<KlLoss> {
    check_inputs(net, theta, obs, b)?;
    check_targets(net, b, targets)?;
    let vars = net.vars(theta)?;
    let dev = net.device();
    let out = net.actor_forward(&vars, &net.obs_tensor(obs, b)?)?;
    let od = net.action_kind().output_dim();
    let mut terms = Vec::with_capacity(targets.len());
    match net.action_kind() {
        ActionKind::Categorical { .. } => {
            let logp = candle_nn::ops::log_softmax(&out, D::Minus1)?;
            let p = logp.exp()?;
            for t in targets {
                let q = Tensor::from_slice(t.outputs, (b, od), dev)?;
                let logq = candle_nn::ops::log_softmax(&q, D::Minus1)?;
                let kl = (&p * (&logp - logq)?)?.sum(1)?.mean_all()?;
                terms.push(kl);
            }
        }
        ActionKind::Gaussian { dim, .. } => {
            let li = net.log_std_entry().expect("a Gaussian policy has log_std");
            let ls = vars[li].as_tensor();
            for t in targets {
                let mu_q = Tensor::from_slice(t.outputs, (b, *dim), dev)?;
                let lq = Tensor::from_slice(t.log_std.expect("checked"), *dim, dev)?;
                let var_q2 = ((&lq * 2.0)?.exp()? * 2.0)?;
                let quad = (out.broadcast_sub(&mu_q)?.sqr()?.broadcast_div(&var_q2)?)
                    .sum(1)?
                    .mean_all()?;
                let rest = ((&lq - ls)? + ((ls * 2.0)?.exp()? / &var_q2)?)?;
                let rest = (rest.sum_all()? - 0.5 * *dim as f64)?;
                terms.push((quad + rest)?);
            }
        }
    }
    let mut kls = Vec::with_capacity(terms.len());
    let mut total: Option<Tensor> = None;
    for (kl, t) in terms.iter().zip(targets) {
        kls.push(kl.to_scalar::<f32>()? as f64);
        let term = (kl * t.weight)?;
        total = Some(match total {
            None => term,
            Some(s) => (s + term)?,
        });
    }
    let Some(total) = total else {
        return Ok(KlLoss {
            loss: 0.0,
            kls,
            grad: vec![0.0; net.layout().len()],
        });
    };
    let grads = total.backward()?;
    let grad = net.flat_grad(&vars, &grads)?;
    Ok(KlLoss {
        loss: total.to_scalar::<f32>()? as f64,
        kls,
        grad,
    })
}

/// The actor's raw outputs `[n · output_dim]` for `n` observations: the
/// plain path for MLPs, candle's forward for networks with an encoder.
pub fn actor_outputs(net: &ActorCritic, theta: &[f32], obs: &[f32], n: usize) -> Result<Vec<f32>> {
    check_inputs(net, theta, obs, n)?;
    if net.has_encoder() {
        let vars = net.vars(theta)?;
        let out = net.actor_forward(&vars, &net.obs_tensor(obs, n)?)?;
        return Ok(out.flatten_all()?.to_vec1::<f32>()?);
    }
    let acts = forward(
        net.layout(),
        theta,
        net.actor_layers(),
        net.activation(),
        obs,
        n,
    );
    Ok(acts.into_iter().last().expect("at least one layer"))
}

/// `mean_b KL(p(·|s_b) ‖ q(·|s_b))` between two policies given by their raw
/// outputs on the same `b` states (and their `log_std`, Gaussian policies).
pub fn mean_kl(
    kind: &ActionKind,
    p: &[f32],
    p_log_std: Option<&[f32]>,
    q: &[f32],
    q_log_std: Option<&[f32]>,
    b: usize,
) -> f64 {
    if b == 0 {
        return 0.0;
    }
    let mut s = 0f64;
    match kind {
        ActionKind::Categorical { n, .. } => {
            let n = *n;
            let (mut lp, mut lq) = (vec![0f32; n], vec![0f32; n]);
            for i in 0..b {
                log_softmax(&p[i * n..(i + 1) * n], &mut lp);
                log_softmax(&q[i * n..(i + 1) * n], &mut lq);
                s += (0..n)
                    .map(|c| (lp[c].exp() * (lp[c] - lq[c])) as f64)
                    .sum::<f64>();
            }
        }
        ActionKind::Gaussian { dim, .. } => {
            let (ls, lq) = (p_log_std.unwrap_or(&[]), q_log_std.unwrap_or(&[]));
            for d in 0..(*dim).min(ls.len()).min(lq.len()) {
                let (ls, lq) = (ls[d] as f64, lq[d] as f64);
                let var_q = (2.0 * lq).exp();
                s += b as f64 * (lq - ls + 0.5 * (2.0 * ls).exp() / var_q - 0.5);
                for i in 0..b {
                    let diff = (p[i * dim + d] - q[i * dim + d]) as f64;
                    s += diff * diff / (2.0 * var_q);
                }
            }
        }
    }
    s / b as f64
}
