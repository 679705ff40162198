//! Built-in experiments (thesis Chapter 3 on CartPole, and the robustness
//! checks of darl-plus). A preset is a list of experiments run one after
//! the other, each into its own folder.
//!
//! | preset | experiments |
//! |---|---|
//! | `chapter3-cartpole` | Table 3.3/3.5, Fig. 3.5: cartpole-ns; ppo, gem, crl-unsup, odcp, darl, darl-plus; Table 3.2 PPO; S = 250; tolerance 25; 5 seeds |
//! | `chapter3-cartpole-ablation` | Table 3.4, Fig. 3.7/3.10: darl, darl-policy-only, darl-episodic-only, darl-oracle, restart-oracle, gem |
//! | `chapter3-window` | Table 3.6/3.7: darl with S = 100, 150, …, 350 |
//! | `chapter3-frequency` | Fig. 3.11: 3, 5 and 10 change points (cartpole-ns-3/5/10) |
//! | `darl-plus-noise` | cartpole-ns with Gaussian velocity noise σ = 0.01 and 0.05 |
//! | `darl-plus-stationary` | stationary CartPole, σ = 0 and 0.05 (false alarms) |
//! | `darl-plus-small` | smaller changes: pole length 0.5 → 0.7 → 0.4; gravity 9.8 → 12.25 → 7.35 (±25 %) |

use nsrl_envs::schedule::{Schedule, Stage};

use super::config::{DarlOptions, ExperimentConfig};
use super::ExperimentError;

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

/// The preset names with their descriptions.
pub const PRESETS: [(&str, &str); 7] = [
    (
        "chapter3-cartpole",
        "Table 3.3/3.5: ppo, gem, crl-unsup, odcp, darl, darl-plus on cartpole-ns",
    ),
    (
        "chapter3-cartpole-ablation",
        "Table 3.4, Fig. 3.7/3.10: joint vs policy-only vs episodic-only detection, oracles",
    ),
    (
        "chapter3-window",
        "Table 3.6/3.7: DARL with windows S = 100..350",
    ),
    ("chapter3-frequency", "Fig. 3.11: 3, 5 and 10 change points"),
    (
        "darl-plus-noise",
        "cartpole-ns with velocity noise 0.01 and 0.05",
    ),
    (
        "darl-plus-stationary",
        "stationary CartPole, noise 0 and 0.05: false alarms",
    ),
    (
        "darl-plus-small",
        "smaller changes: pole length and gravity +-25 %",
    ),
];

/// The base experiment: thesis Table 3.1 CartPole, Table 3.2 PPO, 1500
/// episodes, 5 seeds, tolerance 25 episodes.
pub fn base(name: &str, env: &str, methods: &[&str]) -> ExperimentConfig {
    ExperimentConfig {
        name: name.into(),
        env: env.into(),
        episodes: 1500,
        seeds: 5,
        first_seed: 0,
        methods: methods.iter().map(|m| m.to_string()).collect(),
        tolerance: 25,
        velocity_noise: 0.0,
        env_overrides: Default::default(),
        ppo: Default::default(),
        darl: DarlOptions::default(),
        darl_plus: Default::default(),
        crl_unsup: Default::default(),
        odcp: Default::default(),
        gem: Default::default(),
    }
}

fn three_stage(param: &str, values: [f64; 3]) -> Schedule {
    Schedule::episodes(
        values.iter().map(|v| Stage::new(&[(param, *v)])).collect(),
        vec![500, 1000],
        Some(1500),
    )
}

/// Looks a preset up by name; unknown names list the known ones.
pub fn preset(name: &str) -> Result<Preset, ExperimentError> {
    let main = ["ppo", "gem", "crl-unsup", "odcp", "darl", "darl-plus"];
    let (description, experiments) = match name {
        "chapter3-cartpole" => (PRESETS[0].1, vec![base(name, "cartpole-ns", &main)]),
        "chapter3-cartpole-ablation" => (
            PRESETS[1].1,
            vec![base(
                name,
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
        ),
        "chapter3-window" => (
            PRESETS[2].1,
            [100, 150, 200, 250, 300, 350]
                .iter()
                .map(|&w| {
                    let mut c = base(&format!("chapter3-window-{w}"), "cartpole-ns", &["darl"]);
                    c.darl.policy_window = w;
                    c
                })
                .collect(),
        ),
        "chapter3-frequency" => (
            PRESETS[3].1,
            [3, 5, 10]
                .iter()
                .map(|&k| {
                    base(
                        &format!("chapter3-frequency-{k}"),
                        &format!("cartpole-ns-{k}"),
                        &["ppo", "crl-unsup", "darl", "darl-plus"],
                    )
                })
                .collect(),
        ),
        "darl-plus-noise" => (
            PRESETS[4].1,
            [("0.01", 0.01), ("0.05", 0.05)]
                .iter()
                .map(|(s, v)| {
                    let mut c = base(
                        &format!("darl-plus-noise-{s}"),
                        "cartpole-ns",
                        &["ppo", "darl", "darl-plus"],
                    );
                    c.velocity_noise = *v;
                    c
                })
                .collect(),
        ),
        "darl-plus-stationary" => (
            PRESETS[5].1,
            [("0", 0.0), ("0.05", 0.05)]
                .iter()
                .map(|(s, v)| {
                    let mut c = base(
                        &format!("darl-plus-stationary-{s}"),
                        "cartpole",
                        &["darl", "darl-plus"],
                    );
                    c.velocity_noise = *v;
                    c
                })
                .collect(),
        ),
        "darl-plus-small" => (
            PRESETS[6].1,
            vec![
                {
                    let mut c = base(
                        "darl-plus-small-length",
                        "cartpole",
                        &["ppo", "darl-plus", "darl-plus-oracle"],
                    );
                    c.env_overrides.schedule = Some(three_stage("length", [0.5, 0.7, 0.4]));
                    c
                },
                {
                    let mut c = base(
                        "darl-plus-small-gravity",
                        "cartpole",
                        &["ppo", "darl-plus", "darl-plus-oracle"],
                    );
                    c.env_overrides.schedule = Some(three_stage("gravity", [9.8, 12.25, 7.35]));
                    c
                },
            ],
        ),
        _ => {
            return Err(ExperimentError::UnknownPreset {
                name: name.to_string(),
                known: PRESETS
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
            })
        }
    };
    let name = PRESETS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(n, _)| *n)
        .unwrap_or("custom");
    Ok(Preset {
        name,
        description,
        experiments,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_checks_and_unknown_lists_known() {
        for (n, _) in PRESETS {
            let p = preset(n).unwrap();
            assert!(!p.experiments.is_empty());
            for e in &p.experiments {
                e.check().unwrap_or_else(|err| panic!("{n}: {err}"));
            }
        }
        let e = preset("chapter3").unwrap_err().to_string();
        assert!(e.contains("chapter3-cartpole-ablation"), "{e}");
    }
}
