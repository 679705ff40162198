use super::*;
use crate::{build_detector, registry::parse_options, run_rows};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

#[test]
fn prediction_test_matches_scipy() {
    // SciPy: m = 5, t = (1 − mean) / (sd·√(1 + 1/5)) = 5.773502691896257,
    // stats.t.sf(t, 4) = 0.0022342877780266424.
    let (t, p) = prediction_test(&[0.0, 0.1, -0.1, 0.2, -0.2], 1.0).unwrap();
    assert!((t - 5.773502691896257).abs() < 1e-12, "{t}");
    assert!((p - 0.0022342877780266424).abs() < 1e-12, "{p}");
    assert!(prediction_test(&[1.0], 2.0).is_none());
    // Identical reference values (residuals at rounding level): a rise of
    // 1e-6 in log scale is t = 1e-6 / (0.01·√1.2), no evidence; a rise of 1
    // (the scale × e) is t = 1 / (0.01·√1.2) = 91.3.
    let flat = [-27.6; 5];
    let (t, p) = prediction_test(&flat, -27.6 + 1e-6).unwrap();
    assert!(t < 1e-3 && p > 0.49, "{t} {p}");
    let (t, _) = prediction_test(&flat, -26.6).unwrap();
    assert!((t - 1.0 / (0.01 * 1.2f64.sqrt())).abs() < 1e-6, "{t}");
}

/// A lander in one dimension: height h, velocity v, a contact flag c
/// (h ≤ 0). In the air, action 1 thrusts up, 0 and 2 do nothing, and a
/// wind of scale `wind` jitters v; on the ground the contact's response
/// is heavy-tailed (a Student-t with 2 degrees of freedom). `p_thrust` is
/// the policy's chance of thrusting.
fn lander(rng: &mut impl Rng, wind: f64, p_thrust: f64, steps: usize) -> Vec<Transition> {
    let (mut h, mut v) = (1.0f64, 0.0f64);
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        let c = f64::from(h <= 0.0);
        let u: f64 = rng.random();
        let a = if u < p_thrust {
            1.0
        } else if u < 0.5 + p_thrust / 2.0 {
            0.0
        } else {
            2.0
        };
        let n: f64 = StandardNormal.sample(rng);
        let (h2, v2) = if c == 0.0 {
            let v2 = v - 0.01 + 0.02 * f64::from(a == 1.0) + wind * n;
            (h + v2, v2)
        } else {
            let z: f64 = StandardNormal.sample(rng);
            let chi: f64 = (0..2)
                .map(|_| StandardNormal.sample(rng))
                .map(|x: f64| x * x)
                .sum();
            let kick = 0.02 * (z / (chi / 2.0).sqrt()).abs();
            (kick, kick)
        };
        let c2 = f64::from(h2 <= 0.0);
        out.push(Transition {
            s: vec![h, v, c],
            a: vec![a],
            s_next: vec![h2, v2, c2],
        });
        (h, v) = (h2, v2);
    }
    out
}

/// The onsets declared over `episodes` episodes of `lander`, with wind and
/// policy given per episode.
fn onsets(
    episodes: i64,
    wind: impl Fn(i64) -> f64,
    p_thrust: impl Fn(i64) -> f64,
    flags: bool,
) -> Vec<i64> {
    onsets_with(episodes, wind, p_thrust, flags, true)
}

/// [`onsets`] with the pools on or off.
fn onsets_with(
    episodes: i64,
    wind: impl Fn(i64) -> f64,
    p_thrust: impl Fn(i64) -> f64,
    flags: bool,
    pool: bool,
) -> Vec<i64> {
    let mut rng = crate::util::rng(7);
    let mut det = CellResidualConfig {
        flag_dims: if flags { vec![2] } else { vec![] },
        pool,
        ..Default::default()
    }
    .build(0)
    .unwrap();
    let mut out = Vec::new();
    for ep in 0..episodes {
        let tr = lander(&mut rng, wind(ep), p_thrust(ep), 80);
        if det.update_episode(ep, &tr).unwrap().changed {
            out.push(det.last_onset().unwrap());
        }
    }
    out
}

#[test]
fn a_stronger_wind_in_the_air_is_found_at_its_group() {
    // The wind doubles at episode 200 (a group boundary: groups of 8).
    let found = onsets(320, |e| if e >= 200 { 0.004 } else { 0.002 }, |_| 0.4, true);
    assert_eq!(found, vec![200]);
}

#[test]
fn pools_find_a_small_change_of_every_airborne_cell() {
    // The wind grows by half at episode 200: each of the three airborne
    // cells alone (about 170 transitions a group) never reaches the level
    // twice in a row; their pool does, at the change's group. (On this
    // stream the pool finds 1.4× and more, single cells not even 1.6×.)
    let w = |e| if e >= 200 { 0.003 } else { 0.002 };
    assert_eq!(onsets_with(320, w, |_| 0.4, true, true), vec![200]);
    assert_eq!(onsets_with(320, w, |_| 0.4, true, false), Vec::<i64>::new());
}

#[test]
fn quantile_interpolates_like_numpy() {
    // np.quantile([3, 1, 4, 1, 5, 9, 2, 6], 0.75) = 5.25 (h = 7·0.75 = 5.25
    // between the sorted values 5 and 6), its median 3.5 (the mean of the
    // two middle values);
    // np.quantile([3, 1, 4, 1, 5], 0.75) = 4.0 (h = 3, no interpolation).
    let v = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0];
    assert_eq!(crate::util::quantile_in_place(&mut v.clone(), 0.75), 5.25);
    assert_eq!(crate::util::quantile_in_place(&mut v.clone(), 0.5), 3.5);
    assert_eq!(crate::util::median_in_place(&mut v.clone()), 3.5);
    let odd = [3.0, 1.0, 4.0, 1.0, 5.0];
    assert_eq!(crate::util::quantile_in_place(&mut odd.clone(), 0.75), 4.0);
    // np.median([3, 1, 4, 1, 5]) = 3.0.
    assert_eq!(crate::util::median_in_place(&mut odd.clone()), 3.0);
    assert!(crate::util::quantile_in_place(&mut [], 0.75).is_nan());
}

#[test]
fn stationary_and_policy_drift_streams_stay_quiet() {
    // No change of the world: the same wind throughout.
    assert_eq!(onsets(320, |_| 0.002, |_| 0.4, true), Vec::<i64>::new());
    // Only the policy changes (thrust 0.1 → 0.6 over the run): the states
    // visited move, the dynamics of each cell do not.
    assert_eq!(
        onsets(320, |_| 0.002, |e| 0.1 + 0.5 * e as f64 / 320.0, true),
        Vec::<i64>::new()
    );
}

#[test]
fn cells_by_action_alone_still_find_the_wind() {
    // Without the flag, ground and air share each action's cell: the
    // heavy-tailed ground response is part of every cell's null.
    let found = onsets(
        320,
        |e| if e >= 200 { 0.006 } else { 0.002 },
        |_| 0.4,
        false,
    );
    assert_eq!(found.len(), 1, "{found:?}");
    assert!((200..=216).contains(&found[0]), "{found:?}");
}

#[test]
fn rows_infer_the_state_dimension_and_bad_input_is_named() {
    let mut rng = crate::util::rng(3);
    let mut rows = Vec::new();
    for ep in 0..24 {
        for t in lander(&mut rng, 0.002, 0.4, 30) {
            let mut r = vec![ep as f64];
            r.extend(&t.s);
            r.extend(&t.a);
            r.extend(&t.s_next);
            rows.push(r);
        }
    }
    let o = parse_options(&["flag_dims=[2],group=4".into()]).unwrap();
    let mut d = build_detector("cell-residual", &o, 0).unwrap();
    assert!(run_rows(d.as_mut(), &rows).unwrap().is_empty());
    assert_eq!(d.width(), Some(7));
    let e = parse_options(&["flag_dims=[2,".into()]).map(|_| ());
    assert!(
        e.is_ok(),
        "not a bracketed list: a string, refused by the config"
    );
    let e = parse_options(&["flag_dims=[2,x]".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("is not a list"), "{e}");
    let e = build_detector(
        "cell-residual",
        &parse_options(&["flag_dims=[9]".into(), "state_dim=3".into()]).unwrap(),
        0,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("below state_dim"), "{e}");
    let mut bad_action = rows[..3].to_vec();
    bad_action[1][4] = 0.5;
    let mut d = build_detector("cell-residual", &parse_options(&[]).unwrap(), 0).unwrap();
    let e = run_rows(d.as_mut(), &bad_action).unwrap_err().to_string();
    assert!(
        e.contains("action [0.5]") && e.contains("index in 0..256"),
        "{e}"
    );
    let even: Vec<Vec<f64>> = rows[..3].iter().map(|r| r[..7].to_vec()).collect();
    let mut d = build_detector("cell-residual", &parse_options(&[]).unwrap(), 0).unwrap();
    let e = run_rows(d.as_mut(), &even).unwrap_err().to_string();
    assert!(e.contains("6 data columns"), "{e}");
}

#[test]
fn check_names_the_field_and_its_range() {
    let ok = CellResidualConfig::default();
    let cases = [
        (
            CellResidualConfig {
                flag_dims: vec![0, 1, 2, 3, 4],
                ..ok.clone()
            },
            "at most 4",
        ),
        (
            CellResidualConfig {
                flag_dims: vec![1, 1],
                ..ok.clone()
            },
            "distinct state components",
        ),
        (
            CellResidualConfig {
                state_dim: 3,
                flag_dims: vec![3],
                ..ok.clone()
            },
            "below state_dim",
        ),
        (
            CellResidualConfig {
                group: 0,
                ..ok.clone()
            },
            "`group`: 0 (allowed: an integer in 1..=1000)",
        ),
        (
            CellResidualConfig {
                level: 1.0,
                ..ok.clone()
            },
            "`level`: 1",
        ),
        (
            CellResidualConfig {
                min_reference_groups: 2,
                ..ok.clone()
            },
            "`min_reference_groups`: 2",
        ),
        (
            CellResidualConfig {
                max_reference_groups: 4,
                ..ok.clone()
            },
            "min_reference_groups..=10000",
        ),
        (
            CellResidualConfig {
                quantile: 1.0,
                ..ok.clone()
            },
            "`quantile`: 1 (allowed: a number in (0, 1))",
        ),
        (
            CellResidualConfig {
                ridge: f64::NAN,
                ..ok.clone()
            },
            "`ridge`: NaN",
        ),
    ];
    for (cfg, want) in cases {
        let e = cfg.check().unwrap_err().to_string();
        assert!(e.contains(want), "{e}");
    }
    // A flag beyond the states met first: refused at the first episode.
    let mut d = CellResidualConfig {
        flag_dims: vec![5],
        ..ok
    }
    .build(0)
    .unwrap();
    let e = d
        .update(&[Transition {
            s: vec![0.0, 1.0],
            a: vec![0.0],
            s_next: vec![0.0, 1.0],
        }])
        .unwrap_err()
        .to_string();
    assert!(e.contains("flag_dims [5]"), "{e}");
}
