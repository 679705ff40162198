//! DARL (thesis §3.3), faithful: its detector and its adapter.
//!
//! **Detection.** Policy detection: after every update d_c (Eq. 3.5, the
//! actor's weight matrices) enters nsrl-detect's `policy-distance` detector
//! (FIFO window of S = `policy_window` updates, alarm outside μ ± 3σ).
//! Episodic detection: every finished episode's states enter the `mmd`
//! detector (unbiased MMD², RBF kernel with median heuristic, the last w
//! episodes against the w before, permutation p-value, alarm at p < α).
//! The joint rule (Fig. 3.8) declares a change when both alarms fired
//! within `joint_within_updates` updates of each other, then waits
//! `refractory_episodes` episodes. Choices where the thesis is silent:
//! w = 5 episodes per side, 200 states per side, 200 permutations that move
//! whole episodes (nsrl-detect's default: single-state permutations reject on
//! 58 % of stationary episodes, findings/darl-cartpole-study.md), both
//! alarms consumed by a declaration.
//!
//! **Adaptation** (Eq. 3.11–3.12, SPEC.md §4). At a declared change the
//! outgoing policy's parameters θ_k and a sample M_k of its most recent
//! states (`memory_states`) are stored. Before each later update,
//! d_k^(c) = Π_l(1 + ‖W_l − W_{k,l}‖/‖W_{k,l}‖) (actor weight matrices) and
//! d_k^(m) = −MMD²(M_k, rollout states)/max, where max is the largest MMD²
//! seen so far in the run (clamped to [−1, 0]: the most distant stored
//! policy, or the most distant moment, gives −1, no direction constraint).
//! Every minibatch gradient g is then replaced by the solution of
//! `nsrl_agents::adapters::darl::darl_gradient` with g_k = the PPO loss's
//! gradient at θ_k on the same minibatch; which path the solver took is
//! counted (`full`, `norm_dropped`, `fallback`).
//!
//! **What it reaches** (`chapter3-cartpole`, 5 seeds, 1500 episodes,
//! tolerance 25): F1 0.10 against the thesis's 1.0, 5.0 false alarms per
//! run, detected points e.g. {260, 319, 764, 904, 1012, 1026} for seed 0
//! against the thesis's {508, 1021}. The Table 3.4 ablation (2 seeds):
//! joint 0.12, policy-only 0.05 (20.5 false alarms per run), episodic-only
//! 0.04 (73 per run); the thesis has 1.0, 0.36, 0.57. The joint rule does
//! what the thesis says it does (it filters most of either detector's false
//! alarms), but neither signal separates an environment change from the
//! policy's own learning on a standard PPO: d_c is heavy-tailed and does not
//! spike at the first change, and the episodic MMD also rejects whenever the
//! policy moves (findings/darl-cartpole-study.md found the same, F1 ≤ 0.39
//! for any combination). The adapter itself works as specified: with the
//! true change points (`darl-oracle`) every minibatch after a change goes
//! through the solver (about 77 % solved with the norm constraints, the
//! rest with them dropped as infeasible, none falling back to g).

use nsrl_agents::adapters::darl::{darl_gradient, DarlOutcome, DarlRef};
use nsrl_agents::hook::{GradContext, UpdateHook};
use nsrl_agents::layout::{layer_deltas, policy_change};
use nsrl_agents::ppo::Ppo;
use nsrl_agents::rollout::Rollout;
use nsrl_detect::detectors::mmd::{EpisodicMmd, EpisodicMmdConfig};
use nsrl_detect::detectors::policy_distance::{PolicyDistance, PolicyDistanceConfig};
use nsrl_detect::stats::mmd::{median_heuristic, mmd2_unbiased};
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{Adapter, AdapterCounters, ChangeContext, ChangeDetector, Declared, Evidence};
use crate::experiment::config::DarlOptions;
use crate::experiment::ExperimentError;

/// Which of DARL's detection rules is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Policy and episodic alarms within `joint_within_updates` (DARL).
    Joint,
    /// Policy alarms alone (Table 3.4 ablation).
    PolicyOnly,
    /// Episodic alarms alone (Table 3.4 ablation).
    EpisodicOnly,
}

/// DARL's detector.
pub struct DarlDetector {
    mode: Mode,
    policy: PolicyDistance,
    mmd: EpisodicMmd,
    within: u64,
    refractory: u64,
    last_policy: Option<(u64, f64)>,
    last_mmd: Option<(u64, Option<f64>, Option<f64>)>,
    blocked_until: u64,
}

fn det_err(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Invalid(format!("detector: {e}"))
}

impl DarlDetector {
    /// A detector with the experiment's DARL options.
    pub fn new(o: &DarlOptions, mode: Mode, seed: u64) -> Result<Self, ExperimentError> {
        let policy = PolicyDistanceConfig {
            window: o.policy_window,
            k: o.policy_k,
        }
        .build(seed)
        .map_err(det_err)?;
        let mmd = EpisodicMmdConfig {
            window: o.mmd_episodes,
            max_per_side: o.mmd_max_states,
            permutations: o.mmd_permutations,
            alpha: o.mmd_alpha,
            ..EpisodicMmdConfig::default()
        }
        .build(seed)
        .map_err(det_err)?;
        Ok(Self {
            mode,
            policy,
            mmd,
            within: o.joint_within_updates,
            refractory: o.refractory_episodes,
            last_policy: None,
            last_mmd: None,
            blocked_until: 0,
        })
    }
}

impl ChangeDetector for DarlDetector {
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>, ExperimentError> {
        if self.mode != Mode::EpisodicOnly {
            let d = self.policy.update(ev.d_c);
            if d.changed {
                self.last_policy = Some((ev.update, ev.d_c));
            }
        }
        if self.mode != Mode::PolicyOnly {
            for ep in ev.new_episodes {
                if ep.states.is_empty() {
                    continue;
                }
                let d = self.mmd.update(&ep.states).map_err(det_err)?;
                if d.changed {
                    self.last_mmd = Some((ev.update, d.p_value, d.score));
                }
            }
        }
        // Forget alarms too old to be joined.
        let fresh = |u: u64| ev.update.saturating_sub(u) <= self.within;
        if self.last_policy.is_some_and(|(u, _)| !fresh(u)) {
            self.last_policy = None;
        }
        if self.last_mmd.is_some_and(|(u, _, _)| !fresh(u)) {
            self.last_mmd = None;
        }
        let decl = match self.mode {
            Mode::Joint => match (self.last_policy, self.last_mmd) {
                (Some((_, dc)), Some((_, p, s))) => Some(Declared {
                    p_value: p,
                    score: s,
                    extent: Some(dc),
                }),
                _ => None,
            },
            Mode::PolicyOnly => self.last_policy.map(|(_, dc)| Declared {
                p_value: None,
                score: Some(dc),
                extent: Some(dc),
            }),
            Mode::EpisodicOnly => self.last_mmd.map(|(_, p, s)| Declared {
                p_value: p,
                score: s,
                extent: s,
            }),
        };
        if decl.is_some() {
            self.last_policy = None;
            self.last_mmd = None;
            if ev.episodes_done < self.blocked_until {
                return Ok(None);
            }
            self.blocked_until = ev.episodes_done + self.refractory;
        }
        Ok(decl)
    }
}

/// One stored policy.
struct Memory {
    theta: Vec<f32>,
    states: Vec<Vec<f64>>,
    d_c: f64,
    d_m: f64,
}

/// DARL's adapter.
pub struct DarlAdapter {
    memories: Vec<Memory>,
    max_memories: usize,
    memory_states: usize,
    rng: ChaCha8Rng,
    mmd_max: f64,
    norm_constraint: bool,
    counters: AdapterCounters,
}

impl DarlAdapter {
    /// An adapter with no stored policy yet; `norm_constraint` switches
    /// Eq. 3.12 on (DARL as written) or off (direction constraints only).
    pub fn new(o: &DarlOptions, _ppo: &Ppo, seed: u64, norm_constraint: bool) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(77);
        Self {
            memories: Vec::new(),
            max_memories: o.max_memories,
            memory_states: o.memory_states,
            rng,
            mmd_max: 0.0,
            norm_constraint,
            counters: AdapterCounters::default(),
        }
    }

    fn subsample(&mut self, xs: &[Vec<f64>], n: usize) -> Vec<Vec<f64>> {
        if xs.len() <= n {
            return xs.to_vec();
        }
        let mut idx = sample(&mut self.rng, xs.len(), n).into_vec();
        idx.sort_unstable();
        idx.into_iter().map(|i| xs[i].clone()).collect()
    }
}

impl UpdateHook for DarlAdapter {
    fn on_gradient(&mut self, ctx: &mut GradContext<'_>) -> nsrl_agents::Result<()> {
        if self.memories.is_empty() {
            return Ok(());
        }
        let mut grads = Vec::with_capacity(self.memories.len());
        for m in &self.memories {
            grads.push(ctx.loss_grad_with(&m.theta)?.grad);
        }
        let refs: Vec<DarlRef<'_>> = self
            .memories
            .iter()
            .zip(&grads)
            .map(|(m, g)| DarlRef {
                grad: g,
                d_m: m.d_m,
                d_c: self.norm_constraint.then_some(m.d_c),
            })
            .collect();
        let sol = darl_gradient(ctx.grad, &refs)
            .map_err(|e| nsrl_agents::AgentError::Hook(e.to_string()))?;
        match sol.outcome {
            DarlOutcome::Full => self.counters.full += 1,
            DarlOutcome::NormDropped => self.counters.norm_dropped += 1,
            DarlOutcome::FallbackToG => self.counters.fallback += 1,
            DarlOutcome::Unconstrained => {}
        }
        ctx.grad.copy_from_slice(&sol.grad);
        Ok(())
    }
}

impl Adapter for DarlAdapter {
    fn before_update(&mut self, ppo: &Ppo, rollout: &Rollout) -> Result<(), ExperimentError> {
        if self.memories.is_empty() {
            return Ok(());
        }
        let od = rollout.obs_dim.max(1);
        let current: Vec<Vec<f64>> = rollout
            .obs
            .chunks(od)
            .map(|r| r.iter().map(|x| *x as f64).collect())
            .collect();
        let n = self.memory_states;
        let current = self.subsample(&current, n);
        let layout = ppo.layout();
        for m in &mut self.memories {
            m.d_c = policy_change(&layer_deltas(layout, &m.theta, ppo.params())).max(1.0);
            let pooled: Vec<&[f64]> = m
                .states
                .iter()
                .chain(&current)
                .map(|r| r.as_slice())
                .collect();
            let sigma = median_heuristic(&pooled);
            let d = mmd2_unbiased(&m.states, &current, sigma).max(0.0);
            self.mmd_max = self.mmd_max.max(d);
            m.d_m = if self.mmd_max > 0.0 {
                (-d / self.mmd_max).clamp(-1.0, 0.0)
            } else {
                0.0
            };
        }
        Ok(())
    }

    fn on_change(&mut self, ppo: &mut Ppo, ctx: &ChangeContext<'_>) -> Result<(), ExperimentError> {
        let n = self.memory_states;
        let states = self.subsample(ctx.recent_states, n);
        if self.memories.len() == self.max_memories {
            self.memories.remove(0);
        }
        self.memories.push(Memory {
            theta: ppo.snapshot(),
            states,
            d_c: 1.0,
            d_m: 0.0,
        });
        self.counters.changes += 1;
        Ok(())
    }

    fn counters(&self) -> AdapterCounters {
        self.counters.clone()
    }
}
