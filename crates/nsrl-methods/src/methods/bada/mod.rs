//! `bada`: BADA, faithful (thesis Ch. 4, Alg. 2–3; SPEC.md §3–§4) — the
//! behaviour detector (W₁ permutation test between consecutive updates'
//! trajectory embeddings) on the BGPG learner, and on a change the
//! repulsion F = E[R] − β·W(P_θ, P_{t−1}) + δ·W(P_θ, P_pre) (Eq. 4.9).
//!
//! * Detector ([`detector::BadaDetector`]): after each update, the
//!   episodes that finished in its rollout are embedded by Φ (the same
//!   features and seeded MLP as the learner's, [`nsrl_agents::bgpg::embedding`]);
//!   T = W₁ between them and the previous window's episodes (both embedded
//!   by the current Φ), p-value from `permutations` relabellings of whole
//!   episodes (Eq. 4.7), alarm at p ≤ `alpha`. A window is the episodes
//!   of the updates since the last test, at least `min_episodes` (10) of
//!   them.
//! * Adapter ([`adapter::BadaAdapter`]): at a change declared after update
//!   c, P_pre = the learner's batch of update c − 1 (P_{c−1}) and
//!   δ = W(P_{c−1}, P_c) between the learner's two batches (so `bada-oracle`
//!   gets a δ too), or the fixed `delta` option (Fig. 4.8's sweep). The
//!   repulsion stays until the next change replaces it: only the latest
//!   P_pre is kept.
//!
//! Thesis slips, and the choices made:
//! * Alg. 3 writes a gradient *descent* step on F, which Eq. 4.9 defines
//!   to be maximised: nsrl ascends F (PPO minimises −F).
//! * α is both the learning rate and the test's significance level in
//!   Alg. 2–3: here the significance is `alpha`, the learning rate is
//!   `[ppo]`'s.
//! * Alg. 3's no-change branch cites Eq. 5.12 (Chapter 5's): read as
//!   Eq. 4.8, the plain BGPG step.
//! * The text says P_pre and P_prev for the same set: P_pre here.
//! * The thesis gives no refractory period; `refractory_windows`
//!   (default 0, faithful) silences the detector after an alarm.

pub mod adapter;
pub mod detector;
pub mod presets;

pub use detector::{BadaDetector, WindowSettings, WindowTest};
#[cfg(test)]
mod tests;

use nsrl_agents::bgpg::BgpgConfig;
use nsrl_agents::learner::Learner;
use serde::{Deserialize, Serialize};

use crate::config::{check_test, int_in, real, ExperimentConfig};
use crate::error::Result;
use crate::gradient::{Adapter, ChangeDetector, GradientMethodDef, MethodOptions};
use crate::method::{RunContext, Thesis};
use crate::methods::bgpg::{bgpg_learner, check_bgpg};
use crate::presets::Preset;
use crate::thesis::table4_col;

/// BADA's options (`[method.bada]`, its learner in `[method.bada.bgpg]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BadaOptions {
    /// The test's significance level: alarm at p ≤ alpha. (0, 1).
    pub alpha: f64,
    /// Permutations E of the test (Eq. 4.7). 10 … 100 000.
    pub permutations: usize,
    /// Test windows after an alarm with no new alarm (0: the thesis's none).
    pub refractory_windows: u64,
    /// Episodes per test window: the episodes finished since the last test
    /// are tested once there are this many (the thesis does not say how
    /// many trajectories an update holds). 1 … 10 000.
    pub min_episodes: usize,
    /// A fixed δ ≥ 0 instead of the measured W(P_{c−1}, P_c) (Fig. 4.8).
    pub delta: Option<f64>,
    /// The BGPG learner (β, order, Φ).
    pub bgpg: BgpgConfig,
}

impl Default for BadaOptions {
    fn default() -> Self {
        Self {
            alpha: 0.05,
            permutations: 200,
            refractory_windows: 0,
            min_episodes: 10,
            delta: None,
            bgpg: BgpgConfig::default(),
        }
    }
}

impl BadaOptions {
    /// The detector's window settings.
    pub fn window(&self) -> WindowSettings {
        WindowSettings {
            alpha: self.alpha,
            permutations: self.permutations,
            refractory_windows: self.refractory_windows,
            min_episodes: self.min_episodes,
        }
    }
}

impl MethodOptions for BadaOptions {
    fn check(&self, key: &str) -> Result<()> {
        check_window(key, &self.window())?;
        check_repulsion(key, self.delta, &self.bgpg)
    }
}

/// A window test's settings in `[method.<key>]`: `alpha`, `permutations`,
/// `refractory_windows` (0 … 10⁶), `min_episodes` (1 … 10 000).
pub fn check_window(key: &str, w: &WindowSettings) -> Result<()> {
    check_test(key, w.alpha, w.permutations)?;
    int_in(
        &format!("method.{key}.refractory_windows"),
        w.refractory_windows,
        0,
        1_000_000,
    )?;
    int_in(
        &format!("method.{key}.min_episodes"),
        w.min_episodes,
        1,
        10_000,
    )
}

/// BADA's learner options in `[method.<key>]`: a fixed `delta` in 0 … 100
/// if given, and the `bgpg` table.
pub fn check_repulsion(key: &str, delta: Option<f64>, bgpg: &BgpgConfig) -> Result<()> {
    if let Some(d) = delta {
        real(
            &format!("method.{key}.delta"),
            d,
            d.is_finite() && (0.0..=100.0).contains(&d),
            "0 … 100 (or absent: the measured W)",
        )?;
    }
    check_bgpg(bgpg, &format!("method.{key}.bgpg"))
}

/// Table 4.1's F1 of BADA (basic 0.95, health 0.90, corridor 0.78, defend
/// 0.86), shown for `bada` and for `bada-plus` (held to it) when the
/// experiment runs a Chapter 4 scenario at the full budget.
pub fn bada_thesis(config: &ExperimentConfig, label: &str) -> Thesis {
    match (table4_col(config), label) {
        (Some(col), "bada" | "bada-plus") => Thesis {
            f1: col.pick([Some(0.95), Some(0.90), Some(0.78), Some(0.86)]),
            detected: None,
        },
        _ => Thesis::default(),
    }
}

/// The `bada` method (and `bada-oracle`).
pub struct Bada;

impl GradientMethodDef for Bada {
    type Options = BadaOptions;
    fn name(&self) -> &'static str {
        "bada"
    }
    fn summary(&self) -> &'static str {
        "BADA (faithful): behaviour W1 permutation test + BGPG with repulsion from the pre-change behaviour"
    }
    fn detector(&self, o: &BadaOptions, ctx: &RunContext<'_>) -> Result<Box<dyn ChangeDetector>> {
        Ok(Box::new(detector::BadaDetector::new(
            detector::WindowTest::W1,
            &o.window(),
            &o.bgpg.embedding,
            ctx,
        )?))
    }
    fn learner(&self, o: &BadaOptions, ctx: &RunContext<'_>) -> Result<Box<dyn Learner>> {
        bgpg_learner(&o.bgpg, ctx)
    }
    fn adapter(
        &self,
        o: &BadaOptions,
        _: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        Ok(Box::new(adapter::BadaAdapter::new(o.delta)))
    }
    fn presets(&self) -> Vec<Preset> {
        presets::presets()
    }
    fn thesis(&self, config: &ExperimentConfig, _: &BadaOptions, label: &str) -> Thesis {
        bada_thesis(config, label)
    }
    fn est_run_s(&self) -> f64 {
        20.0
    }
}
