//! The PPO loss gradient of an MLP actor–critic, written out by hand
//! (forward, analytic backward, `gemm` matmuls): the fast engine behind
//! [`crate::ppo::GradEngine::Fused`].
//!
//! Why: on CartPole-sized networks candle's autodiff spends most of a
//! minibatch update in per-op overhead (≈ 60 graph ops, each allocating
//! and dispatching), about 0.9 ms per 64-sample minibatch here, which caps
//! PPO at ≈ 7 k steps/s. The same gradient by hand is a handful of matmuls
//! on preallocated buffers. It computes exactly the loss of
//! [`crate::ppo::PpoLoss`]'s candle graph (including how candle splits the
//! gradient at ties of `min`/`max`); a test checks the two agree to float
//! rounding on discrete and continuous policies with every loss term on.
//!
//! Layouts are row-major: activations `[B, width]`, weights `[out, in]`.

use crate::layout::ParamLayout;
use crate::policy::{ActionKind, Activation, ActorCritic};
use crate::rollout::Minibatch;

/// `C (m×n, row-major) = [C +] op(A) · op(B)` with `op(A)` m×k and `op(B)`
/// k×n; `a_t`/`b_t` say that A is stored as k×m / B as n×k (transposed).
/// Single-threaded, so results never depend on the machine (SAC's
/// hand-written networks use it too).
#[allow(clippy::too_many_arguments)]
pub(crate) fn matmul(
    c: &mut [f32],
    a: &[f32],
    b: &[f32],
    m: usize,
    n: usize,
    k: usize,
    a_t: bool,
    b_t: bool,
    acc: bool,
) {
    assert!(
        c.len() >= m * n && a.len() >= m * k && b.len() >= k * n,
        "matmul: buffers too small"
    );
    let (a_rs, a_cs) = if a_t {
        (1, m as isize)
    } else {
        (k as isize, 1)
    };
    let (b_rs, b_cs) = if b_t {
        (1, k as isize)
    } else {
        (n as isize, 1)
    };
    // SAFETY: the asserts above guarantee every index gemm touches
    // (row-major C of m×n; A, B of m·k and k·n elements with the strides
    // above) lies inside the slices; C does not alias A or B (&mut).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            acc,
            a.as_ptr(),
            a_cs,
            a_rs,
            b.as_ptr(),
            b_cs,
            b_rs,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        )
    }
}

/// Forward through an MLP; returns the input and every layer's output
/// (hidden layers after the activation, the last one linear).
pub(crate) fn forward(
    layout: &ParamLayout,
    theta: &[f32],
    layers: &[(usize, usize)],
    act: Activation,
    x: &[f32],
    b: usize,
) -> Vec<Vec<f32>> {
    let mut acts = vec![x.to_vec()];
    for (l, &(wi, bi)) in layers.iter().enumerate() {
        let we = &layout.entries[wi];
        let (out, inp) = (we.shape[0], we.shape[1]);
        let mut z = vec![0f32; b * out];
        matmul(
            &mut z,
            &acts[l],
            we.slice(theta),
            b,
            out,
            inp,
            false,
            true,
            false,
        );
        let bias = layout.entries[bi].slice(theta);
        let last = l + 1 == layers.len();
        for row in z.chunks_exact_mut(out) {
            for (v, &bb) in row.iter_mut().zip(bias) {
                *v += bb;
                if !last {
                    *v = act.apply_f32(*v);
                }
            }
        }
        acts.push(z);
    }
    acts
}

/// Backward through an MLP given `d_out` = dLoss/d(last output); adds the
/// weight and bias gradients into `grad`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn backward(
    layout: &ParamLayout,
    theta: &[f32],
    layers: &[(usize, usize)],
    act: Activation,
    acts: &[Vec<f32>],
    mut dz: Vec<f32>,
    b: usize,
    grad: &mut [f32],
) {
    for l in (0..layers.len()).rev() {
        let (wi, bi) = layers[l];
        let we = &layout.entries[wi];
        let (out, inp) = (we.shape[0], we.shape[1]);
        // dW = dZᵀ · X_in  (out × in)
        matmul(
            we.slice_mut(grad),
            &dz,
            &acts[l],
            out,
            inp,
            b,
            true,
            false,
            true,
        );
        let db = layout.entries[bi].slice_mut(grad);
        for row in dz.chunks_exact(out) {
            for (g, &d) in db.iter_mut().zip(row) {
                *g += d;
            }
        }
        if l == 0 {
            break;
        }
        // dX_in = dZ · W  (b × in), then through the previous activation.
        let mut dx = vec![0f32; b * inp];
        matmul(
            &mut dx,
            &dz,
            we.slice(theta),
            b,
            inp,
            out,
            false,
            false,
            false,
        );
        for (d, &h) in dx.iter_mut().zip(&acts[l]) {
            *d *= act.deriv_from_output(h);
        }
        dz = dx;
    }
}

/// The loss terms of one minibatch, as [`crate::loss::LossGrad`] reports them.
pub(crate) struct FusedOut {
    pub loss: f64,
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub ratios: Vec<f32>,
    pub grad: Vec<f32>,
}

/// Loss coefficients (as in [`crate::ppo::PpoLoss`]).
pub(crate) struct Coefs {
    pub clip_range: f64,
    pub clip_range_vf: f64,
    pub vf_coef: f64,
    pub ent_coef: f64,
}

/// The PPO loss and its gradient with parameters `theta` on `mb`, with the
/// (already normalised) advantages `adv`.
pub(crate) fn loss_and_grad(
    net: &ActorCritic,
    theta: &[f32],
    mb: &Minibatch,
    adv: &[f32],
    c: &Coefs,
) -> FusedOut {
    let layout = net.layout();
    let b = mb.len();
    let bf = b as f32;
    let act = net.activation();
    let mut grad = vec![0f32; layout.len()];

    // Actor.
    let a_acts = forward(layout, theta, net.actor_layers(), act, &mb.obs, b);
    let out = a_acts.last().expect("at least one layer");
    let od = net.action_kind().output_dim();
    let mut d_out = vec![0f32; b * od];
    let mut logp = vec![0f32; b];
    let mut ent_sum = 0f32;
    let eps = c.clip_range as f32;
    let ent_coef = c.ent_coef as f32;
    // Per-sample entropies (categorical) or the shared one (Gaussian).
    let mut ent = vec![0f32; b];
    let mut p_all = Vec::new();
    let mut logp_all = Vec::new();
    match net.action_kind() {
        ActionKind::Categorical { n, .. } => {
            p_all = vec![0f32; b * n];
            logp_all = vec![0f32; b * n];
            for i in 0..b {
                let z = &out[i * n..(i + 1) * n];
                let m = z.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
                let s: f32 = z.iter().map(|&v| (v - m).exp()).sum();
                let lse = m + s.ln();
                let mut h = 0f32;
                for j in 0..*n {
                    let lp = z[j] - lse;
                    let p = lp.exp();
                    logp_all[i * n + j] = lp;
                    p_all[i * n + j] = p;
                    h -= p * lp;
                }
                ent[i] = h;
                logp[i] = logp_all[i * n + mb.actions[i] as usize];
            }
        }
        ActionKind::Gaussian { dim, .. } => {
            let ls = layout.entries[net.log_std_entry().expect("gaussian")].slice(theta);
            let h: f32 = ls.iter().map(|&s| s + 0.5 + 0.918_938_5).sum();
            for i in 0..b {
                let mut lp = 0f32;
                for d in 0..*dim {
                    let z = (mb.actions[i * dim + d] - out[i * dim + d]) / ls[d].exp();
                    lp += -0.5 * z * z - ls[d] - 0.918_938_5;
                }
                logp[i] = lp;
                ent[i] = h;
            }
        }
    }
    // Clipped surrogate: loss = −mean(min(r·A, clip(r)·A)).
    let mut ratios = vec![0f32; b];
    let mut g_logp = vec![0f32; b];
    let mut pg = 0f32;
    for i in 0..b {
        let r = (logp[i] - mb.old_log_probs[i]).exp();
        ratios[i] = r;
        let s1 = r * adv[i];
        let rc = r.clamp(1.0 - eps, 1.0 + eps);
        let s2 = rc * adv[i];
        pg += s1.min(s2);
        // candle's min/max/clamp split the gradient equally at ties.
        let inside = r > 1.0 - eps && r < 1.0 + eps;
        let w = if inside || s1 < s2 {
            1.0
        } else if s1 == s2 {
            0.5
        } else {
            0.0
        };
        g_logp[i] = -w * adv[i] * r / bf;
        ent_sum += ent[i];
    }
    let policy_loss = -pg / bf;
    match net.action_kind() {
        ActionKind::Categorical { n, .. } => {
            for i in 0..b {
                let ai = mb.actions[i] as usize;
                for j in 0..*n {
                    let p = p_all[i * n + j];
                    let onehot = if j == ai { 1.0 } else { 0.0 };
                    d_out[i * n + j] = g_logp[i] * (onehot - p)
                        + ent_coef / bf * p * (logp_all[i * n + j] + ent[i]);
                }
            }
        }
        ActionKind::Gaussian { dim, .. } => {
            let li = net.log_std_entry().expect("gaussian");
            let ls: Vec<f32> = layout.entries[li].slice(theta).to_vec();
            let mut g_ls = vec![0f32; *dim];
            for i in 0..b {
                for d in 0..*dim {
                    let sigma = ls[d].exp();
                    let z = (mb.actions[i * dim + d] - out[i * dim + d]) / sigma;
                    d_out[i * dim + d] = g_logp[i] * z / sigma;
                    g_ls[d] += g_logp[i] * (z * z - 1.0);
                }
            }
            let gl = layout.entries[li].slice_mut(&mut grad);
            for d in 0..*dim {
                // −ent_coef · mean(H), dH/dlog σ_d = 1.
                gl[d] = g_ls[d] - ent_coef;
            }
        }
    }
    backward(
        layout,
        theta,
        net.actor_layers(),
        act,
        &a_acts,
        d_out,
        b,
        &mut grad,
    );

    // Critic.
    let c_acts = forward(layout, theta, net.critic_layers(), act, &mb.obs, b);
    let v = c_acts.last().expect("at least one layer");
    let vf = c.vf_coef as f32;
    let cv = c.clip_range_vf as f32;
    let mut dv = vec![0f32; b];
    let mut vl = 0f32;
    for i in 0..b {
        let e = v[i] - mb.returns[i];
        if cv > 0.0 {
            let dlt = v[i] - mb.old_values[i];
            let vc = mb.old_values[i] + dlt.clamp(-cv, cv);
            let ec = vc - mb.returns[i];
            let (a2, b2) = (e * e, ec * ec);
            vl += a2.max(b2);
            let inside = dlt > -cv && dlt < cv;
            let w = if inside || a2 > b2 {
                1.0
            } else if a2 == b2 {
                0.5
            } else {
                0.0
            };
            dv[i] = vf * 2.0 * e * w / bf;
        } else {
            vl += e * e;
            dv[i] = vf * 2.0 * e / bf;
        }
    }
    let value_loss = vl / bf;
    backward(
        layout,
        theta,
        net.critic_layers(),
        act,
        &c_acts,
        dv,
        b,
        &mut grad,
    );
    let entropy = ent_sum / bf;
    let loss = policy_loss + vf * value_loss - ent_coef * entropy;
    FusedOut {
        loss: loss as f64,
        policy_loss: policy_loss as f64,
        value_loss: value_loss as f64,
        entropy: entropy as f64,
        ratios,
        grad,
    }
}
