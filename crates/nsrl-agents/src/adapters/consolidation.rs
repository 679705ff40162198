//! Policy consolidation (Kaplanis, Shanahan & Clopath 2019, "Policy
//! Consolidation for Continual Reinforcement Learning"): a cascade of `N`
//! policies `π1 … πN`, where `π1` (the visible policy) acts and learns from
//! rewards and each hidden policy `π_k` (k ≥ 2) is pulled by KL terms
//! towards its neighbours' distributions at the start of the update, with
//! ever larger weights and smaller learning rates down the cascade, so the
//! deep policies remember what the visible one has forgotten and pull it
//! back.
//!
//! The loss of one update, as in the authors' code
//! (`ChristosKap/policy_consolidation`, `tc.py`, `full_kl = True`, "new"
//! KL directions), with `π^old` the policies' distributions at the start of
//! the update (recorded on the rollout's states before the first minibatch
//! and fixed through the update's epochs):
//!
//! ```text
//! L = L_PPO(π1, V)                                   (the learner's own loss)
//!   + β_1 KL(π1 ‖ π1^old) + ω12 KL(π1 ‖ π2^old)       (π1's terms)
//!   + Σ_{k≥2} [ β_k KL(π_k ‖ π_k^old) + ω KL(π_k ‖ π_{k−1}^old)
//!               + 1{k<N} KL(π_k ‖ π_{k+1}^old) ]       (the hidden terms)
//! β_k = β ω^{k−1},   lr_k = lr / ω^{k−1}
//! ```
//!
//! Each `KL(·‖·)` is a mean over the minibatch's states. The authors' paper
//! settings are [`CascadeConfig::paper`]: `N = 8`, `ω = 4`, `ω12 = 1`,
//! `β = 0.5`, all policies initialised equal to the visible one
//! (`var_init = 'equal'`), each policy's gradient clipped on its own to
//! `max_grad_norm` and stepped by its own Adam at `lr_k`.
//!
//! # Design: a hook beside an unchanged learner
//!
//! [`PolicyCascade`] is an [`UpdateHook`] and owns the hidden policies;
//! the learner (PPO) and its network stay as they are:
//!
//! * `π1` is the learner's actor, and the value network is the learner's
//!   critic (shared by the cascade, as in the authors' code: the hidden
//!   policies have no value loss);
//! * each hidden policy is a parameter vector of the learner's layout (its
//!   critic entries unused and never changed) with its own [`Adam`] over
//!   the rest (actor, and an image encoder if the network has one: each
//!   hidden policy has its own copy);
//! * [`PolicyCascade::begin_update`] (call it between collecting and
//!   updating) records every policy's outputs on the rollout's states;
//! * for every minibatch, [`UpdateHook::on_gradient`] adds the gradient of
//!   `π1`'s two terms to the learner's gradient (before the learner clips
//!   it and steps, so they are clipped together as in the authors' single
//!   loss), then steps each hidden policy on its own terms on the same
//!   minibatch. Adding the gradient rather than a loss term
//!   ([`UpdateHook::extra_loss`]) keeps PPO's fused engine; the gradient
//!   is the same. A minibatch the learner does not step (PPO's target-KL
//!   early stop) steps no hidden policy either.
//!
//! The KL gradients are computed by [`kl::kl_loss_grad`] (plain `f32` for
//! MLPs, candle's autodiff for image encoders).
//!
//! When `β_1 = 0` (`visible_kl = false` or `β = 0`) and `ω12 = 0` (or
//! `N = 1`) nothing is added to the learner's gradient: its run is the
//! plain learner's, bit for bit.
//!
//! ```
//! use nsrl_agents::adapters::consolidation::CascadeConfig;
//! let c = CascadeConfig::paper();
//! // π3 (index 2): β ω² to its own old self, ω to π2^old, 1 to π4^old.
//! assert_eq!(c.terms(2), vec![(2, 8.0), (1, 4.0), (3, 1.0)]);
//! assert_eq!(c.lr_scale(2), 1.0 / 16.0);
//! ```

pub mod kl;
#[cfg(test)]
mod tests;

use crate::adam::Adam;
use crate::error::{AgentError, Result};
use crate::hook::{GradContext, UpdateHook};
use crate::layout::{l2, NetPart};
use crate::policy::ActorCritic;
use crate::rollout::Minibatch;
use kl::{actor_outputs, kl_loss_grad, mean_kl, KlLoss, KlTarget};

use super::AdapterError;

/// The cascade's settings (see the module docs for the loss).
#[derive(Debug, Clone, PartialEq)]
pub struct CascadeConfig {
    /// Number of policies `N`, the visible one included (1..=64).
    pub depth: usize,
    /// `ω`: the weight of `KL(π_k ‖ π_{k−1}^old)` and the ratio of
    /// consecutive `β_k` and `1 / lr_k` (> 0).
    pub omega: f64,
    /// `ω12`: the weight of `KL(π1 ‖ π2^old)` (≥ 0).
    pub omega12: f64,
    /// `β`: `β_k = β ω^{k−1}` weighs `KL(π_k ‖ π_k^old)` (≥ 0).
    pub beta: f64,
    /// Whether `π1` gets its `β_1 KL(π1 ‖ π1^old)` term (the authors'
    /// PPO-KL trust region, kept here beside the learner's own clip).
    pub visible_kl: bool,
    /// Each hidden policy's gradient-norm clip (0 = off), as the learner's.
    pub max_grad_norm: f64,
    /// The hidden policies' Adam ε.
    pub adam_eps: f64,
}

impl CascadeConfig {
    /// The authors' settings: `N = 8`, `ω = 4`, `ω12 = 1`, `β = 0.5`, `π1`'s
    /// KL term on, gradient clip 0.5, Adam ε 1e-5 (baselines' PPO2).
    pub fn paper() -> Self {
        Self {
            depth: 8,
            omega: 4.0,
            omega12: 1.0,
            beta: 0.5,
            visible_kl: true,
            max_grad_norm: 0.5,
            adam_eps: 1e-5,
        }
    }

    /// Checks every field.
    pub fn check(&self) -> std::result::Result<(), AdapterError> {
        let bad = |field: &str, value: f64, allowed: &str| AdapterError::OutOfRange {
            field: field.into(),
            value,
            allowed: allowed.into(),
        };
        if !(1..=64).contains(&self.depth) {
            return Err(bad("depth", self.depth as f64, "1..=64"));
        }
        let ok = |v: f64| v >= 0.0 && v.is_finite();
        if !(self.omega > 0.0 && self.omega <= 1e3) {
            return Err(bad("omega", self.omega, "(0, 1000]"));
        }
        if !ok(self.omega12) {
            return Err(bad("omega12", self.omega12, "a finite number >= 0"));
        }
        if !ok(self.beta) {
            return Err(bad("beta", self.beta, "a finite number >= 0"));
        }
        if !ok(self.max_grad_norm) {
            return Err(bad(
                "max_grad_norm",
                self.max_grad_norm,
                "[0, inf) (0 = off)",
            ));
        }
        if !(self.adam_eps > 0.0 && self.adam_eps < 1.0) {
            return Err(bad("adam_eps", self.adam_eps, "(0, 1)"));
        }
        Ok(())
    }

    /// The KL terms of policy `k` (0-based: 0 is `π1`) as
    /// `(target policy, weight)`, each a `weight · KL(π_k ‖ π_target^old)`;
    /// terms of weight 0 are left out.
    pub fn terms(&self, k: usize) -> Vec<(usize, f64)> {
        let mut t = Vec::with_capacity(3);
        if k == 0 {
            if self.visible_kl {
                t.push((0, self.beta));
            }
            if self.depth > 1 {
                t.push((1, self.omega12));
            }
        } else {
            t.push((k, self.beta * self.omega.powi(k as i32)));
            t.push((k - 1, self.omega));
            if k + 1 < self.depth {
                t.push((k + 1, 1.0));
            }
        }
        t.retain(|&(_, w)| w > 0.0);
        t
    }

    /// The learning rate of policy `k` (0-based) over the learner's:
    /// `1 / ω^k`.
    pub fn lr_scale(&self, k: usize) -> f64 {
        self.omega.powi(-(k as i32))
    }
}

/// What the cascade has done and how far apart its policies are.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CascadeStats {
    /// Updates begun ([`PolicyCascade::begin_update`] calls).
    pub updates: u64,
    /// Minibatches on which the hidden policies were stepped.
    pub hidden_steps: u64,
    /// Minibatches on which `π1`'s KL gradient was added.
    pub visible_steps: u64,
    /// `KL(π_k^old ‖ π_{k+1}^old)` on the rollout's states at the start of
    /// the last update, for k = 1 … N−1.
    pub neighbour_kl: Vec<f64>,
    /// The same, summed over all updates.
    pub neighbour_kl_sum: Vec<f64>,
    /// `KL(π_k ‖ π_k at the start of the run)` on the rollout's states at
    /// the start of the last update, for k = 1 … N: how far each policy has
    /// moved.
    pub drift: Vec<f64>,
}

/// The hidden policies of the cascade and the hook that trains them (see
/// the module docs).
#[derive(Debug, Clone)]
pub struct PolicyCascade {
    net: ActorCritic,
    cfg: CascadeConfig,
    hidden: Vec<Vec<f32>>,
    adams: Vec<Adam>,
    initial: Vec<f32>,
    /// Per policy: its outputs `[n · od]` on the rollout at the update's start.
    old: Vec<Vec<f32>>,
    /// Per policy: its `log_std` at the update's start (Gaussian policies).
    old_log_std: Vec<Option<Vec<f32>>>,
    rows: usize,
    lr: f64,
    /// Length of the parameter prefix the hidden policies train (all but
    /// the critic, which is last in the layout).
    trained: usize,
    stats: CascadeStats,
}

impl PolicyCascade {
    /// A cascade for the learner's network `net` whose visible policy has
    /// the parameters `visible` now; every hidden policy starts equal to it.
    pub fn new(net: &ActorCritic, visible: &[f32], cfg: CascadeConfig) -> Result<Self> {
        cfg.check().map_err(|e| AgentError::Hook(e.to_string()))?;
        if visible.len() != net.layout().len() {
            return Err(AgentError::Length {
                what: "visible policy parameters".into(),
                expected: net.layout().len(),
                got: visible.len(),
            });
        }
        let n_hidden = cfg.depth - 1;
        let critic = net.layout().part_range(NetPart::Critic);
        let trained = if critic.end == visible.len() && critic.start > 0 {
            critic.start
        } else {
            visible.len()
        };
        Ok(Self {
            net: net.clone(),
            hidden: vec![visible.to_vec(); n_hidden],
            adams: vec![Adam::new(trained, cfg.adam_eps); n_hidden],
            initial: visible.to_vec(),
            old: Vec::new(),
            old_log_std: Vec::new(),
            rows: 0,
            lr: 0.0,
            trained,
            stats: CascadeStats {
                neighbour_kl: vec![0.0; n_hidden],
                neighbour_kl_sum: vec![0.0; n_hidden],
                drift: vec![0.0; cfg.depth],
                ..CascadeStats::default()
            },
            cfg,
        })
    }

    /// The settings.
    pub fn config(&self) -> &CascadeConfig {
        &self.cfg
    }

    /// The hidden policies' parameters (`π2 … πN`), in the learner's layout.
    pub fn hidden(&self) -> &[Vec<f32>] {
        &self.hidden
    }

    /// The counters and distances so far.
    pub fn stats(&self) -> &CascadeStats {
        &self.stats
    }

    /// The learner's learning rate for the update begun last (`π_k` steps
    /// at `lr · lr_scale(k)`).
    pub fn learning_rate(&self) -> f64 {
        self.lr
    }

    fn log_std_of(&self, theta: &[f32]) -> Option<Vec<f32>> {
        self.net
            .log_std_entry()
            .map(|i| self.net.layout().entries[i].slice(theta).to_vec())
    }

    /// Starts an update: records every policy's outputs on the rollout's
    /// `n` observations `obs` (the `π^old` of this update), with the visible
    /// policy's parameters `visible` as they are now, and sets the
    /// learner's learning rate `lr` for this update.
    pub fn begin_update(&mut self, visible: &[f32], obs: &[f32], n: usize, lr: f64) -> Result<()> {
        if !(lr >= 0.0 && lr.is_finite()) {
            return Err(AgentError::Hook(format!(
                "policy cascade: learning rate {lr} is not a finite number >= 0"
            )));
        }
        let mut old = Vec::with_capacity(self.cfg.depth);
        let mut old_ls = Vec::with_capacity(self.cfg.depth);
        old.push(actor_outputs(&self.net, visible, obs, n)?);
        old_ls.push(self.log_std_of(visible));
        for h in &self.hidden {
            old.push(actor_outputs(&self.net, h, obs, n)?);
            old_ls.push(self.log_std_of(h));
        }
        let kind = self.net.action_kind().clone();
        let init = actor_outputs(&self.net, &self.initial, obs, n)?;
        let init_ls = self.log_std_of(&self.initial);
        for k in 0..self.cfg.depth {
            self.stats.drift[k] = mean_kl(
                &kind,
                &old[k],
                old_ls[k].as_deref(),
                &init,
                init_ls.as_deref(),
                n,
            );
            if k + 1 < self.cfg.depth {
                let d = mean_kl(
                    &kind,
                    &old[k],
                    old_ls[k].as_deref(),
                    &old[k + 1],
                    old_ls[k + 1].as_deref(),
                    n,
                );
                self.stats.neighbour_kl[k] = d;
                self.stats.neighbour_kl_sum[k] += d;
            }
        }
        self.old = old;
        self.old_log_std = old_ls;
        self.rows = n;
        self.lr = lr;
        self.stats.updates += 1;
        Ok(())
    }

    /// The minibatch rows of each policy's recorded outputs.
    fn gathered(&self, mb: &Minibatch) -> Result<Vec<Vec<f32>>> {
        if self.old.is_empty() {
            return Err(AgentError::Hook(
                "policy cascade: begin_update was not called before the update".into(),
            ));
        }
        if mb.indices.len() != mb.len() {
            return Err(AgentError::Length {
                what: "minibatch indices".into(),
                expected: mb.len(),
                got: mb.indices.len(),
            });
        }
        if let Some(&i) = mb.indices.iter().find(|&&i| i >= self.rows) {
            return Err(AgentError::Hook(format!(
                "policy cascade: minibatch row {i} is outside the rollout begun ({} rows)",
                self.rows
            )));
        }
        let od = self.net.action_kind().output_dim();
        Ok(self
            .old
            .iter()
            .map(|o| {
                let mut g = Vec::with_capacity(mb.len() * od);
                for &i in &mb.indices {
                    g.extend_from_slice(&o[i * od..(i + 1) * od]);
                }
                g
            })
            .collect())
    }

    fn loss_of(
        &self,
        k: usize,
        theta: &[f32],
        mb: &Minibatch,
        rows: &[Vec<f32>],
    ) -> Result<Option<KlLoss>> {
        let terms = self.cfg.terms(k);
        if terms.is_empty() {
            return Ok(None);
        }
        let targets: Vec<KlTarget<'_>> = terms
            .iter()
            .map(|&(j, w)| KlTarget {
                weight: w,
                outputs: &rows[j],
                log_std: self.old_log_std[j].as_deref(),
            })
            .collect();
        kl_loss_grad(&self.net, theta, &mb.obs, mb.len(), &targets).map(Some)
    }

    /// `π1`'s terms `β_1 KL(π1 ‖ π1^old) + ω12 KL(π1 ‖ π2^old)` and their
    /// gradient at the visible parameters `visible` on `mb` (a minibatch
    /// of the rollout begun); `None` when both weights are 0.
    pub fn visible_loss_grad(&self, visible: &[f32], mb: &Minibatch) -> Result<Option<KlLoss>> {
        if self.cfg.terms(0).is_empty() {
            return Ok(None);
        }
        let rows = self.gathered(mb)?;
        self.loss_of(0, visible, mb, &rows)
    }

    /// Steps every hidden policy once on its own KL terms on `mb`, its
    /// gradient clipped to `max_grad_norm`, at `lr · lr_scale(k)`. Returns
    /// each hidden policy's loss (before the step).
    pub fn step_hidden(&mut self, mb: &Minibatch) -> Result<Vec<f64>> {
        if self.hidden.is_empty() {
            return Ok(Vec::new());
        }
        let rows = self.gathered(mb)?;
        let mut losses = Vec::with_capacity(self.hidden.len());
        for k in 1..self.cfg.depth {
            let Some(mut lg) = self.loss_of(k, &self.hidden[k - 1], mb, &rows)? else {
                losses.push(0.0);
                continue;
            };
            let norm = l2(&lg.grad);
            if !norm.is_finite() {
                return Err(AgentError::NonFinite(format!(
                    "hidden policy {}'s gradient",
                    k + 1
                )));
            }
            let max = self.cfg.max_grad_norm;
            if max > 0.0 && norm > max {
                let s = (max / (norm + 1e-6)) as f32;
                lg.grad.iter_mut().for_each(|g| *g *= s);
            }
            let lr = self.lr * self.cfg.lr_scale(k);
            let n = self.trained;
            self.adams[k - 1].step(&mut self.hidden[k - 1][..n], &lg.grad[..n], lr);
            losses.push(lg.loss);
        }
        self.stats.hidden_steps += 1;
        Ok(losses)
    }
}

impl UpdateHook for PolicyCascade {
    /// Adds `π1`'s KL gradient to the learner's, then steps the hidden
    /// policies on the same minibatch.
    fn on_gradient(&mut self, ctx: &mut GradContext<'_>) -> Result<()> {
        if let Some(v) = self.visible_loss_grad(ctx.params, ctx.minibatch)? {
            if v.grad.len() != ctx.grad.len() {
                return Err(AgentError::Length {
                    what: "the learner's gradient".into(),
                    expected: v.grad.len(),
                    got: ctx.grad.len(),
                });
            }
            for (g, d) in ctx.grad.iter_mut().zip(&v.grad) {
                *g += d;
            }
            self.stats.visible_steps += 1;
        }
        self.step_hidden(ctx.minibatch)?;
        Ok(())
    }
}
