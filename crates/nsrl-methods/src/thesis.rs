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
    /// MiniGrid, the obstacle moving at episodes 15000 and 30000 of 45000.
    MiniGrid,
    /// ViZDoom, light and textures changing at episodes 2500 and 5000 of
    /// 7500.
    ViZDoom,
}

/// Whether `config` is the CartPole stream of Table 3.1 (two changes, at
/// episodes 500 and 1000 of 1500, no noise, no custom schedule): the
/// setting of Tables 3.3–3.7.
pub fn is_table31(config: &ExperimentConfig) -> bool {
    table3_row(config) == Some(Table3Row::CartPole)
}

/// The row of Tables 3.3–3.5 that `config` reproduces, if any: the
/// environment's own schedule, no noise, and the thesis's full budget
/// (1500 episodes; MiniGrid 45000, ViZDoom 7500): a shorter run misses a
/// change, and the
/// thesis's F1 over two changes is not comparable.
pub fn table3_row(config: &ExperimentConfig) -> Option<Table3Row> {
    if config.env_overrides.schedule.is_some() || config.velocity_noise != 0.0 {
        return None;
    }
    let (row, budget) = table3_env(&config.env)?;
    (config.episodes >= budget).then_some(row)
}

/// Chapter 3's budget (episodes per run, Table 3.2) on `env`, if `env` is
/// one of its environments' schedules.
pub fn table3_budget(env: &str) -> Option<u64> {
    table3_env(env).map(|(_, budget)| budget)
}

/// The row of Chapter 3's tables that `env`'s schedule is, with its budget.
fn table3_env(env: &str) -> Option<(Table3Row, u64)> {
    Some(match env {
        "cartpole-ns" | "cartpole-ns-3" => (Table3Row::CartPole, 1500),
        "lunarlander-ns" => (Table3Row::LunarLander, 1500),
        "minigrid-ns" => (Table3Row::MiniGrid, 45_000),
        "vizdoom-ns" => (Table3Row::ViZDoom, 7500),
        _ => return None,
    })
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
    // Chapter 3's quick ViZDoom preset runs `basic` at Chapter 4's budget;
    // Table 4.1's numbers are not its.
    if config.name.starts_with("chapter5") || config.name.starts_with("chapter3") {
        return None;
    }
    scenario_col(config)
}

/// The ViZDoom scenario `config` runs with its own schedule at the full
/// budget (Chapter 4's and Chapter 5's tables alike).
fn scenario_col(config: &ExperimentConfig) -> Option<Table4Col> {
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

/// Table 5.1's (basic, deadly_corridor, defend) and Table 5.3's (basic
/// with 2, 4, 9 changes) F1 of `label`, when `config` is a Chapter 5
/// experiment (named `chapter5-…`) that reproduces one of their cells:
/// a scenario with its own schedule at the full budget, or
/// `chapter5-frequency-<k>`. `fda-plus` is held to FDA's number.
pub fn table5_f1(config: &ExperimentConfig, label: &str) -> Option<f64> {
    if !config.name.starts_with("chapter5") || config.velocity_noise != 0.0 {
        return None;
    }
    let row: [f64; 6] = match label {
        "crl-unsup" => [0.64, 0.59, 0.63, 0.71, 0.60, 0.37],
        "wmmd" => [0.49, 0.25, 0.29, 0.45, 0.40, 0.28],
        "odcp" => [0.52, 0.47, 0.53, 0.25, 0.21, 0.20],
        "frcl" => [0.44, 0.38, 0.51, 0.44, 0.32, 0.31],
        "fromp" => [0.60, 0.61, 0.45, 0.60, 0.43, 0.27],
        "fda" | "fda-plus" => [0.75, 0.69, 0.73, 0.75, 0.63, 0.53],
        _ => return None,
    };
    let col = match config.name.strip_prefix("chapter5-frequency-") {
        Some("2") => 3,
        Some("4") => 4,
        Some("9") => 5,
        Some(_) => return None,
        None => match scenario_col(config)? {
            Table4Col::Basic => 0,
            Table4Col::Corridor => 1,
            Table4Col::Defend => 2,
            Table4Col::Health => return None,
        },
    };
    Some(row[col])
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
        assert_eq!(
            table3_row(&c("minigrid-ns", 45_000)),
            Some(Table3Row::MiniGrid)
        );
        assert_eq!(table3_row(&c("minigrid-ns", 3000)), None);
        assert_eq!(table3_row(&c("vizdoom-ns", 7500)), Some(Table3Row::ViZDoom));
        assert_eq!(table3_row(&c("vizdoom-basic-ns", 1500)), None);
        assert_eq!(table3_row(&c("cartpole-ns", 1000)), None);
        assert_eq!(table3_row(&c("cartpole-ns-5", 1500)), None);
        let mut noisy = c("cartpole-ns", 1500);
        noisy.velocity_noise = 0.01;
        assert_eq!(table3_row(&noisy), None);
        // Table 3.2's budgets, which the report's notes quote.
        assert_eq!(table3_budget("minigrid-ns"), Some(45_000));
        assert_eq!(table3_budget("vizdoom-ns"), Some(7500));
        assert_eq!(table3_budget("vizdoom-basic-ns"), None);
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
        // A Chapter 5 experiment shows Table 5.1's numbers, not Table 4.1's.
        let named = |name: &str, env: &str| ExperimentConfig::new(name, env, 1500, 1, &["fda"]);
        assert_eq!(
            table4_col(&named("chapter5-basic", "vizdoom-basic-ns")),
            None
        );
    }

    #[test]
    fn table5_cells_need_a_chapter5_experiment() {
        let c = |name: &str, env: &str| ExperimentConfig::new(name, env, 1500, 1, &["fda"]);
        let basic = c("chapter5-basic-quick", "vizdoom-basic-ns");
        assert_eq!(table5_f1(&basic, "fda"), Some(0.75));
        assert_eq!(table5_f1(&basic, "fda-plus"), Some(0.75));
        assert_eq!(table5_f1(&basic, "crl-unsup"), Some(0.64));
        assert_eq!(table5_f1(&basic, "bgpg"), None);
        let corridor = c("chapter5-corridor", "vizdoom-corridor-ns");
        assert_eq!(table5_f1(&corridor, "fromp"), Some(0.61));
        let defend = c("chapter5-defend", "vizdoom-defend-ns");
        assert_eq!(table5_f1(&defend, "wmmd"), Some(0.29));
        // Table 5.3 by the experiment's name.
        let f9 = c("chapter5-frequency-9", "gym:nsrl_gym/VizdoomNS-v0");
        assert_eq!(table5_f1(&f9, "fda"), Some(0.53));
        assert_eq!(table5_f1(&f9, "odcp"), Some(0.20));
        // Not Chapter 5: none; health is not in Table 5.1.
        assert_eq!(
            table5_f1(&c("chapter4-basic", "vizdoom-basic-ns"), "fda"),
            None
        );
        assert_eq!(
            table5_f1(&c("chapter5-x", "vizdoom-health-ns"), "fda"),
            None
        );
    }
}
