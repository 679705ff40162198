//! Configuration of a bridged environment: the Gymnasium id, the keyword
//! arguments for `gymnasium.make`, the worker timeout and the interpreter.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::env::EnvError;

/// Default seconds a worker may take to answer one request.
pub const DEFAULT_TIMEOUT_S: f64 = 30.0;

/// The repository's `python/` folder, where the worker package lives
/// (resolved at compile time; `NSRL_GYM_PYTHONPATH` overrides it).
pub const DEFAULT_PYTHON_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../python");

fn default_timeout() -> f64 {
    match std::env::var("NSRL_GYM_TIMEOUT") {
        // A value that does not parse becomes NaN, which `check` rejects.
        Ok(s) => s.trim().parse().unwrap_or(f64::NAN),
        Err(_) => DEFAULT_TIMEOUT_S,
    }
}

/// A bridged environment's configuration (TOML/JSON, unknown fields rejected).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GymConfig {
    /// The Gymnasium id, e.g. `CartPole-v1` (`module:Id` imports `module` first).
    pub id: String,
    /// Keyword arguments for `gymnasium.make`.
    #[serde(default)]
    pub kwargs: Map<String, Value>,
    /// Seconds a worker may take to answer one request before it is declared
    /// hung and killed (default 30, or `NSRL_GYM_TIMEOUT`); start-up may take
    /// at least 60 s.
    #[serde(default = "default_timeout")]
    pub timeout_s: f64,
    /// The Python interpreter (default `python3`, or `NSRL_PYTHON`).
    #[serde(default)]
    pub python: Option<String>,
    /// The folder holding the `nsrl_gym` package (default: the repository's
    /// `python/`, or `NSRL_GYM_PYTHONPATH`).
    #[serde(default)]
    pub python_path: Option<String>,
}

impl GymConfig {
    /// A configuration for `id` with no keyword arguments and the defaults.
    pub fn new(id: &str) -> Self {
        GymConfig {
            id: id.to_string(),
            kwargs: Map::new(),
            timeout_s: default_timeout(),
            python: None,
            python_path: None,
        }
    }

    /// Parses the part of an env id after `gym:`: `ID[?k=v&k=v...]`. Values
    /// are read as JSON where they parse (`true`, `15`, `0.5`, `[1,2]`),
    /// Python's `True`/`False`/`None` are accepted, anything else is a string.
    pub fn parse(spec: &str) -> Result<Self, EnvError> {
        let (id, query) = match spec.split_once('?') {
            Some((id, q)) => (id, Some(q)),
            None => (spec, None),
        };
        let mut cfg = GymConfig::new(id.trim());
        for pair in query.into_iter().flat_map(|q| q.split('&')) {
            if pair.is_empty() {
                continue;
            }
            let (k, v) = pair.split_once('=').ok_or_else(|| {
                EnvError::Config(format!(
                    "gym id argument '{pair}' has no value; write key=value, e.g. \
                     gym:LunarLander-v3?enable_wind=true&wind_power=5"
                ))
            })?;
            if k.is_empty() {
                return Err(EnvError::Config(format!(
                    "gym id argument '{pair}' has no key"
                )));
            }
            let value = match v {
                "True" => Value::Bool(true),
                "False" => Value::Bool(false),
                "None" => Value::Null,
                _ => serde_json::from_str(v).unwrap_or_else(|_| Value::String(v.to_string())),
            };
            cfg.kwargs.insert(k.to_string(), value);
        }
        cfg.check()?;
        Ok(cfg)
    }

    /// Checks every field, naming the bad one and its allowed values.
    pub fn check(&self) -> Result<(), EnvError> {
        if self.id.is_empty() || self.id.chars().any(char::is_whitespace) {
            return Err(EnvError::Config(format!(
                "gym id '{}' must be a non-empty Gymnasium id without spaces, e.g. gym:CartPole-v1",
                self.id
            )));
        }
        if !(self.timeout_s.is_finite() && self.timeout_s > 0.0 && self.timeout_s <= 86_400.0) {
            return Err(EnvError::Config(format!(
                "timeout_s (default from NSRL_GYM_TIMEOUT) = {} must be a number of seconds in (0, 86400]",
                self.timeout_s
            )));
        }
        Ok(())
    }

    /// The interpreter to run: the config's, `NSRL_PYTHON`, or `python3`.
    pub fn python(&self) -> String {
        self.python
            .clone()
            .or_else(|| std::env::var("NSRL_PYTHON").ok().filter(|s| !s.is_empty()))
            .unwrap_or_else(|| "python3".to_string())
    }

    /// The folder put first on the worker's `PYTHONPATH`.
    pub fn python_path(&self) -> String {
        self.python_path
            .clone()
            .or_else(|| {
                std::env::var("NSRL_GYM_PYTHONPATH")
                    .ok()
                    .filter(|s| !s.is_empty())
            })
            .unwrap_or_else(|| DEFAULT_PYTHON_PATH.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_ids_with_keyword_arguments() {
        let c =
            GymConfig::parse("LunarLander-v3?enable_wind=True&wind_power=5&render_mode=rgb_array")
                .unwrap();
        assert_eq!(c.id, "LunarLander-v3");
        assert_eq!(c.kwargs["enable_wind"], Value::Bool(true));
        assert_eq!(c.kwargs["wind_power"], serde_json::json!(5));
        assert_eq!(c.kwargs["render_mode"], Value::String("rgb_array".into()));
        assert!(GymConfig::parse("CartPole-v1").unwrap().kwargs.is_empty());
    }

    #[test]
    fn rejects_bad_ids_and_fields() {
        assert!(GymConfig::parse("").is_err());
        assert!(GymConfig::parse("CartPole-v1?x").is_err());
        let mut c = GymConfig::new("CartPole-v1");
        c.timeout_s = 0.0;
        let e = c.check().unwrap_err().to_string();
        assert!(e.contains("timeout_s"), "{e}");
        let e = serde_json::from_str::<GymConfig>(r#"{"id": "CartPole-v1", "foo": 1}"#)
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(e.contains("foo"), "{e}");
    }
}
