//! One SAC gradient step, continuous (Haarnoja et al. 2018, as SB3's
//! `SAC.train`) and discrete (Christodoulou 2019), with every gradient
//! written out by hand.
//!
//! The order is SB3's, and it matters for the numbers:
//!
//! 1. `α = exp(log α)` is read once (the value before this step's
//!    temperature update is used in the target and the actor loss);
//! 2. the actor acts on `s` (reparameterised with noise `ε_π`), and the
//!    temperature takes its Adam step on
//!    `L(log α) = −mean(log α · (log π(ã|s) + H̄))`;
//! 3. the target `y = r + (1 − d)·γ·(min_i Q̄_i(s′, a′) − α log π(a′|s′))`
//!    with `a′ ~ π(·|s′)` (noise `ε′`), and the critics take their Adam step
//!    on `½ Σ_i mean((Q_i(s, a) − y)²)`;
//! 4. the actor takes its Adam step on `mean(α log π(ã|s) − min_i Q_i(s, ã))`
//!    with the critics *just updated* (ã and log π are those of step 2: the
//!    actor has not changed in between);
//! 5. every `target_update_interval` gradient steps, `Q̄ ← (1 − τ) Q̄ + τ Q`.
//!
//! The squashed Gaussian: the actor outputs a mean `μ` and a raw log-std
//! `ℓ`, `σ = exp(clamp(ℓ, −20, 2))`, `u = μ + σ ε`, `ã = tanh u`, and
//! `log π = Σ_j [−ε_j²/2 − log σ_j − ½ log 2π − log(1 − ã_j² + 10⁻⁶)]`
//! (SB3's `SquashedDiagGaussianDistribution`, its `10⁻⁶` included). Given
//! `g = ∂L/∂ã` and `c = ∂L/∂log π`, the chain rule gives
//! `∂L/∂u = (g + c·2ã/(1 − ã² + 10⁻⁶))·(1 − ã²)`, `∂L/∂μ = ∂L/∂u` and
//! `∂L/∂ℓ = (∂L/∂u · σε − c)·1[−20 ≤ ℓ ≤ 2]`; the Gaussian term
//! `−(u − μ)²/2σ²` is `−ε²/2` for every `μ, σ` and contributes nothing.
//!
//! Discrete SAC (Christodoulou 2019, "Soft Actor-Critic for Discrete Action
//! Settings", Eqs. 9–12): the actor outputs logits `z`, critics output one
//! value per action, and expectations over `π(·|s)` replace the sampling:
//! `V(s′) = Σ_a π(a|s′)(min_i Q̄_i(s′, a) − α log π(a|s′))`, actor loss
//! `mean_s Σ_a π(a|s)(α log π(a|s) − min_i Q_i(s, a))`, whose gradient is
//! `∂L/∂z_k = π_k (f_k − Σ_a π_a f_a)` with `f = α log π − min Q`, and the
//! temperature loss `−mean(log α · (Σ_a π_a log π_a + H̄))` (the paper
//! writes `α`, SB3's continuous loss `log α`; nsrl uses `log α` in both
//! cases so that one convention holds).

use candle_core::Tensor;

use super::encoder::to_vec;
use super::mlp::Acts;
use super::{Batch, Sac, TrainStats};
use crate::error::Result;

/// SB3's `epsilon` in the log-likelihood correction of the tanh squashing.
const TANH_EPS: f32 = 1e-6;
/// `log √(2π)`, as torch's `Normal.log_prob` subtracts it.
const LOG_SQRT_2PI: f32 = 0.918_938_5;
/// SB3's clamp of the actor's log-std.
const LOG_STD_MIN: f32 = -20.0;
const LOG_STD_MAX: f32 = 2.0;

/// The squashed-Gaussian actions of a batch and what their gradient needs.
pub(crate) struct Squashed {
    /// The actor's forward pass.
    pub acts: Acts,
    /// `ã = tanh(μ + σ ε)`, `[B · A]`.
    pub a: Vec<f32>,
    /// `log π(ã|s)`, `[B]`.
    pub logp: Vec<f32>,
    /// `σ`, `[B · A]`.
    pub sigma: Vec<f32>,
    /// The raw log-std `ℓ` before the clamp, `[B · A]`.
    pub raw_log_std: Vec<f32>,
}

/// `[x_b, y_b]` rows: the critic's input from observations and actions.
pub(crate) fn concat_rows(x: &[f32], xd: usize, y: &[f32], yd: usize, b: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(b * (xd + yd));
    for i in 0..b {
        out.extend_from_slice(&x[i * xd..(i + 1) * xd]);
        out.extend_from_slice(&y[i * yd..(i + 1) * yd]);
    }
    out
}

/// Softmax and log-softmax of each row of `z` (`[B, n]`).
pub(crate) fn softmax_rows(z: &[f32], n: usize) -> (Vec<f32>, Vec<f32>) {
    let mut p = vec![0f32; z.len()];
    let mut lp = vec![0f32; z.len()];
    for ((row, pr), lr) in z
        .chunks_exact(n)
        .zip(p.chunks_exact_mut(n))
        .zip(lp.chunks_exact_mut(n))
    {
        let m = row.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
        let lse = row.iter().map(|&v| (v - m).exp()).sum::<f32>().ln() + m;
        for k in 0..n {
            lr[k] = row[k] - lse;
            pr[k] = lr[k].exp();
        }
    }
    (p, lp)
}

impl Sac {
    /// The squashed-Gaussian actions for actor inputs `obs` (`[b, feat_dim]`) with noise
    /// `eps` (`[b, act_dim]`), under actor parameters `theta`.
    pub(crate) fn squashed(&self, theta: &[f32], obs: &[f32], eps: &[f32], b: usize) -> Squashed {
        let ad = self.act_dim;
        let acts = self.actor.forward(theta, obs, b);
        let out = acts.last().expect("the actor's output");
        let mut s = Squashed {
            a: Vec::with_capacity(b * ad),
            logp: Vec::with_capacity(b),
            sigma: Vec::with_capacity(b * ad),
            raw_log_std: Vec::with_capacity(b * ad),
            acts: Vec::new(),
        };
        for i in 0..b {
            let row = &out[i * 2 * ad..(i + 1) * 2 * ad];
            let (mut gauss, mut corr) = (0f32, 0f32);
            for j in 0..ad {
                let (mu, raw) = (row[j], row[ad + j]);
                let ls = raw.clamp(LOG_STD_MIN, LOG_STD_MAX);
                let sigma = ls.exp();
                let e = eps[i * ad + j];
                let u = mu + e * sigma;
                let a = u.tanh();
                // torch's Normal.log_prob, term by term.
                let d = u - mu;
                gauss += -(d * d) / (2.0 * (sigma * sigma)) - sigma.ln() - LOG_SQRT_2PI;
                corr += (1.0 - a * a + TANH_EPS).ln();
                s.a.push(a);
                s.sigma.push(sigma);
                s.raw_log_std.push(raw);
            }
            s.logp.push(gauss - corr);
        }
        s.acts = acts;
        s
    }

    /// The gradient of a loss with respect to the actor's output, given
    /// `g = ∂L/∂ã` (`[B · A]`) and `c_b = ∂L/∂log π_b` (`[B]`) (formulas in
    /// the module docs).
    fn squashed_backward(&self, s: &Squashed, eps: &[f32], g: &[f32], c: &[f32]) -> Vec<f32> {
        let ad = self.act_dim;
        let b = s.logp.len();
        let mut dout = vec![0f32; b * 2 * ad];
        for i in 0..b {
            for j in 0..ad {
                let k = i * ad + j;
                let a = s.a[k];
                let du = (g[k] + c[i] * (2.0 * a / (1.0 - a * a + TANH_EPS))) * (1.0 - a * a);
                let raw = s.raw_log_std[k];
                let pass = (LOG_STD_MIN..=LOG_STD_MAX).contains(&raw);
                dout[i * 2 * ad + j] = du;
                dout[i * 2 * ad + ad + j] = if pass {
                    du * s.sigma[k] * eps[k] - c[i]
                } else {
                    0.0
                };
            }
        }
        dout
    }

    /// Outputs of both critics (parameters `params`, `[q1 | q2]`) on `x`.
    fn twin_forward(&self, params: &[f32], x: &[f32], b: usize) -> (Acts, Acts) {
        let n = self.critic.n_params();
        (
            self.critic.forward(&params[..n], x, b),
            self.critic.forward(&params[n..], x, b),
        )
    }

    /// Steps the temperature with `∂L/∂log α = −mean(t_b + H̄)`, where `t`
    /// is `log π` (continuous) or `Σ π log π` (discrete); returns the loss.
    fn temperature_step(&mut self, t: &[f32]) -> Option<f64> {
        let opt = self.alpha_opt.as_mut()?;
        let h = self.target_entropy;
        let b = t.len() as f32;
        let la = self.log_alpha;
        let loss = -t.iter().map(|&x| la * (x + h)).sum::<f32>() / b;
        let grad = -t.iter().map(|&x| x + h).sum::<f32>() / b;
        let mut p = [self.log_alpha];
        opt.step(&mut p, &[grad], self.cfg.learning_rate);
        self.log_alpha = p[0];
        Some(loss as f64)
    }

    /// The critic loss `½ Σ_i mean((Q_i(x)[col(b)] − y)²)` and its
    /// gradient with respect to both critics' parameters; with `want_dx`
    /// also `∂L/∂x` (`[b, input width]`, both critics' parts summed).
    pub(crate) fn critic_grad(
        &self,
        x: &[f32],
        b: usize,
        y: &[f32],
        col: impl Fn(usize) -> usize,
        want_dx: bool,
    ) -> (f64, Vec<f32>, Option<Vec<f32>>) {
        let n = self.critic.n_params();
        let w = self.critic.output_dim();
        let (a1, a2) = self.twin_forward(&self.critic_p, x, b);
        let mut grad = vec![0f32; 2 * n];
        let mut loss = 0f64;
        let mut dx: Option<Vec<f32>> = None;
        for (k, acts) in [a1, a2].into_iter().enumerate() {
            let q = acts.last().expect("critic output");
            let mut dy = vec![0f32; b * w];
            let mut se = 0f32;
            for i in 0..b {
                let d = q[i * w + col(i)] - y[i];
                se += d * d;
                // ∂(½ · mean(d²))/∂q = d / B.
                dy[i * w + col(i)] = d / b as f32;
            }
            loss += 0.5 * (se / b as f32) as f64;
            let p = &self.critic_p[k * n..(k + 1) * n];
            let g = Some(&mut grad[k * n..(k + 1) * n]);
            if let Some(d) = self.critic.backward(p, &acts, dy, b, g, want_dx) {
                match dx.as_mut() {
                    None => dx = Some(d),
                    Some(acc) => acc.iter_mut().zip(&d).for_each(|(a, v)| *a += v),
                }
            }
        }
        (loss, grad, dx)
    }

    /// The continuous actor loss `mean(α log π(ã|s) − min_i Q_i(s, ã))`
    /// (current critics, which read `feats_c`, the critics' view of `s`) for
    /// the sample `pi` drawn with noise `eps`, and its gradient with respect
    /// to the actor's parameters; with `want_dx` also the gradient with
    /// respect to the actor's input.
    pub(crate) fn actor_grad_continuous(
        &self,
        feats_c: &[f32],
        pi: &Squashed,
        eps: &[f32],
        alpha: f32,
        want_dx: bool,
    ) -> (f64, Vec<f32>, Option<Vec<f32>>) {
        let (fd, ad) = (self.feat_dim, self.act_dim);
        let b = pi.logp.len();
        let xp = concat_rows(feats_c, fd, &pi.a, ad, b);
        let (q1, q2) = self.twin_forward(&self.critic_p, &xp, b);
        let (v1, v2) = (q1.last().unwrap(), q2.last().unwrap());
        let bf = b as f32;
        let mut loss = 0f32;
        let (mut d1, mut d2) = (vec![0f32; b], vec![0f32; b]);
        for i in 0..b {
            // torch.min over the pair returns the first index on ties.
            let m = if v1[i] <= v2[i] {
                d1[i] = -1.0 / bf;
                v1[i]
            } else {
                d2[i] = -1.0 / bf;
                v2[i]
            };
            loss += alpha * pi.logp[i] - m;
        }
        let n = self.critic.n_params();
        let dx1 = self
            .critic
            .backward(&self.critic_p[..n], &q1, d1, b, None, true);
        let dx2 = self
            .critic
            .backward(&self.critic_p[n..], &q2, d2, b, None, true);
        let (dx1, dx2) = (dx1.unwrap(), dx2.unwrap());
        let w = fd + ad;
        let mut g = vec![0f32; b * ad];
        for i in 0..b {
            for j in 0..ad {
                g[i * ad + j] = dx1[i * w + fd + j] + dx2[i * w + fd + j];
            }
        }
        let c = vec![alpha / bf; b];
        let dout = self.squashed_backward(pi, eps, &g, &c);
        let mut grad = vec![0f32; self.actor_p.len()];
        let dx = self
            .actor
            .backward(&self.actor_p, &pi.acts, dout, b, Some(&mut grad), want_dx);
        ((loss / bf) as f64, grad, dx)
    }

    /// The discrete actor loss `mean_s Σ_a π(a|s)(α log π(a|s) − min_i
    /// Q_i(s, a))` (current critics, reading `feats_c`) and its gradient with
    /// respect to the actor's parameters (and, with `want_dx`, its input);
    /// `z` is the actor's forward pass.
    pub(crate) fn actor_grad_discrete(
        &self,
        feats_c: &[f32],
        z: &Acts,
        alpha: f32,
        want_dx: bool,
    ) -> (f64, Vec<f32>, Option<Vec<f32>>) {
        let n_act = self.n_actions;
        let b = feats_c.len() / self.feat_dim;
        let bf = b as f32;
        let (p, lp) = softmax_rows(z.last().unwrap(), n_act);
        let (q1, q2) = self.twin_forward(&self.critic_p, feats_c, b);
        let (v1, v2) = (q1.last().unwrap(), q2.last().unwrap());
        let mut dz = vec![0f32; b * n_act];
        let mut loss = 0f32;
        for i in 0..b {
            let r = i * n_act..(i + 1) * n_act;
            let f: Vec<f32> = r
                .clone()
                .map(|j| alpha * lp[j] - v1[j].min(v2[j]))
                .collect();
            let l: f32 = r.clone().zip(&f).map(|(j, fk)| p[j] * fk).sum();
            loss += l;
            for (k, j) in r.enumerate() {
                dz[j] = p[j] * (f[k] - l) / bf;
            }
        }
        let mut grad = vec![0f32; self.actor_p.len()];
        let dx = self
            .actor
            .backward(&self.actor_p, z, dz, b, Some(&mut grad), want_dx);
        ((loss / bf) as f64, grad, dx)
    }

    /// Counts the gradient step just taken and, on every
    /// `target_update_interval`-th one (the first included, as SB3), moves
    /// the targets: `Q̄ ← (1 − τ) Q̄ + τ Q` (torch's `mul_(1 − τ)` then
    /// `add(·, alpha = τ)`), the target encoder included.
    fn finish_step(&mut self) -> Result<()> {
        let k = self.grad_steps;
        self.grad_steps += 1;
        if k.is_multiple_of(self.cfg.target_update_interval) {
            let tau = self.cfg.tau as f32;
            let mix = |t: &mut [f32], p: &[f32]| {
                for (t, &p) in t.iter_mut().zip(p) {
                    *t = *t * (1.0 - tau) + tau * p;
                }
            };
            mix(&mut self.target_p, &self.critic_p);
            if let Some(e) = &self.encoders {
                let mut t = e.target.params();
                mix(&mut t, &e.critic.params());
                e.target.set_params(&t)?;
            }
        }
        Ok(())
    }

    /// The MLP input for observations `obs` seen by `net`: the observations
    /// themselves, or the encoder's features (and their candle graph).
    pub(crate) fn feats(
        &self,
        net: Net,
        obs: &[f32],
        b: usize,
    ) -> Result<(Vec<f32>, Option<Tensor>)> {
        let Some(e) = &self.encoders else {
            return Ok((obs.to_vec(), None));
        };
        let enc = match net {
            Net::Actor => &e.actor,
            Net::Critic => &e.critic,
            Net::Target => &e.target,
        };
        let t = enc.forward(obs, b)?;
        Ok((to_vec(&t), Some(t)))
    }

    /// Backpropagates `dx` (the MLP input gradient, `[b, width]`, whose first
    /// `feat_dim` columns belong to the features) into `net`'s encoder and
    /// takes its Adam step.
    fn encoder_step(&mut self, net: Net, feats: &Tensor, dx: &[f32], width: usize) -> Result<()> {
        let fd = self.feat_dim;
        let d: Vec<f32> = dx
            .chunks_exact(width)
            .flat_map(|r| r[..fd].to_vec())
            .collect();
        let lr = self.cfg.learning_rate;
        let e = self
            .encoders
            .as_mut()
            .expect("an encoder step needs encoders");
        let (enc, opt) = match net {
            Net::Actor => (&e.actor, &mut e.actor_opt),
            Net::Critic => (&e.critic, &mut e.critic_opt),
            Net::Target => unreachable!("the target encoder is not trained"),
        };
        let g = enc.backward(feats, d)?;
        let mut p = enc.params();
        opt.step(&mut p, &g, lr);
        enc.set_params(&p)
    }

    /// One continuous-action gradient step on `batch` with noise `eps_pi`
    /// (for `s`) and `eps_next` (for `s′`), each `[B · act_dim]`.
    pub(crate) fn update_continuous(
        &mut self,
        batch: &Batch,
        eps_pi: &[f32],
        eps_next: &[f32],
    ) -> Result<TrainStats> {
        let (b, fd, ad) = (batch.len, self.feat_dim, self.act_dim);
        let alpha = self.log_alpha.exp();
        let (fa, ta) = self.feats(Net::Actor, &batch.obs, b)?;
        let pi = self.squashed(&self.actor_p, &fa, eps_pi, b);
        let ent_coef_loss = self.temperature_step(&pi.logp);

        // Target.
        let (fan, _) = self.feats(Net::Actor, &batch.next_obs, b)?;
        let next = self.squashed(&self.actor_p, &fan, eps_next, b);
        let (ftn, _) = self.feats(Net::Target, &batch.next_obs, b)?;
        let xn = concat_rows(&ftn, fd, &next.a, ad, b);
        let (t1, t2) = self.twin_forward(&self.target_p, &xn, b);
        let (t1, t2) = (t1.last().unwrap(), t2.last().unwrap());
        let gamma = self.cfg.gamma as f32;
        let y: Vec<f32> = (0..b)
            .map(|i| {
                let v = t1[i].min(t2[i]) - alpha * next.logp[i];
                batch.rewards[i] + (1.0 - batch.dones[i]) * gamma * v
            })
            .collect();

        // Critics.
        let (fc, tc) = self.feats(Net::Critic, &batch.obs, b)?;
        let x = concat_rows(&fc, fd, &batch.actions, ad, b);
        let (critic_loss, grad, dx) = self.critic_grad(&x, b, &y, |_| 0, tc.is_some());
        let lr = self.cfg.learning_rate;
        self.critic_opt.step(&mut self.critic_p, &grad, lr);
        if let (Some(t), Some(dx)) = (&tc, &dx) {
            self.encoder_step(Net::Critic, t, dx, fd + ad)?;
        }

        // Actor, through the updated critics (and their updated encoder).
        let fc = match tc {
            Some(_) => self.feats(Net::Critic, &batch.obs, b)?.0,
            None => fc,
        };
        let (actor_loss, grad, dx) =
            self.actor_grad_continuous(&fc, &pi, eps_pi, alpha, ta.is_some());
        self.actor_opt.step(&mut self.actor_p, &grad, lr);
        if let (Some(t), Some(dx)) = (&ta, &dx) {
            self.encoder_step(Net::Actor, t, dx, fd)?;
        }

        self.finish_step()?;
        Ok(TrainStats {
            critic_loss,
            actor_loss,
            ent_coef: alpha as f64,
            ent_coef_loss,
            entropy: -(pi.logp.iter().map(|&v| v as f64).sum::<f64>()) / b as f64,
        })
    }

    /// One discrete-action gradient step on `batch` (Christodoulou 2019).
    pub(crate) fn update_discrete(&mut self, batch: &Batch) -> Result<TrainStats> {
        let (b, fd, n_act) = (batch.len, self.feat_dim, self.n_actions);
        let alpha = self.log_alpha.exp();
        let (fa, ta) = self.feats(Net::Actor, &batch.obs, b)?;
        let z = self.actor.forward(&self.actor_p, &fa, b);
        let (p, lp) = softmax_rows(z.last().unwrap(), n_act);
        let plogp: Vec<f32> = (0..b)
            .map(|i| {
                (0..n_act)
                    .map(|k| p[i * n_act + k] * lp[i * n_act + k])
                    .sum()
            })
            .collect();
        let ent_coef_loss = self.temperature_step(&plogp);

        // Target: the soft state value of s′ under π.
        let (fan, _) = self.feats(Net::Actor, &batch.next_obs, b)?;
        let zn = self.actor.forward(&self.actor_p, &fan, b);
        let (pn, lpn) = softmax_rows(zn.last().unwrap(), n_act);
        let (ftn, _) = self.feats(Net::Target, &batch.next_obs, b)?;
        let (t1, t2) = self.twin_forward(&self.target_p, &ftn, b);
        let (t1, t2) = (t1.last().unwrap(), t2.last().unwrap());
        let gamma = self.cfg.gamma as f32;
        let y: Vec<f32> = (0..b)
            .map(|i| {
                let v: f32 = (0..n_act)
                    .map(|k| {
                        let j = i * n_act + k;
                        pn[j] * (t1[j].min(t2[j]) - alpha * lpn[j])
                    })
                    .sum();
                batch.rewards[i] + (1.0 - batch.dones[i]) * gamma * v
            })
            .collect();

        let (fc, tc) = self.feats(Net::Critic, &batch.obs, b)?;
        let acts = &batch.actions;
        let (critic_loss, grad, dx) =
            self.critic_grad(&fc, b, &y, |i| acts[i] as usize, tc.is_some());
        let lr = self.cfg.learning_rate;
        self.critic_opt.step(&mut self.critic_p, &grad, lr);
        if let (Some(t), Some(dx)) = (&tc, &dx) {
            self.encoder_step(Net::Critic, t, dx, fd)?;
        }

        // Actor: expectation over the categorical, updated critics.
        let fc = match tc {
            Some(_) => self.feats(Net::Critic, &batch.obs, b)?.0,
            None => fc,
        };
        let (actor_loss, grad, dx) = self.actor_grad_discrete(&fc, &z, alpha, ta.is_some());
        self.actor_opt.step(&mut self.actor_p, &grad, lr);
        if let (Some(t), Some(dx)) = (&ta, &dx) {
            self.encoder_step(Net::Actor, t, dx, fd)?;
        }

        self.finish_step()?;
        Ok(TrainStats {
            critic_loss,
            actor_loss,
            ent_coef: alpha as f64,
            ent_coef_loss,
            entropy: -(plogp.iter().map(|&v| v as f64).sum::<f64>()) / b as f64,
        })
    }
}

/// Which network's view of an observation [`Sac::feats`] computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Net {
    /// The actor (its own encoder).
    Actor,
    /// The critics (their shared encoder).
    Critic,
    /// The target critics (the target encoder).
    Target,
}
