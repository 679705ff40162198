//! Every detector with its defaults on synthetic standardised streams with
//! known change points (mean shift, variance shift, distribution-shape
//! shift, and a stationary stream), fixed seeds, exact alarm indices.
//!
//! Per-row streams: 600 values, the change at t = 300. Episode streams: 60
//! episodes, the change at episode 30. The shape shift keeps mean 0 and
//! variance 1 (N(0, 1) → ±0.95 + N(0, 0.312²), bimodal), so mean and
//! variance detectors are not expected to see it.

use nsrl_detect::registry::{build_detector, parse_options};
use nsrl_detect::run_rows;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

const KINDS: [&str; 4] = ["stationary", "mean", "variance", "shape"];

fn draw(kind: &str, after: bool, r: &mut ChaCha8Rng) -> f64 {
    let z: f64 = StandardNormal.sample(r);
    if !after {
        return z;
    }
    match kind {
        "mean" => z + 2.0,
        "variance" => 3.0 * z,
        "shape" => {
            let sign = if StandardNormal.sample(r) > 0.0f64 { 0.95 } else { -0.95 };
            sign + 0.3122 * z
        }
        _ => z,
    }
}

/// 600 rows of dimension `dim`, change at 300.
fn row_stream(kind: &str, dim: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    (0..600).map(|t| (0..dim).map(|_| draw(kind, t >= 300, &mut r)).collect()).collect()
}

/// 60 episodes × `len` rows `episode, x…` of dimension `dim`, change at
/// episode 30.
fn episode_stream(kind: &str, dim: usize, len: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let mut rows = Vec::new();
    for ep in 0..60 {
        for _ in 0..len {
            let mut row = vec![ep as f64];
            row.extend((0..dim).map(|_| draw(kind, ep >= 30, &mut r)));
            rows.push(row);
        }
    }
    rows
}

/// Linear dynamics s′ = A s + b a + σ ε over 60 episodes of 100 steps;
/// from episode 30: `mean` flips b, `variance` triples σ, `shape` adds a
/// nonlinear term 0.3·tanh(3 s₀). Rows `episode, s0, s1, a, s0′, s1′`.
fn dynamics_stream(kind: &str, seed: u64) -> Vec<Vec<f64>> {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let mut rows = Vec::new();
    for ep in 0..60 {
        let after = ep >= 30;
        let mut s = [0.0f64, 0.0];
        for _ in 0..100 {
            let a = if StandardNormal.sample(&mut r) > 0.0f64 { 1.0 } else { -1.0 };
            let b = if after && kind == "mean" { -0.2 } else { 0.2 };
            let sigma = if after && kind == "variance" { 0.15 } else { 0.05 };
            let e0: f64 = StandardNormal.sample(&mut r);
            let e1: f64 = StandardNormal.sample(&mut r);
            let mut n0 = 0.9 * s[0] + 0.1 * s[1] + b * a + sigma * e0;
            let n1 = -0.1 * s[0] + 0.8 * s[1] + 0.5 * b * a + sigma * e1;
            if after && kind == "shape" {
                n0 += 0.3 * (3.0 * s[0]).tanh();
            }
            rows.push(vec![ep as f64, s[0], s[1], a, n0, n1]);
            s = [n0, n1];
        }
    }
    rows
}

fn alarms(id: &str, opts: &[&str], rows: &[Vec<f64>]) -> Vec<usize> {
    let o = parse_options(&opts.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap();
    let mut d = build_detector(id, &o, 7).unwrap();
    run_rows(d.as_mut(), rows)
        .unwrap()
        .iter()
        .map(|a| a.episode.map_or(a.t, |e| e as usize))
        .collect()
}

fn table(id: &str, make: impl Fn(&str) -> Vec<Vec<f64>>) -> Vec<(&'static str, Vec<usize>)> {
    KINDS.iter().map(|k| (*k, alarms(id, &[], &make(k)))).collect()
}

fn show(t: &[(&str, Vec<usize>)]) -> String {
    format!("{t:?}")
}

#[test]
fn scalar_detectors() {
    for id in ["cusum", "page-hinkley", "adwin", "crl-unsup", "policy-distance", "bocpd"] {
        let t = table(id, |k| row_stream(k, 1, 1));
        println!("{id}: {}", show(&t));
    }
}

#[test]
fn vector_detectors() {
    for id in ["bocpd", "wmmd", "perm-kl", "odcp"] {
        let t = table(id, |k| row_stream(k, 2, 2));
        println!("{id}: {}", show(&t));
    }
}

#[test]
fn episode_detectors() {
    for (id, dim, len) in [("mmd", 2, 20), ("behaviour-w1", 3, 16), ("surprise-welch", 1, 32)] {
        let t = table(id, |k| episode_stream(k, dim, len, 3));
        println!("{id}: {}", show(&t));
    }
}

#[test]
fn dynamics_residual_detector() {
    for rule in ["rule=f-test", "rule=threshold"] {
        let t: Vec<_> = KINDS
            .iter()
            .map(|k| (*k, alarms("dynamics-residual", &["state_dim=2", rule], &dynamics_stream(k, 4))))
            .collect();
        println!("{rule}: {}", show(&t));
    }
}
