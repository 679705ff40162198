use super::*;
use crate::{build_detector, registry::parse_options, run_rows};

/// A ring of `cells` cells: action 1 moves `step` cells on, action 0 stays;
/// the actions follow a fixed pseudo-random pattern per episode.
fn ring(ep: i64, cells: i64, step: i64, len: i64) -> Vec<Transition> {
    let mut s = 0i64;
    (0..len)
        .map(|t| {
            let a = ((t * 5 + ep * 3 + t * t) % 7 > 2) as i64;
            let s2 = (s + a * step) % cells;
            let tr = Transition {
                s: vec![s as f64],
                a: vec![a as f64],
                s_next: vec![s2 as f64],
            };
            s = s2;
            tr
        })
        .collect()
}

fn tr(s: f64, a: f64, s2: f64) -> Transition {
    Transition {
        s: vec![s],
        a: vec![a],
        s_next: vec![s2],
    }
}

#[test]
fn contradictions_are_read_on_known_pairs_with_their_null_probability() {
    let ep = |v: &[(f64, f64, f64)]| -> Vec<Transition> {
        v.iter().map(|&(s, a, s2)| tr(s, a, s2)).collect()
    };
    let mut t = Table::default();
    // Episode 1 starts at 0: 0 -a0-> 1 -a0-> 2. Nothing is known yet.
    let e1 = episode_keys(&ep(&[(0.0, 0.0, 1.0), (1.0, 0.0, 2.0)]), true);
    assert_eq!(e1.len(), 3);
    assert!(t.probe(&e1).is_empty());
    t.add(&e1);
    // Episode 2 starts at 0 too: the reset and (0, a0) were seen once with
    // one successor (d / (m + 1) = 1/2 each) and answer alike; (1, a0)
    // leads to 3 instead of 2 (a contradiction); (3, a1) is new: not read.
    let e2 = episode_keys(
        &ep(&[(0.0, 0.0, 1.0), (1.0, 0.0, 3.0), (3.0, 1.0, 0.0)]),
        true,
    );
    assert_eq!(t.probe(&e2), vec![(0.5, false), (0.5, false), (0.5, true)]);
    t.add(&e2);
    assert_eq!((t.transitions, t.episodes), (7, 2));
    // Now the reset has m = 2, d = 1 (1/3); (1, a0) m = 2, d = 2 (2/3). A
    // first state never seen is a contradiction of the reset; without
    // initial_state it is not read.
    let e3 = ep(&[(5.0, 0.0, 1.0), (1.0, 0.0, 2.0), (1.0, 0.0, 3.0)]);
    let third = 1.0 / 3.0;
    assert_eq!(
        t.probe(&episode_keys(&e3, true)),
        vec![(third, true), (2.0 * third, false), (2.0 * third, false)]
    );
    assert_eq!(episode_keys(&e3, false).len(), 3);
    // −0.0 and +0.0 are one value.
    assert_eq!(hash(&[&[0.0]]), hash(&[&[-0.0]]));
}

#[test]
fn the_p_value_is_the_poisson_binomial_tail_by_hand() {
    // Equal probabilities: the binomial tail,
    // P(X ≥ 2 | n = 10, p = 0.2) = 1 − 0.8¹⁰ − 10 · 0.2 · 0.8⁹.
    let b = poisson_binomial_sf(&[0.2; 10], 2);
    assert!((b - 0.624_190_361_6).abs() < 1e-9, "{b}");
    assert!((poisson_binomial_sf(&[0.2; 10], 10) - 0.2f64.powi(10)).abs() < 1e-20);
    // p = (0.5, 0.1): P(K ≥ 1) = 1 − 0.5 · 0.9, P(K ≥ 2) = 0.05, P(K ≥ 0) = 1.
    assert!((poisson_binomial_sf(&[0.5, 0.1], 1) - 0.55).abs() < 1e-15);
    assert!((poisson_binomial_sf(&[0.5, 0.1], 2) - 0.05).abs() < 1e-15);
    assert_eq!(poisson_binomial_sf(&[0.5, 0.1], 0), 1.0);
    assert_eq!(poisson_binomial_sf(&[0.5, 0.1], 3), 0.0);
    // The detector: 1000 episodes all starting at 0, then one starting at 5.
    // Its only known pair is the reset (m = 1000, d = 1): p = 1/1001, below
    // the per-episode level (0.05 / 1000)^(1/3) = 0.0368 of confirm = 3.
    let det = TransitionTableConfig {
        confirm: 3,
        ..Default::default()
    }
    .build(0)
    .unwrap();
    let mut table = Table::default();
    for _ in 0..1000 {
        table.add(&episode_keys(&[tr(0.0, 0.0, 1.0)], true));
    }
    let t = det
        .test(&table, 1000, &episode_keys(&[tr(5.0, 0.0, 1.0)], true))
        .unwrap();
    assert_eq!((t.known, t.contradictions), (1, 1));
    assert!((t.p_value - 1000.0 / 1001.0).abs() < 1e-12, "{}", t.p_value);
    assert!(t.anomalous);
    // The same start as always: no contradiction, p = 1.
    let t = det
        .test(&table, 1000, &episode_keys(&[tr(0.0, 0.0, 1.0)], true))
        .unwrap();
    assert!(!t.anomalous && t.p_value == 1.0);
}

#[test]
fn a_stationary_world_stays_quiet_and_a_change_is_declared_once() {
    let mut det = TransitionTableConfig {
        confirm: 3,
        refractory_episodes: 50,
        ..Default::default()
    }
    .build(0)
    .unwrap();
    det.set_trace(true);
    let mut alarms = Vec::new();
    for ep in 0..400 {
        let step = if ep >= 200 { 3 } else { 1 };
        if det
            .update_episode(ep, &ring(ep, 11, step, 40))
            .unwrap()
            .changed
        {
            alarms.push(ep);
        }
    }
    // Anomalous at 200, 201, 202: declared when 202 ends; the onset is 200.
    assert_eq!(alarms, vec![202]);
    assert_eq!(det.last_onset(), Some(200));
    assert_eq!(det.world(), 1);
    let trace = det.trace().unwrap();
    assert!(trace.iter().filter(|t| t.index < 200).all(|t| !t.anomalous));
    assert!(trace.iter().filter(|t| t.index > 202).all(|t| !t.anomalous));
}

/// Feeds `episodes` episodes (confirm 2, four kept worlds) and lists the
/// declared changes and recognised returns: (what, episode, world).
fn worlds_seen(
    episodes: i64,
    episode: impl Fn(i64) -> Vec<Transition>,
) -> (Vec<(&'static str, i64, usize)>, TransitionTable) {
    let mut det = TransitionTableConfig {
        confirm: 2,
        remember_worlds: 4,
        ..Default::default()
    }
    .build(0)
    .unwrap();
    let mut seen = Vec::new();
    for ep in 0..episodes {
        let d = det.update_episode(ep, &episode(ep)).unwrap();
        if d.changed {
            seen.push(("change", ep, det.world()));
        }
        if let Some(w) = det.recognised() {
            seen.push(("return", ep, w));
        }
    }
    (seen, det)
}

#[test]
fn a_return_to_a_kept_world_is_recognised() {
    // Worlds: step 1, step 2 from episode 100, step 1 again from 200.
    let (seen, det) = worlds_seen(300, |ep| {
        let step = if (100..200).contains(&ep) { 2 } else { 1 };
        ring(ep, 11, step, 40)
    });
    // The change to step 2 is declared at 101 (world 1), the change back at
    // 201 (a new number, 2, at first); the two episodes after it are
    // explained by world 0's kept table: recognised at 203.
    assert_eq!(
        seen,
        vec![("change", 101, 1), ("change", 201, 2), ("return", 203, 0)]
    );
    assert_eq!(det.world(), 0);
}

#[test]
fn a_world_the_declaring_episodes_contradict_is_not_recognised() {
    // World 0: the ring of 11 cells, step 1. From episode 100 (world 1)
    // action 1 from cell 5 lands on cell 7 (a moved wall). Episodes 100 and
    // 101 (120 steps) cross cell 5 several times and declare the change; from 102 on the episodes are
    // 4 steps long and never reach cell 5, so world 0's table contradicts
    // none of them. Without the declaring episodes' check they would
    // recognise a "return" to world 0 at 103 (two in a row).
    let episode = |ep: i64| {
        let len = match ep {
            ..100 => 40,
            100..102 => 120,
            _ => 4,
        };
        let mut e = ring(ep, 11, 1, len);
        if ep >= 100 {
            let mut s = 0.0;
            for t in e.iter_mut() {
                t.s = vec![s];
                let next = if t.a[0] == 1.0 {
                    (s as i64 + 1) % 11
                } else {
                    s as i64
                };
                let next = if s == 5.0 && t.a[0] == 1.0 { 7 } else { next };
                t.s_next = vec![next as f64];
                s = next as f64;
            }
        }
        e
    };
    let (seen, det) = worlds_seen(200, episode);
    assert_eq!(seen, vec![("change", 101, 1)]);
    assert_eq!(det.world(), 1);
}

#[test]
fn rows_infer_the_state_and_bad_rows_are_refused() {
    let opts = parse_options(&["confirm=2".to_string()]).unwrap();
    let mut det = build_detector("transition-table", &opts, 0).unwrap();
    let mut rows = Vec::new();
    for ep in 0..60i64 {
        let step = if ep >= 40 { 2 } else { 1 };
        for t in ring(ep, 6, step, 30) {
            rows.push(vec![ep as f64, t.s[0], t.a[0], t.s_next[0]]);
        }
    }
    let alarms = run_rows(det.as_mut(), &rows).unwrap();
    assert_eq!(
        alarms.iter().map(|a| a.episode).collect::<Vec<_>>(),
        vec![Some(41)]
    );
    assert_eq!(det.width(), Some(3));
    let e = det.update_rows(&[vec![1.0, 2.0]]).unwrap_err().to_string();
    assert!(e.contains("expected 2·state_dim + action_dim = 3"), "{e}");
    let e = det
        .update_rows(&[vec![1.0, f64::NAN, 2.0]])
        .unwrap_err()
        .to_string();
    assert!(e.contains("non-finite"), "{e}");
}

#[test]
fn bad_options_name_the_field() {
    for (set, field) in [
        ("min_rate=1.5", "min_rate"),
        ("min_episodes=0", "min_episodes"),
        ("confirm=0", "confirm"),
        ("alpha=1", "alpha"),
        ("remember_worlds=65", "remember_worlds"),
    ] {
        let opts = parse_options(&[set.to_string()]).unwrap();
        let e = build_detector("transition-table", &opts, 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains(field), "{set}: {e}");
    }
}
