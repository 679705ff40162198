//! `odcp`: ODCP (SOURCES.md) — a Dirichlet likelihood-ratio test on
//! compositional data as the detector; restart the network on a detection.
//!
//! Choice where the source is silent: the detector is fed one vector per
//! finished episode (the episode's mean state; per-step feeding at about
//! 500 k steps a run with a permutation test per step is not affordable).

use nsrl_agents::learner::Learner;
use nsrl_detect::detectors::odcp::{Odcp as OdcpTest, OdcpConfig};
use serde::{Deserialize, Serialize};

use crate::config::{check_test, int_in, ExperimentConfig};
use crate::error::Result;
use crate::gradient::{
    det_err, Adapter, ChangeDetector, Evidence, GradientMethodDef, MethodOptions,
};
use crate::method::{Declared, RunContext, Thesis};
use crate::methods::restart::RestartAdapter;
use crate::thesis::{table3_row, table4_col, Table3Row};

/// ODCP's options (`[method.odcp]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdcpOptions {
    /// Significance level (0.05). (0, 1).
    pub alpha: f64,
    /// Permutations (the authors use 1000; fewer keep a run affordable).
    /// 10..=100_000.
    pub permutations: usize,
    /// Episodes after a detection with no new detection.
    pub refractory_episodes: u64,
}

impl Default for OdcpOptions {
    fn default() -> Self {
        Self {
            alpha: 0.05,
            permutations: 200,
            refractory_episodes: 25,
        }
    }
}

impl MethodOptions for OdcpOptions {
    fn check(&self, key: &str) -> Result<()> {
        check_test(key, self.alpha, self.permutations)?;
        int_in(
            &format!("method.{key}.refractory_episodes"),
            self.refractory_episodes,
            0,
            100_000,
        )
    }
}

/// ODCP's Dirichlet test on per-episode mean states.
pub struct OdcpDetector {
    det: OdcpTest,
    refractory: u64,
    blocked_until: u64,
}

impl OdcpDetector {
    /// A detector with the method's options.
    pub fn new(o: &OdcpOptions, seed: u64) -> Result<Self> {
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
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>> {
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

/// The `odcp` method.
pub struct Odcp;

impl GradientMethodDef for Odcp {
    type Options = OdcpOptions;
    fn name(&self) -> &'static str {
        "odcp"
    }
    fn summary(&self) -> &'static str {
        "ODCP: Dirichlet likelihood-ratio detector + restart"
    }
    fn detector(&self, o: &OdcpOptions, ctx: &RunContext<'_>) -> Result<Box<dyn ChangeDetector>> {
        Ok(Box::new(OdcpDetector::new(o, ctx.seed)?))
    }
    fn adapter(
        &self,
        _: &OdcpOptions,
        _: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        Ok(Box::new(RestartAdapter::default()))
    }
    fn thesis(&self, config: &ExperimentConfig, _: &OdcpOptions, label: &str) -> Thesis {
        // Tables 5.1 and 5.3 (Chapter 5's experiments).
        if let Some(f1) = crate::thesis::table5_f1(config, label) {
            return Thesis {
                f1: Some(f1),
                detected: None,
            };
        }
        // Table 4.1 (its corridor and defend cells are lost in the thesis's text).
        if let (Some(col), "odcp") = (table4_col(config), label) {
            return Thesis {
                f1: col.pick([Some(0.55), Some(0.37), None, None]),
                detected: None,
            };
        }
        // Table 3.3.
        let f1 = match (table3_row(config), label) {
            (Some(Table3Row::CartPole), "odcp") => 0.67,
            (Some(Table3Row::LunarLander), "odcp") => 0.5,
            (Some(Table3Row::MiniGrid), "odcp") => 0.4,
            (Some(Table3Row::ViZDoom), "odcp") => 0.4,
            _ => return Thesis::default(),
        };
        Thesis {
            f1: Some(f1),
            detected: None,
        }
    }
    fn est_run_s(&self) -> f64 {
        12.0
    }
}
