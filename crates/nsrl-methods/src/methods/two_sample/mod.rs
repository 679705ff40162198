//! `perm-kl` and `wmmd`: Table 4.1's detection baselines ("a permutation
//! test using KL divergence", "a two-sample test using weighted MMD"), run
//! as BADA's detector is — consecutive windows of at least `min_episodes`
//! finished episodes, embedded by the same Φ — with their own statistic in
//! place of W₁ ([`crate::methods::bada::WindowTest`]), and a restart at
//! each detection (the thesis does not say what adapts after these
//! detectors; restart is the plainest, as for ODCP). Same windows, same
//! embeddings, same permutations: the tables compare the statistics.

use nsrl_agents::bgpg::embedding::EmbeddingConfig;
use nsrl_agents::learner::Learner;
use serde::{Deserialize, Serialize};

use crate::config::{int_in, ExperimentConfig};
use crate::error::Result;
use crate::gradient::{Adapter, ChangeDetector, GradientMethodDef, MethodOptions};
use crate::method::{RunContext, Thesis};
use crate::methods::bada::{check_window, BadaDetector, WindowSettings, WindowTest};
use crate::methods::bgpg::option_err;
use crate::methods::restart::RestartAdapter;
use crate::thesis::table4_col;

/// The options of `perm-kl` and `wmmd` (`[method.perm-kl]`, `[method.wmmd]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TwoSampleOptions {
    /// Alarm at p ≤ alpha. (0, 1).
    pub alpha: f64,
    /// Permutations. 10 … 100 000.
    pub permutations: usize,
    /// Windows after an alarm with no new alarm.
    pub refractory_windows: u64,
    /// Episodes per window (at least). 1 … 10 000.
    pub min_episodes: usize,
    /// Φ (as BGPG's `embedding`).
    pub embedding: EmbeddingConfig,
}

impl Default for TwoSampleOptions {
    fn default() -> Self {
        Self {
            alpha: 0.05,
            permutations: 200,
            refractory_windows: 0,
            min_episodes: 10,
            embedding: EmbeddingConfig::default(),
        }
    }
}

impl TwoSampleOptions {
    fn window(&self) -> WindowSettings {
        WindowSettings {
            alpha: self.alpha,
            permutations: self.permutations,
            refractory_windows: self.refractory_windows,
            min_episodes: self.min_episodes,
        }
    }
}

impl MethodOptions for TwoSampleOptions {
    fn check(&self, key: &str) -> Result<()> {
        check_window(key, &self.window())?;
        // k-NN KL with k = 1 needs two rows on the tested side.
        int_in(
            &format!("method.{key}.min_episodes"),
            self.min_episodes,
            2,
            10_000,
        )?;
        self.embedding
            .check(&format!("method.{key}.embedding"))
            .map_err(option_err)
    }
}

/// `perm-kl` (`TwoSample(WindowTest::Kl)`) or `wmmd` (`TwoSample(WindowTest::Wmmd)`).
pub struct TwoSample(pub WindowTest);

impl GradientMethodDef for TwoSample {
    type Options = TwoSampleOptions;
    fn name(&self) -> &'static str {
        match self.0 {
            WindowTest::Kl => "perm-kl",
            _ => "wmmd",
        }
    }
    fn summary(&self) -> &'static str {
        match self.0 {
            WindowTest::Kl => "Table 4.1's Permutation (KL): k-NN KL test on BADA's episode-embedding windows + restart",
            _ => "Table 4.1's WMMD: weighted-MMD test on BADA's episode-embedding windows + restart",
        }
    }
    fn detector(
        &self,
        o: &TwoSampleOptions,
        ctx: &RunContext<'_>,
    ) -> Result<Box<dyn ChangeDetector>> {
        Ok(Box::new(BadaDetector::new(
            self.0,
            &o.window(),
            &o.embedding,
            ctx,
        )?))
    }
    fn adapter(
        &self,
        _: &TwoSampleOptions,
        _: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        Ok(Box::new(RestartAdapter::default()))
    }
    fn thesis(&self, config: &ExperimentConfig, _: &TwoSampleOptions, label: &str) -> Thesis {
        // Tables 5.1 and 5.3 (Chapter 5's experiments).
        if let Some(f1) = crate::thesis::table5_f1(config, label) {
            return Thesis {
                f1: Some(f1),
                detected: None,
            };
        }
        // Table 4.1.
        let row = match (self.0, label) {
            (WindowTest::Kl, "perm-kl") => [Some(0.70), Some(0.50), Some(0.69), Some(0.50)],
            (WindowTest::Wmmd, "wmmd") => [Some(0.50), Some(0.56), Some(0.47), Some(0.62)],
            _ => return Thesis::default(),
        };
        match table4_col(config) {
            Some(col) => Thesis {
                f1: col.pick(row),
                detected: None,
            },
            None => Thesis::default(),
        }
    }
    fn est_run_s(&self) -> f64 {
        20.0
    }
}
