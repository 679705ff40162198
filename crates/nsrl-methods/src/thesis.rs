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

/// A column of Table 4.1 (Chapter 4's ViZDoom scenarios): the scenario of
/// an experiment that runs it with its own schedule at the full budget.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Table4Col {
    /// `basic` (`vizdoom-basic-ns`).
    Basic,
    /// `health_gathering` (`vizdoom-health-ns`).
    Health,
    /// `deadly_corridor` (`vizdoom-corridor-ns`).
    Corridor,
    /// `defend_the_line` (`vizdoom-defend-ns`).
    Defend,
}

impl Table4Col {
    /// This column's entry of a row of four (basic, health, corridor, defend).
    pub fn pick(self, row: [Option<f64>; 4]) -> Option<f64> {
        row[self as usize]
    }
}

/// The column of Table 4.1 that `config` reproduces, if any (the scenario's
/// own schedule, no noise, at least 1500 episodes: nsrl's full budget for
/// Chapter 4, which the thesis does not state).
pub fn table4_col(config: &ExperimentConfig) -> Option<Table4Col> {
    if config.env_overrides.schedule.is_some()
        || config.velocity_noise != 0.0
        || config.episodes < 1500
    {
        return None;
    }
    match config.env.split('?').next().unwrap_or("") {
        "vizdoom-basic-ns" => Some(Table4Col::Basic),
        "vizdoom-health-ns" => Some(Table4Col::Health),
        "vizdoom-corridor-ns" => Some(Table4Col::Corridor),
        "vizdoom-defend-ns" => Some(Table4Col::Defend),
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

    #[test]
    fn table4_columns_need_the_full_budget() {
        let c = |env: &str, episodes| ExperimentConfig::new("x", env, episodes, 1, &["bada"]);
        assert_eq!(
            table4_col(&c("vizdoom-corridor-ns", 1500)),
            Some(Table4Col::Corridor)
        );
        assert_eq!(
            table4_col(&c("vizdoom-basic-ns?grey=false", 1500)),
            Some(Table4Col::Basic)
        );
        assert_eq!(table4_col(&c("vizdoom-basic-ns", 600)), None);
        assert_eq!(table4_col(&c("vizdoom-ns", 7500)), None);
        assert_eq!(
            Table4Col::Defend.pick([None, None, None, Some(0.86)]),
            Some(0.86)
        );
    }
}
