//! Issue 16's property suite: every statistic and every detector in the
//! registry fed random, extreme (±1e308, subnormal), NaN/±∞, empty and
//! huge-shaped inputs. Nothing may panic: each call returns a result or an
//! error naming the cause. Case counts are bounded so the suite runs in a
//! few seconds.

use nsrl_detect::registry::{build_detector, parse_options, IDS};
use nsrl_detect::stats::{
    bocpd::{Bocpd, NormalGamma},
    dirichlet::dirichlet_change,
    knn_kl::knn_kl_test,
    mmd::{median_heuristic, mmd2_unbiased, mmd_test, Bandwidth},
    ot::{assignment_cost, transport_cost, wasserstein_test},
    sigma::SigmaWindow,
    welch::welch,
    wmmd::wmmd_test,
};
use nsrl_detect::{run_rows, Structure};
use proptest::prelude::*;

/// Ordinary, extreme, subnormal and non-finite values.
fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0f64..10.0,
        1 => prop::num::f64::ANY,
        1 => Just(1e308),
        1 => Just(-1e308),
        1 => Just(f64::MAX),
        1 => Just(f64::from_bits(1)),
        1 => Just(-2.2e-308),
        1 => Just(0.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
    ]
}

/// Only finite values, ordinary to extreme.
fn finite() -> impl Strategy<Value = f64> {
    value().prop_map(|v| if v.is_finite() { v } else { 1.0 })
}

/// Up to `rows` rows of width 0..=3 (ragged rows now and then).
fn rows(max_rows: usize, v: BoxedStrategy<f64>) -> impl Strategy<Value = Vec<Vec<f64>>> {
    (
        1usize..=3,
        prop::bool::weighted(0.1),
        prop::collection::vec(prop::collection::vec(v, 0..=3), 0..=max_rows),
    )
        .prop_map(|(w, ragged, mut r)| {
            // Mostly rectangular (width w); ragged in one case in ten.
            if !ragged {
                for (i, row) in r.iter_mut().enumerate() {
                    row.resize(w, 0.5 + i as f64);
                }
            }
            r
        })
}

fn no_panic_error(e: &impl std::fmt::Display) {
    let s = e.to_string();
    assert!(!s.is_empty());
    assert_eq!(s.lines().count(), 1, "one line: {s}");
}

proptest! {
    // A fixed seed: the same cases on every run (no unseeded randomness).
    #![proptest_config(ProptestConfig {
        cases: 256,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(16),
        ..ProptestConfig::default()
    })]

    #[test]
    fn two_sample_statistics_never_panic(
        x in prop_oneof![3 => rows(8, finite().boxed()), 1 => rows(8, value().boxed())],
        y in prop_oneof![3 => rows(8, finite().boxed()), 1 => rows(8, value().boxed())],
        perms in 0usize..5,
        order in 0u32..4,
    ) {
        for r in [
            mmd_test(&x, &y, Bandwidth::Median, perms, 1, None).map(|r| r.test.statistic),
            mmd_test(&x, &y, Bandwidth::Fixed(1e-300), perms, 1, None).map(|r| r.test.statistic),
            wasserstein_test(&x, &y, order, perms, 1, None).map(|r| r.statistic),
            knn_kl_test(&x, &y, 1, perms, 1, None).map(|r| r.statistic),
        ] {
            if let Err(e) = r {
                no_panic_error(&e);
            }
        }
        // Wasserstein's result is finite whenever it is Ok.
        if let Ok(r) = wasserstein_test(&x, &y, order, 0, 0, None) {
            prop_assert!(r.statistic.is_finite() && r.statistic >= 0.0, "{r:?}");
        }
        let wx = vec![1.0; x.len()];
        let wy = vec![1.0; y.len()];
        if let Err(e) = wmmd_test(&x, &wx, &y, &wy, Bandwidth::Median, perms, 0) {
            no_panic_error(&e);
        }
        let _ = mmd2_unbiased(&x, &y, 1.0);
        let refs: Vec<&[f64]> = x.iter().map(|r| r.as_slice()).collect();
        let _ = median_heuristic(&refs);
        let a: Vec<f64> = x.iter().filter_map(|r| r.first().copied()).collect();
        let b: Vec<f64> = y.iter().filter_map(|r| r.first().copied()).collect();
        match welch(&a, &b) {
            Ok(r) => prop_assert!(r.p_value.is_nan() || (0.0..=1.0).contains(&r.p_value)),
            Err(e) => no_panic_error(&e),
        }
        if let Err(e) = dirichlet_change(&x, 2) {
            no_panic_error(&e);
        }
    }

    /// Finite inputs of any magnitude: W_p is finite (or an error), and it
    /// is scale-equivariant to within rounding.
    #[test]
    fn wasserstein_is_correct_over_the_f64_range(
        x in prop::collection::vec(prop::collection::vec(-1.0f64..1.0, 2), 1..6),
        y in prop::collection::vec(prop::collection::vec(-1.0f64..1.0, 2), 1..6),
        exp in -320i32..307,
        order in 1u32..=2,
    ) {
        let base = wasserstein_test(&x, &y, order, 0, 0, None).unwrap().statistic;
        let s = 10f64.powi(exp);
        let sx: Vec<Vec<f64>> = x.iter().map(|r| r.iter().map(|v| v * s).collect()).collect();
        let sy: Vec<Vec<f64>> = y.iter().map(|r| r.iter().map(|v| v * s).collect()).collect();
        let w = wasserstein_test(&sx, &sy, order, 0, 0, None).unwrap().statistic;
        prop_assert!(w.is_finite());
        if exp > -290 {
            // Away from the subnormal range the relative error is rounding.
            prop_assert!((w - base * s).abs() <= 1e-9 * (base * s).abs() + 1e-300 * s, "{w} vs {}", base * s);
        }
    }

    #[test]
    fn solvers_and_streams_never_panic(
        cost in prop::collection::vec(value(), 0..16),
        n in 0usize..5,
        m in 0usize..5,
        stream in prop::collection::vec(finite(), 0..40),
    ) {
        let _ = assignment_cost(&cost, n);
        let _ = transport_cost(&cost, n, m);
        let mut b = Bocpd::new(1, NormalGamma::default(), 50.0, 20);
        let mut w = SigmaWindow::new(5, 3.0);
        for v in &stream {
            b.update(&[*v]);
            let _ = w.push(*v);
        }
    }

    /// Every detector in the registry, fed any rows.
    #[test]
    fn every_detector_never_panics(
        data in prop_oneof![3 => rows(60, finite().boxed()), 1 => rows(60, value().boxed())],
        ep_len in 1usize..8,
        seed in 0u64..4,
    ) {
        for id in IDS {
            let opts = match id {
                // Small tests so a case stays fast.
                "mmd" | "behaviour-w1" | "wmmd" | "perm-kl" | "odcp" =>
                    parse_options(&["permutations=9".to_string()]).unwrap(),
                "dynamics-residual" =>
                    parse_options(&["state_dim=1,action_dim=1".to_string()]).unwrap(),
                _ => Default::default(),
            };
            let mut det = build_detector(id, &opts, seed).unwrap();
            let input: Vec<Vec<f64>> = if det.structure() == Structure::PerEpisode {
                data.iter().enumerate().map(|(i, r)| {
                    let mut row = vec![(i / ep_len) as f64];
                    row.extend_from_slice(r);
                    row
                }).collect()
            } else {
                data.clone()
            };
            if let Err(e) = run_rows(det.as_mut(), &input) {
                no_panic_error(&e);
            }
            // Direct updates skip run_rows's checks: still no panic.
            det.reset();
            for r in input.iter().take(10) {
                let _ = det.update_rows(std::slice::from_ref(r));
            }
            let _ = det.update_rows(&[]);
        }
    }

    /// `--set` parsing: any text is Ok or one error line.
    #[test]
    fn option_parsing_never_panics(s in ".{0,40}", id in 0usize..13) {
        match parse_options(&[s]) {
            Ok(m) => {
                if let Err(e) = build_detector(IDS[id], &m, 0) {
                    no_panic_error(&e);
                }
            }
            Err(e) => no_panic_error(&e),
        }
    }
}

/// Huge shapes are refused with the limit and the figure named, before the
/// n × n matrix is allocated.
#[test]
fn robust_huge_inputs_are_refused_with_the_limit() {
    let big: Vec<Vec<f64>> = (0..10_001).map(|i| vec![i as f64]).collect();
    let small = vec![vec![0.0], vec![1.0]];
    let e = mmd_test(&big, &small, Bandwidth::Median, 0, 0, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("10003 pooled rows") && e.contains("limit of 10000") && e.contains("GB"),
        "{e}"
    );
    let e = knn_kl_test(&big, &small, 1, 0, 0, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("limit of 10000"), "{e}");
    let e = wasserstein_test(&big[..4000], &small, 1, 0, 0, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("limit of 4000"), "{e}");
    let w = vec![1.0; big.len()];
    let e = wmmd_test(&big, &w, &small, &[1.0, 1.0], Bandwidth::Median, 0, 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("limit of 10000"), "{e}");
}

/// Counts with no upper bound before issue 16 are refused in `check()`,
/// naming the field and the limit.
#[test]
fn robust_counts_have_upper_bounds() {
    for (id, opt, field) in [
        ("mmd", "permutations=18446744073709551615", "permutations"),
        ("mmd", "max_per_side=1000000", "max_per_side"),
        ("mmd", "window=100000", "window"),
        ("behaviour-w1", "history=100000000", "history"),
        ("wmmd", "window=100000", "window"),
        ("perm-kl", "permutations=1000000", "permutations"),
        ("odcp", "max_window=1000000", "max_window"),
        ("policy-distance", "window=100000000", "window"),
        ("bocpd", "max_run_length=100000000", "max_run_length"),
        ("crl-unsup", "long=100000000", "long"),
        ("cusum", "warmup=100000000", "warmup"),
        ("adwin", "clock=100000000", "clock"),
        ("page-hinkley", "min_instances=100000000", "min_instances"),
        ("dynamics-residual", "state_dim=100000000", "state_dim"),
    ] {
        let e = build_detector(id, &parse_options(&[opt.to_string()]).unwrap(), 0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("`{field}`")) && e.contains("<=") || e.contains("..="),
            "{id} {opt}: {e}"
        );
    }
}
