//! One TRPO update, as sb3-contrib's `TRPO.train`: the natural-gradient
//! policy step on the whole (shuffled, optionally sub-sampled) rollout,
//! then `n_critic_updates` epochs of Adam steps on the critic's squared
//! error over shuffled minibatches.

use rand::seq::SliceRandom;
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::cg::conjugate_gradient;
use super::natural::{critic_loss_grad, image_shape, PolicyBatch};
use super::Trpo;
use crate::error::{AgentError, Result};
use crate::hook::{GradContext, LossContext, UpdateHook};
use crate::layout::{dot, l2, layer_deltas, NetPart};
use crate::learner::{explained_variance, UpdateStats};
use crate::rollout::{Minibatch, Rollout};

/// sb3-contrib's residual tolerance of conjugate gradient (not exposed
/// there either).
pub const CG_RESIDUAL_TOL: f64 = 1e-10;

/// sb3-contrib's scale of the random start of conjugate gradient,
/// `x0 = 1e-4 · N(0, 1)` (drawn from the learner's RNG here).
pub const CG_INIT_SCALE: f32 = 1e-4;

/// What the policy step of one update did ([`Trpo::last_policy_step`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyStep {
    /// The surrogate `mean(Â · r)` at the old parameters.
    pub surrogate_before: f64,
    /// The surrogate at the accepted parameters (`surrogate_before` when
    /// the line search failed).
    pub surrogate_after: f64,
    /// Mean `KL(π_new ‖ π_old)` of the accepted step (0 when it failed, as
    /// sb3-contrib logs it).
    pub kl: f64,
    /// Mean entropy of the old policy on the batch.
    pub entropy: f64,
    /// Whether the line search accepted a step.
    pub accepted: bool,
    /// Line-search trials evaluated (1 = the full step was accepted; 0 when
    /// `sᵀ(F + λI)s` was not positive and finite, so no step was tried).
    pub line_search_steps: usize,
    /// `√(2δ / sᵀ(F + λI)s)`: the step length of the full step along `s`.
    pub max_step: f64,
    /// `sᵀ(F + λI)s`.
    pub shs: f64,
    /// The accepted multiple of `s`, `0.8^k · max_step` (0 when rejected).
    pub step_scale: f64,
    /// Conjugate-gradient iterations done.
    pub cg_iterations: usize,
    /// Norm of the policy-loss gradient after the hook.
    pub grad_norm: f64,
    /// The search direction `s ≈ (F + λI)⁻¹ ∇L` (actor part of the layout).
    pub search_direction: Vec<f32>,
    /// The policy-loss gradient after the hook (actor part; the loss is
    /// `−surrogate`, so `s` solves `(F + λI) s = −gradient`).
    pub gradient: Vec<f32>,
}

/// Inputs that replace the learner's random draws in one update, for
/// replaying another library's update step for step
/// ([`Trpo::update_replay`]; sb3-contrib's, in `tests/trpo_sb3.rs`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrpoReplay {
    /// The permutation of the rollout the policy step sees (sb3-contrib's
    /// `rollout_buffer.get(None)` shuffles too; it matters for
    /// sub-sampling and for float rounding).
    pub policy_order: Vec<usize>,
    /// The start of conjugate gradient (actor part of the layout).
    pub cg_init: Vec<f32>,
    /// One permutation of the rollout per critic epoch.
    pub critic_orders: Vec<Vec<usize>>,
}

fn permutation<R: Rng + ?Sized>(n: usize, rng: &mut R) -> Vec<usize> {
    let mut o: Vec<usize> = (0..n).collect();
    o.shuffle(rng);
    o
}

fn check_perm(o: &[usize], n: usize, what: &str) -> Result<()> {
    let mut seen = vec![false; n];
    if o.len() != n
        || !o
            .iter()
            .all(|&i| i < n && !std::mem::replace(&mut seen[i], true))
    {
        return Err(AgentError::Length {
            what: format!("{what} (a permutation of the rollout's transitions)"),
            expected: n,
            got: o.len(),
        });
    }
    Ok(())
}

impl Trpo {
    /// One TRPO update on `rollout` (advantages must be computed: rollouts
    /// from [`Trpo::collect`] are). `hook` sees the policy-loss gradient
    /// once, before conjugate gradient (see [`super`]'s "Hooks").
    pub fn update(&mut self, rollout: &Rollout, hook: &mut dyn UpdateHook) -> Result<UpdateStats> {
        self.update_with(rollout, hook, None)
    }

    /// [`Trpo::update`] with the random draws given (the policy batch's
    /// order, conjugate gradient's start, the critic's minibatch orders)
    /// instead of drawn from the learner's RNG (left untouched).
    pub fn update_replay(
        &mut self,
        rollout: &Rollout,
        hook: &mut dyn UpdateHook,
        replay: &TrpoReplay,
    ) -> Result<UpdateStats> {
        let n = rollout.len();
        check_perm(&replay.policy_order, n, "policy order")?;
        if replay.critic_orders.len() != self.cfg.n_critic_updates {
            return Err(AgentError::Length {
                what: "critic orders (one per critic epoch)".into(),
                expected: self.cfg.n_critic_updates,
                got: replay.critic_orders.len(),
            });
        }
        for o in &replay.critic_orders {
            check_perm(o, n, "critic order")?;
        }
        let na = self.layout().part_range(NetPart::Actor).end;
        if replay.cg_init.len() != na {
            return Err(AgentError::Length {
                what: "conjugate gradient's start (the actor's parameters)".into(),
                expected: na,
                got: replay.cg_init.len(),
            });
        }
        self.update_with(rollout, hook, Some(replay))
    }

    fn update_with(
        &mut self,
        rollout: &Rollout,
        hook: &mut dyn UpdateHook,
        replay: Option<&TrpoReplay>,
    ) -> Result<UpdateStats> {
        let n = rollout.len();
        if n == 0 || rollout.advantages.len() != n || rollout.returns.len() != n {
            return Err(AgentError::Length {
                what: "rollout advantages (call compute_advantages)".into(),
                expected: n,
                got: rollout.advantages.len(),
            });
        }
        let before = self.inner.theta.clone();
        let order = match replay {
            Some(r) => r.policy_order.clone(),
            None => permutation(n, &mut self.inner.rng),
        };
        let idx: Vec<usize> = order
            .iter()
            .step_by(self.cfg.sub_sampling_factor)
            .copied()
            .collect();
        let mb = rollout.minibatch(&idx);
        let step = self.policy_step(&mb, hook, replay.map(|r| r.cg_init.as_slice()))?;

        // The critic: Adam on its own entries only (sb3-contrib drops the
        // actor's gradients before `optimizer.step()`).
        let lr = self.cfg.learning_rate;
        let critic = self.critic.clone();
        let (mut vl, mut steps) = (0f64, 0usize);
        for epoch in 0..self.cfg.n_critic_updates {
            let order = match replay {
                Some(r) => r.critic_orders[epoch].clone(),
                None => permutation(n, &mut self.inner.rng),
            };
            for chunk in order.chunks(self.cfg.batch_size) {
                let cmb = rollout.minibatch(chunk);
                let (loss, g) = critic_loss_grad(self.inner.loss.net(), &self.inner.theta, &cmb)?;
                if !loss.is_finite() {
                    return Err(AgentError::NonFinite("critic loss".into()));
                }
                self.critic_adam.step(
                    &mut self.inner.theta[critic.clone()],
                    &g[critic.clone()],
                    lr,
                );
                vl += loss;
                steps += 1;
                self.opt_steps += 1;
            }
        }
        self.updates += 1;
        let stats = UpdateStats {
            policy_loss: -step.surrogate_after,
            value_loss: vl / steps.max(1) as f64,
            entropy: step.entropy,
            approx_kl: step.kl,
            clip_fraction: 0.0,
            grad_norm: step.grad_norm,
            explained_variance: explained_variance(&rollout.values, &rollout.returns),
            learning_rate: lr,
            minibatch_steps: steps,
            epochs: self.cfg.n_critic_updates,
            early_stopped: false,
            layer_deltas: layer_deltas(self.layout(), &before, &self.inner.theta),
        };
        self.last_step = Some(step);
        Ok(stats)
    }

    /// The natural-gradient step on the policy batch `mb`.
    fn policy_step(
        &mut self,
        mb: &Minibatch,
        hook: &mut dyn UpdateHook,
        cg_init: Option<&[f32]>,
    ) -> Result<PolicyStep> {
        let net = self.inner.loss.net().clone();
        let cfg = self.cfg.clone();
        let image = image_shape(&net, &self.inner.obs_space);
        let pb = PolicyBatch::new(&net, mb, cfg.normalize_advantage, image);
        let na = pb.n_actor;
        let theta_old = self.inner.theta.clone();
        let old = pb.dists(&theta_old)?;
        let lp = pb.log_probs(&old);
        let obj_old = pb.surrogate(&lp);
        let entropy = pb.entropy(&old);
        let mut g = pb.surrogate_loss_grad(&theta_old, &old, &lp)?;
        if hook.adds_loss() {
            let vars = net.vars(&theta_old)?;
            let obs = net.obs_tensor(&mb.obs, mb.len())?;
            let ctx = LossContext {
                net: &net,
                vars: &vars,
                obs: &obs,
                minibatch: mb,
            };
            if let Some(term) = hook.extra_loss(&ctx)? {
                let eg = net.flat_grad(&vars, &term.backward()?)?;
                g[..na].iter_mut().zip(&eg[..na]).for_each(|(a, e)| *a += e);
            }
        }
        let mut ctx = GradContext {
            grad: &mut g,
            params: &theta_old,
            layout: net.layout(),
            minibatch: mb,
            epoch: 0,
            index: 0,
            step: self.opt_steps,
            loss: &self.loss,
        };
        hook.on_gradient(&mut ctx)?;
        let grad_norm = l2(&g[..na]);
        if !grad_norm.is_finite() {
            return Err(AgentError::NonFinite("policy gradient".into()));
        }
        let rhs: Vec<f32> = g[..na].iter().map(|x| -x).collect();
        let x0 = match cg_init {
            Some(x) => x.to_vec(),
            None => (0..na)
                .map(|_| CG_INIT_SCALE * self.inner.rng.sample::<f32, _>(StandardNormal))
                .collect(),
        };
        let damping = cfg.cg_damping as f32;
        let fvp = |v: &[f32]| -> Result<Vec<f32>> {
            let mut f = pb.fisher_vector(&theta_old, &old, v)?;
            f.iter_mut().zip(v).for_each(|(fi, vi)| *fi += damping * vi);
            Ok(f)
        };
        let cg = conjugate_gradient(fvp, &rhs, x0, cfg.cg_max_steps, CG_RESIDUAL_TOL)?;
        let s = cg.x;
        let shs = dot(&s, &fvp(&s)?);
        let max_step = (2.0 * cfg.target_kl / shs).sqrt();
        let (mut accepted, mut tries) = (false, 0usize);
        let (mut obj_new, mut kl, mut scale_used) = (obj_old, 0.0, 0.0);
        if shs > 0.0 && max_step.is_finite() {
            let mut theta = theta_old.clone();
            let mut coeff = 1.0f64;
            for _ in 0..cfg.line_search_max_iter {
                tries += 1;
                // As torch: `old + (coeff · max_step) · s` with the scalar
                // rounded to f32.
                let scale = (coeff * max_step) as f32;
                for i in 0..na {
                    theta[i] = theta_old[i] + scale * s[i];
                }
                let d = pb.dists(&theta)?;
                let o = pb.surrogate(&pb.log_probs(&d));
                let k = pb.kl(&d, &old);
                if k < cfg.target_kl && o > obj_old {
                    accepted = true;
                    obj_new = o;
                    kl = k;
                    scale_used = coeff * max_step;
                    self.inner.theta[..na].copy_from_slice(&theta[..na]);
                    break;
                }
                coeff *= cfg.line_search_shrinking_factor;
            }
        }
        self.opt_steps += 1;
        Ok(PolicyStep {
            surrogate_before: obj_old,
            surrogate_after: obj_new,
            kl,
            entropy,
            accepted,
            line_search_steps: tries,
            max_step,
            shs,
            step_scale: scale_used,
            cg_iterations: cg.iterations,
            grad_norm,
            search_direction: s,
            gradient: g[..na].to_vec(),
        })
    }
}
