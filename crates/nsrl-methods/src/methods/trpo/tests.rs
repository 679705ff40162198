//! `trpo` through the runner: a short CartPole run, its options checked
//! with the field named, and the same seed giving the same run.

use nsrl_envs::schedule::{Schedule, Stage};

use crate::presets::base;
use crate::registry::Registry;
use crate::run::folder::RunResult;
use crate::run::{run_one, NoProgress};

fn short_run(options: &str, tag: &str) -> RunResult {
    let reg = Registry::builtin();
    let mut cfg = base("trpo-test", "cartpole-ns", &["trpo"]);
    cfg.episodes = 40;
    cfg.env_overrides.schedule = Some(Schedule::episodes(
        [0.5, 1.5]
            .iter()
            .map(|&l| Stage::new(&[("length", l)]))
            .collect(),
        vec![20],
        None,
    ));
    let table: toml::Table = toml::from_str(options).unwrap();
    cfg.method.insert("trpo".into(), table);
    reg.check(&cfg).unwrap();
    let spec = reg.parse("trpo").unwrap();
    let dir = std::env::temp_dir().join(format!("nsrl-trpo-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let r = run_one(&cfg, spec, 3, &dir, &NoProgress).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    r
}

#[test]
fn trpo_runs_through_the_runner_and_repeats_bit_for_bit() {
    let opts = "n_steps = 128\nbatch_size = 64\nn_envs = 2";
    let r = short_run(opts, "a");
    assert_eq!(r.returns.len(), 40);
    assert!(r.detections.is_empty());
    let again = short_run(opts, "b");
    let bits = |r: &RunResult| r.returns.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&r), bits(&again));
}

#[test]
fn trpo_options_are_checked_with_the_field_named() {
    let reg = Registry::builtin();
    assert!(reg.parse("trpo-oracle").is_err());
    let mut cfg = base("trpo-opts", "cartpole-ns", &["trpo"]);
    let bad: toml::Table = toml::from_str("target_kl = 0.0").unwrap();
    cfg.method.insert("trpo".into(), bad);
    let e = reg.check(&cfg).unwrap_err().to_string();
    assert!(e.contains("method.trpo.target_kl"), "{e}");
    let unknown: toml::Table = toml::from_str("clip_range = 0.2").unwrap();
    cfg.method.insert("trpo".into(), unknown);
    assert!(reg.check(&cfg).is_err());
}
