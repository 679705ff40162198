//! Chapter 4's presets (ViZDoom, §4.4) and nsrl's CartPole one.
//!
//! Every ViZDoom experiment runs PPO-based learners with the thesis's
//! Table 3.2 PPO (`[ppo]` preset `thesis`), the thesis's conv encoder
//! (`encoder = "thesis"`: 4 conv 3×3×16 + one linear layer) and rewards
//! × 0.01 for learning (ViZDoom's returns are in the hundreds; unscaled,
//! the critic's gradient swamped the policy's under the 0.5 gradient clip
//! and PPO did not learn `basic` in 1500 episodes; scaled it did). The
//! thesis states no budget for Chapter 4: nsrl runs Chapter 3's 1500
//! episodes with changes at 500 and 1000 (the `vizdoom-*-ns` ids).
//! `trpo` is not in them: its own options table has no reward scale yet.

use nsrl_agents::policy::EncoderKind;

use crate::config::ExperimentConfig;
use crate::presets::{held_out, Preset};
use nsrl_envs::schedule::{Schedule, Stage};

/// A ViZDoom scenario's presets: env id, the full preset's name and
/// description, the quick preset's name and description.
pub type Scenario = (
    &'static str,
    &'static str,
    &'static str,
    &'static str,
    &'static str,
);

/// Each scenario's full preset (10 seeds, `main`) and quick one (3 seeds,
/// `quick`), in that order (Chapters 4 and 5).
pub fn scenario_presets(scenarios: &[Scenario], main: &[&str], quick: &[&str]) -> Vec<Preset> {
    scenarios
        .iter()
        .flat_map(|&(env, name, description, quick_name, quick_description)| {
            [
                Preset {
                    name,
                    description,
                    experiments: vec![vizdoom(name, env, 10, main)],
                },
                Preset {
                    name: quick_name,
                    description: quick_description,
                    experiments: vec![vizdoom(quick_name, env, 3, quick)],
                },
            ]
        })
        .collect()
}

/// Chapter 4's scenarios, one row each.
const SCENARIOS: [Scenario; 4] = [
    (
        "vizdoom-basic-ns",
        "chapter4-basic",
        "Table 4.1 basic: simpler_basic -> basic -> dim basic; ppo, bgpg, crl-unsup, odcp, perm-kl, wmmd, bada, bada-plus, 10 seeds",
        "chapter4-basic-quick",
        "chapter4-basic with 3 seeds and ppo, bgpg, bada, bada-plus (1500 episodes; 7 min here)",
    ),
    (
        "vizdoom-health-ns",
        "chapter4-health",
        "Table 4.1 health_gathering: new rooms (walls, medkit look) twice; ppo, bgpg, crl-unsup, odcp, perm-kl, wmmd, bada, bada-plus, 10 seeds",
        "chapter4-health-quick",
        "chapter4-health with 3 seeds and ppo, bgpg, bada, bada-plus (1500 episodes; long episodes, not timed here)",
    ),
    (
        "vizdoom-corridor-ns",
        "chapter4-corridor",
        "Table 4.1 deadly_corridor: 6 -> 5 -> 4 enemies; ppo, bgpg, crl-unsup, odcp, perm-kl, wmmd, bada, bada-plus, 10 seeds",
        "chapter4-corridor-quick",
        "chapter4-corridor with 3 seeds and ppo, bgpg, bada, bada-plus (1500 episodes; 3 min here)",
    ),
    (
        "vizdoom-defend-ns",
        "chapter4-defend",
        "Table 4.1 defend_the_line -> defend_the_center -> dim center; ppo, bgpg, crl-unsup, odcp, perm-kl, wmmd, bada, bada-plus, 10 seeds",
        "chapter4-defend-quick",
        "chapter4-defend with 3 seeds and ppo, bgpg, bada, bada-plus (1500 episodes; 15 min here)",
    ),
];

/// A ViZDoom experiment with Chapter 4's learner settings (module docs).
pub fn vizdoom(name: &str, env: &str, seeds: usize, methods: &[&str]) -> ExperimentConfig {
    let mut c = ExperimentConfig::new(name, env, 1500, seeds, methods);
    c.ppo.encoder = Some(EncoderKind::Thesis);
    c.ppo.reward_scale = Some(0.01);
    c
}

/// `basic` with `k` evenly spaced changes in 1500 episodes, its three
/// looks (simpler_basic, basic, basic at light 0.5) in turn (Tables 4.2
/// and 5.3): the experiment `<chapter>-frequency-<k>`.
pub fn frequency(chapter: &str, k: u64, seeds: usize, methods: &[&str]) -> ExperimentConfig {
    let looks = [(0.0, 1.0), (1.0, 1.0), (1.0, 0.5)];
    let stages = (0..=k as usize)
        .map(|i| {
            let (s, l) = looks[i % 3];
            Stage::new(&[("scenario", s), ("light", l)])
        })
        .collect();
    let points = (1..=k).map(|i| 1500 * i / (k + 1)).collect();
    let mut c = vizdoom(
        &format!("{chapter}-frequency-{k}"),
        "gym:nsrl_gym/VizdoomNS-v0",
        seeds,
        methods,
    );
    c.env_overrides.schedule = Some(Schedule::episodes(stages, points, Some(1500)));
    c
}

/// The presets of `bada`'s folder.
pub fn presets() -> Vec<Preset> {
    let main = [
        "ppo",
        "bgpg",
        "crl-unsup",
        "odcp",
        "perm-kl",
        "wmmd",
        "bada",
        "bada-plus",
    ];
    let quick = ["ppo", "bgpg", "bada", "bada-plus"];
    let mut out = scenario_presets(&SCENARIOS, &main, &quick);
    out.push(Preset {
        name: "chapter4-frequency",
        description: "Table 4.2, Fig. 4.7: basic with 2, 4 and 9 change points; ppo, crl-unsup, bada, bada-plus",
        experiments: [2, 4, 9]
            .iter()
            .map(|&k| frequency("chapter4", k, 10, &["ppo", "crl-unsup", "bada", "bada-plus"]))
            .collect(),
    });
    out.push(Preset {
        name: "chapter4-delta",
        description: "Fig. 4.8: bada-oracle on basic with a fixed delta of 0, 0.1, 0.5, 1 and 2",
        experiments: ["0", "0.1", "0.5", "1", "2"]
            .iter()
            .map(|d| {
                let mut c = vizdoom(
                    &format!("chapter4-delta-{d}"),
                    "vizdoom-basic-ns",
                    10,
                    &["bada-oracle"],
                );
                c.set_option("bada", "delta", d.parse::<f64>().unwrap_or(0.0));
                c
            })
            .collect(),
    });
    out.push(Preset {
        name: "chapter4-adaptation",
        description: "Fig. 4.6: adaptation with the true change points on basic: bada-oracle, crl-unsup-oracle, restart-oracle, bgpg, ppo",
        experiments: vec![vizdoom(
            "chapter4-adaptation",
            "vizdoom-basic-ns",
            10,
            &["ppo", "bgpg", "bada-oracle", "crl-unsup-oracle", "restart-oracle"],
        )],
    });
    let c = held_out(
        "bada-cartpole",
        "cartpole-ns",
        &[
            "ppo",
            "trpo",
            "bgpg",
            "bada",
            "bada-plus",
            "bada-oracle",
            "restart-oracle",
        ],
    );
    out.push(Preset {
        name: "bada-cartpole",
        description: "nsrl's Chapter 4 on cartpole-ns: ppo, trpo, bgpg, bada, bada-plus, bada-oracle, restart-oracle, held-out seeds 10-19",
        experiments: vec![c],
    });
    out
}
