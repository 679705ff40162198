//! DNN2GP's own checks: the f64 logits equal the network's forward, the
//! Jacobian equals central differences of those logits, and the surprise
//! formulas on hand-computed cases. (PyTorch's values are in
//! `tests/dnn2gp_reference.rs`.)

use nsrl_envs::Space;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::policy::{EncoderKind, NetConfig};

fn net(image: bool) -> (ActorCritic, Vec<f32>, Vec<f32>, usize) {
    let (obs, cfg) = if image {
        let s = Space::Box {
            low: vec![0.0; 7 * 9 * 2],
            high: vec![1.0; 7 * 9 * 2],
            shape: vec![7, 9, 2],
        };
        let c = NetConfig {
            hidden_sizes: vec![6],
            encoder: EncoderKind::Thesis,
            encoder_features: 5,
            ..NetConfig::default()
        };
        (s, c)
    } else {
        let s = Space::Box {
            low: vec![-1.0; 3],
            high: vec![1.0; 3],
            shape: vec![3],
        };
        let c = NetConfig {
            hidden_sizes: vec![5, 4],
            ortho_init: false,
            ..NetConfig::default()
        };
        (s, c)
    };
    let act = Space::Discrete { n: 3, start: 0 };
    let n = ActorCritic::new(&cfg, &obs, &act).unwrap();
    let mut theta = n.init_params(&mut ChaCha8Rng::seed_from_u64(3));
    // Larger output weights so the probabilities are not all ≈ 1/3.
    for v in theta.iter_mut() {
        *v *= 3.0;
    }
    let b = 4;
    let x: Vec<f32> = (0..b * obs.flat_dim())
        .map(|k| ((k * 37 % 101) as f32) / 101.0)
        .collect();
    (n, theta, x, b)
}

fn forward_f64(gp: &Dnn2Gp, theta: &[f32], x: &[f32], b: usize) -> Vec<f64> {
    gp.jacobians(theta, x, b).unwrap().logits
}

/// The f64 logits equal the candle forward, and the Jacobian equals
/// central differences of the f64 logits (step 1e-3 on f32 parameters
/// that are exactly representable: the difference quotient is exact up to
/// O(h²) curvature), for an MLP and a conv policy.
#[test]
fn jacobian_matches_finite_differences() {
    for image in [false, true] {
        let (n, theta, x, b) = net(image);
        let gp = Dnn2Gp::new(&n).unwrap();
        let j = gp.jacobians(&theta, &x, b).unwrap();
        let vars = n.vars(&theta).unwrap();
        let xt = n.obs_tensor(&x, b).unwrap();
        let want: Vec<f32> = n
            .actor_forward(&vars, &xt)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        for (a, w) in j.logits.iter().zip(&want) {
            assert!(
                (a - f64::from(*w)).abs() < 1e-4,
                "image {image}: {a} vs {w}"
            );
        }
        let range = gp.param_range();
        let h = 1.0 / 1024.0;
        for col in (0..gp.params()).step_by(gp.params() / 37 + 1) {
            let mut up = theta.clone();
            let mut dn = theta.clone();
            up[range.start + col] += h;
            dn[range.start + col] -= h;
            let (fu, fd) = (forward_f64(&gp, &up, &x, b), forward_f64(&gp, &dn, &x, b));
            let hu = f64::from(up[range.start + col]) - f64::from(dn[range.start + col]);
            for q in 0..b * 3 {
                let fdq = (fu[q] - fd[q]) / hu;
                let jq = j.jac[q * gp.params() + col];
                assert!(
                    (fdq - jq).abs() <= 1e-5 * (1.0 + jq.abs()),
                    "image {image} col {col} row {q}: fd {fdq} vs {jq}"
                );
            }
        }
    }
}

/// The GGN diagonal equals Σ_i diag(J_iᵀ Λ_i J_i) written out with Λ's
/// matrix, and each kernel's diagonal is the marginal variance.
#[test]
fn ggn_and_kernel_agree_with_their_definitions() {
    let (n, theta, x, b) = net(false);
    let gp = Dnn2Gp::new(&n).unwrap();
    let j = gp.jacobians(&theta, &x, b).unwrap();
    let g = j.ggn_diagonal();
    for (col, &gc) in g.iter().enumerate() {
        let mut want = 0.0;
        for i in 0..b {
            let p = &j.probs[i * 3..i * 3 + 3];
            for d in 0..3 {
                for k in 0..3 {
                    let lam = if d == k {
                        p[d] - p[d] * p[k]
                    } else {
                        -p[d] * p[k]
                    };
                    want += j.row(i, d)[col] * lam * j.row(i, k)[col];
                }
            }
        }
        assert!((gc - want).abs() < 1e-12 * (1.0 + want.abs()), "{col}");
    }
    let prec = j.posterior_precision(0.7);
    let m = j.marginals(&prec);
    let k = j.kernels(&prec, 0.0);
    for i in 0..b {
        for (d, kd) in k.iter().enumerate() {
            let v = m.var[i * 3 + d];
            assert!((kd[i * b + i] - v).abs() < 1e-14 * (1.0 + v), "{i} {d}");
            assert!(v > 0.0);
        }
    }
}

/// The three surprises on hand-computed cases.
#[test]
fn surprise_formulas() {
    // W₂²: (0.5 − 0.2)² + (√0.09 − √0.04)² = 0.09 + 0.01.
    let w = Surprise::Wasserstein.between(0.2, 0.04, 0.5, 0.09);
    assert!((w - 0.1).abs() < 1e-15, "{w}");
    // Sym. KL with a = 1, b = 4, dm = 1: ½(2/4 + 5/1) − 1 = 1.75.
    let s = Surprise::SymmetricKl.between(0.0, 1.0, 1.0, 4.0);
    assert!((s - 1.75).abs() < 1e-15, "{s}");
    assert_eq!(Surprise::Euclidean.between(0.25, 3.0, 0.75, 9.0), 0.25);
    // Identical marginals: no surprise.
    for k in [
        Surprise::Wasserstein,
        Surprise::SymmetricKl,
        Surprise::Euclidean,
    ] {
        assert!(k.between(0.3, 0.2, 0.3, 0.2).abs() < 1e-15);
    }
}

/// A Gaussian policy is refused.
#[test]
fn gaussian_policy_is_refused() {
    let obs = Space::Box {
        low: vec![-1.0; 3],
        high: vec![1.0; 3],
        shape: vec![3],
    };
    let act = Space::Box {
        low: vec![-1.0],
        high: vec![1.0],
        shape: vec![1],
    };
    let n = ActorCritic::new(&NetConfig::default(), &obs, &act).unwrap();
    let e = Dnn2Gp::new(&n).unwrap_err();
    assert!(e.to_string().contains("categorical"), "{e}");
}
