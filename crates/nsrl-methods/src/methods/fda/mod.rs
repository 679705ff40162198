//! `fda`: FDA, faithful (thesis Ch. 5, Alg. 4–5; SPEC.md §3–§4) — the
//! DNN2GP surprise detector and the functional regulariser on a
//! representative memory, on the BGPG learner — and the baselines of
//! Tables 5.1–5.2 on the same pipeline:
//!
//! | method | surprise | at a change |
//! |---|---|---|
//! | `fda` | 2-Wasserstein | functional regulariser (Eq. 5.14) |
//! | `fda-r` | 2-Wasserstein | restart |
//! | `wda` | 2-Wasserstein | weight-space regulariser |
//! | `frcl` | symmetrised KL | functional regulariser |
//! | `fromp` | Euclidean | functional regulariser |
//!
//! Detector: [`detector::SurpriseDetector`]; adapter:
//! [`adapter::FdaAdapter`]; memory and selection strategies:
//! [`memory::Memory`]. Library pieces: [`nsrl_agents::dnn2gp`] and
//! [`nsrl_agents::adapters::functional`].
//!
//! Thesis slips, and the choices made:
//! * Eq. 5.6's "+ Λ^(d,d)" is the predictive noise, not part of the
//!   kernel (DNN2GP's code): variances are the kernel's unless `noise`.
//! * Eq. 5.13 has a trace term FROMP's regulariser has not; the thesis
//!   optimises Eq. 5.14, without it: so does nsrl (by autodiff, not the
//!   approximate gradient of Eq. 5.15).
//! * D − 1 classes in the text, D in Eq. 5.6 and DNN2GP's code: all D.
//! * With D = 2 the two classes' surprises are identical: one is tested.
//! * Eq. 5.14's "δ" is also DNN2GP's prior precision in Eq. 5.2–5.4: here
//!   the regulariser's weight is `delta` (or the detector's extent), the
//!   prior precision is `prior_precision`.
//! * δ = |1/(S̄_c − S̄_{c−1})| is unbounded (infinite when the means are
//!   equal): nsrl caps it at `max_delta`.
//! * M (the memory size), B (the batch), the prior precision and the
//!   kernel jitter are not given: M = 40, prior precision 1e-3 and jitter
//!   1e-6 are FROMP's split-MNIST defaults (SOURCES.md); B = 64.

pub mod adapter;
pub mod detector;
pub mod memory;
pub mod presets;
#[cfg(test)]
mod tests;

use nsrl_agents::bgpg::BgpgConfig;
use nsrl_agents::dnn2gp::Surprise;
use nsrl_agents::learner::Learner;
use nsrl_agents::policy::ActorCritic;
use serde::{Deserialize, Serialize};

use crate::config::{int_in, real, ExperimentConfig};
use crate::error::Result;
use crate::gradient::{learner_err, Adapter, ChangeDetector, GradientMethodDef, MethodOptions};
use crate::method::{RunContext, Thesis};
use crate::methods::bgpg::{bgpg_learner, check_bgpg};
use crate::presets::Preset;
use crate::thesis::table5_f1;
use adapter::{Adaptation, FdaAdapter, RegulariserSettings};
use detector::{SurpriseDetector, SurpriseSettings};
use memory::{Memory, Selection};

/// FDA's options (`[method.fda]`, and the same table for `fda-r`, `wda`,
/// `frcl`, `fromp`; the learner in `[method.<name>.bgpg]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FdaOptions {
    /// Welch's significance level: alarm at p < alpha. (0, 1).
    pub alpha: f64,
    /// States per update whose surprise is tested (B). 2 … 4096.
    pub batch: usize,
    /// Prior precision of the Laplace posteriors (DNN2GP's δ). 1e-8 … 1e8.
    pub prior_precision: f64,
    /// Add the predictive noise p(1 − p) to the GP variances.
    pub noise: bool,
    /// Updates after an alarm with no new alarm (0: the thesis's none).
    pub refractory_updates: u64,
    /// States in the representative memory (M). 1 … 10 000.
    pub memory: usize,
    /// How the memory is chosen.
    pub selection: Selection,
    /// A fixed regulariser weight δ instead of the detector's extent.
    /// 0 … 1000.
    pub delta: Option<f64>,
    /// The largest δ from the detector's extent. (0, 1e6].
    pub max_delta: f64,
    /// Jitter ε added to the prior's kernels. (0, 1].
    pub jitter: f64,
    /// The BGPG learner.
    pub bgpg: BgpgConfig,
}

impl Default for FdaOptions {
    fn default() -> Self {
        Self {
            alpha: 0.05,
            batch: 64,
            prior_precision: 1e-3,
            noise: false,
            refractory_updates: 0,
            memory: 40,
            selection: Selection::BoundaryReward,
            delta: None,
            max_delta: 100.0,
            jitter: 1e-6,
            bgpg: BgpgConfig::default(),
        }
    }
}

impl FdaOptions {
    /// The detector's settings with surprise `kind`.
    pub fn surprise(&self, kind: Surprise) -> SurpriseSettings {
        SurpriseSettings {
            kind,
            alpha: self.alpha,
            batch: self.batch,
            prior_precision: self.prior_precision,
            noise: self.noise,
            refractory_updates: self.refractory_updates,
        }
    }

    /// The adapter's settings for `mode`.
    pub fn regulariser(&self, mode: Adaptation) -> RegulariserSettings {
        RegulariserSettings {
            mode,
            delta: self.delta,
            max_delta: self.max_delta,
            prior_precision: self.prior_precision,
            jitter: self.jitter,
        }
    }
}

/// Checks the fields shared with `fda-plus`: `memory`, `delta`,
/// `max_delta`, `prior_precision`, `jitter`, and the `bgpg` table.
pub fn check_regulariser(key: &str, o: &FdaOptions) -> Result<()> {
    let f = |name: &str| format!("method.{key}.{name}");
    int_in(&f("memory"), o.memory, 1, 10_000)?;
    if let Some(d) = o.delta {
        real(
            &f("delta"),
            d,
            (0.0..=1000.0).contains(&d),
            "0 … 1000 (or absent: the detector's extent)",
        )?;
    }
    let m = o.max_delta;
    real(&f("max_delta"), m, m > 0.0 && m <= 1e6, "(0, 1e6]")?;
    let p = o.prior_precision;
    real(
        &f("prior_precision"),
        p,
        (1e-8..=1e8).contains(&p),
        "1e-8 … 1e8",
    )?;
    let j = o.jitter;
    real(&f("jitter"), j, j > 0.0 && j <= 1.0, "(0, 1]")?;
    check_bgpg(&o.bgpg, &f("bgpg"))
}

impl MethodOptions for FdaOptions {
    fn check(&self, key: &str) -> Result<()> {
        let a = self.alpha;
        real(
            &format!("method.{key}.alpha"),
            a,
            a > 0.0 && a < 1.0,
            "(0, 1)",
        )?;
        int_in(&format!("method.{key}.batch"), self.batch, 2, 4096)?;
        int_in(
            &format!("method.{key}.refractory_updates"),
            self.refractory_updates,
            0,
            1_000_000,
        )?;
        check_regulariser(key, self)
    }
}

/// The learner's network, as the detector and adapter read it.
pub fn policy_net(ctx: &RunContext<'_>) -> Result<ActorCritic> {
    ActorCritic::new(&ctx.config.ppo.resolve()?.net, ctx.obs_space, ctx.act_space)
        .map_err(learner_err)
}

/// The representative memory of a run.
pub fn memory_of(o: &FdaOptions, ctx: &RunContext<'_>) -> Result<Memory> {
    let gamma = ctx.config.ppo.resolve()?.gamma;
    Ok(Memory::new(
        o.memory,
        o.selection,
        gamma,
        ctx.seed ^ 0x3e3_0417,
    ))
}

/// One of the methods of this folder (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// FDA.
    Fda,
    /// FDA with restart.
    FdaR,
    /// Weight-space regulariser.
    Wda,
    /// FRCL's surprise.
    Frcl,
    /// FROMP's surprise.
    Fromp,
}

/// The `fda`, `fda-r`, `wda`, `frcl` and `fromp` methods.
pub struct Fda(pub Variant);

impl GradientMethodDef for Fda {
    type Options = FdaOptions;
    fn name(&self) -> &'static str {
        match self.0 {
            Variant::Fda => "fda",
            Variant::FdaR => "fda-r",
            Variant::Wda => "wda",
            Variant::Frcl => "frcl",
            Variant::Fromp => "fromp",
        }
    }
    fn summary(&self) -> &'static str {
        match self.0 {
            Variant::Fda => "FDA (faithful): DNN2GP W2 surprise + Welch, functional regulariser on a representative memory, on BGPG",
            Variant::FdaR => "FDA-R: FDA's surprise detector, restart at a change (BGPG)",
            Variant::Wda => "WDA: FDA's surprise detector, weight-space W2 regulariser (BGPG)",
            Variant::Frcl => "FRCL's surprise (symmetrised KL) + Welch on FDA's pipeline",
            Variant::Fromp => "FROMP's surprise (Euclidean) + Welch on FDA's pipeline",
        }
    }
    fn detector(&self, o: &FdaOptions, ctx: &RunContext<'_>) -> Result<Box<dyn ChangeDetector>> {
        let kind = match self.0 {
            Variant::Frcl => Surprise::SymmetricKl,
            Variant::Fromp => Surprise::Euclidean,
            _ => Surprise::Wasserstein,
        };
        Ok(Box::new(SurpriseDetector::new(
            &policy_net(ctx)?,
            &o.surprise(kind),
            ctx.seed,
        )?))
    }
    fn learner(&self, o: &FdaOptions, ctx: &RunContext<'_>) -> Result<Box<dyn Learner>> {
        bgpg_learner(&o.bgpg, ctx)
    }
    fn adapter(
        &self,
        o: &FdaOptions,
        ctx: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        let mode = match self.0 {
            Variant::FdaR => Adaptation::Restart,
            Variant::Wda => Adaptation::Weight,
            _ => Adaptation::Functional,
        };
        Ok(Box::new(FdaAdapter::new(
            &o.regulariser(mode),
            policy_net(ctx)?,
            memory_of(o, ctx)?,
        )?))
    }
    fn presets(&self) -> Vec<Preset> {
        if self.0 == Variant::Fda {
            presets::presets()
        } else {
            Vec::new()
        }
    }
    fn notes(&self, config: &ExperimentConfig, _: &FdaOptions) -> Vec<String> {
        // Table 5.2 (average reward per episode over the run, 10 seeds).
        let row = match (self.0, table5_f1(config, "fda")) {
            (Variant::Fda, Some(_)) => match config.env.as_str() {
                "vizdoom-basic-ns" => "BGPG -58.92, FDA-R -35.74, FDA 10.28",
                "vizdoom-corridor-ns" => "BGPG 153.16, FDA-R 203.83, FDA 255.78",
                "vizdoom-defend-ns" => "BGPG 4.89, FDA-R 3.54, FDA 5.83",
                _ => return Vec::new(),
            },
            _ => return Vec::new(),
        };
        vec![format!(
            "Thesis Table 5.2, average reward per episode: {row} (ours: cumulative reward / episodes)."
        )]
    }
    fn thesis(&self, config: &ExperimentConfig, _: &FdaOptions, label: &str) -> Thesis {
        Thesis {
            f1: table5_f1(config, label),
            detected: None,
        }
    }
    fn est_run_s(&self) -> f64 {
        40.0
    }
}
