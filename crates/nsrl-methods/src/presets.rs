//! Built-in experiments. A preset is a list of experiments run one after
//! the other, each into its own folder. The presets of Chapter 3 that
//! compare several methods are here; a preset that belongs to one method
//! lives in that method's folder ([`crate::method::MethodDef::presets`]).
//!
//! | preset | experiments |
//! |---|---|
//! | `chapter3-cartpole` | Table 3.3/3.5, Fig. 3.5: cartpole-ns; ppo, gem, crl-unsup, odcp, darl, darl-plus; Table 3.2 PPO; S = 250; tolerance 25; 5 seeds |
//! | `chapter3-cartpole-ablation` | Table 3.4, Fig. 3.7/3.10: darl, darl-policy-only, darl-episodic-only, darl-oracle, restart-oracle, gem |
//! | `chapter3-frequency` | Fig. 3.11: 3, 5 and 10 change points (cartpole-ns-3/5/10) |
//! | `chapter3-window` (darl) | Table 3.6/3.7: darl with S = 100, 150, …, 350 |
//! | `darl-plus-noise`, `darl-plus-stationary`, `darl-plus-small` (darl-plus) | its robustness checks |
//! | `robustness-cartpole`, `robustness-cartpole-dev` ([`crate::suite`]) | drawn schedules: held-out and dev parts |

use crate::config::ExperimentConfig;

/// A named list of experiments.
#[derive(Debug, Clone)]
pub struct Preset {
    /// Name.
    pub name: &'static str,
    /// One line.
    pub description: &'static str,
    /// The experiments.
    pub experiments: Vec<ExperimentConfig>,
}

/// The base experiment: thesis Table 3.1 CartPole, Table 3.2 PPO, 1500
/// episodes, 5 seeds, tolerance 25 episodes.
pub fn base(name: &str, env: &str, methods: &[&str]) -> ExperimentConfig {
    ExperimentConfig::new(name, env, 1500, 5, methods)
}

/// The presets that compare several methods (the registry adds those of
/// single methods: [`crate::registry::Registry::presets`]).
pub fn shared() -> Vec<Preset> {
    let main = ["ppo", "gem", "crl-unsup", "odcp", "darl", "darl-plus"];
    vec![
        Preset {
            name: "chapter3-cartpole",
            description: "Table 3.3/3.5: ppo, gem, crl-unsup, odcp, darl, darl-plus on cartpole-ns",
            experiments: vec![base("chapter3-cartpole", "cartpole-ns", &main)],
        },
        Preset {
            name: "chapter3-cartpole-ablation",
            description:
                "Table 3.4, Fig. 3.7/3.10: joint vs policy-only vs episodic-only detection, oracles",
            experiments: vec![base(
                "chapter3-cartpole-ablation",
                "cartpole-ns",
                &[
                    "darl",
                    "darl-policy-only",
                    "darl-episodic-only",
                    "darl-oracle",
                    "restart-oracle",
                    "gem",
                ],
            )],
        },
        Preset {
            name: "chapter3-frequency",
            description: "Fig. 3.11: 3, 5 and 10 change points",
            experiments: [3, 5, 10]
                .iter()
                .map(|&k| {
                    base(
                        &format!("chapter3-frequency-{k}"),
                        &format!("cartpole-ns-{k}"),
                        &["ppo", "crl-unsup", "darl", "darl-plus"],
                    )
                })
                .collect(),
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registry::Registry;

    #[test]
    fn every_preset_checks_round_trips_and_unknown_lists_known() {
        let reg = Registry::builtin();
        let all = reg.presets();
        assert_eq!(all.len(), 9);
        for p in &all {
            assert!(!p.experiments.is_empty());
            for e in &p.experiments {
                reg.check(e)
                    .unwrap_or_else(|err| panic!("{}: {err}", p.name));
                let back = ExperimentConfig::from_toml(&e.to_toml().unwrap()).unwrap();
                assert_eq!(&back, e, "{}", p.name);
            }
        }
        let e = reg.preset("chapter3").unwrap_err().to_string();
        assert!(
            e.contains("chapter3-cartpole-ablation") && e.contains("darl-plus-small"),
            "{e}"
        );
    }
}
