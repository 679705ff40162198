//! The planner's latent roll-out without a graph: the RSSM prior step and
//! the reward model on plain `f32` buffers, one gemm per dense layer.
//!
//! Written by hand rather than with candle tensors because a CEM plan makes
//! `iterations × horizon` steps of about thirty small ops each, and at the
//! quick preset's sizes candle's per-op allocation and dispatch cost more
//! than the arithmetic; here each step is six gemm calls and a few loops
//! over preallocated buffers. It computes the same function as
//! [`super::Rssm::imagine`] + [`super::WorldModel::predict_reward`] (tested
//! against them), from a snapshot of the weights taken after each update.

use candle_core::Result;

use super::model::WorldModel;
use crate::conv::kernels::matmul;
use crate::fast_tanh::tanh;

/// A dense layer's weight `(out, in)` row-major and bias.
#[derive(Clone, Debug)]
struct Dense {
    w: Vec<f32>,
    b: Vec<f32>,
    out: usize,
    inp: usize,
}

impl Dense {
    /// The layer whose weight and bias are the variables named `weight` and
    /// `bias` among `vars` (a [`WorldModel::vars`] snapshot).
    fn from_vars(vars: &[(String, candle_core::Var)], weight: &str, bias: &str) -> Result<Self> {
        let get = |k: &str| -> Result<candle_core::Tensor> {
            vars.iter()
                .find(|(n, _)| n == k)
                .map(|(_, v)| v.as_tensor().clone())
                .ok_or_else(|| candle_core::Error::Msg(format!("planet roll-out: no variable {k}")))
        };
        let w = get(weight)?;
        let (out, inp) = w.dims2()?;
        Ok(Dense {
            w: w.flatten_all()?.to_vec1()?,
            b: get(bias)?.to_vec1()?,
            out,
            inp,
        })
    }

    /// `dst (n × out) = [dst +] x (n × cols) · W[:, c0..c0+cols]ᵀ`, then `+ b`
    /// unless `accumulate` (the second half of a split input adds the bias
    /// once, in the first call).
    fn apply(
        &self,
        n: usize,
        x: &[f32],
        c0: usize,
        cols: usize,
        dst: &mut [f32],
        accumulate: bool,
    ) {
        if !accumulate {
            for row in dst[..n * self.out].chunks_mut(self.out) {
                row.copy_from_slice(&self.b);
            }
        }
        matmul(
            n,
            self.out,
            cols,
            dst,
            self.out,
            true,
            x,
            (cols, 1),
            &self.w[c0..],
            (1, self.inp),
        );
    }
}

fn relu(v: &mut [f32]) {
    v.iter_mut().for_each(|x| *x = x.max(0.0));
}

/// `σ(x) = ½ + ½ tanh(x/2)` with nsrl's fast tanh (error below 5e-7,
/// branch-free, so the gate loops vectorise).
#[inline]
fn sigmoid(x: f32) -> f32 {
    0.5 + 0.5 * tanh(0.5 * x)
}

/// `relu(x) + ln(1 + e^{−|x|})`, as [`super::rssm`]'s softplus.
fn softplus(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// The weights the planner needs, snapshotted from a [`WorldModel`].
#[derive(Clone, Debug)]
pub struct LatentRollout {
    embed_sa: Dense,
    w_ih: Dense,
    w_hh: Dense,
    prior_hidden: Dense,
    prior_out: Dense,
    reward: Vec<Dense>,
    belief: usize,
    state: usize,
    action: usize,
    min_std: f32,
}

/// Scratch buffers of one batch size.
#[derive(Default)]
struct Scratch {
    x: Vec<f32>,
    gi: Vec<f32>,
    gh: Vec<f32>,
    hid: Vec<f32>,
    out: Vec<f32>,
    r: [Vec<f32>; 2],
}

impl LatentRollout {
    /// Snapshots `model`'s transition, prior and reward weights.
    pub fn new(model: &WorldModel) -> Result<Self> {
        let cfg = model.config();
        let vars = model.vars();
        let layer = |n: &str| Dense::from_vars(&vars, &format!("{n}.weight"), &format!("{n}.bias"));
        let t = |n: &str| layer(&format!("transition.{n}"));
        let gru = |which: &str| {
            Dense::from_vars(
                &vars,
                &format!("transition.rnn.weight_{which}"),
                &format!("transition.rnn.bias_{which}"),
            )
        };
        let reward = (1..=cfg.reward_layers + 1)
            .map(|i| layer(&format!("reward.fc{i}")))
            .collect::<Result<Vec<_>>>()?;
        Ok(LatentRollout {
            embed_sa: t("fc_embed_state_action")?,
            w_ih: gru("ih")?,
            w_hh: gru("hh")?,
            prior_hidden: t("fc_embed_belief_prior")?,
            prior_out: t("fc_state_prior")?,
            reward,
            belief: cfg.belief_size,
            state: cfg.state_size,
            action: model.action_dim(),
            min_std: cfg.min_std as f32,
        })
    }

    /// Imagined returns of `n` candidates from one `(belief, state)`:
    /// `actions` time-major `(horizon, n, A)`, `noise(t, buf)` fills the
    /// prior draws `(n, S)` of step `t`.
    pub fn returns(
        &self,
        belief: &[f32],
        state: &[f32],
        actions: &[f32],
        n: usize,
        mut noise: impl FnMut(&mut [f32]),
    ) -> Vec<f32> {
        let (hb, ss, a) = (self.belief, self.state, self.action);
        let horizon = actions.len() / (n * a);
        let mut h: Vec<f32> = belief.iter().copied().cycle().take(n * hb).collect();
        let mut s: Vec<f32> = state.iter().copied().cycle().take(n * ss).collect();
        let mut eps = vec![0f32; n * ss];
        let mut sc = Scratch::default();
        let mut total = vec![0f32; n];
        for t in 0..horizon {
            let act = &actions[t * n * a..(t + 1) * n * a];
            noise(&mut eps);
            self.step(n, &mut h, &mut s, act, &eps, &mut sc);
            let r = self.reward_of(n, &h, &s, &mut sc);
            total.iter_mut().zip(r).for_each(|(acc, v)| *acc += v);
        }
        total
    }

    /// One prior step in place: `h ← GRU(relu(W[s, a]), h)`, `s ← μ + σ ε`.
    fn step(
        &self,
        n: usize,
        h: &mut [f32],
        s: &mut [f32],
        act: &[f32],
        eps: &[f32],
        sc: &mut Scratch,
    ) {
        let (hb, ss) = (self.belief, self.state);
        sc.x.resize(n * hb, 0.0);
        self.embed_sa.apply(n, s, 0, ss, &mut sc.x, false);
        self.embed_sa
            .apply(n, act, ss, self.action, &mut sc.x, true);
        relu(&mut sc.x);
        sc.gi.resize(n * 3 * hb, 0.0);
        sc.gh.resize(n * 3 * hb, 0.0);
        self.w_ih.apply(n, &sc.x, 0, hb, &mut sc.gi, false);
        self.w_hh.apply(n, h, 0, hb, &mut sc.gh, false);
        // Gates r, z in place of the first two thirds of gi, then
        // h′ = n + z ⊙ (h − n) with n = tanh(gi_n + r ⊙ gh_n).
        for ((gi, gh), hi) in sc
            .gi
            .chunks_exact_mut(3 * hb)
            .zip(sc.gh.chunks_exact(3 * hb))
            .zip(h.chunks_exact_mut(hb))
        {
            let (rz, gi_n) = gi.split_at_mut(2 * hb);
            rz.iter_mut()
                .zip(&gh[..2 * hb])
                .for_each(|(g, &u)| *g = sigmoid(*g + u));
            let (r, z) = rz.split_at(hb);
            for ((((hj, &gn), &hn), &rj), &zj) in hi
                .iter_mut()
                .zip(gi_n.iter())
                .zip(&gh[2 * hb..])
                .zip(r)
                .zip(z)
            {
                let nn = tanh(gn + rj * hn);
                *hj = nn + zj * (*hj - nn);
            }
        }
        let hid = self.prior_hidden.out;
        sc.hid.resize(n * hid, 0.0);
        self.prior_hidden.apply(n, h, 0, hb, &mut sc.hid, false);
        relu(&mut sc.hid);
        sc.out.resize(n * 2 * ss, 0.0);
        self.prior_out.apply(n, &sc.hid, 0, hid, &mut sc.out, false);
        for i in 0..n {
            let o = &sc.out[i * 2 * ss..(i + 1) * 2 * ss];
            for j in 0..ss {
                let std = softplus(o[ss + j]) + self.min_std;
                s[i * ss + j] = o[j] + std * eps[i * ss + j];
            }
        }
    }

    /// The reward model on `[h, s]`.
    fn reward_of(&self, n: usize, h: &[f32], s: &[f32], sc: &mut Scratch) -> Vec<f32> {
        let [cur, next] = &mut sc.r;
        let first = &self.reward[0];
        cur.resize(n * first.out, 0.0);
        first.apply(n, h, 0, self.belief, cur, false);
        first.apply(n, s, self.belief, self.state, cur, true);
        for layer in &self.reward[1..] {
            relu(cur);
            next.resize(n * layer.out, 0.0);
            layer.apply(n, cur, 0, layer.inp, next, false);
            std::mem::swap(cur, next);
        }
        cur[..n].to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planet::PlanetConfig;
    use candle_core::{Device, Tensor};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    #[test]
    fn graph_free_rollout_equals_the_candle_model() {
        let cfg = PlanetConfig {
            belief_size: 12,
            state_size: 5,
            hidden_size: 9,
            cnn_depth: 1,
            reward_layers: 2,
            reward_units: 7,
            ..PlanetConfig::planet()
        };
        let model = WorldModel::new(&cfg, (3, 32, 32), 2, 3).unwrap();
        let fast = LatentRollout::new(&model).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (n, horizon) = (6, 4);
        let mut draw =
            |k: usize| -> Vec<f32> { (0..k).map(|_| rng.sample(StandardNormal)).collect() };
        let belief = draw(12);
        let state = draw(5);
        let actions: Vec<f32> = draw(horizon * n * 2)
            .iter()
            .map(|a| a.clamp(-1.0, 1.0))
            .collect();
        let noise = draw(horizon * n * 5);
        let mut t = 0;
        let got = fast.returns(&belief, &state, &actions, n, |eps| {
            eps.copy_from_slice(&noise[t * n * 5..(t + 1) * n * 5]);
            t += 1;
        });
        // The same roll-out through the candle model.
        let dev = Device::Cpu;
        let mut h = Tensor::from_vec(belief.repeat(n), (n, 12), &dev).unwrap();
        let mut s = Tensor::from_vec(state.repeat(n), (n, 5), &dev).unwrap();
        let mut want = vec![0f32; n];
        for t in 0..horizon {
            let a = Tensor::from_slice(&actions[t * n * 2..(t + 1) * n * 2], (n, 2), &dev).unwrap();
            let e = Tensor::from_slice(&noise[t * n * 5..(t + 1) * n * 5], (n, 5), &dev).unwrap();
            (h, s) = model.rssm.imagine(&s, &a, &h, &e).unwrap();
            let r = model
                .predict_reward(&h, &s)
                .unwrap()
                .to_vec1::<f32>()
                .unwrap();
            want.iter_mut().zip(r).for_each(|(w, v)| *w += v);
        }
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() <= 1e-5 * w.abs().max(1.0), "{g} vs {w}");
        }
    }
}
