//! `crl-unsup`: CRL-Unsup (SOURCES.md) — reward moving averages, short
//! minus long below a threshold, as the change trigger; EWC consolidates
//! on a trigger.
//!
//! Choices where the sources are silent: the detector is fed, per update,
//! the mean return of the episodes that finished in that update
//! (CartPole's per-step reward is always 1, so the authors' per-update
//! reward would be constant); updates where no episode finished feed
//! nothing. The threshold is in raw return units (the authors' `all`
//! setting: −100). EWC accumulates the diagonal Fisher from the squared
//! minibatch gradients of the current stage and consolidates at each
//! trigger.

use std::collections::BTreeMap;

use nsrl_agents::adapters::ewc::Ewc;
use nsrl_agents::hook::{GradContext, UpdateHook};
use nsrl_agents::learner::Learner;
use nsrl_detect::detectors::crl_unsup::{CrlUnsup as CrlUnsupRule, CrlUnsupConfig};
use serde::{Deserialize, Serialize};

use crate::config::{int_in, real, ExperimentConfig};
use crate::error::{ExperimentError, Result};
use crate::gradient::{
    det_err, Adapter, ChangeContext, ChangeDetector, Evidence, GradientMethodDef, MethodOptions,
};
use crate::method::{Declared, RunContext, Thesis};
use crate::thesis::{table3_row, table4_col, Table3Row};

/// CRL-Unsup's options (`[method.crl-unsup]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CrlUnsupOptions {
    /// Short moving-average window, updates (6). 1..=10_000.
    pub short: usize,
    /// Long moving-average window, updates (50). short+1..=100_000.
    pub long: usize,
    /// Trigger when short − long < threshold (negative).
    pub threshold: f64,
    /// EWC penalty weight λ (≥ 0).
    pub ewc_lambda: f64,
    /// Fisher entries are clamped to [0, fisher_clamp].
    pub fisher_clamp: f64,
    /// Episodes after a trigger with no new trigger. 0..=100_000.
    pub refractory_episodes: u64,
}

impl Default for CrlUnsupOptions {
    fn default() -> Self {
        Self {
            short: 6,
            long: 50,
            threshold: -100.0,
            ewc_lambda: 1e6,
            fisher_clamp: 1e-6,
            refractory_episodes: 25,
        }
    }
}

impl MethodOptions for CrlUnsupOptions {
    fn check(&self, key: &str) -> Result<()> {
        let f = |n: &str| format!("method.{key}.{n}");
        int_in(&f("short"), self.short, 1, 10_000)?;
        if !(self.short + 1..=100_000).contains(&self.long) {
            return Err(ExperimentError::field(
                &f("long"),
                self.long,
                "short+1..=100000",
            ));
        }
        let t = self.threshold;
        real(
            &f("threshold"),
            t,
            t < 0.0 && t.is_finite(),
            "a finite number < 0",
        )?;
        let l = self.ewc_lambda;
        real(
            &f("ewc_lambda"),
            l,
            l >= 0.0 && l.is_finite(),
            "a finite number >= 0",
        )?;
        let c = self.fisher_clamp;
        real(
            &f("fisher_clamp"),
            c,
            c > 0.0 && c.is_finite(),
            "a finite number > 0",
        )?;
        int_in(
            &f("refractory_episodes"),
            self.refractory_episodes,
            0,
            100_000,
        )
    }
}

/// CRL-Unsup's trigger on per-update mean returns.
pub struct CrlUnsupDetector {
    det: CrlUnsupRule,
    refractory: u64,
    blocked_until: u64,
}

impl CrlUnsupDetector {
    /// A detector with the method's options.
    pub fn new(o: &CrlUnsupOptions) -> Result<Self> {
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
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>> {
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

/// EWC's adapter (CRL-Unsup).
pub struct EwcAdapter {
    ewc: Ewc,
    changes: u64,
}

impl EwcAdapter {
    /// An adapter for `n_params` parameters.
    pub fn new(o: &CrlUnsupOptions, n_params: usize) -> Result<Self> {
        let ewc = Ewc::new(n_params, o.ewc_lambda, o.fisher_clamp)
            .map_err(|e| ExperimentError::Invalid(format!("crl_unsup: {e}")))?;
        Ok(Self { ewc, changes: 0 })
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
    fn on_change(&mut self, learner: &mut dyn Learner, _: &ChangeContext<'_>) -> Result<()> {
        self.ewc
            .consolidate(learner.params())
            .map_err(|e| ExperimentError::Invalid(format!("crl_unsup: {e}")))?;
        self.changes += 1;
        Ok(())
    }

    fn counters(&self) -> BTreeMap<String, u64> {
        BTreeMap::from([("changes".to_string(), self.changes)])
    }
}

/// The `crl-unsup` method.
pub struct CrlUnsup;

impl GradientMethodDef for CrlUnsup {
    type Options = CrlUnsupOptions;
    fn name(&self) -> &'static str {
        "crl-unsup"
    }
    fn summary(&self) -> &'static str {
        "CRL-Unsup: reward moving-average detector + EWC"
    }
    fn detector(&self, o: &CrlUnsupOptions, _: &RunContext<'_>) -> Result<Box<dyn ChangeDetector>> {
        Ok(Box::new(CrlUnsupDetector::new(o)?))
    }
    fn adapter(
        &self,
        o: &CrlUnsupOptions,
        _: &RunContext<'_>,
        learner: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        Ok(Box::new(EwcAdapter::new(o, learner.params().len())?))
    }
    fn thesis(&self, config: &ExperimentConfig, _: &CrlUnsupOptions, label: &str) -> Thesis {
        // Tables 5.1 and 5.3 (Chapter 5's experiments).
        if let Some(f1) = crate::thesis::table5_f1(config, label) {
            return Thesis {
                f1: Some(f1),
                detected: None,
            };
        }
        // Table 4.1 (ViZDoom; F1 only).
        if let (Some(col), "crl-unsup") = (table4_col(config), label) {
            return Thesis {
                f1: col.pick([Some(0.80), Some(0.35), Some(0.67), Some(0.72)]),
                detected: None,
            };
        }
        // Tables 3.3 and 3.5.
        let (f1, detected) = match (table3_row(config), label) {
            (Some(Table3Row::CartPole), "crl-unsup") => (1.0, "{502, 1003}"),
            (Some(Table3Row::LunarLander), "crl-unsup") => (0.67, "{504, 1017}"),
            // Table 3.5 has no MiniGrid or ViZDoom row.
            (Some(Table3Row::MiniGrid), "crl-unsup") | (Some(Table3Row::ViZDoom), "crl-unsup") => {
                (1.0, "")
            }
            _ => return Thesis::default(),
        };
        Thesis {
            f1: Some(f1),
            detected: (!detected.is_empty()).then(|| detected.into()),
        }
    }
    fn est_run_s(&self) -> f64 {
        12.0
    }
}
