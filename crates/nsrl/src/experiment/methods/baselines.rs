//! The thesis's baselines and the oracle: detectors (true change points,
//! CRL-Unsup's reward rule, ODCP's Dirichlet test) and adapters (GEM, EWC,
//! restart).
//!
//! Choices where the sources are silent (SOURCES.md has what they say):
//!
//! * **Oracle** declares a change at the first update after which episode c
//!   has started, for every true change point c, and reports episode c.
//! * **CRL-Unsup** is fed, per update, the mean return of the episodes that
//!   finished in that update (CartPole's per-step reward is always 1, so the
//!   authors' per-update reward would be constant); updates where no episode
//!   finished feed nothing. The threshold is in raw return units (the
//!   authors' `all` setting: −100). On a trigger, EWC consolidates.
//! * **ODCP** is fed one vector per finished episode (the mean state of the
//!   episode; per-step feeding at ~500 k steps a run with a permutation test
//!   per step is not affordable) and restarts the network on a detection.
//! * **GEM** stores, at each true change, up to `memory_size` transitions of
//!   the last rollout before the change (with their log-probabilities and
//!   advantages at the time) and projects every later minibatch gradient
//!   against the PPO loss's gradient on each stored memory.
//! * **EWC** accumulates the diagonal Fisher from the squared minibatch
//!   gradients of the current stage and consolidates at each trigger.

use nsrl_agents::adapters::ewc::Ewc;
use nsrl_agents::adapters::gem::{gem_project, GEM_RIDGE};
use nsrl_agents::hook::{GradContext, UpdateHook};
use nsrl_agents::ppo::{Ppo, PpoLoss};
use nsrl_agents::rollout::Minibatch;
use nsrl_detect::detectors::crl_unsup::{CrlUnsup, CrlUnsupConfig};
use nsrl_detect::detectors::odcp::{Odcp, OdcpConfig};
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{Adapter, AdapterCounters, ChangeContext, ChangeDetector, Declared, Evidence};
use crate::experiment::config::{CrlUnsupOptions, GemOptions, OdcpOptions};
use crate::experiment::ExperimentError;

fn det_err(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Invalid(format!("detector: {e}"))
}

/// Declares the true change points.
pub struct OracleDetector {
    pending: Vec<u64>,
}

impl OracleDetector {
    /// An oracle for the given change points (episodes).
    pub fn new(change_points: &[u64]) -> Self {
        let mut pending = change_points.to_vec();
        pending.sort_unstable();
        pending.reverse();
        Self { pending }
    }
}

impl ChangeDetector for OracleDetector {
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>, ExperimentError> {
        // Episode c has started once more than c episodes... or exactly c
        // finished: the next reset starts episode c.
        match self.pending.last() {
            Some(&c) if ev.episodes_done >= c => {
                self.pending.pop();
                // Several change points inside one update: declare one now,
                // the next at the following update.
                Ok(Some(Declared {
                    p_value: None,
                    score: None,
                    extent: None,
                }))
            }
            _ => Ok(None),
        }
    }
}

/// CRL-Unsup's trigger on per-update mean returns.
pub struct CrlUnsupDetector {
    det: CrlUnsup,
    refractory: u64,
    blocked_until: u64,
}

impl CrlUnsupDetector {
    /// A detector with the experiment's options.
    pub fn new(o: &CrlUnsupOptions) -> Result<Self, ExperimentError> {
        let det = CrlUnsupConfig {
            short: o.short,
            long: o.long,
            threshold: o.threshold,
        }
        .build(0)
        .map_err(det_err)?;
        Ok(Self {
            det,
            refractory: o.refractory_episodes,
            blocked_until: 0,
        })
    }
}

impl ChangeDetector for CrlUnsupDetector {
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>, ExperimentError> {
        if ev.new_episodes.is_empty() {
            return Ok(None);
        }
        let r = ev.new_episodes.iter().map(|e| e.ret).sum::<f64>() / ev.new_episodes.len() as f64;
        let d = self.det.update(r);
        if d.changed && ev.episodes_done >= self.blocked_until {
            self.blocked_until = ev.episodes_done + self.refractory;
            return Ok(Some(Declared {
                p_value: d.p_value,
                score: d.score,
                extent: d.extent,
            }));
        }
        Ok(None)
    }
}

/// ODCP's Dirichlet test on per-episode mean states.
pub struct OdcpDetector {
    det: Odcp,
    refractory: u64,
    blocked_until: u64,
}

impl OdcpDetector {
    /// A detector with the experiment's options.
    pub fn new(o: &OdcpOptions, seed: u64) -> Result<Self, ExperimentError> {
        let det = OdcpConfig {
            alpha: o.alpha,
            permutations: o.permutations,
            ..OdcpConfig::default()
        }
        .build(seed)
        .map_err(det_err)?;
        Ok(Self {
            det,
            refractory: o.refractory_episodes,
            blocked_until: 0,
        })
    }
}

impl ChangeDetector for OdcpDetector {
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>, ExperimentError> {
        let mut out = None;
        for ep in ev.new_episodes {
            if ep.states.is_empty() {
                continue;
            }
            let dim = ep.states[0].len();
            let mut mean = vec![0.0; dim];
            for s in &ep.states {
                for (m, x) in mean.iter_mut().zip(s) {
                    *m += x / ep.states.len() as f64;
                }
            }
            let d = self.det.update(&mean).map_err(det_err)?;
            if d.changed && ep.index + 1 >= self.blocked_until && out.is_none() {
                self.blocked_until = ep.index + 1 + self.refractory;
                out = Some(Declared {
                    p_value: d.p_value,
                    score: d.score,
                    extent: d.extent,
                });
            }
        }
        Ok(out)
    }
}

/// GEM's adapter.
pub struct GemAdapter {
    loss: PpoLoss,
    memories: Vec<Minibatch>,
    margin: f64,
    memory_size: usize,
    rng: ChaCha8Rng,
    counters: AdapterCounters,
}

impl GemAdapter {
    /// An adapter for `ppo`'s loss.
    pub fn new(o: &GemOptions, ppo: &Ppo, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(78);
        Self {
            loss: ppo.loss().clone(),
            memories: Vec::new(),
            margin: o.margin,
            memory_size: o.memory_size,
            rng,
            counters: AdapterCounters::default(),
        }
    }
}

impl UpdateHook for GemAdapter {
    fn on_gradient(&mut self, ctx: &mut GradContext<'_>) -> nsrl_agents::Result<()> {
        if self.memories.is_empty() {
            return Ok(());
        }
        let mut grads = Vec::with_capacity(self.memories.len());
        for m in &self.memories {
            grads.push(self.loss.loss_and_grad(ctx.params, m, None)?.grad);
        }
        let refs: Vec<&[f32]> = grads.iter().map(|g| g.as_slice()).collect();
        let p = gem_project(ctx.grad, &refs, self.margin, GEM_RIDGE)
            .map_err(|e| nsrl_agents::AgentError::Hook(e.to_string()))?;
        if p.projected {
            self.counters.projected += 1;
            ctx.grad.copy_from_slice(&p.grad);
        }
        Ok(())
    }
}

impl Adapter for GemAdapter {
    fn on_change(
        &mut self,
        _ppo: &mut Ppo,
        ctx: &ChangeContext<'_>,
    ) -> Result<(), ExperimentError> {
        if let Some(r) = ctx.previous_rollout {
            let n = r.len();
            if n > 0 {
                let k = self.memory_size.min(n);
                let mut idx = sample(&mut self.rng, n, k).into_vec();
                idx.sort_unstable();
                self.memories.push(r.minibatch(&idx));
            }
        }
        self.counters.changes += 1;
        Ok(())
    }

    fn counters(&self) -> AdapterCounters {
        self.counters.clone()
    }
}

/// EWC's adapter (CRL-Unsup).
pub struct EwcAdapter {
    ewc: Ewc,
    counters: AdapterCounters,
}

impl EwcAdapter {
    /// An adapter for `ppo`'s parameters.
    pub fn new(o: &CrlUnsupOptions, ppo: &Ppo) -> Result<Self, ExperimentError> {
        let ewc = Ewc::new(ppo.params().len(), o.ewc_lambda, o.fisher_clamp)
            .map_err(|e| ExperimentError::Invalid(format!("crl_unsup: {e}")))?;
        Ok(Self {
            ewc,
            counters: AdapterCounters::default(),
        })
    }
}

impl UpdateHook for EwcAdapter {
    fn on_gradient(&mut self, ctx: &mut GradContext<'_>) -> nsrl_agents::Result<()> {
        let hook =
            |e: nsrl_agents::adapters::AdapterError| nsrl_agents::AgentError::Hook(e.to_string());
        self.ewc.accumulate(ctx.grad).map_err(hook)?;
        self.ewc
            .add_penalty_grad(ctx.params, ctx.grad)
            .map_err(hook)?;
        Ok(())
    }
}

impl Adapter for EwcAdapter {
    fn on_change(
        &mut self,
        ppo: &mut Ppo,
        _ctx: &ChangeContext<'_>,
    ) -> Result<(), ExperimentError> {
        self.ewc
            .consolidate(ppo.params())
            .map_err(|e| ExperimentError::Invalid(format!("crl_unsup: {e}")))?;
        self.counters.changes += 1;
        Ok(())
    }

    fn counters(&self) -> AdapterCounters {
        self.counters.clone()
    }
}

/// Restart: a fresh network at each change.
#[derive(Default)]
pub struct RestartAdapter {
    counters: AdapterCounters,
}

impl UpdateHook for RestartAdapter {}

impl Adapter for RestartAdapter {
    fn on_change(
        &mut self,
        ppo: &mut Ppo,
        _ctx: &ChangeContext<'_>,
    ) -> Result<(), ExperimentError> {
        ppo.reinit();
        self.counters.changes += 1;
        Ok(())
    }

    fn counters(&self) -> AdapterCounters {
        self.counters.clone()
    }
}
