//! Where the thesis's numbers apply: each method's folder holds its own
//! numbers ([`crate::method::MethodDef::thesis`]); this module says which
//! experiments they belong to.

use crate::config::ExperimentConfig;

/// Whether `config` is the CartPole stream of Table 3.1 (two changes, at
/// episodes 500 and 1000, no noise, no custom schedule): the setting of
/// Tables 3.3–3.7.
pub fn is_table31(config: &ExperimentConfig) -> bool {
    matches!(config.env.as_str(), "cartpole-ns" | "cartpole-ns-3")
        && config.env_overrides.schedule.is_none()
        && config.velocity_noise == 0.0
}
