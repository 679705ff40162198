//! The native dm_control cartpole (`nsrl_envs::control`) against MuJoCo and
//! dm_control: trajectories, observations and rewards recorded by
//! `scripts/gen_dmc_cartpole_reference.py` (MuJoCo and dm_control versions
//! are in the JSON), plus determinism, rendering and registry checks.

use nsrl_envs::control::physics::{capsule_inertia, CartpoleModel, Physics};
use nsrl_envs::control::render::{Pose, Renderer, SceneColors};
use nsrl_envs::control::reward::smooth_reward;
use nsrl_envs::control::{DmcCartpole, ObsKind, Task};
use nsrl_envs::{registry, Action, Env, EnvError};
use serde_json::Value;

fn reference() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/dmc_cartpole/reference.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn pair(v: &Value) -> [f64; 2] {
    let x = f64s(v);
    [x[0], x[1]]
}

/// Relative error with a floor of 1 on the scale (absolute for small values).
fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

/// Positions and velocities agree with MuJoCo to this relative error
/// (scale floored at 1) at every step until the slider limit first becomes
/// active (observed: about 5e-15 over 300 steps, i.e. rounding only) ...
const TOL_FREE: f64 = 1e-12;
/// ... and to this one over whole trajectories that run into the soft
/// slider limit (observed: 5.2e-8 after 300 steps). The only difference
/// there is MuJoCo's Newton constraint solver, which stops at its
/// tolerance (`opt.tolerance = 1e-8`) instead of the closed-form single-row
/// solution nsrl uses: restarted from MuJoCo's state, nsrl's one-step error
/// is below 1e-15 on every step but one, 4.4e-10 (2.3e-9 m/s in ẋ) on the step where the limit
/// force switches off within an RK4 stage; the rest is that error carried
/// along the trajectory.
const TOL_LIMIT: f64 = 1e-6;
/// One step from MuJoCo's own state: error bound while the limit is not
/// active (rounding) and while it is (solver tolerance).
const TOL_ONE_STEP_FREE: f64 = 1e-13;
const TOL_ONE_STEP_LIMIT: f64 = 1e-8;

#[test]
fn model_constants_match_mujocos_compilation() {
    let r = reference();
    let m = &r["model"];
    assert_eq!(m["integrator"].as_i64(), Some(1), "RK4");
    assert_eq!(m["timestep"].as_f64(), Some(0.01));
    let d = CartpoleModel::default().derived();
    let inertia = f64s(&m["body_inertia"][2]);
    let (perp, axial) = capsule_inertia(0.1, 0.045, 1.0);
    assert!(rel(perp, inertia[0]) < 1e-14, "{perp} vs {}", inertia[0]);
    assert!(rel(axial, inertia[2]) < 1e-14, "{axial} vs {}", inertia[2]);
    assert_eq!(f64s(&m["body_mass"]), vec![0.0, 1.0, 0.1]);
    let w = f64s(&m["dof_invweight0"]);
    assert!(rel(d.invweight0[0], w[0]) < 1e-14 && rel(d.invweight0[1], w[1]) < 1e-14);
    assert_eq!(f64s(&m["dof_damping"]), vec![5e-4, 2e-6]);
    assert_eq!(f64s(&m["dof_armature"]), vec![0.0, 0.0]);
    assert_eq!(f64s(&m["jnt_solref"][0]), vec![0.08, 1.0]);
    assert_eq!(f64s(&m["jnt_solimp"][0]), vec![0.9, 0.95, 0.001, 0.5, 2.0]);
    assert_eq!(m["actuator_gear"].as_f64(), Some(10.0));
}

/// Replays every case through [`Physics`]; returns per case the largest
/// error before the limit first became active, the largest error overall,
/// and the number of limit steps.
fn replay() -> Vec<(String, f64, f64, usize)> {
    let r = reference();
    let mut out = Vec::new();
    for case in r["cases"].as_array().unwrap() {
        let mut p = Physics::default().with_state(pair(&case["qpos0"]), pair(&case["qvel0"]));
        let u = f64s(&case["controls"]);
        let limit: Vec<bool> = case["limit"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b.as_bool().unwrap())
            .collect();
        let (mut free, mut all, mut seen_limit) = (0f64, 0f64, false);
        for (t, &ut) in u.iter().enumerate() {
            p.step(ut);
            let (q, v) = (pair(&case["qpos"][t]), pair(&case["qvel"][t]));
            let e = (0..2)
                .map(|i| rel(p.qpos[i], q[i]).max(rel(p.qvel[i], v[i])))
                .fold(0.0, f64::max);
            seen_limit |= limit[t];
            if !seen_limit {
                free = free.max(e);
            }
            all = all.max(e);
        }
        let n_limit = limit.iter().filter(|b| **b).count();
        out.push((
            case["name"].as_str().unwrap().to_string(),
            free,
            all,
            n_limit,
        ));
    }
    out
}

#[test]
fn trajectories_match_mujoco() {
    for (name, free, all, n_limit) in replay() {
        println!("{name}: max rel error {free:.3e} before the limit, {all:.3e} overall ({n_limit} limit steps)");
        assert!(free < TOL_FREE, "{name}: {free:e} before the limit");
        assert!(all < TOL_LIMIT, "{name}: {all:e} overall");
    }
    // The cases exercise both regimes: one never touches the limit, the
    // others run into it.
    let r = replay();
    assert_eq!(r[0].3, 0);
    assert!(r[1].3 > 0 && r[2].3 > 0);
}

#[test]
fn one_step_from_mujocos_state_matches() {
    let r = reference();
    for case in r["cases"].as_array().unwrap() {
        let u = f64s(&case["controls"]);
        let (mut q, mut v) = (pair(&case["qpos0"]), pair(&case["qvel0"]));
        let (mut free, mut lim) = (0f64, 0f64);
        for (t, &ut) in u.iter().enumerate() {
            let mut p = Physics::default().with_state(q, v);
            p.step(ut);
            q = pair(&case["qpos"][t]);
            v = pair(&case["qvel"][t]);
            let e = (0..2)
                .map(|i| rel(p.qpos[i], q[i]).max(rel(p.qvel[i], v[i])))
                .fold(0.0, f64::max);
            if case["limit"][t].as_bool().unwrap() {
                lim = lim.max(e);
            } else {
                free = free.max(e);
            }
        }
        println!(
            "{}: one-step error {free:.2e} free, {lim:.2e} at the limit",
            case["name"]
        );
        assert!(free < TOL_ONE_STEP_FREE && lim < TOL_ONE_STEP_LIMIT);
    }
}

#[test]
fn rewards_and_observations_match_dm_control() {
    let r = reference();
    for case in r["cases"].as_array().unwrap() {
        let u = f64s(&case["controls"]);
        let mut env = DmcCartpole::new(Task::Swingup, ObsKind::State, 0);
        let q0 = pair(&case["qpos0"]);
        let v0 = pair(&case["qvel0"]);
        env.set_state(&[q0[0], q0[1], v0[0], v0[1]]).unwrap();
        let mut worst_ref_state = 0f64;
        let mut worst_traj = 0f64;
        for (t, &ut) in u.iter().enumerate() {
            let want = case["reward"][t].as_f64().unwrap();
            // dm_control's reward on MuJoCo's own state.
            let q = pair(&case["qpos"][t]);
            let v = pair(&case["qvel"][t]);
            let got = smooth_reward(q[0], q[1].cos(), v[1], ut);
            worst_ref_state = worst_ref_state.max((got - want).abs());
            // The environment's reward and observation along its own trajectory.
            let s = env.step(&Action::Continuous(vec![ut as f32])).unwrap();
            worst_traj = worst_traj.max((s.reward - want).abs());
            let pos = f64s(&case["position_obs"][t]);
            for i in 0..3 {
                assert!(
                    (s.obs[i] as f64 - pos[i]).abs() <= 1e-6 * pos[i].abs().max(1.0),
                    "{} step {t}: obs {:?} vs {pos:?}",
                    case["name"],
                    &s.obs[..3]
                );
            }
            assert!((s.obs[3] as f64 - v[0]).abs() <= 1e-6 * v[0].abs().max(1.0));
            assert!((s.obs[4] as f64 - v[1]).abs() <= 1e-6 * v[1].abs().max(1.0));
        }
        println!(
            "{}: reward max abs error {worst_ref_state:.2e} on MuJoCo's states, {worst_traj:.2e} along nsrl's trajectory",
            case["name"]
        );
        assert!(worst_ref_state < 1e-14, "{worst_ref_state:e}");
        assert!(worst_traj < 1e-6, "{worst_traj:e}");
    }
}

#[test]
fn same_seed_same_observations_bit_for_bit() {
    let run = |seed: u64| {
        let mut env = registry::make("dmc-cartpole-swingup-32", 7).unwrap();
        let (mut obs, _) = env.reset(Some(seed)).unwrap();
        let mut rewards = Vec::new();
        for k in 0..50 {
            let a = ((k as f32) * 0.37).sin();
            let s = env.step(&Action::Continuous(vec![a])).unwrap();
            obs.extend_from_slice(&s.obs);
            rewards.push(s.reward.to_bits());
        }
        (obs.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), rewards)
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3).0, run(4).0);
}

#[test]
fn episodes_last_1000_steps_and_never_terminate() {
    for id in ["dmc-cartpole-balance-state", "dmc-cartpole-swingup"] {
        let mut env = registry::make(id, 0).unwrap();
        assert_eq!(env.max_episode_steps(), Some(1000));
        env.reset(Some(0)).unwrap();
        for t in 1..=1000 {
            let s = env.step(&Action::Continuous(vec![1.0])).unwrap();
            assert!(!s.terminated);
            assert_eq!(s.truncated, t == 1000, "{id} step {t}");
            assert!((0.0..=1.0).contains(&s.reward));
        }
        assert!(matches!(
            env.step(&Action::Continuous(vec![0.0])),
            Err(EnvError::NeedsReset)
        ));
    }
}

fn pixel(img: &[f32], w: usize, r: usize, c: usize) -> [f32; 3] {
    let i = (r * w + c) * 3;
    [img[i], img[i + 1], img[i + 2]]
}

/// The mean column of the cart-coloured pixels in the cart's rows.
fn cart_column(img: &[f32], h: usize, w: usize, body: [f32; 3]) -> f64 {
    let r = h / 2;
    let cols: Vec<usize> = (0..w).filter(|&c| pixel(img, w, r, c) == body).collect();
    assert!(!cols.is_empty(), "no cart pixels in row {r}");
    cols.iter().sum::<usize>() as f64 / cols.len() as f64
}

#[test]
fn the_cart_moves_right_and_the_pole_tilts_at_32_and_64() {
    let colors = SceneColors::default();
    let body = colors.body.map(|v| (v / 255.0) as f32);
    for side in [32, 64] {
        let r = Renderer::new(side, side).unwrap();
        let pose = |x, theta| Pose {
            x,
            theta,
            pole_length: 1.0,
        };
        let mut last = -1.0;
        for x in [-1.2, -0.6, 0.0, 0.6, 1.2] {
            let c = cart_column(&r.render(&pose(x, 0.0), &colors), side, side, body);
            assert!(
                c > last + 1.0,
                "{side}px: x = {x} at column {c}, previous {last}"
            );
            last = c;
        }
        // The pole tilted right: its upper half is right of the cart.
        for (theta, right) in [(0.6, true), (-0.6, false)] {
            let img = r.render(&pose(0.0, theta), &colors);
            let row = (r.row_of(1.0 + 0.75 * f64::cos(theta), 4.0)) as usize;
            let cols: Vec<usize> = (0..side)
                .filter(|&c| pixel(&img, side, row, c) == body)
                .collect();
            assert!(!cols.is_empty(), "{side}px: pole visible in row {row}");
            let mean = cols.iter().sum::<usize>() as f64 / cols.len() as f64;
            assert_eq!(mean > side as f64 / 2.0 + 1.0, right, "{side}px θ={theta}");
        }
        // Hanging down, the pole is below the cart.
        let img = r.render(&pose(0.0, std::f64::consts::PI), &colors);
        let below = (r.row_of(0.4, 4.0)) as usize;
        assert_eq!(pixel(&img, side, below, side / 2), body);
        let above = (r.row_of(1.6, 4.0)) as usize;
        assert_ne!(pixel(&img, side, above, side / 2), body);
    }
}

#[test]
fn skybox_colour_is_exact_and_changes_only_the_background() {
    let mut env = DmcCartpole::new(Task::Balance, ObsKind::pixels(64, 64).unwrap(), 0);
    let a = env.set_state(&[0.3, 0.2, 0.0, 0.0]).unwrap();
    assert_eq!(
        pixel(&a, 64, 0, 0),
        [102.0 / 255.0, 153.0 / 255.0, 204.0 / 255.0].map(|v: f64| v as f32)
    );
    env.set_param("skybox_r", 26.0).unwrap();
    let b = env.set_state(&[0.3, 0.2, 0.0, 0.0]).unwrap();
    assert_eq!(pixel(&b, 64, 0, 63)[0], (26.0f64 / 255.0) as f32);
    let sky = pixel(&a, 64, 0, 0);
    let mut changed = 0;
    for i in 0..64 * 64 {
        let (pa, pb) = (&a[3 * i..3 * i + 3], &b[3 * i..3 * i + 3]);
        if pa != pb {
            changed += 1;
            assert_eq!(pa, sky, "pixel {i} changed but was not background");
            assert_eq!(pa[1..], pb[1..], "only the red channel changes");
        } else {
            assert_ne!(pa, sky, "background pixel {i} did not change");
        }
    }
    assert!(changed > 64 * 64 / 3, "{changed} background pixels");
    // The self colour changes only cart and pole.
    env.set_param("self_g", 0.0).unwrap();
    let c = env.set_state(&[0.3, 0.2, 0.0, 0.0]).unwrap();
    let n = (0..64 * 64)
        .filter(|&i| b[3 * i..3 * i + 3] != c[3 * i..3 * i + 3])
        .count();
    assert!(n > 20 && n < 300, "{n} body pixels");
}

#[test]
fn out_of_range_colours_name_the_allowed_range() {
    let mut env = registry::make("dmc-cartpole-balance", 0).unwrap();
    let e = env.set_param("skybox_g", 300.0).unwrap_err().to_string();
    assert!(e.contains("skybox_g") && e.contains("[0, 255]"), "{e}");
    let e = env.set_param("self_b", -1.0).unwrap_err().to_string();
    assert!(e.contains("[0, 255]"), "{e}");
    let e = env.set_param("skybox", 1.0).unwrap_err().to_string();
    assert!(e.contains("skybox_r [0, 255]"), "{e}");
}

#[test]
fn registry_ids_schedules_and_spaces() {
    let e = registry::make("dmc-cartpole", 0).err().unwrap().to_string();
    for id in [
        "dmc-cartpole-balance",
        "dmc-cartpole-swingup",
        "dmc-cartpole-balance-ns",
        "dmc-cartpole-swingup-ns",
        "dmc-cartpole-balance-32",
        "dmc-cartpole-swingup-ns-32",
        "dmc-cartpole-swingup-state",
    ] {
        assert!(e.contains(id), "{id} missing from: {e}");
        assert_eq!(registry::make(id, 0).unwrap().id(), id);
    }
    let shape = |id| registry::make(id, 0).unwrap().observation_space().shape();
    assert_eq!(shape("dmc-cartpole-balance"), vec![64, 64, 3]);
    assert_eq!(shape("dmc-cartpole-swingup-ns-32"), vec![32, 32, 3]);
    assert_eq!(shape("dmc-cartpole-balance-state"), vec![5]);
    assert!(registry::make("dmc-cartpole-balance", 0)
        .unwrap()
        .change_points()
        .is_empty());

    // The -ns schedule: skybox (102,153,204) until the change point, then (26,26,26).
    for (id, at) in [
        ("dmc-cartpole-balance-ns", 100),
        ("dmc-cartpole-swingup-ns-32", 150),
    ] {
        let mut env = registry::make(id, 0).unwrap();
        assert_eq!(env.change_points(), vec![at]);
        let sky = |env: &dyn Env| {
            let p = env.hidden_params();
            ["skybox_r", "skybox_g", "skybox_b"]
                .map(|n| p.iter().find(|x| x.name == n).unwrap().value)
        };
        for e in 0..=at {
            let (obs, info) = env.reset(None).unwrap();
            let want = if e < at {
                [102.0, 153.0, 204.0]
            } else {
                [26.0, 26.0, 26.0]
            };
            assert_eq!(sky(env.as_ref()), want, "{id} episode {e}");
            assert_eq!(info.stage, usize::from(e >= at));
            assert_eq!(obs[0], (want[0] / 255.0) as f32, "top-left pixel is sky");
        }
        let sched = registry::schedule_of(id, &Default::default())
            .unwrap()
            .unwrap();
        assert_eq!(sched.total, Some(2 * at));
    }
}
