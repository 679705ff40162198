//! TRPO's policy-side maths for a network with the thesis's image encoder
//! (`net.encoder = "thesis"`, [`crate::conv::ThesisEncoder`]: 4 conv 3×3,
//! 16 maps, stride 2, padding 1, ReLU, then a linear head and the
//! network's activation), the configuration of the thesis's Chapter 4.
//!
//! The Fisher-vector product keeps its Gauss–Newton form (`natural.rs`):
//! `J v` by forward-mode differentiation, here through the convolutions
//! too — a convolution is linear in its input and in its weights, so the
//! tangent of `z = conv(h; W) + b` is `conv(h; dW) + db + conv(dh; W)`, and
//! ReLU passes it where its output is positive — and `Jᵀ u` by candle's
//! autodiff of `Σ out ⊙ u` (the encoder's backward is nsrl's exact im2col
//! op). The surrogate's gradient and the critic's also come from candle
//! here; the critic's gradient on the shared encoder is dropped (as
//! sb3-contrib drops the actor's parameters' gradients in its critic step).

use candle_core::{DType, Tensor};

use crate::conv::{conv2d, ThesisEncoder};
use crate::error::{AgentError, Result};
use crate::layout::NetPart;
use crate::policy::ActorCritic;
use crate::rollout::Minibatch;

/// ThesisEncoder's convolution stride and padding.
const STRIDE: usize = 2;
const PADDING: usize = 1;

/// The encoder's forward activations on a batch, kept for its tangent.
pub(crate) struct EncForward {
    /// The images `(B, C, H, W)`.
    x: Tensor,
    /// Each conv layer's ReLU output.
    hs: Vec<Tensor>,
}

/// The tensor of layout entry `name` in the flat vector `flat`.
fn entry(net: &ActorCritic, flat: &[f32], name: &str) -> Result<Tensor> {
    let e = net
        .layout()
        .get(name)
        .ok_or_else(|| AgentError::UnsupportedSpace(format!("no layout entry {name}")))?;
    Ok(Tensor::from_slice(
        e.slice(flat),
        e.shape.as_slice(),
        net.device(),
    )?)
}

/// The encoder's forward on `obs` (`[B, H·W·C]`, `hwc` its shape) at
/// `theta`: its activations and the features the actor's MLP reads
/// (`[B · features]`, from the network's own forward).
pub(crate) fn forward(
    net: &ActorCritic,
    theta: &[f32],
    obs: &[f32],
    b: usize,
    hwc: (usize, usize, usize),
) -> Result<(EncForward, Vec<f32>)> {
    let (h, w, c) = hwc;
    let dev = net.device();
    let x = Tensor::from_slice(obs, (b, h, w, c), dev)?
        .permute((0, 3, 1, 2))?
        .contiguous()?;
    let mut hs = Vec::with_capacity(ThesisEncoder::LAYERS);
    let mut cur = x.clone();
    for l in 1..=ThesisEncoder::LAYERS {
        let wt = entry(net, theta, &format!("encoder.conv{l}.weight"))?;
        let bt = entry(net, theta, &format!("encoder.conv{l}.bias"))?;
        cur = conv2d(&cur, &wt, Some(&bt), STRIDE, PADDING)?.relu()?;
        hs.push(cur.clone());
    }
    net.vars(theta)?; // loads the encoder's weights for `torso`
    let feats = net
        .torso(&net.obs_tensor(obs, b)?)?
        .flatten_all()?
        .to_vec1::<f32>()?;
    Ok((EncForward { x, hs }, feats))
}

/// The tangent of the encoder's output before its activation (`[B · F]`)
/// along the whole-layout vector `v`, at `theta`.
pub(crate) fn jvp(
    net: &ActorCritic,
    theta: &[f32],
    enc: &EncForward,
    v: &[f32],
) -> Result<Vec<f32>> {
    let mut dh: Option<Tensor> = None;
    for l in 0..ThesisEncoder::LAYERS {
        let name = |p: &str| format!("encoder.conv{}.{p}", l + 1);
        let wt = entry(net, theta, &name("weight"))?;
        let (dw, db) = (
            entry(net, v, &name("weight"))?,
            entry(net, v, &name("bias"))?,
        );
        let input = if l == 0 { &enc.x } else { &enc.hs[l - 1] };
        let mut dz = conv2d(input, &dw, Some(&db), STRIDE, PADDING)?;
        if let Some(d) = &dh {
            dz = (dz + conv2d(d, &wt, None, STRIDE, PADDING)?)?;
        }
        let mask = enc.hs[l].gt(0f32)?.to_dtype(DType::F32)?;
        dh = Some((dz * mask)?);
    }
    let dh = dh.expect("the encoder has conv layers").flatten_from(1)?;
    let hf = enc.hs[ThesisEncoder::LAYERS - 1].flatten_from(1)?;
    let wh = entry(net, theta, "encoder.head.weight")?;
    let (dwh, dbh) = (
        entry(net, v, "encoder.head.weight")?,
        entry(net, v, "encoder.head.bias")?,
    );
    let df = (dh.matmul(&wh.t()?)? + hf.matmul(&dwh.t()?)?)?.broadcast_add(&dbh)?;
    Ok(df.flatten_all()?.to_vec1::<f32>()?)
}

/// `Jᵀ u`: the flat gradient of `Σ out ⊙ u` at `theta`, `out` the actor's
/// raw output `[B, k]` (`u` flat `[B · k]`), through the encoder.
pub(crate) fn vjp(
    net: &ActorCritic,
    theta: &[f32],
    obs: &[f32],
    b: usize,
    u: Vec<f32>,
) -> Result<Vec<f32>> {
    let vars = net.vars(theta)?;
    let out = net.actor_forward(&vars, &net.obs_tensor(obs, b)?)?;
    let k = out.dim(1)?;
    let ut = Tensor::from_vec(u, (b, k), net.device())?;
    let s = (out * ut)?.sum_all()?;
    net.flat_grad(&vars, &s.backward()?)
}

/// The flat gradient of `−mean(Â · r)` (advantages `adv`) at `theta`, by
/// candle (the critic's entries 0).
pub(crate) fn surrogate_loss_grad(
    net: &ActorCritic,
    theta: &[f32],
    mb: &Minibatch,
    adv: &[f32],
) -> Result<Vec<f32>> {
    let b = mb.len();
    let dev = net.device();
    let vars = net.vars(theta)?;
    let obs = net.obs_tensor(&mb.obs, b)?;
    let ev = net.evaluate(&vars, &obs, &net.actions_tensor(&mb.actions, b)?)?;
    let old = Tensor::from_slice(&mb.old_log_probs, b, dev)?;
    let ratio = (&ev.log_prob - &old)?.exp()?;
    let adv = Tensor::from_slice(adv, b, dev)?;
    let loss = (ratio * adv)?.mean_all()?.neg()?;
    let mut g = net.flat_grad(&vars, &loss.backward()?)?;
    g[net.layout().part_range(NetPart::Critic)].fill(0.0);
    Ok(g)
}

/// The critic's `mean((V − R)²)` on `mb` at `theta` and its flat gradient
/// on the critic's own entries (the rest 0), by candle.
pub(crate) fn critic_loss_grad(
    net: &ActorCritic,
    theta: &[f32],
    mb: &Minibatch,
) -> Result<(f64, Vec<f32>)> {
    let b = mb.len();
    let vars = net.vars(theta)?;
    let v = net.critic_forward(&vars, &net.obs_tensor(&mb.obs, b)?)?;
    let r = Tensor::from_slice(&mb.returns, b, net.device())?;
    let loss = (v - r)?.sqr()?.mean_all()?;
    let mut g = net.flat_grad(&vars, &loss.backward()?)?;
    let c = net.layout().part_range(NetPart::Critic);
    g[..c.start].fill(0.0);
    Ok((loss.to_scalar::<f32>()? as f64, g))
}
