//! Chapter 6's presets (pixel cartpole with a hidden skybox change, §6.4)
//! on nsrl's native dm_control cartpole (`dmc-cartpole-*`, rendered in
//! Rust; MuJoCo's physics and dm_control's reward).
//!
//! * `chapter6-balance`, `chapter6-swingup`: 64×64 pixels, PlaNet's
//!   defaults, the skybox (102, 153, 204) → (26, 26, 26) in the middle of
//!   training (`dmc-cartpole-*-ns`: balance 200 episodes, change at 100;
//!   swingup 300, change at 150), `planet` and `llcd`, 5 seeds. At PlaNet's
//!   sizes one update takes about 30 s on one core here (`nsrl bench
//!   planet`), so these are for a GPU or a cluster.
//! * `-quick`: 32×32 pixels, [`PlanetConfig::quick`]'s sizes with 100
//!   updates per episode, 60 episodes with the change at 30, 2 seeds.
//! * `chapter6-latents`: `llcd` alone on `chapter6-balance-quick`'s
//!   setting, 1 seed, writing `latents.csv` (Fig. 6.10's data; no plot yet).
//!
//! The detection tolerance is 10 episodes (5 % of the balance budget; the
//! thesis reports no tolerance for Chapter 6).

use nsrl_agents::planet::PlanetConfig;

use crate::config::ExperimentConfig;
use crate::presets::Preset;
use nsrl_envs::registry::skybox_stages;
use nsrl_envs::schedule::Schedule;

/// The methods of the Chapter 6 presets.
const METHODS: [&str; 2] = ["planet", "llcd"];

/// PlaNet's sizes for a quick run: [`PlanetConfig::quick`] with 100
/// updates per episode (PlaNet's count).
pub fn quick_planet() -> PlanetConfig {
    PlanetConfig {
        updates_per_episode: 100,
        ..PlanetConfig::quick()
    }
}

fn with_planet(mut c: ExperimentConfig, cfg: &PlanetConfig) -> ExperimentConfig {
    let table = match toml::Value::try_from(cfg) {
        Ok(toml::Value::Table(t)) => t,
        _ => unreachable!("a PlanetConfig serialises to a table"),
    };
    for (k, v) in &table {
        c.set_option("planet", k, v.clone());
    }
    c.method
        .entry("llcd".to_string())
        .or_default()
        .insert("planet".into(), toml::Value::Table(table));
    c
}

/// A Chapter 6 experiment on `env` (its own schedule) or, with `change`,
/// on the stationary id's pixels with the skybox changing at episode
/// `change` of `episodes`.
fn experiment(
    name: &str,
    env: &str,
    episodes: u64,
    seeds: usize,
    change: Option<u64>,
    cfg: &PlanetConfig,
) -> ExperimentConfig {
    let mut c = ExperimentConfig::new(name, env, episodes, seeds, &METHODS);
    c.tolerance = 10;
    if let Some(cp) = change {
        c.env_overrides.schedule = Some(Schedule::episodes(
            skybox_stages().to_vec(),
            vec![cp],
            Some(episodes),
        ));
    }
    with_planet(c, cfg)
}

/// The presets of `llcd`'s folder.
pub fn presets() -> Vec<Preset> {
    let full = PlanetConfig::planet();
    let quick = quick_planet();
    let one = |name, description, c| Preset {
        name,
        description,
        experiments: vec![c],
    };
    vec![
        one(
            "chapter6-balance",
            "Table 6.2 cartpole-balance: 64x64 pixels, skybox darkens at episode 100 of 200; planet, llcd, PlaNet's sizes, 5 seeds",
            experiment("chapter6-balance", "dmc-cartpole-balance-ns", 200, 5, None, &full),
        ),
        one(
            "chapter6-swingup",
            "Table 6.2 cartpole-swingup: 64x64 pixels, skybox darkens at episode 150 of 300; planet, llcd, PlaNet's sizes, 5 seeds",
            experiment("chapter6-swingup", "dmc-cartpole-swingup-ns", 300, 5, None, &full),
        ),
        one(
            "chapter6-balance-quick",
            "chapter6-balance at 32x32 with quick PlaNet sizes, 60 episodes (change at 30), 2 seeds",
            experiment("chapter6-balance-quick", "dmc-cartpole-balance-32", 60, 2, Some(30), &quick),
        ),
        one(
            "chapter6-latents",
            "Fig. 6.10's data: llcd on chapter6-balance-quick (1 seed) writing latents.csv (posterior means, mean pixel value, BOCPD's MAP run length per step)",
            {
                let mut c = experiment(
                    "chapter6-latents",
                    "dmc-cartpole-balance-32",
                    60,
                    1,
                    Some(30),
                    &quick,
                );
                c.methods = vec!["llcd".into()];
                c.set_option("llcd", "log_latents", true);
                c
            },
        ),
        one(
            "chapter6-swingup-quick",
            "chapter6-swingup at 32x32 with quick PlaNet sizes, 60 episodes (change at 30), 2 seeds",
            experiment("chapter6-swingup-quick", "dmc-cartpole-swingup-32", 60, 2, Some(30), &quick),
        ),
    ]
}

/// Thesis Table 6.2's average returns (change in the middle of training)
/// for the experiment's task, as a report note.
pub fn table6_2(config: &ExperimentConfig) -> Option<&'static str> {
    let name = config.name.as_str();
    if !name.starts_with("chapter6-") {
        return None;
    }
    if name.contains("balance") {
        Some("cartpole-balance: LLCD 646.4 ± 13.1, PlaNet 541.8 ± 9.2")
    } else if name.contains("swingup") {
        Some("cartpole-swingup: LLCD 462.0 ± 8.2, PlaNet 449.8 ± 6.2")
    } else {
        None
    }
}
