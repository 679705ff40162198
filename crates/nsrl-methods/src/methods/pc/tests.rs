//! `pc` in short CartPole runs: the options' checks, no oracle mode, PPO's
//! run bit for bit when `π1`'s terms are off, the same run for the same
//! seed, and hidden policies that move less than the visible one.

use super::*;
use crate::registry::Registry;
use crate::run::folder::RunResult;
use crate::run::{run_one, NoProgress};
use nsrl_envs::schedule::{Schedule, Stage};

/// A 40-episode CartPole run whose pole length changes at episode 20, with
/// `[method.pc]` set to `options`.
fn short_run(method: &str, tag: &str, options: &[(&str, toml::Value)]) -> RunResult {
    let reg = Registry::builtin();
    let mut cfg = crate::presets::base("pc-wiring", "cartpole", &[method]);
    cfg.episodes = 40;
    cfg.env_overrides.schedule = Some(Schedule::episodes(
        vec![
            Stage::new(&[("length", 0.5)]),
            Stage::new(&[("length", 1.5)]),
        ],
        vec![20],
        None,
    ));
    for (k, v) in options {
        cfg.set_option("pc", k, v.clone());
    }
    reg.check(&cfg).unwrap();
    let spec = reg.parse(method).unwrap();
    let dir = std::env::temp_dir().join(format!("nsrl-pc-{}-{method}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let r = run_one(&cfg, spec, 0, &dir, &NoProgress).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    r
}

#[test]
fn pc_options_are_checked_and_pc_has_no_oracle_mode() {
    PcOptions::default().check("pc").unwrap();
    let e = PcOptions {
        omega: 0.0,
        ..PcOptions::default()
    }
    .check("pc")
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("method.pc.omega") && e.contains("(0, 1000]"),
        "{e}"
    );
    let e = PcOptions {
        depth: 0,
        ..PcOptions::default()
    }
    .check("pc")
    .unwrap_err()
    .to_string();
    assert!(e.contains("method.pc.depth") && e.contains("1..=64"), "{e}");
    let e = PcOptions {
        beta: -1.0,
        ..PcOptions::default()
    }
    .check("pc")
    .unwrap_err()
    .to_string();
    assert!(e.contains("method.pc.beta"), "{e}");
    // Unknown fields are refused.
    assert!(toml::from_str::<PcOptions>("depht = 3").is_err());
    let o: PcOptions = toml::from_str("depth = 3").unwrap();
    assert_eq!((o.depth, o.omega), (3, 4.0));
    // No detector, so no oracle mode.
    let reg = Registry::builtin();
    assert!(reg.parse("pc").is_ok());
    let e = reg.parse("pc-oracle").err().unwrap().to_string();
    assert!(e.contains("no detector"), "{e}");
}

#[test]
fn pc_with_pi1s_terms_off_is_ppo_bit_for_bit() {
    let ppo = short_run("ppo", "a", &[]);
    let off = [
        ("omega12", toml::Value::Float(0.0)),
        ("visible_kl", toml::Value::Boolean(false)),
    ];
    let r = short_run("pc", "off", &off);
    assert_eq!(r.returns, ppo.returns);
    assert!(r.detections.is_empty());
    let c = &r.record.counters;
    assert!(c["hidden_steps"] > 0 && c["visible_steps"] == 0, "{c:?}");
}

#[test]
fn pc_is_deterministic_and_its_deep_policies_move_less_than_the_visible_one() {
    let ppo = short_run("ppo", "b", &[]);
    let a = short_run("pc", "x", &[]);
    let b = short_run("pc", "y", &[]);
    assert_eq!(a.returns, b.returns);
    assert_eq!(a.record.counters, b.record.counters);
    assert!(a.detections.is_empty());
    assert_ne!(a.returns, ppo.returns);
    let c = &a.record.counters;
    assert_eq!(c["hidden_steps"], c["visible_steps"], "{c:?}");
    assert!(
        c["drift_visible_micro"] > 0 && c["drift_deepest_micro"] < c["drift_visible_micro"],
        "{c:?}"
    );
    assert!(c.contains_key("kl_1_2_micro") && c.contains_key("kl_neighbours_micro"));
}
