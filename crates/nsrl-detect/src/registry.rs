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
    cell_residual::CellResidualConfig, crl_unsup::CrlUnsupConfig, cusum::CusumConfig,
    dynamics_residual::DynamicsResidualConfig, mmd::EpisodicMmdConfig, odcp::OdcpConfig,
    page_hinkley::PageHinkleyConfig, perm_kl::PermKlConfig, policy_distance::PolicyDistanceConfig,
    surprise_welch::SurpriseWelchConfig, transition_table::TransitionTableConfig, wmmd::WmmdConfig,
};
use crate::error::{DetectError, Result};
use serde::Serialize;
use serde_json::{Map, Value};

/// Every detector's command-line id.
pub const IDS: [&str; 15] = [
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
    "cell-residual",
    "transition-table",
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
        info::<CellResidualConfig>(
            "cell-residual",
            "A least-squares model per cell (action x flag bits of s and s'); per group of episodes each cell's log median |residual| vs the reference groups' (prediction t-test); the same cell in confirm groups in a row: darl-plus's rule on LunarLander-like states",
            "episode, s..., a, s'... (a: a discrete action's index)",
            PerEpisode,
        ),
        info::<TransitionTableConfig>(
            "transition-table",
            "Discrete observations: per episode, known (s, a) pairs leading to successors never seen since the last alarm (and first states never seen), Poisson-binomial test; darl-plus's rule on symbolic grids",
            "episode, s..., a..., s'... (a: action_dim values; a discrete action is its index)",
            PerEpisode,
        ),
    ]
}

/// Splits one `--set` argument into its `k=v` pairs: `a=1,b=2` is two
/// pairs. A comma starts a new pair only when what follows it looks like
/// `key=` (a letter or `_`, then letters, digits or `_`, then `=`), so a
/// value that itself holds commas (`k=a,b`) stays whole.
pub fn split_pairs(arg: &str) -> Vec<&str> {
    let starts_pair = |rest: &str| {
        let key_len = rest
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        key_len > 0
            && rest[..1]
                .chars()
                .all(|c| c.is_ascii_alphabetic() || c == '_')
            && rest[key_len..].trim_start().starts_with('=')
    };
    let mut out = Vec::new();
    let mut start = 0;
    for (i, _) in arg.match_indices(',') {
        if starts_pair(arg[i + 1..].trim_start()) {
            out.push(&arg[start..i]);
            start = i + 1;
        }
    }
    out.push(&arg[start..]);
    out
}

/// The most `k=v` options accepted in one call (every detector has fewer).
pub const MAX_OPTIONS: usize = 1_000;

/// Parses `k=v` pairs into an options map; each argument may hold several
/// comma-separated pairs (`state_dim=4,action_dim=1`, see [`split_pairs`]).
/// Values: `true`/`false`, `null`, integers, decimals, lists in brackets
/// (`flag_dims=[6,7]`), otherwise strings (e.g. `rule=f-test`). A key given twice keeps its last value.
pub fn parse_options(pairs: &[String]) -> Result<Map<String, Value>> {
    let mut m = Map::new();
    let split: Vec<&str> = pairs.iter().flat_map(|p| split_pairs(p)).collect();
    if split.len() > MAX_OPTIONS {
        return Err(DetectError::Input(format!(
            "{} options given; at most {MAX_OPTIONS} are accepted",
            split.len()
        )));
    }
    for p in split {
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
        } else if let Ok(u) = v.parse::<u64>() {
            Value::from(u)
        } else if let Ok(f) = v.parse::<f64>() {
            serde_json::Number::from_f64(f)
                .map(Value::Number)
                .ok_or_else(|| {
                    DetectError::Input(format!("option `{k}`: {v} is not a finite number"))
                })?
        } else if v.starts_with('[') && v.ends_with(']') {
            match serde_json::from_str::<Value>(v) {
                Ok(list @ Value::Array(_)) => list,
                _ => {
                    return Err(DetectError::Input(format!(
                        "option `{k}`: {v} is not a list (allowed: numbers in brackets, e.g. [6,7])"
                    )))
                }
            }
        } else {
            Value::String(v.to_string())
        };
        m.insert(k.to_string(), val);
    }
    Ok(m)
}

fn config<C: serde::de::DeserializeOwned + Serialize + Default>(
    id: &str,
    options: &Map<String, Value>,
) -> Result<C> {
    serde_json::from_value(Value::Object(options.clone())).map_err(|e| {
        // Name the option: the first one that fails on its own, with the
        // type its default has (serde's message alone names neither).
        let defaults = serde_json::to_value(C::default()).unwrap_or(Value::Null);
        for (k, v) in options {
            let one: Map<String, Value> = [(k.clone(), v.clone())].into_iter().collect();
            if let Err(e1) = serde_json::from_value::<C>(Value::Object(one)) {
                let msg = e1.to_string();
                let expected = match defaults.get(k) {
                    Some(d) => format!(" (allowed: {}; default {d})", json_type(d)),
                    None => String::new(),
                };
                let message = if msg.contains(&format!("`{k}`")) {
                    format!("{msg}{expected}")
                } else {
                    format!("option `{k}` = {v}: {msg}{expected}")
                };
                return DetectError::Option {
                    id: id.to_string(),
                    message,
                };
            }
        }
        DetectError::Option {
            id: id.to_string(),
            message: e.to_string(),
        }
    })
}

/// The type of a default value, in words.
fn json_type(v: &Value) -> &'static str {
    match v {
        Value::Bool(_) => "true or false",
        Value::Number(n) if n.is_u64() => "a non-negative integer",
        Value::Number(n) if n.is_i64() => "an integer",
        Value::Number(_) => "a number",
        Value::String(_) => "a name",
        Value::Null => "a number or null",
        _ => "a value",
    }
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
        "cell-residual" => Box::new(
            config::<CellResidualConfig>(id, options)?
                .build(seed)
                .map_err(wrap)?,
        ),
        "transition-table" => Box::new(
            config::<TransitionTableConfig>(id, options)?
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
        // Issue 16: type errors name the option and the expected type.
        let e = build_detector("cusum", &parse_options(&["h=abc".into()]).unwrap(), 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`h`") && e.contains("allowed: a number"), "{e}");
        let e = build_detector("mmd", &parse_options(&["window=-3".into()]).unwrap(), 0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`window`") && e.contains("non-negative integer"),
            "{e}"
        );
    }

    /// Issue 16: the README's `--set state_dim=4,action_dim=1` is two options.
    #[test]
    fn comma_separated_pairs_in_one_set() {
        let m = parse_options(&["state_dim=4,action_dim=1".into()]).unwrap();
        assert_eq!(m["state_dim"], 4);
        assert_eq!(m["action_dim"], 1);
        assert_eq!(split_pairs("a=1, b_2=x"), vec!["a=1", " b_2=x"]);
        // A comma not followed by `key=` stays in the value.
        assert_eq!(split_pairs("k=a,b,c=1"), vec!["k=a,b", "c=1"]);
        assert_eq!(split_pairs("k=1,2"), vec!["k=1,2"]);
        let d = build_detector("dynamics-residual", &m, 0).unwrap();
        assert_eq!(d.width(), Some(9));
    }
}
