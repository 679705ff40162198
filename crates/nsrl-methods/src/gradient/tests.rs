//! The wiring of the gradient family: the oracle's timing, each baseline's
//! detector on hand-made evidence, and each adapter in a short run against
//! plain PPO (identical up to the change, acting after it).

use super::*;
use crate::episodes::EpisodeRecord;
use crate::methods::crl_unsup::{CrlUnsupDetector, CrlUnsupOptions};
use crate::methods::odcp::{OdcpDetector, OdcpOptions};
use crate::registry::Registry;
use crate::run::folder::RunResult;
use crate::run::{run_one, NoProgress};
use nsrl_envs::schedule::{Schedule, Stage};

fn episode(index: u64, ret: f64, state: Vec<f64>) -> EpisodeRecord {
    EpisodeRecord {
        index,
        ret,
        length: 10,
        stage: 0,
        env_step: 0,
        states: vec![state; 10],
        actions: vec![vec![0.0]; 10],
    }
}

fn evidence(update: u64, episodes_done: u64, eps: &[EpisodeRecord]) -> Evidence<'_> {
    Evidence {
        update,
        episodes_done,
        env_step: 0,
        d_c: 1.0,
        new_episodes: eps,
        params: &[],
    }
}

#[test]
fn the_oracle_declares_each_change_at_the_first_update_past_it() {
    // Changes at 5 and 6, episodes done after each update 3, 5, 8, 9:
    // declared at the update that reaches 5 and, since two changes fall
    // inside it, the second one at the next update.
    let mut o = OracleDetector::new(&[6, 5]);
    let got: Vec<bool> = [3, 5, 8, 9]
        .iter()
        .enumerate()
        .map(|(u, &e)| o.observe(&evidence(u as u64, e, &[])).unwrap().is_some())
        .collect();
    assert_eq!(got, vec![false, true, true, false]);
}

#[test]
fn crl_unsup_triggers_on_a_reward_drop_once_per_refractory_period() {
    // short 2, long 4, threshold −40; per-update mean returns 100 (updates
    // 0–5), 10 (6–11), −100 (12–). At update 7 the last four are
    // [100, 100, 10, 10]: short 10 − long 55 = −45 < −40, a trigger. The
    // averages restart; at update 13 [10, 10, −100, −100] gives −100 − (−45)
    // = −55, a second trigger, 14 episodes done (update u has u + 1): inside
    // the 25-episode refractory period it is not declared; with none it is.
    let run = |refractory: u64| {
        let o = CrlUnsupOptions {
            short: 2,
            long: 4,
            threshold: -40.0,
            refractory_episodes: refractory,
            ..Default::default()
        };
        let mut d = CrlUnsupDetector::new(&o).unwrap();
        let mut alarms = Vec::new();
        for u in 0..20u64 {
            let r = match u {
                0..=5 => 100.0,
                6..=11 => 10.0,
                _ => -100.0,
            };
            let eps = [episode(u, r, vec![0.0])];
            if d.observe(&evidence(u, u + 1, &eps)).unwrap().is_some() {
                alarms.push(u);
            }
        }
        // An update without finished episodes feeds nothing.
        assert!(d.observe(&evidence(20, 21, &[])).unwrap().is_none());
        alarms
    };
    assert_eq!(run(25), vec![7]);
    assert_eq!(run(0), vec![7, 13]);
}

#[test]
fn odcp_sees_a_shift_of_the_mean_state_and_not_a_constant_stream() {
    let o = OdcpOptions::default();
    let mut shifted = OdcpDetector::new(&o, 0).unwrap();
    let mut constant = OdcpDetector::new(&o, 0).unwrap();
    let (mut s_alarms, mut c_alarms) = (Vec::new(), Vec::new());
    for i in 0..80u64 {
        // A small deterministic wobble; the composition moves at episode 40.
        let w = 0.01 * ((i * 7 % 5) as f64 - 2.0);
        let base = [0.3 + w, 0.3 - w, 0.4];
        let moved = [0.6 + w, 0.1 - w, 0.3];
        let a = [episode(i, 1.0, if i >= 40 { moved } else { base }.to_vec())];
        let b = [episode(i, 1.0, base.to_vec())];
        if shifted.observe(&evidence(i, i + 1, &a)).unwrap().is_some() {
            s_alarms.push(i);
        }
        if constant.observe(&evidence(i, i + 1, &b)).unwrap().is_some() {
            c_alarms.push(i);
        }
    }
    assert!(
        s_alarms.iter().any(|&i| (40..50).contains(&i)),
        "{s_alarms:?}"
    );
    assert!(c_alarms.len() < s_alarms.len(), "{c_alarms:?} {s_alarms:?}");
}

/// A 60-episode CartPole run whose pole length changes at episode 20.
fn short_run(method: &str, tag: &str) -> RunResult {
    short_run_of(method, tag, &[0.5, 1.5])
}

/// A 60-episode CartPole run whose pole length takes the `lengths` in
/// turn, changing every 20 episodes.
fn short_run_of(method: &str, tag: &str, lengths: &[f64]) -> RunResult {
    let reg = Registry::builtin();
    let mut cfg = crate::presets::base("wiring", "cartpole", &[method]);
    cfg.episodes = 60;
    cfg.env_overrides.schedule = Some(Schedule::episodes(
        lengths
            .iter()
            .map(|&l| Stage::new(&[("length", l)]))
            .collect(),
        (1..lengths.len() as u64).map(|k| 20 * k).collect(),
        None,
    ));
    reg.check(&cfg).unwrap();
    let spec = reg.parse(method).unwrap();
    let dir =
        std::env::temp_dir().join(format!("nsrl-wiring-{}-{method}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let r = run_one(&cfg, spec, 0, &dir, &NoProgress).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    r
}

#[test]
fn every_adapter_is_plain_ppo_until_the_change_and_acts_after_it() {
    let ppo = short_run("ppo", "a");
    assert!(ppo.detections.is_empty());
    assert_eq!(ppo.returns.len(), 60);
    for (method, counter) in [
        ("gem", "projected"),
        ("darl-oracle", "full"),
        ("crl-unsup-oracle", "changes"),
        ("restart-oracle", "changes"),
        ("odcp-oracle", "changes"),
    ] {
        let r = short_run(method, "a");
        // Declared once, at the first update with 20 episodes done.
        assert_eq!(r.detections.len(), 1, "{method}");
        let at = r.detections[0] as usize;
        assert!((20..30).contains(&at), "{method}: {at}");
        assert_eq!(r.record.counters.get("changes"), Some(&1), "{method}");
        assert!(
            r.record.counters[counter] > 0,
            "{method}: {:?}",
            r.record.counters
        );
        // Nothing differs from PPO before the change is declared (the
        // episodes of the declaring update were played by the same policy)...
        assert_eq!(r.returns[..at], ppo.returns[..at], "{method}");
        // ... and the adapter changes the learning after it.
        assert_ne!(r.returns[at..], ppo.returns[at..], "{method}");
    }
}

#[test]
fn darl_plus_changes_nothing_on_a_new_world_and_recognises_a_return() {
    // A world never seen: darl-plus is PPO's run, step for step.
    let ppo = short_run("ppo", "b");
    let r = short_run("darl-plus-oracle", "b");
    assert_eq!(r.detections.len(), 1);
    assert_eq!(r.returns, ppo.returns);
    let c = &r.record.counters;
    assert_eq!((c["changes"], c["returns_recognised"]), (1, 0), "{c:?}");
    // Back to the first world at 40: the return is recognised, and the
    // stored learner is either resumed or judged no better and kept.
    let r = short_run_of("darl-plus-oracle", "c", &[0.5, 1.5, 0.5]);
    let c = &r.record.counters;
    assert_eq!((c["changes"], c["returns_recognised"]), (2, 1), "{c:?}");
    assert_eq!(c["resumed"] + c["kept_current"], 1, "{c:?}");
}

#[test]
fn the_same_seed_gives_the_same_run() {
    let a = short_run("darl-oracle", "x");
    let b = short_run("darl-oracle", "y");
    assert_eq!(a.returns, b.returns);
    assert_eq!(a.detections, b.detections);
    assert_eq!(a.record.counters, b.record.counters);
}
