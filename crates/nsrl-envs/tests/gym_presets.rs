//! The bridged presets step with their schedules changing at the right
//! episodes, and each change is the change Gymnasium would make itself.
//!
//! Needs the optional packages of `python/requirements.txt` (box2d,
//! minigrid, vizdoom); a test whose package is missing says so and skips.

use std::collections::BTreeMap;

use nsrl_envs::gym::{self, GymConfig, GymEnv, GymVectorEnv};

use nsrl_envs::schedule::{Schedule, ScheduledEnv, Stage};
use nsrl_envs::vector::{SyncVectorEnv, VectorEnv};
use nsrl_envs::{Action, Env};

fn python_has(module: &str) -> bool {
    let python = GymConfig::new("x").python();
    let ok = std::process::Command::new(&python)
        .args(["-c", &format!("import {module}")])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !ok {
        eprintln!(
            "SKIPPED: Python module '{module}' is not importable by {python}; \
             install it with: python3 -m pip install -r python/requirements.txt"
        );
    }
    ok
}

/// Resets `env` with `seed`, then takes `n` steps of `action` (stopping at
/// the episode's end); returns the observations.
fn rollout(env: &mut dyn Env, seed: u64, action: &Action, n: usize) -> (usize, Vec<Vec<f32>>) {
    let (o, info) = env.reset(Some(seed)).unwrap();
    let mut obs = vec![o];
    for _ in 0..n {
        let s = env.step(action).unwrap();
        obs.push(s.obs);
        if s.terminated || s.truncated {
            break;
        }
    }
    (info.stage, obs)
}

/// Starts episodes 0 to the last of `keep` (each with `reset(seed)`),
/// checking that each runs under the stage its change points give, and
/// returns the first observations of the episodes in `keep`.
fn first_obs_of(env: &mut dyn Env, seed: Option<u64>, keep: &[u64]) -> BTreeMap<u64, Vec<f32>> {
    let change_points = env.change_points();
    let mut first = BTreeMap::new();
    for e in 0..=keep.iter().copied().max().unwrap_or(0) {
        let (obs, info) = env.reset(seed).unwrap();
        let want = change_points.iter().filter(|&&c| c <= e).count();
        assert_eq!(info.stage, want, "episode {e}");
        if keep.contains(&e) {
            first.insert(e, obs);
        }
    }
    first
}

fn direct(spec: &str) -> GymEnv {
    GymEnv::new(&GymConfig::parse(spec).unwrap(), 0).unwrap()
}

#[test]
fn lunarlander_ns_wind_changes_at_episodes_500_and_1000() {
    if !python_has("Box2D") {
        return;
    }
    let mut env = gym::make("lunarlander-ns", 0).unwrap().unwrap();
    assert_eq!(env.id(), "lunarlander-ns");
    assert_eq!(env.change_points(), vec![500, 1000]);
    let noop = Action::Discrete(0);
    let mut at = BTreeMap::new();
    for e in 0..=1000u64 {
        if [0, 499, 500, 999, 1000].contains(&e) {
            let (stage, obs) = rollout(env.as_mut(), 7, &noop, 80);
            at.insert(e, (stage, obs));
        } else {
            let (_, info) = env.reset(Some(7)).unwrap();
            let want = usize::from(e >= 500) + usize::from(e >= 1000);
            assert_eq!(info.stage, want, "episode {e}");
        }
    }
    let stages: Vec<usize> = at.values().map(|(s, _)| *s).collect();
    assert_eq!(stages, vec![0, 0, 1, 1, 2]);
    // Each stage is exactly Gymnasium's LunarLander made with that wind
    // (Table 3.1: wind_power = 20 * level for levels 0, 0.25, 0.5).
    let calm = rollout(&mut direct("LunarLander-v3"), 7, &noop, 80).1;
    let w5 = rollout(
        &mut direct("LunarLander-v3?enable_wind=true&wind_power=5.0"),
        7,
        &noop,
        80,
    )
    .1;
    let w10 = rollout(
        &mut direct("LunarLander-v3?enable_wind=true&wind_power=10.0"),
        7,
        &noop,
        80,
    )
    .1;
    assert_eq!(at[&499].1, calm);
    assert_eq!(at[&500].1, w5);
    assert_eq!(at[&1000].1, w10);
    assert_ne!(calm, w5, "wind must change the trajectory");
    let p = env.hidden_params();
    let wind = p.iter().find(|p| p.name == "wind_power").unwrap();
    assert_eq!(wind.value, 10.0);
}

#[test]
fn minigrid_ns_layout_changes_at_episodes_15000_and_30000() {
    if !python_has("minigrid") {
        return;
    }
    let mut env = gym::make("minigrid-ns", 0).unwrap().unwrap();
    assert_eq!(env.change_points(), vec![15_000, 30_000]);
    // MiniGrid's egocentric 7x7 view, (object, colour, state) per cell.
    assert_eq!(env.observation_space().shape(), vec![7, 7, 3]);
    let first = first_obs_of(env.as_mut(), None, &[14_999, 15_000, 30_000]);
    // The first view of each stage is that of the room built with its layout.
    for (e, layout) in [(14_999, 0), (15_000, 1), (30_000, 2)] {
        let mut d = direct(&format!("nsrl_gym/MiniGridNS-v0?layout={layout}"));
        assert_eq!(first[&e], d.reset(Some(0)).unwrap().0, "layout {layout}");
    }
    assert_ne!(first[&14_999], first[&15_000]);
    assert_ne!(first[&15_000], first[&30_000]);
    // MiniGrid rules: turning in place never ends an episode before max_steps (256).
    for t in 0..256 {
        let s = env.step(&Action::Discrete(0)).unwrap();
        assert!(!s.terminated);
        assert_eq!(s.truncated, t == 255, "step {t}");
    }
}

#[test]
fn vizdoom_ns_scenario_and_light_change_at_episodes_2500_and_5000() {
    if !python_has("vizdoom") {
        return;
    }
    let mut env = gym::make("vizdoom-ns", 0).unwrap().unwrap();
    assert_eq!(env.change_points(), vec![2500, 5000]);
    assert_eq!(env.observation_space().shape(), vec![64, 80, 1]);
    let first = first_obs_of(env.as_mut(), Some(3), &[2499, 2500, 5000]);
    let mean = |o: &Vec<f32>| o.iter().sum::<f32>() / o.len() as f32;
    let (m0, m1, m2) = (
        mean(&first[&2499]),
        mean(&first[&2500]),
        mean(&first[&5000]),
    );
    // simpler_basic is brighter than basic, and light 0.5 halves basic's
    // brightness (measured here: about 80, 62 and 31 grey levels).
    assert!(
        m0 > m1 + 5.0 && (m2 - 0.5 * m1).abs() < 1.0,
        "{m0} {m1} {m2}"
    );
    for (e, spec) in [
        (2499, "nsrl_gym/VizdoomNS-v0?scenario=0"),
        (2500, "nsrl_gym/VizdoomNS-v0?scenario=1"),
        (5000, "nsrl_gym/VizdoomNS-v0?scenario=1&light=0.5"),
    ] {
        assert_eq!(first[&e], direct(spec).reset(Some(3)).unwrap().0, "{spec}");
    }
    // basic's 300-tic timeout with frame skip 12: standing still is truncated
    // after ceil(300 / 12) = 25 steps, not terminated.
    let mut n = 0;
    loop {
        n += 1;
        let s = env.step(&Action::Discrete(0)).unwrap();
        if s.terminated || s.truncated {
            assert!(s.truncated && !s.terminated);
            break;
        }
    }
    assert_eq!(n, 25);
    // RGB when configured: H x W x 3 bytes.
    let rgb = gym::make("vizdoom-ns?grey=false", 0).unwrap().unwrap();
    assert_eq!(rgb.observation_space().shape(), vec![64, 80, 3]);
}

/// Chapter 4's scenarios: each stage's first observation is what the
/// Gymnasium env made directly with that stage's variant shows, the action
/// spaces are the scenarios' buttons, and the new rooms and the second
/// map look different from the first.
#[test]
fn vizdoom_chapter4_scenarios_change_at_episodes_500_and_1000() {
    if !python_has("vizdoom") || !python_has("omg") {
        return;
    }
    for (id, task, buttons, light2) in [
        ("vizdoom-health-ns", "health", 3, false),
        ("vizdoom-corridor-ns", "corridor", 7, false),
        ("vizdoom-defend-ns", "defend", 3, true),
    ] {
        let mut env = gym::make(id, 0).unwrap().unwrap();
        assert_eq!(env.change_points(), vec![500, 1000], "{id}");
        assert_eq!(
            env.action_space(),
            &nsrl_envs::Space::Discrete {
                n: buttons,
                start: 0
            },
            "{id}"
        );
        let first = first_obs_of(env.as_mut(), Some(3), &[499, 500, 1000]);
        let third = if light2 {
            format!("nsrl_gym/VizdoomNS-v0?task={task}&scenario=1&light=0.5")
        } else {
            format!("nsrl_gym/VizdoomNS-v0?task={task}&scenario=2")
        };
        for (e, spec) in [
            (499, format!("nsrl_gym/VizdoomNS-v0?task={task}&scenario=0")),
            (500, format!("nsrl_gym/VizdoomNS-v0?task={task}&scenario=1")),
            (1000, third),
        ] {
            assert_eq!(first[&e], direct(&spec).reset(Some(3)).unwrap().0, "{spec}");
        }
        if task != "corridor" {
            // The removed enemies of deadly_corridor may be out of view at the start.
            assert_ne!(first[&499], first[&500], "{id}");
        }
    }
}

#[test]
fn vector_env_applies_a_schedule_per_sub_env_like_the_scheduled_env() {
    let schedule = Schedule::episodes(
        vec![
            Stage::new(&[("gravity", 9.8)]),
            Stage::new(&[("gravity", 20.0), ("force_mag", 30.0)]),
        ],
        vec![3],
        None,
    );
    let cfg = GymConfig::parse("CartPole-v1").unwrap();
    let mut v = GymVectorEnv::new(&cfg, Some(schedule.clone()), 2, 2, 5).unwrap();
    let reference: Vec<Box<dyn Env>> = (0..2)
        .map(|i| {
            let e = GymEnv::new(&cfg, 5 + i).unwrap();
            Box::new(ScheduledEnv::new(e, schedule.clone()).unwrap()) as Box<dyn Env>
        })
        .collect();
    let mut r = SyncVectorEnv::new(reference).unwrap();
    assert_eq!(v.reset(None).unwrap(), r.reset(None).unwrap());
    let mut stages_seen = vec![Vec::new(); 2];
    for t in 0..400 {
        let acts: Vec<Action> = (0..2)
            .map(|i| Action::Discrete(((t / 3 + i) % 2) as i64))
            .collect();
        let a = v.step(&acts).unwrap();
        let b = r.step(&acts).unwrap();
        assert_eq!(a.obs, b.obs, "step {t}");
        assert_eq!(a.final_obs, b.final_obs);
        assert_eq!(a.episode, b.episode);
        for (i, ep) in a.episode.iter().enumerate() {
            if let Some(ep) = ep {
                stages_seen[i].push(ep.stage);
            }
        }
    }
    for s in &stages_seen {
        assert!(s.len() > 4, "{s:?}");
        assert_eq!(
            &s[..4],
            &[0, 0, 0, 1],
            "the change applies at each sub-env's episode 3"
        );
    }
    assert_eq!(v.stages(), vec![1, 1]);
}

#[test]
fn minigrid_ns_layouts_each_need_their_own_path_to_the_goal() {
    if !python_has("minigrid") {
        return;
    }
    // Hand-planned paths (0 = turn left, 1 = turn right, 2 = forward) from
    // (1, 1) facing east to the goal at (6, 6), through each layout's gap in
    // the wall at column 4 (gap rows 1, 6, 3).
    let f = |n: usize| vec![2i64; n];
    let paths: [Vec<i64>; 3] = [
        [f(5), vec![1], f(5)].concat(),
        [vec![1], f(5), vec![0], f(5)].concat(),
        [f(2), vec![1], f(2), vec![0], f(3), vec![1], f(3)].concat(),
    ];
    for layout in 0..3 {
        for (k, path) in paths.iter().enumerate() {
            let mut env = direct(&format!("nsrl_gym/MiniGridNS-v0?layout={layout}"));
            env.reset(Some(0)).unwrap();
            let mut last = None;
            for a in path {
                last = Some(env.step(&Action::Discrete(*a)).unwrap());
            }
            let last = last.unwrap();
            assert_eq!(last.terminated, k == layout, "layout {layout}, path {k}");
            if k == layout {
                // MiniGrid's reward: 1 - 0.9 * steps / max_steps, max_steps 256.
                let want = 1.0 - 0.9 * path.len() as f64 / 256.0;
                assert!(
                    (last.reward - want).abs() < 1e-6,
                    "{} vs {want}",
                    last.reward
                );
            }
        }
    }
}
