//! Where the thesis's numbers apply: each method's folder holds its own
//! numbers ([`crate::method::MethodDef::thesis`]); this module says which
//! experiments they belong to.

use crate::config::ExperimentConfig;

/// A row of Chapter 3's tables (3.3–3.5): the environment of an experiment
/// that runs the thesis's setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Table3Row {
    /// CartPole, Table 3.1's stream.
    CartPole,
    /// LunarLander, wind changing at episodes 500 and 1000 of 1500.
    LunarLander,
}

/// Whether `config` is the CartPole stream of Table 3.1 (two changes, at
/// episodes 500 and 1000 of 1500, no noise, no custom schedule): the
/// setting of Tables 3.3–3.7.
pub fn is_table31(config: &ExperimentConfig) -> bool {
    table3_row(config) == Some(Table3Row::CartPole)
}

/// The row of Tables 3.3–3.5 that `config` reproduces, if any: the
/// environment's own schedule, no noise, and the thesis's full budget of
/// 1500 episodes (a shorter run misses a change at 500 or 1000, and the
/// thesis's F1 over two changes is not comparable).
pub fn table3_row(config: &ExperimentConfig) -> Option<Table3Row> {
    if config.env_overrides.schedule.is_some()
        || config.velocity_noise != 0.0
        || config.episodes < 1500
    {
        return None;
    }
    match config.env.as_str() {
        "cartpole-ns" | "cartpole-ns-3" => Some(Table3Row::CartPole),
        "lunarlander-ns" => Some(Table3Row::LunarLander),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_need_the_thesis_setting() {
        let c = |env: &str, episodes| ExperimentConfig::new("x", env, episodes, 1, &["darl"]);
        assert_eq!(
            table3_row(&c("cartpole-ns", 1500)),
            Some(Table3Row::CartPole)
        );
        assert_eq!(
            table3_row(&c("lunarlander-ns", 1500)),
            Some(Table3Row::LunarLander)
        );
        assert_eq!(table3_row(&c("lunarlander-ns", 600)), None);
        assert_eq!(table3_row(&c("cartpole-ns", 1000)), None);
        assert_eq!(table3_row(&c("cartpole-ns-5", 1500)), None);
        let mut noisy = c("cartpole-ns", 1500);
        noisy.velocity_noise = 0.01;
        assert_eq!(table3_row(&noisy), None);
    }
}
