//! Scoring as the experiments use it: SPEC §5 matching on thesis-like
//! schedules, and reward intervals against SciPy.

use nsrl_eval::{mean_ci, per_episode_ci, score};

#[test]
fn t_intervals_match_scipy() {
    // scipy.stats.t.interval(0.95, n - 1, loc=mean, scale=scipy.stats.sem(v))
    // and numpy std(ddof=1), SciPy 1.17.1.
    let cases: [(&[f64], f64, f64, f64, f64); 3] = [
        (
            &[12.5, 30.1, 22.0, 18.7, 25.3],
            21.72,
            13.454583076801294,
            29.985416923198706,
            6.656725921952924,
        ),
        (
            &[0.1, 0.4, 0.35, 0.8, 0.2, 0.55, 0.6, 0.3, 0.45, 0.5],
            0.425,
            0.2797103255718191,
            0.5702896744281809,
            0.203100960115899,
        ),
        (
            &[-120.0, -80.5, -99.9],
            -100.13333333333333,
            -149.19762106366045,
            -51.0690456030062,
            19.75103372822125,
        ),
    ];
    for (v, m, lo, hi, sd) in cases {
        let c = mean_ci(v, 0.95);
        for (got, want) in [(c.mean, m), (c.lower, lo), (c.upper, hi), (c.sd, sd)] {
            assert!(
                (got - want).abs() <= 1e-9 * want.abs(),
                "{got} vs scipy {want}"
            );
        }
    }
    // Per episode across seeds: the first episode's values are case 1.
    let runs: Vec<Vec<f64>> = [12.5, 30.1, 22.0, 18.7, 25.3]
        .iter()
        .map(|&x| vec![x, 0.0])
        .collect();
    let per = per_episode_ci(&runs, 0.95);
    assert_eq!(per.len(), 2);
    assert!((per[0].upper - 29.985416923198706).abs() < 1e-9);
}

#[test]
fn cartpole_schedule_with_spec_tolerance() {
    // Changes at episodes 500 and 1000, tol 5 (SPEC §5): 503 hits, 1007 is
    // too late (a false alarm), 250 is a false alarm.
    let s = score(&[250, 503, 1007], &[500, 1000], 0, 5);
    assert_eq!((s.true_positives, s.false_alarms, s.missed), (1, 2, 1));
    assert_eq!(s.matched, vec![(500, 503)]);
    assert_eq!(s.false_alarm_times, vec![250, 1007]);
    // F1 = 2·1 / (2·1 + 2 + 1) = 0.4.
    assert!((s.f1 - 0.4).abs() < 1e-12);
    // Unsorted input gives the same score.
    assert_eq!(score(&[1007, 250, 503], &[1000, 500], 0, 5), s);
}
