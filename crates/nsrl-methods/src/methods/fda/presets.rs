//! Chapter 5's presets (ViZDoom, §5.4) and nsrl's CartPole one.
//!
//! The ViZDoom experiments use Chapter 4's learner settings
//! ([`crate::methods::bada::presets::vizdoom`]: the thesis's PPO with its
//! conv encoder, rewards × 0.01) and scenarios: `basic` (simpler_basic →
//! basic → dim basic), `deadly_corridor` (6 → 5 → 4 enemies) and
//! `defend_the_line` → `defend_the_center` → dim center, as §5.4.1
//! describes them; 1500 episodes, changes at 500 and 1000 (the thesis
//! states no budget). Fig. 5.5's and Fig. 5.6's ablations run
//! `fda-oracle` (the true change points), so the adaptation is compared
//! without the detector's errors.

use crate::config::ExperimentConfig;
use crate::methods::bada::presets::{frequency, scenario_presets, vizdoom, Scenario};
use crate::presets::{held_out, Preset};

/// Chapter 5's scenarios, one row each.
const SCENARIOS: [Scenario; 3] = [
    (
        "vizdoom-basic-ns",
        "chapter5-basic",
        "Tables 5.1-5.2 basic: simpler_basic -> basic -> dim basic; bgpg, crl-unsup, odcp, wmmd, frcl, fromp, fda, fda-r, wda, fda-plus, 10 seeds",
        "chapter5-basic-quick",
        "chapter5-basic with 3 seeds (1500 episodes)",
    ),
    (
        "vizdoom-corridor-ns",
        "chapter5-corridor",
        "Tables 5.1-5.2 deadly_corridor: 6 -> 5 -> 4 enemies; bgpg, crl-unsup, odcp, wmmd, frcl, fromp, fda, fda-r, wda, fda-plus, 10 seeds",
        "chapter5-corridor-quick",
        "chapter5-corridor with 3 seeds (1500 episodes)",
    ),
    (
        "vizdoom-defend-ns",
        "chapter5-defend",
        "Tables 5.1-5.2 defend_the_line -> defend_the_center -> dim center; bgpg, crl-unsup, odcp, wmmd, frcl, fromp, fda, fda-r, wda, fda-plus, 10 seeds",
        "chapter5-defend-quick",
        "chapter5-defend with 3 seeds (1500 episodes)",
    ),
];

/// The selection strategies of Fig. 5.5–5.6, FDA's first.
pub const SELECTIONS: [&str; 5] = ["boundary_reward", "boundary", "reward", "reservoir", "td"];

/// `fda-oracle` on `basic` with the memory chosen by `selection` (and a
/// fixed δ if given).
fn ablation(name: &str, selection: &str, delta: Option<f64>, seeds: usize) -> ExperimentConfig {
    let mut c = vizdoom(name, "vizdoom-basic-ns", seeds, &["fda-oracle"]);
    c.set_option("fda", "selection", selection);
    if let Some(d) = delta {
        c.set_option("fda", "delta", d);
    }
    c
}

/// The presets of `fda`'s folder.
pub fn presets() -> Vec<Preset> {
    let main = [
        "bgpg",
        "crl-unsup",
        "odcp",
        "wmmd",
        "frcl",
        "fromp",
        "fda",
        "fda-r",
        "wda",
        "fda-plus",
    ];
    let mut out = scenario_presets(&SCENARIOS, &main, &main);
    let detectors = [
        "bgpg",
        "crl-unsup",
        "wmmd",
        "odcp",
        "frcl",
        "fromp",
        "fda",
        "fda-plus",
    ];
    out.push(Preset {
        name: "chapter5-frequency",
        description: "Table 5.3, Fig. 5.7: basic with 2, 4 and 9 change points; bgpg, crl-unsup, wmmd, odcp, frcl, fromp, fda, fda-plus, 5 seeds",
        experiments: [2, 4, 9]
            .iter()
            .map(|&k| frequency("chapter5", k, 5, &detectors))
            .collect(),
    });
    out.push(Preset {
        name: "chapter5-selection",
        description: "Fig. 5.5: fda-oracle on basic with the memory chosen by boundary+reward (FDA), boundary, reward, reservoir, td error; 10 seeds",
        experiments: SELECTIONS
            .iter()
            .map(|s| ablation(&format!("chapter5-selection-{s}"), s, None, 10))
            .collect(),
    });
    out.push(Preset {
        name: "chapter5-delta",
        description: "Fig. 5.6: fda-oracle on basic with a fixed delta of 0.1, 0.3, 0.5, 0.7, 0.9 for each selection strategy; 5 seeds",
        experiments: ["0.1", "0.3", "0.5", "0.7", "0.9"]
            .iter()
            .flat_map(|d| {
                SELECTIONS.iter().map(move |s| {
                    let v = d.parse::<f64>().unwrap_or(0.5);
                    ablation(&format!("chapter5-delta-{d}-{s}"), s, Some(v), 5)
                })
            })
            .collect(),
    });
    let c = held_out(
        "fda-cartpole",
        "cartpole-ns",
        &[
            "ppo",
            "bgpg",
            "fda",
            "fda-r",
            "wda",
            "frcl",
            "fromp",
            "fda-plus",
            "fda-oracle",
        ],
    );
    out.push(Preset {
        name: "fda-cartpole",
        description: "nsrl's Chapter 5 on cartpole-ns: ppo, bgpg, fda, fda-r, wda, frcl, fromp, fda-plus, fda-oracle, held-out seeds 10-19",
        experiments: vec![c],
    });
    out
}
