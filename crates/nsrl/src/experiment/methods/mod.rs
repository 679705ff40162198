//! Methods: presets of learner (PPO) + change detector + adapter
//! (SPEC.md §0, §3, §4), and the two small traits the runner drives.
//!
//! | method | detector | adapter |
//! |---|---|---|
//! | `ppo` | none | none |
//! | `darl` | policy d_c (3σ window) joined with episodic MMD within 3 updates | DARL's gradient constraint |
//! | `darl-policy-only` | policy d_c alone | DARL |
//! | `darl-episodic-only` | episodic MMD alone | DARL |
//! | `darl-plus` | nsrl's dynamics-residual detector, confirmed over 3 episodes | DARL's direction constraints (Eq. 3.11) |
//! | `gem` | true change points (as the thesis runs it) | GEM projection |
//! | `crl-unsup` | reward moving averages (short − long < threshold) | EWC |
//! | `odcp` | Dirichlet likelihood-ratio test | restart |
//! | `restart-oracle` | true change points | restart |
//!
//! Any method with a detector also runs in **oracle mode** with the suffix
//! `-oracle` (`darl-oracle`, `crl-unsup-oracle`, ...): the detector is
//! bypassed and a change is declared at every true change point.
//!
//! One update of a run, in order: collect → [`Adapter::before_update`] →
//! PPO update with the adapter as the gradient hook → the detector sees the
//! update's evidence ([`Evidence`]) → on a declared change,
//! [`Adapter::on_change`].

use nsrl_agents::hook::UpdateHook;
use nsrl_agents::ppo::Ppo;
use nsrl_agents::rollout::Rollout;
use serde::Serialize;

use super::config::ExperimentConfig;
use super::episodes::EpisodeRecord;
use super::ExperimentError;

pub mod baselines;
pub mod darl;
pub mod darl_plus;

/// The base methods (without `-oracle`), with one line each.
pub const METHODS: [(&str, &str); 9] = [
    ("ppo", "plain PPO, no detection, no adaptation"),
    (
        "darl",
        "DARL: policy d_c (3-sigma window) joined with episodic MMD, DARL adapter",
    ),
    (
        "darl-policy-only",
        "DARL with policy detection alone (Table 3.4)",
    ),
    (
        "darl-episodic-only",
        "DARL with episodic MMD detection alone (Table 3.4)",
    ),
    (
        "darl-plus",
        "nsrl: dynamics-residual detector (3-episode confirmation) with DARL's direction constraints",
    ),
    (
        "gem",
        "GEM projection at the true change points (as the thesis runs it)",
    ),
    (
        "crl-unsup",
        "CRL-Unsup: reward moving-average detector + EWC",
    ),
    (
        "odcp",
        "ODCP: Dirichlet likelihood-ratio detector + restart",
    ),
    (
        "restart",
        "restart at each detected change (run as restart-oracle)",
    ),
];

/// The detector part of a method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DetectorKind {
    /// No detection.
    None,
    /// DARL's joint policy + episodic rule.
    DarlJoint,
    /// DARL's policy detection alone.
    DarlPolicy,
    /// DARL's episodic detection alone.
    DarlEpisodic,
    /// The dynamics-residual detector.
    DynamicsResidual,
    /// CRL-Unsup's reward rule.
    CrlUnsup,
    /// ODCP's Dirichlet test.
    Odcp,
    /// The true change points.
    Oracle,
}

/// The adapter part of a method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AdapterKind {
    /// No adaptation.
    None,
    /// DARL's distance-relaxed gradient constraint.
    Darl,
    /// GEM's projection.
    Gem,
    /// Elastic weight consolidation.
    Ewc,
    /// A fresh network.
    Restart,
}

/// A parsed method name.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct MethodSpec {
    /// The base name (`darl`, `gem`, ...).
    pub base: String,
    /// Oracle mode: true change points, detector bypassed.
    pub oracle: bool,
    /// The detector used (after oracle substitution).
    pub detector: DetectorKind,
    /// The adapter used.
    pub adapter: AdapterKind,
}

impl MethodSpec {
    /// The name as written (`darl`, `darl-oracle`).
    pub fn label(&self) -> String {
        if self.oracle && !matches!(self.base.as_str(), "gem") {
            format!("{}-oracle", self.base)
        } else {
            self.base.clone()
        }
    }
}

/// `ppo, darl, ...` and the oracle rule, for error messages.
pub fn known_list() -> String {
    let names: Vec<&str> = METHODS.iter().map(|(n, _)| *n).collect();
    format!(
        "{} (any of them with the suffix -oracle: true change points, detector bypassed; restart only as restart-oracle)",
        names.join(", ")
    )
}

/// Parses a method name.
pub fn parse(name: &str) -> Result<MethodSpec, ExperimentError> {
    let (base, oracle) = match name.strip_suffix("-oracle") {
        Some(b) => (b, true),
        None => (name, false),
    };
    let (detector, adapter) = match base {
        "ppo" => (DetectorKind::None, AdapterKind::None),
        "darl" => (DetectorKind::DarlJoint, AdapterKind::Darl),
        "darl-policy-only" => (DetectorKind::DarlPolicy, AdapterKind::Darl),
        "darl-episodic-only" => (DetectorKind::DarlEpisodic, AdapterKind::Darl),
        "darl-plus" => (DetectorKind::DynamicsResidual, AdapterKind::Darl),
        "gem" => (DetectorKind::Oracle, AdapterKind::Gem),
        "crl-unsup" => (DetectorKind::CrlUnsup, AdapterKind::Ewc),
        "odcp" => (DetectorKind::Odcp, AdapterKind::Restart),
        "restart" if oracle => (DetectorKind::Oracle, AdapterKind::Restart),
        _ => {
            return Err(ExperimentError::UnknownMethod {
                name: name.to_string(),
                known: known_list(),
            })
        }
    };
    let detector = if oracle && detector != DetectorKind::None {
        DetectorKind::Oracle
    } else {
        detector
    };
    Ok(MethodSpec {
        base: base.to_string(),
        oracle: oracle || base == "gem",
        detector,
        adapter,
    })
}

/// What the detector sees after one update.
pub struct Evidence<'a> {
    /// Updates done so far (this one included).
    pub update: u64,
    /// Episodes finished so far.
    pub episodes_done: u64,
    /// Env steps so far.
    pub env_step: u64,
    /// d_c of this update (Eq. 3.5).
    pub d_c: f64,
    /// Episodes that finished in this update's rollout.
    pub new_episodes: &'a [EpisodeRecord],
}

/// A change a detector declared.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Declared {
    /// The detector's p-value, if it tests.
    pub p_value: Option<f64>,
    /// Its score (statistic).
    pub score: Option<f64>,
    /// Its extent.
    pub extent: Option<f64>,
}

/// The detector half of a method.
pub trait ChangeDetector: Send {
    /// Sees one update's evidence; `Some` declares a change.
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>, ExperimentError>;
}

/// What an adapter learns at a declared change.
pub struct ChangeContext<'a> {
    /// States of the recent episodes (most recent last), for DARL's M_k.
    pub recent_states: &'a [Vec<f64>],
    /// The rollout before the current one (GEM's memory), if any.
    pub previous_rollout: Option<&'a Rollout>,
}

/// Counters an adapter reports into the run's `run.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct AdapterCounters {
    /// DARL: minibatches solved with the full problem.
    pub full: u64,
    /// DARL: minibatches solved with the norm constraints dropped.
    pub norm_dropped: u64,
    /// DARL: minibatches that fell back to g.
    pub fallback: u64,
    /// GEM: minibatches projected.
    pub projected: u64,
    /// Changes the adapter acted on.
    pub changes: u64,
}

/// The adapter half of a method; it is also the PPO update's gradient hook.
pub trait Adapter: UpdateHook + Send {
    /// Called after collecting, before the update (e.g. DARL's d_m on the
    /// rollout's states).
    fn before_update(&mut self, ppo: &Ppo, rollout: &Rollout) -> Result<(), ExperimentError> {
        let _ = (ppo, rollout);
        Ok(())
    }
    /// Called when a change is declared.
    fn on_change(&mut self, ppo: &mut Ppo, ctx: &ChangeContext<'_>) -> Result<(), ExperimentError>;
    /// The counters so far.
    fn counters(&self) -> AdapterCounters;
}

/// The adapter of plain PPO.
pub struct NoAdapter;

impl UpdateHook for NoAdapter {}

impl Adapter for NoAdapter {
    fn on_change(&mut self, _: &mut Ppo, _: &ChangeContext<'_>) -> Result<(), ExperimentError> {
        Ok(())
    }
    fn counters(&self) -> AdapterCounters {
        AdapterCounters::default()
    }
}

/// Never declares a change.
pub struct NoDetector;

impl ChangeDetector for NoDetector {
    fn observe(&mut self, _: &Evidence<'_>) -> Result<Option<Declared>, ExperimentError> {
        Ok(None)
    }
}

/// Builds a method's detector for one run.
pub fn build_detector(
    spec: &MethodSpec,
    cfg: &ExperimentConfig,
    change_points: &[u64],
    obs_space: &nsrl_envs::Space,
    act_space: &nsrl_envs::Space,
    seed: u64,
) -> Result<Box<dyn ChangeDetector>, ExperimentError> {
    Ok(match spec.detector {
        DetectorKind::None => Box::new(NoDetector),
        DetectorKind::Oracle => Box::new(baselines::OracleDetector::new(change_points)),
        DetectorKind::DarlJoint => {
            Box::new(darl::DarlDetector::new(&cfg.darl, darl::Mode::Joint, seed)?)
        }
        DetectorKind::DarlPolicy => Box::new(darl::DarlDetector::new(
            &cfg.darl,
            darl::Mode::PolicyOnly,
            seed,
        )?),
        DetectorKind::DarlEpisodic => Box::new(darl::DarlDetector::new(
            &cfg.darl,
            darl::Mode::EpisodicOnly,
            seed,
        )?),
        DetectorKind::DynamicsResidual => Box::new(darl_plus::ResidualDetector::new(
            &cfg.darl_plus,
            obs_space,
            act_space,
            seed,
        )?),
        DetectorKind::CrlUnsup => Box::new(baselines::CrlUnsupDetector::new(&cfg.crl_unsup)?),
        DetectorKind::Odcp => Box::new(baselines::OdcpDetector::new(&cfg.odcp, seed)?),
    })
}

/// Builds a method's adapter for one run.
pub fn build_adapter(
    spec: &MethodSpec,
    cfg: &ExperimentConfig,
    ppo: &Ppo,
    seed: u64,
) -> Result<Box<dyn Adapter>, ExperimentError> {
    Ok(match spec.adapter {
        AdapterKind::None => Box::new(NoAdapter),
        AdapterKind::Darl => {
            let norm =
                if spec.detector == DetectorKind::DynamicsResidual || spec.base == "darl-plus" {
                    cfg.darl_plus.norm_constraint
                } else {
                    cfg.darl.norm_constraint
                };
            Box::new(darl::DarlAdapter::new(&cfg.darl, ppo, seed, norm))
        }
        AdapterKind::Gem => Box::new(baselines::GemAdapter::new(&cfg.gem, ppo, seed)),
        AdapterKind::Ewc => Box::new(baselines::EwcAdapter::new(&cfg.crl_unsup, ppo)?),
        AdapterKind::Restart => Box::new(baselines::RestartAdapter::default()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_oracle_bypasses_the_detector() {
        let d = parse("darl").unwrap();
        assert_eq!(
            (d.detector, d.adapter, d.oracle),
            (DetectorKind::DarlJoint, AdapterKind::Darl, false)
        );
        let o = parse("darl-oracle").unwrap();
        assert_eq!((o.detector, o.oracle), (DetectorKind::Oracle, true));
        assert_eq!(o.label(), "darl-oracle");
        assert_eq!(parse("gem").unwrap().label(), "gem");
        assert_eq!(
            parse("restart-oracle").unwrap().adapter,
            AdapterKind::Restart
        );
        let e = parse("darll").unwrap_err().to_string();
        assert!(e.contains("darll") && e.contains("darl-plus"), "{e}");
        assert!(parse("restart").is_err());
    }
}
