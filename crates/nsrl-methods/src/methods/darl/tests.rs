//! DARL's joint rule (Fig. 3.8) on hand-made alarm sequences, and the
//! detector on a stream where both of its detectors fire.

use super::detector::{JointRule, Mode};
use super::*;
use crate::episodes::EpisodeRecord;
use crate::gradient::{ChangeDetector, Evidence};

/// Feeds `(update, policy alarm?, episodic alarm?)` with one episode per
/// update; returns the updates at which a change was declared.
fn declared(rule: &mut JointRule, alarms: &[(u64, bool, bool)]) -> Vec<u64> {
    let mut out = Vec::new();
    for &(u, p, m) in alarms {
        if p {
            rule.policy_alarm(u, 2.0);
        }
        if m {
            rule.episodic_alarm(u, Some(0.01), Some(0.5));
        }
        if rule.decide(u, u + 1).is_some() {
            out.push(u);
        }
    }
    out
}

fn quiet(from: u64, to: u64) -> Vec<(u64, bool, bool)> {
    (from..to).map(|u| (u, false, false)).collect()
}

#[test]
fn both_alarms_within_three_updates_declare_a_change() {
    // Policy alarm at update 10, episodic at 13 (3 apart): declared at 13,
    // carrying the MMD's p-value and statistic and d_c as the extent.
    let mut r = JointRule::new(Mode::Joint, 3, 0);
    let mut s = quiet(0, 10);
    s.push((10, true, false));
    s.extend(quiet(11, 13));
    s.push((13, false, true));
    assert_eq!(declared(&mut r, &s), vec![13]);
    let mut r = JointRule::new(Mode::Joint, 3, 0);
    r.policy_alarm(1, 2.5);
    r.episodic_alarm(2, Some(0.01), Some(0.4));
    let d = r.decide(2, 3).unwrap();
    assert_eq!(
        (d.p_value, d.score, d.extent),
        (Some(0.01), Some(0.4), Some(2.5))
    );
    // The same alarms in the other order join too.
    let mut r = JointRule::new(Mode::Joint, 3, 0);
    assert_eq!(
        declared(&mut r, &[(5, false, true), (7, true, false)]),
        vec![7]
    );
}

#[test]
fn each_alarm_alone_is_not_enough() {
    // Four updates apart: the first alarm is forgotten before the second.
    let mut r = JointRule::new(Mode::Joint, 3, 0);
    assert!(declared(&mut r, &[(10, true, false), (14, false, true)]).is_empty());
    let mut r = JointRule::new(Mode::Joint, 3, 0);
    let only_policy: Vec<_> = (0..20).map(|u| (u, u % 2 == 0, false)).collect();
    assert!(declared(&mut r, &only_policy).is_empty());
    let mut r = JointRule::new(Mode::Joint, 3, 0);
    let only_mmd: Vec<_> = (0..20).map(|u| (u, false, true)).collect();
    assert!(declared(&mut r, &only_mmd).is_empty());
    // The ablations declare on their own detector alone.
    let mut r = JointRule::new(Mode::PolicyOnly, 3, 0);
    assert_eq!(
        declared(&mut r, &[(4, true, false), (6, false, true)]),
        vec![4]
    );
    let mut r = JointRule::new(Mode::EpisodicOnly, 3, 0);
    assert_eq!(
        declared(&mut r, &[(4, true, false), (6, false, true)]),
        vec![6]
    );
}

#[test]
fn the_refractory_period_blocks_and_consumes_alarms() {
    // Refractory 5 episodes (update u has u + 1 episodes done): declared at
    // update 2 (3 episodes); the pair at update 4 (5 episodes < 3 + 5) is
    // consumed without a declaration; the pair at 8 (9 ≥ 8) is declared.
    let mut r = JointRule::new(Mode::Joint, 3, 5);
    let s = [
        (2, true, true),
        (4, true, true),
        (5, false, false),
        (8, true, true),
    ];
    assert_eq!(declared(&mut r, &s), vec![2, 8]);
    // Consumed: a policy alarm right after the blocked pair does not join
    // the blocked pair's episodic alarm.
    let mut r = JointRule::new(Mode::Joint, 3, 5);
    let s = [(2, true, true), (4, true, true), (9, true, false)];
    assert_eq!(declared(&mut r, &s), vec![2]);
}

#[test]
fn the_detector_joins_its_two_detectors() {
    // d_c steady (with a small deterministic wobble) for 40 updates, then a
    // spike; the states jump from N(0)-like to a far cluster at the same
    // update. Window S = 20, MMD over 5 episodes per side (whole-episode
    // permutations of 3 + 3 episodes could not reach p < 0.05: 20 splits).
    let o = DarlOptions {
        policy_window: 20,
        mmd_episodes: 5,
        mmd_permutations: 100,
        ..DarlOptions::default()
    };
    let mut det = DarlDetector::new(&o, Mode::Joint, 0).unwrap();
    let mut declared = Vec::new();
    for u in 0..50u64 {
        let shift = if u >= 40 { 5.0 } else { 0.0 };
        let states: Vec<Vec<f64>> = (0..30)
            .map(|t| {
                let w = ((t * 13 + u * 7) % 17) as f64 / 17.0 - 0.5;
                vec![shift + w, shift - w]
            })
            .collect();
        let ep = EpisodeRecord {
            index: u,
            ret: 1.0,
            length: 30,
            stage: 0,
            env_step: 0,
            actions: vec![vec![0.0]; 30],
            states,
        };
        let d_c = if u == 41 {
            5.0
        } else {
            1.01 + 0.001 * ((u * 3) % 7) as f64
        };
        let ev = Evidence {
            update: u,
            episodes_done: u + 1,
            env_step: 0,
            d_c,
            new_episodes: std::slice::from_ref(&ep),
            params: &[],
        };
        if det.observe(&ev).unwrap().is_some() {
            declared.push(u);
        }
    }
    assert_eq!(declared.len(), 1, "{declared:?}");
    // The spike at 41 joins the first MMD alarm within 3 updates (by 44,
    // when the last 5 episodes are all shifted).
    assert!((41..=44).contains(&declared[0]), "{declared:?}");
}
