//! `llcd`, faithful (thesis Ch. 6, Alg. 6–7): PlaNet whose change detector
//! runs in the world model's latent space, and whose adaptation pulls the
//! posterior towards the detector's predictive after a change.
//!
//! * **Detector** (Alg. 6, SPEC §3): nsrl-detect's
//!   [`BocpdDetector`] (Normal–Gamma per dimension, hazard 1/λ) fed the
//!   filter's posterior means `E[s_t | h_t, o_t]`, one point per agent step
//!   of every planned episode (random seed episodes run no filter, so give
//!   none). Rule `window-max` by default (Alg. 6: BOCPD restarts at each
//!   detection window; alarm when the window's maximum MAP run length
//!   exceeds mean + 3·std of the previous windows' maxima, at least 3 of
//!   them). The thesis's window is 1000 steps; nsrl reads that as env steps
//!   (one dm_control episode), i.e. `window_env_steps / action_repeat`
//!   agent steps per window (125 at PlaNet's cartpole repeat of 8). A
//!   change is declared at the end of the episode in which the detector
//!   alarmed.
//! * **Adaptation** (Eq. 6.12–6.14, SPEC §4): for the next
//!   `ceil(adapt_ratio × episodes)` episodes (ratio 0.1 of the run's
//!   budget: nsrl's reading of "adaptation window (ratio 0.1)"), every
//!   model update adds `beta · KL[q(s_t | h_t, o_t) ‖ p̂]`, with `p̂` the
//!   detector's predictive at the alarm moment-matched to a diagonal
//!   Gaussian ([`BocpdDetector::predictive_moments`]).
//!
//! Options: `[method.llcd]` with `window_env_steps`, `lambda`, `rule`,
//! `min_drop` (for `map-drop`), `beta`, `adapt_ratio`, `log_latents`
//! (`latents.csv`: Fig. 6.10's data), and PlaNet's
//! hyperparameters in `[method.llcd.planet]` (every field of
//! [`PlanetConfig`]; PlaNet's defaults). With `-oracle` the detector is
//! bypassed and a change is declared at each true change point (after the
//! last episode of the old stage, so the adaptation starts with the new
//! stage).

pub mod presets;
#[cfg(test)]
mod tests;

use std::collections::BTreeMap;

use nsrl_agents::planet::{LatentAnchor, PlanetConfig};
use nsrl_detect::detectors::bocpd::{BocpdConfig, BocpdDetector, BocpdRule};
use nsrl_envs::vector::VectorEnv;
use serde::{Deserialize, Serialize};

use crate::config::{parse_options, ExperimentConfig};
use crate::error::{ExperimentError, Result};
use crate::method::{Declared, Method, MethodDef, OracleMode, RunContext, StepReport};
use crate::methods::planet::{check_env, config_err, metric_values, PlanetRun, METRICS};
use crate::presets::Preset;
use crate::run::folder::ReplayLog;

/// `llcd`'s options (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LlcdOptions {
    /// Env steps per detection window, 2·`action_repeat`..=10⁷. Thesis: 1000.
    pub window_env_steps: usize,
    /// BOCPD's expected run length λ (hazard 1/λ), > 1.
    pub lambda: f64,
    /// `window-max` (Alg. 6, default) or `map-drop`.
    pub rule: BocpdRule,
    /// `map-drop`'s drop of the MAP run length that alarms, ≥ 1.
    pub min_drop: usize,
    /// Weight β of the adaptation term, in [0, 1e3].
    pub beta: f64,
    /// Adaptation window as a fraction of the run's episodes, in [0, 1].
    pub adapt_ratio: f64,
    /// Write `latents.csv` in the run folder: per agent step the episode,
    /// the step, the mean pixel value of the observation, BOCPD's MAP run
    /// length after it and the posterior means `z0..` (thesis Fig. 6.10's
    /// data: latents and raw pixels with the run length).
    pub log_latents: bool,
    /// PlaNet's hyperparameters.
    pub planet: PlanetConfig,
}

impl Default for LlcdOptions {
    fn default() -> Self {
        LlcdOptions {
            window_env_steps: 1000,
            lambda: 1000.0,
            rule: BocpdRule::WindowMax,
            min_drop: 20,
            beta: 1.0,
            adapt_ratio: 0.1,
            log_latents: false,
            planet: PlanetConfig::planet(),
        }
    }
}

impl LlcdOptions {
    /// Agent steps per detection window.
    pub fn window(&self) -> usize {
        (self.window_env_steps / self.planet.action_repeat).max(2)
    }

    fn bocpd(&self) -> BocpdConfig {
        BocpdConfig {
            lambda: self.lambda,
            rule: self.rule,
            min_drop: self.min_drop,
            window: self.window(),
            ..BocpdConfig::default()
        }
    }
}

/// The `llcd` method.
pub struct Llcd;

impl Llcd {
    fn options(t: &toml::Table) -> Result<LlcdOptions> {
        let o: LlcdOptions = parse_options("llcd", t)?;
        o.planet.check().map_err(|e| config_err("llcd.planet", e))?;
        let lo = 2 * o.planet.action_repeat;
        if o.window_env_steps < lo || o.window_env_steps > 10_000_000 {
            return Err(ExperimentError::field(
                "method.llcd.window_env_steps",
                o.window_env_steps,
                &format!("{lo}..=10000000 (at least two agent steps)"),
            ));
        }
        if !(o.beta.is_finite() && (0.0..=1e3).contains(&o.beta)) {
            return Err(ExperimentError::field(
                "method.llcd.beta",
                o.beta,
                "[0, 1000]",
            ));
        }
        if !(o.adapt_ratio.is_finite() && (0.0..=1.0).contains(&o.adapt_ratio)) {
            return Err(ExperimentError::field(
                "method.llcd.adapt_ratio",
                o.adapt_ratio,
                "[0, 1]",
            ));
        }
        o.bocpd()
            .check()
            .map_err(|e| ExperimentError::Invalid(format!("[method.llcd]: {e}")))?;
        Ok(o)
    }
}

impl MethodDef for Llcd {
    fn name(&self) -> &'static str {
        "llcd"
    }
    fn summary(&self) -> &'static str {
        "LLCD (faithful): BOCPD on PlaNet's posterior latents (3σ window rule), KL towards the predictive after a change"
    }
    fn oracle_mode(&self) -> OracleMode {
        OracleMode::Suffix
    }
    fn check(&self, config: &ExperimentConfig, t: &toml::Table) -> Result<()> {
        Self::options(t)?;
        check_env(config)
    }
    fn resolved(&self, _: &ExperimentConfig, t: &toml::Table) -> Result<toml::Value> {
        toml::Value::try_from(Self::options(t)?)
            .map_err(|e| ExperimentError::Invalid(e.to_string()))
    }
    fn num_envs(&self, _: &ExperimentConfig, _: &toml::Table) -> Result<usize> {
        Ok(1)
    }
    fn build(&self, ctx: &RunContext<'_>) -> Result<Box<dyn Method>> {
        let o = Self::options(ctx.options)?;
        let detector = o
            .bocpd()
            .build(ctx.seed)
            .map_err(|e| ExperimentError::Invalid(format!("[method.llcd]: {e}")))?;
        let adapt_episodes = (o.adapt_ratio * ctx.config.episodes as f64).ceil() as u64;
        let log = if o.log_latents {
            let mut header = String::from("episode,step,pixel_mean,map_run_length");
            for i in 0..o.planet.state_size {
                header.push_str(&format!(",z{i}"));
            }
            Some(ReplayLog::open(&ctx.dir.join("latents.csv"), &header)?)
        } else {
            None
        };
        Ok(Box::new(LlcdRun {
            run: PlanetRun::new(o.planet.clone(), ctx)?,
            detector,
            oracle: ctx.oracle.then(|| ctx.change_points.to_vec()),
            beta: o.beta,
            adapt_episodes,
            adapt_left: 0,
            alarms: 0,
            adapted: 0,
            log,
        }))
    }
    fn presets(&self) -> Vec<Preset> {
        presets::presets()
    }
    fn notes(&self, config: &ExperimentConfig) -> Vec<String> {
        presets::table6_2(config)
            .map(|row| {
                vec![format!(
                    "Thesis Table 6.2, average return: {row} (ours: cumulative reward / episodes)."
                )]
            })
            .unwrap_or_default()
    }
    fn est_run_s(&self) -> f64 {
        // Not a CartPole method: about 40 s per 1000-step episode at the
        // quick presets' sizes, scaled to the 1500 episodes this counts.
        60_000.0
    }
}

/// One LLCD run.
struct LlcdRun {
    run: PlanetRun,
    detector: BocpdDetector,
    /// Oracle mode: the true change points.
    oracle: Option<Vec<u64>>,
    beta: f64,
    adapt_episodes: u64,
    adapt_left: u64,
    alarms: u64,
    adapted: u64,
    /// `latents.csv`, with `log_latents`.
    log: Option<ReplayLog>,
}

impl Method for LlcdRun {
    fn step(&mut self, envs: &mut dyn VectorEnv) -> Result<StepReport> {
        let st = self.run.episode(envs)?;
        let finished = self.run.agent.episodes();
        if self.adapt_left > 0 {
            self.adapt_left -= 1;
            self.adapted += 1;
            if self.adapt_left == 0 {
                self.run.agent.set_anchor(None);
            }
        }
        let mut declared = None;
        let agent = &self.run.agent;
        for (step, (z, px)) in agent
            .episode_latents()
            .iter()
            .zip(agent.episode_frame_means())
            .enumerate()
        {
            let x: Vec<f64> = z.iter().map(|&v| v as f64).collect();
            let d = self
                .detector
                .update(&x)
                .map_err(|e| ExperimentError::Invalid(format!("llcd detector: {e}")))?;
            if let Some(log) = self.log.as_mut() {
                let r = self.detector.model().map_or(0, |m| m.map_run_length());
                let mut row = format!("{},{step},{px},{r}", finished - 1);
                for v in z {
                    row.push_str(&format!(",{v}"));
                }
                log.row(&row)?;
            }
            if d.changed && declared.is_none() {
                declared = Some(Declared {
                    p_value: None,
                    score: d.score,
                    extent: d.extent,
                });
            }
        }
        if let Some(cps) = &self.oracle {
            declared = cps.contains(&finished).then(Declared::default);
        }
        if declared.is_some() {
            self.alarms += 1;
            if let Some((mean, var)) = self.detector.predictive_moments() {
                if self.adapt_episodes > 0 && self.beta > 0.0 {
                    self.run.agent.set_anchor(Some(LatentAnchor {
                        mean: mean.iter().map(|&m| m as f32).collect(),
                        std: var.iter().map(|&v| (v.max(1e-12)).sqrt() as f32).collect(),
                        weight: self.beta,
                    }));
                    self.adapt_left = self.adapt_episodes;
                }
            }
        }
        Ok(StepReport {
            updates: self.run.agent.episodes(),
            metrics: Some(metric_values(st.losses)),
            detection: declared,
        })
    }
    fn metric_names(&self) -> Vec<String> {
        METRICS.iter().map(|m| m.to_string()).collect()
    }
    fn counters(&self) -> BTreeMap<String, u64> {
        BTreeMap::from([
            ("alarms".to_string(), self.alarms),
            ("adapted_episodes".to_string(), self.adapted),
        ])
    }
}
