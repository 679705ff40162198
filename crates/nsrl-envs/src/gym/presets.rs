//! The bridged non-stationary presets of the thesis: `lunarlander-ns`,
//! `minigrid-ns` and `vizdoom-ns` (SPEC §1, Table 3.1, §3.4.1, §4.4.1).
//!
//! Each is a Gymnasium environment plus a [`Schedule`] over hidden
//! attributes of the unwrapped env, counted in episodes. A preset id takes
//! `?k=v` arguments like a `gym:` id; they go to `gymnasium.make` (e.g.
//! `vizdoom-ns?grey=false&height=120&width=160`).
//!
//! | id | Gymnasium env | stages | change points |
//! |---|---|---|---|
//! | `lunarlander-ns` | `LunarLander-v3` | wind level 0 → 0.25 → 0.5: `enable_wind` off, then on with `wind_power = 20·level` = 5, 10 (turbulence stays Gymnasium's 1.5) | episodes 500, 1000 of 1500 |
//! | `minigrid-ns` | `nsrl_gym/MiniGridNS-v0` (8×8 room, `python/nsrl_gym/minigrid_ns.py`) | obstacle `layout` 0 → 1 → 2 | episodes 15000, 30000 of 45000 |
//! | `vizdoom-ns` | `nsrl_gym/VizdoomNS-v0` (basic, frame skip 12, 64×80 grey, `python/nsrl_gym/vizdoom_ns.py`) | `simpler_basic` → `basic` (darker, other textures) → `basic` at light level 0.5 | episodes 2500, 5000 of 7500 |
//! | `vizdoom-basic-ns` | the same (`task=basic`) | as `vizdoom-ns` | episodes 500, 1000 of 1500 |
//! | `vizdoom-health-ns` | the same, `task=health` (`health_gathering`) | new rooms: walls and medkit sprite changed twice (scenario 0 → 1 → 2) | episodes 500, 1000 of 1500 |
//! | `vizdoom-corridor-ns` | `task=corridor` (`deadly_corridor`, 7 actions) | 6 → 5 → 4 enemies | episodes 500, 1000 of 1500 |
//! | `vizdoom-defend-ns` | `task=defend` | `defend_the_line` → `defend_the_center` → the centre at light level 0.5 | episodes 500, 1000 of 1500 |
//!
//! The VizDoom change points are the thesis's Ch. 3 figures' (Figs. 3.5,
//! 3.6: "changes at episode {2500, 5000}"). Chapter 4 states neither its
//! budget nor its change points; its scenarios (§4.4.1, with Ch. 5's
//! "from 6 to 5 and 4" enemies and darker `defend_the_center`) take
//! Chapter 3's CartPole/LunarLander schedule: 1500 episodes, changes at
//! 500 and 1000. The edited maps are made by `omgifol` (the module docs of
//! `vizdoom_ns.py` say what changes).

use crate::env::EnvError;
use crate::schedule::{Schedule, Stage};

use super::config::GymConfig;

/// The preset ids with a one-line description each.
pub const PRESETS: [(&str, &str); 7] = [
    (
        "lunarlander-ns",
        "LunarLander-v3 (bridged), wind level 0 -> 0.25 -> 0.5 (wind_power = 20*level) at episodes 500, 1000 of 1500",
    ),
    (
        "minigrid-ns",
        "MiniGrid 8x8 room (bridged), obstacle layout 0 -> 1 -> 2 at episodes 15000, 30000 of 45000",
    ),
    (
        "vizdoom-ns",
        "ViZDoom basic (bridged, frame skip 12, 64x80 grey): simpler_basic -> basic -> basic at light 0.5, episodes 2500, 5000 of 7500",
    ),
    (
        "vizdoom-basic-ns",
        "ViZDoom basic (bridged), Chapter 4's schedule: simpler_basic -> basic -> basic at light 0.5, episodes 500, 1000 of 1500",
    ),
    (
        "vizdoom-health-ns",
        "ViZDoom health_gathering (bridged): walls and medkit look changed twice (new rooms; maps edited with omgifol), episodes 500, 1000 of 1500",
    ),
    (
        "vizdoom-corridor-ns",
        "ViZDoom deadly_corridor (bridged, 7 actions): 6 -> 5 -> 4 enemies (map edited with omgifol), episodes 500, 1000 of 1500",
    ),
    (
        "vizdoom-defend-ns",
        "ViZDoom defend_the_line -> defend_the_center -> defend_the_center at light 0.5 (bridged), episodes 500, 1000 of 1500",
    ),
];

/// ViZDoom's three stages of a map and its successor: the first map, the
/// second, the second at light level 0.5 (`vizdoom-ns`, `vizdoom-basic-ns`,
/// `vizdoom-defend-ns`).
fn three_looks() -> Vec<Stage> {
    vec![
        Stage::new(&[("scenario", 0.0), ("light", 1.0)]),
        Stage::new(&[("scenario", 1.0), ("light", 1.0)]),
        Stage::new(&[("scenario", 1.0), ("light", 0.5)]),
    ]
}

/// The Gymnasium configuration and schedule of a preset id (with optional
/// `?k=v` arguments), or `None` when `id` is not a bridged preset.
pub fn preset(id: &str) -> Result<Option<(GymConfig, Schedule)>, EnvError> {
    let (name, query) = match id.split_once('?') {
        Some((n, q)) => (n, Some(q)),
        None => (id, None),
    };
    let (gym_id, stages, change_points, total) = match name {
        "lunarlander-ns" => (
            "LunarLander-v3",
            [0.0, 0.25, 0.5]
                .iter()
                .map(|&level: &f64| {
                    Stage::new(&[
                        ("enable_wind", if level > 0.0 { 1.0 } else { 0.0 }),
                        ("wind_power", 20.0 * level),
                    ])
                })
                .collect::<Vec<_>>(),
            vec![500, 1000],
            1500,
        ),
        "minigrid-ns" => (
            "nsrl_gym/MiniGridNS-v0",
            (0..3)
                .map(|k| Stage::new(&[("layout", k as f64)]))
                .collect(),
            vec![15_000, 30_000],
            45_000,
        ),
        "vizdoom-ns" => (
            "nsrl_gym/VizdoomNS-v0",
            three_looks(),
            vec![2500, 5000],
            7500,
        ),
        "vizdoom-health-ns" | "vizdoom-corridor-ns" => (
            if name == "vizdoom-health-ns" {
                "nsrl_gym/VizdoomNS-v0?task=health"
            } else {
                "nsrl_gym/VizdoomNS-v0?task=corridor"
            },
            (0..3)
                .map(|k| Stage::new(&[("scenario", k as f64), ("light", 1.0)]))
                .collect(),
            vec![500, 1000],
            1500,
        ),
        "vizdoom-basic-ns" => (
            "nsrl_gym/VizdoomNS-v0",
            three_looks(),
            vec![500, 1000],
            1500,
        ),
        "vizdoom-defend-ns" => (
            "nsrl_gym/VizdoomNS-v0?task=defend",
            three_looks(),
            vec![500, 1000],
            1500,
        ),
        _ => return Ok(None),
    };
    let spec = match (query, gym_id.contains('?')) {
        (Some(q), true) => format!("{gym_id}&{q}"),
        (Some(q), false) => format!("{gym_id}?{q}"),
        (None, _) => gym_id.to_string(),
    };
    let cfg = GymConfig::parse(&spec)?;
    Ok(Some((
        cfg,
        Schedule::episodes(stages, change_points, Some(total)),
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_have_the_thesis_schedules() {
        let (cfg, s) = preset("lunarlander-ns").unwrap().unwrap();
        assert_eq!(cfg.id, "LunarLander-v3");
        assert_eq!(s.change_points, vec![500, 1000]);
        assert_eq!(s.total, Some(1500));
        // Table 3.1: wind level 0.5 -> wind_power 20 * 0.5 = 10.
        assert_eq!(s.stages[2].params["wind_power"], 10.0);
        assert_eq!(s.stages[0].params["enable_wind"], 0.0);
        let (_, s) = preset("minigrid-ns").unwrap().unwrap();
        assert_eq!(s.change_points, vec![15_000, 30_000]);
        let (cfg, s) = preset("vizdoom-ns?grey=false").unwrap().unwrap();
        assert_eq!(cfg.kwargs["grey"], serde_json::Value::Bool(false));
        assert_eq!(s.change_points, vec![2500, 5000]);
        for (id, _) in PRESETS {
            preset(id).unwrap().unwrap().1.check().unwrap();
        }
        let (cfg, s) = preset("vizdoom-corridor-ns?grey=false").unwrap().unwrap();
        assert_eq!(
            cfg.kwargs["task"],
            serde_json::Value::String("corridor".into())
        );
        assert_eq!(cfg.kwargs["grey"], serde_json::Value::Bool(false));
        assert_eq!(s.change_points, vec![500, 1000]);
        assert!(preset("cartpole").unwrap().is_none());
    }
}
