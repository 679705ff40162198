//! The Gymnasium bridge against Gymnasium itself: trajectories, seeding,
//! spaces, errors, and workers that crash or hang.
//!
//! Needs `python3` with the packages in `python/requirements.txt`.

use std::time::{Duration, Instant};

use nsrl_envs::classic::CartPole;
use nsrl_envs::gym::{GymConfig, GymEnv, GymVectorEnv};
use nsrl_envs::vector::VectorEnv;
use nsrl_envs::{Action, Env, EnvError, Space};
use serde_json::Value;

fn reference() -> Value {
    // Written by scripts/gym_bridge_reference.py (Gymnasium 1.2.2, NumPy 2.4).
    let text = include_str!("data/gym_bridge_reference.json");
    serde_json::from_str(text).unwrap()
}

fn f32s(v: &Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

fn cfg(id: &str) -> GymConfig {
    GymConfig::parse(id).unwrap()
}

/// Replays the reference actions and checks every observation, reward and
/// flag against Gymnasium's, bit for bit.
fn check_against(env: &mut dyn Env, first: &[f32], r: &Value) {
    let obs = r["obs"].as_array().unwrap();
    assert_eq!(first, f32s(&obs[0]).as_slice());
    for (t, a) in r["actions"].as_array().unwrap().iter().enumerate() {
        let s = env.step(&Action::Discrete(a.as_i64().unwrap())).unwrap();
        assert_eq!(s.obs, f32s(&obs[t + 1]), "obs at step {t}");
        assert_eq!(s.reward, r["reward"][t].as_f64().unwrap());
        assert_eq!(
            s.terminated,
            r["terminated"][t].as_bool().unwrap(),
            "step {t}"
        );
        assert_eq!(s.truncated, r["truncated"][t].as_bool().unwrap());
    }
}

#[test]
fn cartpole_matches_gymnasium_from_a_seed() {
    let r = reference();
    let mut env = GymEnv::new(&cfg("CartPole-v1"), 0).unwrap();
    assert_eq!(env.observation_space().flat_dim(), 4);
    assert_eq!(env.action_space(), &Space::discrete(2));
    assert_eq!(env.max_episode_steps(), Some(500));
    let (first, _) = env.reset(Some(42)).unwrap();
    check_against(&mut env, &first, &r["cartpole_seed42"]);
    // The episode terminated: Gymnasium semantics, stepping again is an error.
    assert!(matches!(
        env.step(&Action::Discrete(0)),
        Err(EnvError::NeedsReset)
    ));
}

#[test]
fn cartpole_from_a_set_state_matches_gymnasium_and_native() {
    let r = &reference()["cartpole_from_state"];
    let state: Vec<f64> = r["state"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let mut bridged = GymEnv::new(&cfg("CartPole-v1"), 0).unwrap();
    bridged.reset(Some(0)).unwrap();
    let first = bridged.set_state(&state).unwrap();
    check_against(&mut bridged, &first, r);
    // Native CartPole from the same state and actions gives the same numbers.
    let mut native = CartPole::new(0);
    native.reset(Some(0)).unwrap();
    let first = native.set_state(&state).unwrap();
    check_against(&mut native, &first, r);
    assert!(bridged.set_state(&[0.0; 3]).is_err());
}

#[test]
fn dict_observations_flatten_like_gymnasium_and_actions_decode() {
    let mut env = GymEnv::new(&cfg("nsrl_gym.testing:NsrlEcho-v0"), 0).unwrap();
    // Dict(a: Discrete(3), img: Box(uint8, 2x2x3)) flattens (keys sorted) to a
    // one-hot of 3 followed by the 12 image bytes: gymnasium.spaces.flatten.
    assert_eq!(env.observation_space().flat_dim(), 15);
    assert_eq!(
        env.action_space(),
        &Space::MultiDiscrete { nvec: vec![3, 4] }
    );
    let (obs, info) = env.reset(None).unwrap();
    let mut want = vec![1.0, 0.0, 0.0];
    want.extend((0..12).map(|x| x as f32));
    assert_eq!(obs, want);
    assert_eq!(info.extra, vec![("k".to_string(), 0.5)]);
    let s = env.step(&Action::MultiDiscrete(vec![2, 3])).unwrap();
    // Hand calculation: a = 2 -> one-hot [0, 0, 1]; img = arange(12) + 3; reward 2 + 3.
    let mut want = vec![0.0, 0.0, 1.0];
    want.extend((3..15).map(|x| x as f32));
    assert_eq!(s.obs, want);
    assert_eq!(s.reward, 5.0);
    // Only numeric info entries cross the bridge.
    assert_eq!(s.info.extra, vec![("k".to_string(), 1.5)]);
    let bad = env.step(&Action::MultiDiscrete(vec![3, 0])).unwrap_err();
    assert!(matches!(bad, EnvError::InvalidAction { .. }), "{bad}");
}

#[test]
fn uint8_images_keep_their_shape_and_values() {
    let mut env = GymEnv::new(&cfg("nsrl_gym.testing:NsrlImage-v0"), 0).unwrap();
    assert_eq!(
        env.observation_space(),
        &Space::box_uniform(0.0, 255.0, vec![2, 2, 3])
    );
    env.reset(None).unwrap();
    // Hand calculation: arange(12) + 3, H x W x C row-major.
    let s = env.step(&Action::Discrete(3)).unwrap();
    assert_eq!(s.obs, (3..15).map(|x| x as f32).collect::<Vec<_>>());
}

#[test]
fn hidden_params_reach_the_unwrapped_env_and_recompute() {
    // CartPole: a set_param reaches the unwrapped env and its derived values.
    let mut env = GymEnv::new(&cfg("CartPole-v1"), 3).unwrap();
    let names: Vec<String> = env.hidden_params().into_iter().map(|p| p.name).collect();
    for n in ["gravity", "masspole", "force_mag", "length", "masscart"] {
        assert!(names.contains(&n.to_string()), "{names:?}");
    }
    let e = env.set_param("gravty", 1.0).unwrap_err().to_string();
    assert!(e.contains("gravity"), "{e}");
    assert!(env.set_param("gravity", 1000.0).is_err());
    // masspole 10 changes the dynamics only if total_mass and polemass_length
    // are recomputed: compare one step with a fresh env built with masspole 10.
    env.set_param("masspole", 10.0).unwrap();
    env.reset(Some(5)).unwrap();
    let a = env.step(&Action::Discrete(1)).unwrap().obs;
    let mut direct = CartPole::new(0);
    direct.set_param("masspole", 10.0).unwrap();
    direct.reset(Some(0)).unwrap();
    let mut bridged2 = GymEnv::new(&cfg("CartPole-v1"), 3).unwrap();
    let (s0, _) = bridged2.reset(Some(5)).unwrap();
    direct
        .set_state(&s0.iter().map(|&x| x as f64).collect::<Vec<_>>())
        .unwrap();
    let b = direct.step(&Action::Discrete(1)).unwrap().obs;
    // f32 start state: the native one starts from the rounded observation, so
    // compare to 1e-6 rather than bit for bit.
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-6, "{a:?} vs {b:?}");
    }
    let unchanged = bridged2.step(&Action::Discrete(1)).unwrap().obs;
    assert!(
        (unchanged[3] - a[3]).abs() > 1e-3,
        "masspole 10 must change the pole's motion"
    );
}

#[test]
fn seeding_is_deterministic_and_first_reset_uses_the_seed() {
    let mut a = GymEnv::new(&cfg("CartPole-v1"), 11).unwrap();
    let mut b = GymEnv::new(&cfg("CartPole-v1"), 11).unwrap();
    let mut c = GymEnv::new(&cfg("CartPole-v1"), 12).unwrap();
    let (oa, _) = a.reset(None).unwrap();
    assert_eq!(oa, b.reset(None).unwrap().0);
    assert_ne!(oa, c.reset(None).unwrap().0);
    // reset(None) later continues Gymnasium's stream, the same in both.
    assert_eq!(a.reset(None).unwrap().0, b.reset(None).unwrap().0);
    assert_eq!(a.reset(Some(11)).unwrap().0, oa);
}

#[test]
fn errors_name_their_cause() {
    let msg = |r: Result<GymEnv, EnvError>| {
        let e = r.err().expect("must fail").to_string();
        eprintln!("{e}");
        e
    };
    let e = msg(GymEnv::new(&cfg("NoSuchEnv-v0"), 0));
    assert!(
        e.contains("NoSuchEnv") && e.contains("doesn't exist"),
        "{e}"
    );
    let e = msg(GymEnv::new(&cfg("CartPole-v1?no_such_kwarg=1"), 0));
    assert!(e.contains("no_such_kwarg"), "{e}");
    let e = msg(GymEnv::new(&cfg("MiniGrid-Empty-8x8-v0"), 0));
    assert!(e.contains("unsupported") && e.contains("mission"), "{e}");
    let mut c = cfg("CartPole-v1");
    c.python = Some("/nonexistent/python3".into());
    let e = msg(GymEnv::new(&c, 0));
    assert!(
        e.contains("/nonexistent/python3") && e.contains("NSRL_PYTHON"),
        "{e}"
    );
    let mut c = cfg("CartPole-v1");
    c.python_path = Some("/nonexistent".into());
    let e = msg(GymEnv::new(&c, 0));
    assert!(e.contains("No module named 'nsrl_gym'"), "{e}");
    // A Python without gymnasium: a stand-in package that fails to import
    // the way a missing one does, put first on the path.
    let fake = std::env::temp_dir().join(format!("nsrl-no-gymnasium-{}", std::process::id()));
    std::fs::create_dir_all(fake.join("gymnasium")).unwrap();
    std::fs::write(
        fake.join("gymnasium/__init__.py"),
        "raise ModuleNotFoundError(\"No module named 'gymnasium'\", name='gymnasium')\n",
    )
    .unwrap();
    let mut c = cfg("CartPole-v1");
    c.python_path = Some(format!(
        "{}:{}",
        fake.display(),
        nsrl_envs::gym::DEFAULT_PYTHON_PATH
    ));
    let e = msg(GymEnv::new(&c, 0));
    assert!(e.contains("pip install gymnasium==1.2.2"), "{e}");
    let mut env = GymEnv::new(&cfg("CartPole-v1"), 0).unwrap();
    assert!(matches!(
        env.step(&Action::Discrete(0)),
        Err(EnvError::NotReset)
    ));
}

/// Sends SIGKILL to `pid` (through Python, which these tests need anyway).
fn kill(pid: u32) {
    let python = GymConfig::new("x").python();
    let ok = std::process::Command::new(python)
        .args([
            "-c",
            &format!("import os, signal; os.kill({pid}, signal.SIGKILL)"),
        ])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -9 {pid}");
}

#[test]
fn a_killed_worker_gives_a_clear_error_not_a_hang() {
    let mut c = cfg("CartPole-v1");
    c.timeout_s = 5.0;
    let mut env = GymEnv::new(&c, 0).unwrap();
    env.reset(None).unwrap();
    for _ in 0..5 {
        env.step(&Action::Discrete(0)).unwrap();
    }
    kill(env.worker_pid());
    let t0 = Instant::now();
    let e = env.step(&Action::Discrete(0)).unwrap_err().to_string();
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "took {:?}",
        t0.elapsed()
    );
    assert!(e.contains("exited") && e.contains("CartPole-v1"), "{e}");
    // Every later call fails the same way, at once.
    assert!(env.reset(None).unwrap_err().to_string().contains("exited"));
}

#[test]
fn a_crashing_worker_reports_its_last_stderr_line() {
    let mut env = GymEnv::new(&cfg("nsrl_gym.testing:NsrlFaulty-v0"), 0).unwrap();
    env.reset(None).unwrap();
    env.step(&Action::Discrete(0)).unwrap();
    let e = env.step(&Action::Discrete(2)).unwrap_err().to_string();
    assert!(
        e.contains("NsrlFaulty: crashing now") && e.contains("exit status: 3"),
        "{e}"
    );
}

#[test]
fn a_hung_worker_is_detected_within_the_timeout() {
    let mut c = cfg("nsrl_gym.testing:NsrlFaulty-v0");
    c.timeout_s = 1.0;
    let mut env = GymEnv::new(&c, 0).unwrap();
    env.reset(None).unwrap();
    let t0 = Instant::now();
    let e = env.step(&Action::Discrete(1)).unwrap_err().to_string();
    let took = t0.elapsed();
    assert!(
        took >= Duration::from_millis(900) && took < Duration::from_secs(4),
        "{took:?}"
    );
    assert!(
        e.contains("did not answer within 1.0 s") && e.contains("hanging now"),
        "{e}"
    );
}

#[test]
fn vector_env_matches_single_envs_and_seeds_seed_plus_i() {
    let mut v = GymVectorEnv::new(&cfg("CartPole-v1"), None, 4, 2, 0).unwrap();
    assert_eq!(v.num_workers(), 2);
    let obs = v.reset(Some(100)).unwrap();
    let mut singles: Vec<GymEnv> = (0..4)
        .map(|_| GymEnv::new(&cfg("CartPole-v1"), 0).unwrap())
        .collect();
    for (i, e) in singles.iter_mut().enumerate() {
        assert_eq!(e.reset(Some(100 + i as u64)).unwrap().0, obs[i]);
    }
    let mut ended = 0;
    for t in 0..120 {
        let acts: Vec<Action> = (0..4)
            .map(|i| Action::Discrete(((t + i) % 2) as i64))
            .collect();
        let acts = if t % 7 == 0 {
            vec![Action::Discrete(1); 4]
        } else {
            acts
        };
        let s = v.step(&acts).unwrap();
        for (i, e) in singles.iter_mut().enumerate() {
            let one = e.step(&acts[i]).unwrap();
            assert_eq!(s.reward[i], one.reward);
            assert_eq!(
                (s.terminated[i], s.truncated[i]),
                (one.terminated, one.truncated)
            );
            if one.terminated || one.truncated {
                ended += 1;
                assert_eq!(s.final_obs[i].as_ref(), Some(&one.obs));
                assert_eq!(
                    s.obs[i],
                    e.reset(None).unwrap().0,
                    "autoreset continues the RNG"
                );
                assert!(s.episode[i].is_some());
            } else {
                assert_eq!(s.obs[i], one.obs);
            }
        }
    }
    assert!(ended > 4, "episodes must end and autoreset ({ended})");
}

#[test]
fn box_actions_cross_the_bridge_pendulum_matches_native() {
    use nsrl_envs::classic::Pendulum;
    let mut bridged = GymEnv::new(&cfg("Pendulum-v1"), 0).unwrap();
    assert_eq!(bridged.action_space(), &Space::box1(vec![-2.0], vec![2.0]));
    let mut native = Pendulum::new(0);
    bridged.reset(Some(0)).unwrap();
    native.reset(Some(0)).unwrap();
    let state = [1.0, 0.5];
    assert_eq!(
        bridged.set_state(&state).unwrap(),
        native.set_state(&state).unwrap()
    );
    for t in 0..50 {
        let a = Action::Continuous(vec![(t as f32 * 0.37).sin() * 2.0]);
        let (b, n) = (bridged.step(&a).unwrap(), native.step(&a).unwrap());
        assert_eq!(b.obs, n.obs, "step {t}");
        assert_eq!(b.reward, n.reward, "step {t}");
    }
    let out = bridged.step(&Action::Continuous(vec![3.0])).unwrap_err();
    assert!(matches!(out, EnvError::InvalidAction { .. }), "{out}");
}

#[test]
fn killing_one_worker_of_a_vector_env_stops_the_rollout_with_its_name() {
    let mut c = cfg("CartPole-v1");
    c.timeout_s = 5.0;
    let mut v = GymVectorEnv::new(&c, None, 4, 2, 0).unwrap();
    v.reset(None).unwrap();
    let acts = vec![Action::Discrete(0); 4];
    for _ in 0..3 {
        v.step(&acts).unwrap();
    }
    kill(v.worker_pids()[1]);
    let t0 = Instant::now();
    let mut err = None;
    // The first step after the kill may still be written into the pipe; the
    // rollout must stop within a step or two, never hang.
    for _ in 0..2 {
        if let Err(e) = v.step(&acts) {
            err = Some(e.to_string());
            break;
        }
    }
    let e = err.expect("a dead worker must stop the rollout");
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
    assert!(e.contains("gym worker 1") && e.contains("exited"), "{e}");
}

#[test]
fn tuple_observations_and_multibinary_actions() {
    let mut env = GymEnv::new(&cfg("nsrl_gym.testing:NsrlTuple-v0"), 0).unwrap();
    // Tuple(Discrete(2, start=1), Box(2)): gymnasium.spaces.flatten one-hots
    // the Discrete part relative to its start, then appends the box.
    assert_eq!(env.observation_space().flat_dim(), 4);
    assert_eq!(
        env.action_space(),
        &Space::MultiDiscrete {
            nvec: vec![2, 2, 2]
        }
    );
    let (obs, _) = env.reset(None).unwrap();
    assert_eq!(obs, vec![1.0, 0.0, 0.25, -0.5]);
    let s = env.step(&Action::MultiDiscrete(vec![1, 0, 1])).unwrap();
    // Hand calculation: value 1 + 1 = 2 -> one-hot [0, 1]; box [0, 1].
    assert_eq!(s.obs, vec![0.0, 1.0, 0.0, 1.0]);
    assert!(
        s.truncated && !s.terminated,
        "Gymnasium's truncated flag, not terminated"
    );
}
