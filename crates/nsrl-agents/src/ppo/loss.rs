//! PPO's minibatch loss (clipped surrogate, value loss, entropy bonus) and
//! its gradient, by candle's autodiff or by the fused engine
//! ([`crate::fused`]).

use candle_core::Tensor;

use super::config::{GradEngine, PpoConfig};
use crate::error::{AgentError, Result};
use crate::hook::{LossContext, UpdateHook};
use crate::loss::{LossGrad, MinibatchLoss};
use crate::policy::ActorCritic;
use crate::rollout::Minibatch;

/// The PPO loss of a network (everything needed to evaluate it with any
/// parameter set of the network's layout: hooks see it as a
/// [`MinibatchLoss`]).
#[derive(Debug, Clone)]
pub struct PpoLoss {
    net: ActorCritic,
    engine: GradEngine,
    clip_range: f64,
    clip_range_vf: f64,
    vf_coef: f64,
    ent_coef: f64,
    normalize_advantage: bool,
}

impl PpoLoss {
    /// The loss of `net` with `cfg`'s coefficients and gradient engine.
    pub fn new(net: ActorCritic, cfg: &PpoConfig) -> Self {
        PpoLoss {
            net,
            engine: cfg.grad_engine,
            clip_range: cfg.clip_range,
            clip_range_vf: cfg.clip_range_vf,
            vf_coef: cfg.vf_coef,
            ent_coef: cfg.ent_coef,
            normalize_advantage: cfg.normalize_advantage,
        }
    }

    /// The network.
    pub fn net(&self) -> &ActorCritic {
        &self.net
    }

    /// The loss and its flat gradient with parameters `theta` on `mb`,
    /// including a hook's extra term when `hook` is given.
    pub fn loss_and_grad(
        &self,
        theta: &[f32],
        mb: &Minibatch,
        hook: Option<&mut dyn UpdateHook>,
    ) -> Result<LossGrad> {
        let n = self.net.layout().len();
        if theta.len() != n {
            return Err(AgentError::Length {
                what: "parameter vector".into(),
                expected: n,
                got: theta.len(),
            });
        }
        let b = mb.len();
        if b == 0 {
            return Err(AgentError::Length {
                what: "minibatch".into(),
                expected: 1,
                got: 0,
            });
        }
        let adds = hook.as_ref().is_some_and(|h| h.adds_loss());
        if self.engine == GradEngine::Fused && !adds && !self.net.has_encoder() {
            return Ok(self.fused(theta, mb));
        }
        let dev = self.net.device();
        let vars = self.net.vars(theta)?;
        let obs = self.net.obs_tensor(&mb.obs, b)?;
        let acts = self.net.actions_tensor(&mb.actions, b)?;
        let ev = self.net.evaluate(&vars, &obs, &acts)?;

        let adv = normalised(&mb.advantages, self.normalize_advantage);
        let adv_t = Tensor::from_vec(adv, b, dev)?;
        let old_lp = Tensor::from_slice(&mb.old_log_probs, b, dev)?;
        let ratio = (&ev.log_prob - &old_lp)?.exp()?;
        let c = self.clip_range;
        let surr1 = (&ratio * &adv_t)?;
        let surr2 = (ratio.clamp(1.0 - c, 1.0 + c)? * &adv_t)?;
        let policy_loss = surr1.minimum(&surr2)?.mean_all()?.neg()?;
        let ret = Tensor::from_slice(&mb.returns, b, dev)?;
        let value_loss = if self.clip_range_vf > 0.0 {
            let old_v = Tensor::from_slice(&mb.old_values, b, dev)?;
            let cv = self.clip_range_vf;
            let v_clip = (&old_v + (&ev.value - &old_v)?.clamp(-cv, cv)?)?;
            let a = (&ev.value - &ret)?.sqr()?;
            let bb = (v_clip - &ret)?.sqr()?;
            a.maximum(&bb)?.mean_all()?
        } else {
            (&ev.value - &ret)?.sqr()?.mean_all()?
        };
        let entropy = ev.entropy.mean_all()?;
        let mut loss =
            ((&policy_loss + (&value_loss * self.vf_coef)?)? - (&entropy * self.ent_coef)?)?;
        if let Some(h) = hook {
            let ctx = LossContext {
                net: &self.net,
                vars: &vars,
                obs: &obs,
                minibatch: mb,
            };
            if let Some(extra) = h.extra_loss(&ctx)? {
                loss = (loss + extra)?;
            }
        }
        let grads = loss.backward()?;
        let grad = self.net.flat_grad(&vars, &grads)?;
        let (approx_kl, clip_fraction) = ratio_stats(&ratio.to_vec1::<f32>()?, c);
        Ok(LossGrad {
            loss: loss.to_scalar::<f32>()? as f64,
            policy_loss: policy_loss.to_scalar::<f32>()? as f64,
            value_loss: value_loss.to_scalar::<f32>()? as f64,
            entropy: entropy.to_scalar::<f32>()? as f64,
            approx_kl,
            clip_fraction,
            grad,
        })
    }

    fn fused(&self, theta: &[f32], mb: &Minibatch) -> LossGrad {
        let adv = normalised(&mb.advantages, self.normalize_advantage);
        let coefs = crate::fused::Coefs {
            clip_range: self.clip_range,
            clip_range_vf: self.clip_range_vf,
            vf_coef: self.vf_coef,
            ent_coef: self.ent_coef,
        };
        let o = crate::fused::loss_and_grad(&self.net, theta, mb, &adv, &coefs);
        let (approx_kl, clip_fraction) = ratio_stats(&o.ratios, self.clip_range);
        LossGrad {
            loss: o.loss,
            policy_loss: o.policy_loss,
            value_loss: o.value_loss,
            entropy: o.entropy,
            approx_kl,
            clip_fraction,
            grad: o.grad,
        }
    }
}

impl MinibatchLoss for PpoLoss {
    fn loss_and_grad(&self, params: &[f32], mb: &Minibatch) -> Result<LossGrad> {
        PpoLoss::loss_and_grad(self, params, mb, None)
    }
}

/// `(approx KL = mean((r − 1) − log r), fraction with |r − 1| > clip)`.
fn ratio_stats(r: &[f32], clip: f64) -> (f64, f64) {
    let (mut kl, mut clipped) = (0f64, 0usize);
    for &x in r {
        let x = x as f64;
        kl += (x - 1.0) - x.ln();
        if (x - 1.0).abs() > clip {
            clipped += 1;
        }
    }
    let n = r.len().max(1) as f64;
    (kl / n, clipped as f64 / n)
}

/// Advantages normalised to mean 0 and unbiased standard deviation 1
/// (`(a − mean) / (std + 1e-8)`, as SB3); unchanged for a single sample or
/// when `on` is false.
fn normalised(a: &[f32], on: bool) -> Vec<f32> {
    if !on || a.len() < 2 {
        return a.to_vec();
    }
    let n = a.len() as f64;
    let mean = a.iter().map(|&x| x as f64).sum::<f64>() / n;
    let var = a.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let sd = var.sqrt() + 1e-8;
    a.iter().map(|&x| ((x as f64 - mean) / sd) as f32).collect()
}
