//! `pcgrad` and `cagrad` in short CartPole runs: plain PPO until the first
//! true change, adapting after it (with memories of two stages after the
//! second change), and the same seed gives bit-identical runs.

use nsrl_envs::schedule::{Schedule, Stage};
use nsrl_methods::presets::base;
use nsrl_methods::registry::Registry;
use nsrl_methods::run::folder::RunResult;
use nsrl_methods::run::{run_one, NoProgress};

/// A 60-episode `cartpole-ns` run whose pole length changes at episodes 20
/// and 40.
fn short_run(method: &str, tag: &str) -> RunResult {
    let reg = Registry::builtin();
    let mut cfg = base("pcgrad-cagrad", "cartpole-ns", &[method]);
    cfg.episodes = 60;
    cfg.env_overrides.schedule = Some(Schedule::episodes(
        [0.5, 1.5, 0.8]
            .iter()
            .map(|&l| Stage::new(&[("length", l)]))
            .collect(),
        vec![20, 40],
        None,
    ));
    reg.check(&cfg).unwrap();
    let spec = reg.parse(method).unwrap();
    let dir = std::env::temp_dir().join(format!(
        "nsrl-pcgrad-cagrad-{}-{method}-{tag}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    let r = run_one(&cfg, spec, 3, &dir, &NoProgress).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    r
}

#[test]
fn pcgrad_and_cagrad_act_after_the_first_change_and_repeat_bit_for_bit() {
    let ppo = short_run("ppo", "a");
    for (method, counter) in [("pcgrad", "projected"), ("cagrad", "adapted")] {
        let r = short_run(method, "a");
        let c = &r.record.counters;
        // Always oracle: both true changes are declared, the first one at
        // the first update with 20 episodes done.
        assert_eq!(r.detections.len(), 2, "{method}: {:?}", r.detections);
        let at = r.detections[0] as usize;
        assert!((20..30).contains(&at), "{method}: {at}");
        assert_eq!(c["changes"], 2, "{method}: {c:?}");
        assert!(c[counter] > 0, "{method}: {c:?}");
        assert_eq!(c["fallback"], 0, "{method}: {c:?}");
        // Plain PPO up to the first change (the declaring update's episodes
        // were played by the same policy), different learning after it.
        assert_eq!(r.returns[..at], ppo.returns[..at], "{method}");
        assert_ne!(r.returns[at..], ppo.returns[at..], "{method}");
        // The same seed, the same run, bit for bit.
        let again = short_run(method, "b");
        assert_eq!(
            r.returns.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            again
                .returns
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>(),
            "{method}"
        );
        assert_eq!(r.detections, again.detections, "{method}");
        assert_eq!(r.record.counters, again.record.counters, "{method}");
    }
}

#[test]
fn pcgrad_and_cagrad_are_always_oracle_and_check_their_options() {
    let reg = Registry::builtin();
    for m in ["pcgrad", "cagrad"] {
        let spec = reg.parse(m).unwrap();
        assert_eq!(spec.label(), m);
        assert!(reg.parse(&format!("{m}-oracle")).is_err(), "{m}-oracle");
    }
    let mut cfg = base("opts", "cartpole-ns", &["cagrad", "pcgrad"]);
    cfg.episodes = 60;
    reg.check(&cfg).unwrap();
    let mut bad = cfg.clone();
    bad.set_option("cagrad", "c", 1.5);
    let e = reg.check(&bad).unwrap_err().to_string();
    assert!(e.contains("method.cagrad.c"), "{e}");
    let mut bad = cfg;
    bad.set_option("pcgrad", "margin", 0.5);
    assert!(reg.check(&bad).is_err());
}
