//! `planet` and `llcd` through the runner: tiny PlaNets on the 32×32 pixel
//! cartpole (1000-step episodes at action repeat 100: 10 agent steps), the
//! skybox darkening at episode 5 of 10; runs repeat bit for bit, the
//! oracle declares at the true change and adapts for its window, and bad
//! options name their field.

use nsrl_envs::registry::skybox_stages;
use nsrl_envs::schedule::Schedule;

use crate::config::ExperimentConfig;
use crate::methods::testing::bits;
use crate::registry::Registry;
use crate::run::folder::RunResult;
use crate::run::{run_one, NoProgress};

const TINY: &str = "belief_size = 8\nstate_size = 4\nhidden_size = 8\ncnn_depth = 1\n\
                    reward_layers = 1\nreward_units = 8\nbatch_size = 2\nchunk_size = 4\n\
                    seed_episodes = 1\nupdates_per_episode = 2\naction_repeat = 100\n\
                    planning_horizon = 3\noptimisation_iters = 2\ncandidates = 8\ntop_candidates = 2\n";

fn config(method_options: &str) -> ExperimentConfig {
    let mut c = ExperimentConfig::new("llcd-test", "dmc-cartpole-balance-32", 10, 1, &["planet"]);
    c.env_overrides.schedule = Some(Schedule::episodes(skybox_stages().to_vec(), vec![5], None));
    let planet: toml::Table = toml::from_str(TINY).unwrap();
    c.method.insert("planet".into(), planet.clone());
    let mut llcd: toml::Table = toml::from_str(method_options).unwrap();
    llcd.insert("planet".into(), toml::Value::Table(planet));
    c.method.insert("llcd".into(), llcd);
    c
}

/// A run's result and its `updates.csv` rows.
fn run_logged(method: &str, options: &str, tag: &str) -> (RunResult, Vec<String>) {
    let reg = Registry::builtin();
    let mut cfg = config(options);
    cfg.methods = vec![method.to_string()];
    reg.check(&cfg).unwrap();
    let spec = reg.parse(method).unwrap();
    let dir = std::env::temp_dir().join(format!("nsrl-llcd-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let r = run_one(&cfg, spec, 1, &dir, &NoProgress).unwrap();
    let updates = std::fs::read_to_string(dir.join("updates.csv")).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    (r, updates.lines().map(str::to_string).collect())
}

fn run(method: &str, options: &str, tag: &str) -> RunResult {
    run_logged(method, options, tag).0
}

#[test]
fn planet_and_llcd_run_and_repeat_bit_for_bit() {
    for m in ["planet", "llcd"] {
        let a = run(m, "", &format!("{m}-a"));
        assert_eq!(a.returns.len(), 10, "{m}");
        assert_eq!(a.record.env_steps, 10_000, "{m}");
        let b = run(m, "", &format!("{m}-b"));
        assert_eq!(bits(&a), bits(&b), "{m}");
    }
}

#[test]
fn the_oracle_declares_at_the_change_and_adapts_for_its_window() {
    // adapt_ratio 0.2 of 10 episodes: 2 episodes with the anchor.
    let (r, logged) = run_logged("llcd-oracle", "adapt_ratio = 0.2", "oracle");
    assert_eq!(r.detections, vec![5]);
    let c = &r.record.counters;
    assert_eq!((c["alarms"], c["adapted_episodes"]), (1, 2), "{c:?}");
    // The anchor changes the model's losses after the change (rows of
    // episodes 5 and 6; header first), not before. (The tiny planner's
    // 8 candidates may still rank alike, so returns can agree.)
    let (_, plain) = run_logged("llcd-oracle", "adapt_ratio = 0.2\nbeta = 0.0", "no-anchor");
    assert_eq!(logged[..=5], plain[..=5]);
    assert_ne!(logged[6], plain[6]);
}

#[test]
fn llcd_logs_latents_pixels_and_run_lengths_per_step() {
    let reg = Registry::builtin();
    let mut cfg = config("log_latents = true");
    cfg.methods = vec!["llcd".into()];
    reg.check(&cfg).unwrap();
    let spec = reg.parse("llcd").unwrap();
    let dir = std::env::temp_dir().join(format!("nsrl-llcd-{}-latents", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    run_one(&cfg, spec, 1, &dir, &NoProgress).unwrap();
    let text = std::fs::read_to_string(dir.join("latents.csv")).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(
        rows[0],
        "episode,step,pixel_mean,map_run_length,z0,z1,z2,z3"
    );
    // 9 planned episodes (the first is a random seed episode) × 10 steps.
    assert_eq!(rows.len(), 1 + 9 * 10);
    let first: Vec<f64> = rows[1].split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!((first[0], first[1]), (1.0, 0.0));
    assert!((0.0..=1.0).contains(&first[2]) && first.len() == 8);
    // BOCPD restarts each 10-step window: the MAP run length stays below it.
    assert!(rows[1..]
        .iter()
        .all(|r| r.split(',').nth(3).unwrap().parse::<u64>().unwrap() <= 10));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_llcd_options_name_their_field() {
    let reg = Registry::builtin();
    for (opts, field) in [
        ("beta = -1.0", "method.llcd.beta"),
        ("adapt_ratio = 2.0", "method.llcd.adapt_ratio"),
        ("window_env_steps = 10", "method.llcd.window_env_steps"),
    ] {
        let mut cfg = config(opts);
        cfg.methods = vec!["llcd".into()];
        let e = reg.check(&cfg).unwrap_err().to_string();
        assert!(e.contains(field), "{opts}: {e}");
    }
    let mut cfg = config("");
    cfg.methods = vec!["llcd".into()];
    cfg.method.get_mut("llcd").unwrap().insert(
        "planet".into(),
        toml::from_str::<toml::Value>("x = { bit_depth = 9 }").unwrap()["x"].clone(),
    );
    let e = reg.check(&cfg).unwrap_err().to_string();
    assert!(e.contains("method.llcd.planet.bit_depth"), "{e}");
}
