//! Every statistic against its reference on the committed vectors of
//! `scripts/gen_detect_reference.py` (tests/data/reference.json; library
//! versions are recorded in the file).

use nsrl_detect::stats::{
    bocpd::{Bocpd, NormalGamma},
    dirichlet::dirichlet_change,
    knn_kl::knn_kl,
    mmd::{median_heuristic, mmd2_unbiased, mmd_test, Bandwidth},
    ot::wasserstein,
    welch::welch,
    wmmd::wmmd_test,
};
use serde_json::Value;

fn data() -> Value {
    let s = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/reference.json"
    ))
    .unwrap();
    serde_json::from_str(&s).unwrap()
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

fn vec1(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

#[test]
fn welch_matches_scipy_ttest_ind() {
    for c in data()["welch"].as_array().unwrap() {
        let r = welch(&vec1(&c["a"]), &vec1(&c["b"])).unwrap();
        let (t, df, p) = (
            c["statistic"].as_f64().unwrap(),
            c["df"].as_f64().unwrap(),
            c["p_value"].as_f64().unwrap(),
        );
        assert!(
            close(r.statistic, t, 1e-12),
            "t {} vs scipy {t}",
            r.statistic
        );
        assert!(close(r.df, df, 1e-12), "df {} vs scipy {df}", r.df);
        // p goes through the regularised incomplete beta of statrs vs SciPy's
        // cephes: agreement to 1e-9 relative.
        assert!(close(r.p_value, p, 1e-9), "p {} vs scipy {p}", r.p_value);
    }
}

#[test]
fn mmd2_and_median_heuristic_match_numpy() {
    for c in data()["mmd"].as_array().unwrap() {
        let (x, y) = (rows(&c["x"]), rows(&c["y"]));
        let sigma = c["sigma"].as_f64().unwrap();
        if c["bandwidth"].is_null() {
            let pooled: Vec<&[f64]> = x.iter().chain(&y).map(|r| r.as_slice()).collect();
            assert!(close(median_heuristic(&pooled), sigma, 1e-12));
            let r = mmd_test(&x, &y, Bandwidth::Median, 0, 0, None).unwrap();
            assert!(close(r.sigma, sigma, 1e-12));
        }
        let m = mmd2_unbiased(&x, &y, sigma);
        let want = c["mmd2"].as_f64().unwrap();
        assert!(
            (m - want).abs() <= 1e-9 * want.abs().max(1e-3),
            "mmd2 {m} vs numpy {want}"
        );
    }
}

#[test]
fn weighted_mmd_matches_numpy() {
    for c in data()["wmmd"].as_array().unwrap() {
        let (t, s) = wmmd_test(
            &rows(&c["x"]),
            &vec1(&c["wx"]),
            &rows(&c["y"]),
            &vec1(&c["wy"]),
            Bandwidth::Fixed(c["sigma"].as_f64().unwrap()),
            0,
            0,
        )
        .unwrap();
        assert_eq!(s, c["sigma"].as_f64().unwrap());
        let want = c["wmmd2"].as_f64().unwrap();
        assert!(close(t.statistic, want, 1e-9), "{} vs {want}", t.statistic);
    }
}

#[test]
fn wasserstein_matches_pot_emd2() {
    for c in data()["ot"].as_array().unwrap() {
        let (x, y) = (rows(&c["x"]), rows(&c["y"]));
        let (w1, w2) = (c["w1"].as_f64().unwrap(), c["w2"].as_f64().unwrap());
        let a1 = wasserstein(&x, &y, 1).unwrap();
        let a2 = wasserstein(&x, &y, 2).unwrap();
        assert!(
            close(a1, w1, 1e-9),
            "{}x{}: W1 {a1} vs POT {w1}",
            x.len(),
            y.len()
        );
        assert!(
            close(a2, w2, 1e-9),
            "{}x{}: W2 {a2} vs POT {w2}",
            x.len(),
            y.len()
        );
        // Symmetric in its arguments.
        assert!(close(wasserstein(&y, &x, 1).unwrap(), w1, 1e-9));
    }
}

/// The dual potentials of the exact transport: their dual objective is
/// POT's `ot.emd2` value (W₁, and W₂² with squared costs), and they are
/// feasible (u_i + v_j ≤ c_ij) — so they are optimal duals, whichever of
/// the optimal pairs the solver returns (POT's `ot.emd(log=True)` may
/// return another).
#[test]
fn wasserstein_potentials_are_optimal_duals_of_pot_emd2() {
    use nsrl_detect::stats::ot::wasserstein_potentials;
    for c in data()["ot"].as_array().unwrap() {
        let (x, y) = (rows(&c["x"]), rows(&c["y"]));
        for (order, want) in [
            (1, c["w1"].as_f64().unwrap()),
            (2, c["w2"].as_f64().unwrap().powi(2)),
        ] {
            let p = wasserstein_potentials(&x, &y, order).unwrap();
            let (n, m) = (x.len() as f64, y.len() as f64);
            let dual = p.u.iter().sum::<f64>() / n + p.v.iter().sum::<f64>() / m;
            assert!(
                close(p.cost, want, 1e-9),
                "order {order}: {} vs {want}",
                p.cost
            );
            assert!(
                close(dual, want, 1e-9),
                "order {order}: dual {dual} vs {want}"
            );
            for (i, xi) in x.iter().enumerate() {
                for (j, yj) in y.iter().enumerate() {
                    let d2: f64 = xi.iter().zip(yj).map(|(a, b)| (a - b).powi(2)).sum();
                    let cij = if order == 1 { d2.sqrt() } else { d2 };
                    assert!(
                        p.u[i] + p.v[j] <= cij + 1e-9 * (1.0 + cij),
                        "infeasible dual"
                    );
                }
            }
        }
    }
}

#[test]
fn knn_kl_matches_ckdtree() {
    for c in data()["knn_kl"].as_array().unwrap() {
        let k = c["k"].as_u64().unwrap() as usize;
        let v = knn_kl(&rows(&c["x"]), &rows(&c["y"]), k).unwrap();
        let want = c["kl"].as_f64().unwrap();
        assert!(close(v, want, 1e-9), "k {k}: {v} vs {want}");
    }
}

#[test]
fn dirichlet_statistic_matches_scipy_mle() {
    for c in data()["dirichlet"].as_array().unwrap() {
        let (z, split) =
            dirichlet_change(&rows(&c["x"]), c["min_seg"].as_u64().unwrap() as usize).unwrap();
        let want = c["statistic"].as_f64().unwrap();
        // Iterative MLEs on both sides (L-BFGS-B to gtol 1e-13 vs Newton to
        // 1e-13): agreement to 1e-7 relative.
        assert!(close(z, want, 1e-7), "Z* {z} vs scipy {want}");
        assert_eq!(split as u64, c["split"].as_u64().unwrap());
    }
}

#[test]
fn bocpd_matches_numpy_recursion() {
    let c = &data()["bocpd"];
    let x = rows(&c["x"]);
    let p = &c["prior"];
    let prior = NormalGamma {
        mu: p["mu"].as_f64().unwrap(),
        kappa: p["kappa"].as_f64().unwrap(),
        alpha: p["alpha"].as_f64().unwrap(),
        beta: p["beta"].as_f64().unwrap(),
    };
    let mut b = Bocpd::new(2, prior, c["lambda"].as_f64().unwrap(), 0);
    let posts = c["posteriors"].as_array().unwrap();
    for (t, xt) in x.iter().enumerate() {
        b.update(xt);
        let want = vec1(&posts[t]);
        let got = b.run_length_posterior();
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert!(
                (g - w).abs() <= 1e-9 * w.abs().max(1e-12),
                "t {t}: {g} vs {w}"
            );
        }
        assert_eq!(
            b.map_run_length() as u64,
            c["map"][t].as_u64().unwrap(),
            "MAP at t {t}"
        );
        let (m, v) = b.predictive_moments();
        for j in 0..2 {
            assert!(close(m[j], c["pred_mean"][t][j].as_f64().unwrap(), 1e-9));
            assert!(close(v[j], c["pred_var"][t][j].as_f64().unwrap(), 1e-9));
        }
    }
}
