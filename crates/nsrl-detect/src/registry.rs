//! Detectors by command-line id: their options and defaults, `--set k=v`
//! parsing, and building a `Box<dyn Detector>` from an id and options.
//!
//! ```
//! use nsrl_detect::registry::{build_detector, parse_options};
//! let opts = parse_options(&["threshold=20".to_string()]).unwrap();
//! let det = build_detector("page-hinkley", &opts, 0).unwrap();
//! assert_eq!(det.id(), "page-hinkley");
//! let err = build_detector("page-hinkley", &parse_options(&["nope=1".into()]).unwrap(), 0);
//! assert!(err.unwrap_err().to_string().contains("unknown field `nope`"));
//! ```

use crate::decision::{Detector, Structure};
use crate::detectors::{
    adwin::AdwinConfig, behaviour_w1::BehaviourW1Config, bocpd::BocpdConfig,
    crl_unsup::CrlUnsupConfig, cusum::CusumConfig, dynamics_residual::DynamicsResidualConfig,
    mmd::EpisodicMmdConfig, odcp::OdcpConfig, page_hinkley::PageHinkleyConfig,
    perm_kl::PermKlConfig, policy_distance::PolicyDistanceConfig,
    surprise_welch::SurpriseWelchConfig, wmmd::WmmdConfig,
};
use crate::error::{DetectError, Result};
use serde::Serialize;
use serde_json::{Map, Value};

/// Every detector's command-line id.
pub const IDS: [&str; 13] = [
    "policy-distance",
    "mmd",
    "behaviour-w1",
    "surprise-welch",
    "bocpd",
    "crl-unsup",
    "odcp",
    "wmmd",
    "perm-kl",
    "cusum",
    "page-hinkley",
    "adwin",
    "dynamics-residual",
];

/// A detector's entry in the registry.
#[derive(Debug, Clone, Serialize)]
pub struct DetectorInfo {
    /// Command-line id.
    pub id: &'static str,
    /// One line on what it is.
    pub summary: &'static str,
    /// What each row holds.
    pub rows: &'static str,
    /// How rows are grouped into updates.
    pub structure: Structure,
    /// Every option with its default value.
    pub defaults: Value,
}

fn info<C: Serialize + Default>(
    id: &'static str,
    summary: &'static str,
    rows: &'static str,
    structure: Structure,
) -> DetectorInfo {
    DetectorInfo {
        id,
        summary,
        rows,
        structure,
        defaults: serde_json::to_value(C::default()).expect("configs serialise"),
    }
}

/// Every detector with its options and defaults, in [`IDS`] order.
pub fn list_detectors() -> Vec<DetectorInfo> {
    use Structure::*;
    vec![
        info::<PolicyDistanceConfig>(
            "policy-distance",
            "DARL policy detector: d_c outside mean ± k·sd of the last S values (Eq. 3.5, 3.9)",
            "d_c",
            PerRow,
        ),
        info::<EpisodicMmdConfig>(
            "mmd",
            "DARL episodic detector: MMD² permutation test, last w episodes vs the w before (Eq. 3.10)",
            "episode, s...",
            PerEpisode,
        ),
        info::<BehaviourW1Config>(
            "behaviour-w1",
            "BADA behaviour detector: W1 permutation test between consecutive updates' embeddings (Alg. 2)",
            "update, z...",
            PerEpisode,
        ),
        info::<SurpriseWelchConfig>(
            "surprise-welch",
            "FDA surprise detector: Welch's t-test between consecutive updates' surprise (Eq. 5.10-5.11)",
            "update, S",
            PerEpisode,
        ),
        info::<BocpdConfig>(
            "bocpd",
            "LLCD: BOCPD (Normal-Gamma, Student-t) with a MAP run-length rule (Alg. 6)",
            "x...",
            PerRow,
        ),
        info::<CrlUnsupConfig>(
            "crl-unsup",
            "CRL-Unsup: short minus long moving average of reward below a threshold",
            "reward",
            PerRow,
        ),
        info::<OdcpConfig>(
            "odcp",
            "ODCP: Dirichlet likelihood-ratio change test on compositional data, growing window",
            "x...",
            PerRow,
        ),
        info::<WmmdConfig>(
            "wmmd",
            "WMMD: weighted-MMD permutation test, recent window vs the one before",
            "x...",
            PerRow,
        ),
        info::<PermKlConfig>(
            "perm-kl",
            "Permutation-KL: k-NN KL estimate permutation test, recent window vs the one before",
            "x...",
            PerRow,
        ),
        info::<CusumConfig>(
            "cusum",
            "Two-sided CUSUM against a warm-up reference",
            "x",
            PerRow,
        ),
        info::<PageHinkleyConfig>(
            "page-hinkley",
            "Page-Hinkley test (river's semantics)",
            "x",
            PerRow,
        ),
        info::<AdwinConfig>("adwin", "ADWIN adaptive windowing (river's semantics)", "x", PerRow),
        info::<DynamicsResidualConfig>(
            "dynamics-residual",
            "One-step dynamics model residuals per episode vs the reference since the last alarm; with confirm, null_margin, refractory_episodes: darl-plus's rule",
            "episode, s..., a..., s'... (a: action_dim values, or the action index with action_encoding sign / one-hot)",
            PerEpisode,
        ),
    ]
}

/// Parses `k=v` pairs into an options map. Values: `true`/`false`, `null`,
/// integers, decimals, otherwise strings (e.g. `rule=f-test`).
pub fn parse_options(pairs: &[String]) -> Result<Map<String, Value>> {
    let mut m = Map::new();
    for p in pairs {
        let Some((k, v)) = p.split_once('=') else {
            return Err(DetectError::Input(format!(
                "option `{p}` is not of the form key=value"
            )));
        };
        let (k, v) = (k.trim(), v.trim());
        if k.is_empty() {
            return Err(DetectError::Input(format!("option `{p}` has an empty key")));
        }
        let val = if v == "true" {
            Value::Bool(true)
        } else if v == "false" {
            Value::Bool(false)
        } else if v == "null" {
            Value::Null
        } else if let Ok(i) = v.parse::<i64>() {
            Value::from(i)
        } else if let Ok(f) = v.parse::<f64>() {
            serde_json::Number::from_f64(f)
                .map(Value::Number)
                .ok_or_else(|| {
                    DetectError::Input(format!("option `{k}`: {v} is not a finite number"))
                })?
        } else {
            Value::String(v.to_string())
        };
        m.insert(k.to_string(), val);
    }
    Ok(m)
}

fn config<C: serde::de::DeserializeOwned>(id: &str, options: &Map<String, Value>) -> Result<C> {
    serde_json::from_value(Value::Object(options.clone())).map_err(|e| DetectError::Option {
        id: id.to_string(),
        message: e.to_string(),
    })
}

/// Builds detector `id` with `options` (missing ones take their defaults)
/// and `seed`. Unknown ids, unknown options, wrong types and out-of-range
/// values are errors naming the allowed ones.
pub fn build_detector(
    id: &str,
    options: &Map<String, Value>,
    seed: u64,
) -> Result<Box<dyn Detector>> {
    let wrap = |e: DetectError| match e {
        DetectError::Config { .. } => DetectError::Option {
            id: id.to_string(),
            message: e.to_string(),
        },
        other => other,
    };
    let d: Box<dyn Detector> = match id {
        "policy-distance" => Box::new(
            config::<PolicyDistanceConfig>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        "mmd" => Box::new(
            config::<EpisodicMmdConfig>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        "behaviour-w1" => Box::new(
            config::<BehaviourW1Config>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        "surprise-welch" => Box::new(
            config::<SurpriseWelchConfig>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        "bocpd" => Box::new(
            config::<BocpdConfig>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        "crl-unsup" => Box::new(
            config::<CrlUnsupConfig>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        "odcp" => Box::new(
            config::<OdcpConfig>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        "wmmd" => Box::new(
            config::<WmmdConfig>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        "perm-kl" => Box::new(
            config::<PermKlConfig>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        "cusum" => Box::new(
            config::<CusumConfig>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        "page-hinkley" => Box::new(
            config::<PageHinkleyConfig>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        "adwin" => Box::new(
            config::<AdwinConfig>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        "dynamics-residual" => Box::new(
            config::<DynamicsResidualConfig>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        _ => {
            return Err(DetectError::UnknownDetector {
                id: id.to_string(),
                known: IDS.join(", "),
            })
        }
    };
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_id_builds_with_defaults_and_is_listed() {
        let listed: Vec<&str> = list_detectors().iter().map(|d| d.id).collect();
        assert_eq!(listed, IDS.to_vec());
        for id in IDS {
            let d = build_detector(id, &Map::new(), 0).unwrap();
            assert_eq!(d.id(), id);
        }
    }

    #[test]
    fn bad_options_name_the_cause() {
        let e = build_detector("nope", &Map::new(), 0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown detector `nope`") && e.contains("dynamics-residual"),
            "{e}"
        );
        let e = build_detector("cusum", &parse_options(&["h=-1".into()]).unwrap(), 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`h`") && e.contains("> 0"), "{e}");
        let e = build_detector("cusum", &parse_options(&["k=abc".into()]).unwrap(), 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("invalid type"), "{e}");
        assert!(parse_options(&["novalue".into()]).is_err());
    }
}
