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
            let sign = if Distribution::<f64>::sample(&StandardNormal, r) > 0.0 {
                0.95
            } else {
                -0.95
            };
            sign + 0.3122 * z
        }
        _ => z,
    }
}

/// 600 rows of dimension `dim`, change at 300.
fn row_stream(kind: &str, dim: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    (0..600)
        .map(|t| (0..dim).map(|_| draw(kind, t >= 300, &mut r)).collect())
        .collect()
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
/// from episode 30: `mean` flips b, `variance` multiplies σ by 4, `shape` adds a
/// nonlinear term 0.3·tanh(3 s₀). Rows `episode, s0, s1, a, s0′, s1′`.
/// Rows `episode, s, a, s′` on a ring of 7 cells: action 1 steps one cell
/// on (two from episode 30), action 0 stays; 60 episodes of 40 random
/// actions (transition-table's discrete stream).
fn ring_stream(seed: u64) -> Vec<Vec<f64>> {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let mut rows = Vec::new();
    for ep in 0..60 {
        let step = if ep >= 30 { 2 } else { 1 };
        let mut s = 0u64;
        for _ in 0..40 {
            let a = u64::from(Distribution::<f64>::sample(&StandardNormal, &mut r) > 0.0);
            let s2 = (s + a * step) % 7;
            rows.push(vec![ep as f64, s as f64, a as f64, s2 as f64]);
            s = s2;
        }
    }
    rows
}

fn dynamics_stream(kind: &str, seed: u64) -> Vec<Vec<f64>> {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let mut rows = Vec::new();
    for ep in 0..60 {
        let after = ep >= 30;
        let mut s = [0.0f64, 0.0];
        for _ in 0..100 {
            let a = if Distribution::<f64>::sample(&StandardNormal, &mut r) > 0.0 {
                1.0
            } else {
                -1.0
            };
            let b = if after && kind == "mean" { -0.2 } else { 0.2 };
            let sigma = if after && kind == "variance" {
                0.2
            } else {
                0.05
            };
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
    KINDS
        .iter()
        .map(|k| (*k, alarms(id, &[], &make(k))))
        .collect()
}

type Table = Vec<(&'static str, Vec<usize>)>;

fn expect(got: Table, want: &[(&str, &[usize])]) {
    let want: Vec<(&str, Vec<usize>)> = want.iter().map(|(k, v)| (*k, v.to_vec())).collect();
    assert_eq!(got, want);
}

// Alarm indices below were produced by these detectors on these seeded
// streams and checked by hand for plausibility (comments say why each looks
// right); they pin the behaviour bit for bit.

#[test]
fn cusum_on_standard_streams() {
    // 2σ mean shift: z − k ≈ 1.5 per step reaches h = 8 in ~6 steps
    // (10 here: the self-starting reference absorbs part of the shift). On
    // ten more stationary N(0, 1) streams of 2 000 values: 2 false alarms.
    expect(
        table("cusum", |k| row_stream(k, 1, 1)),
        &[
            ("stationary", &[]),
            ("mean", &[310]),
            ("variance", &[304]),
            ("shape", &[]),
        ],
    );
}

#[test]
fn page_hinkley_on_standard_streams() {
    // A mean detector: after a variance shift (σ 1 → 3) the sums keep
    // leaving the band, so it re-alarms every ~30 steps.
    expect(
        table("page-hinkley", |k| row_stream(k, 1, 1)),
        &[
            ("stationary", &[]),
            ("mean", &[311]),
            ("variance", &[304, 336, 368, 399, 429, 473, 503, 533, 570]),
            ("shape", &[]),
        ],
    );
}

#[test]
fn adwin_on_standard_streams() {
    // Checks every 32 steps (clock), Hoeffding-type bound: slow but quiet.
    expect(
        table("adwin", |k| row_stream(k, 1, 1)),
        &[
            ("stationary", &[]),
            ("mean", &[383]),
            ("variance", &[]),
            ("shape", &[]),
        ],
    );
}

#[test]
fn crl_unsup_on_standard_streams() {
    // Triggers on reward *drops* only: the +2 shift is an improvement; the
    // variance shift brings short dips below −1.5.
    expect(
        table("crl-unsup", |k| row_stream(k, 1, 1)),
        &[
            ("stationary", &[]),
            ("mean", &[]),
            ("variance", &[307, 393, 473, 525, 575]),
            ("shape", &[]),
        ],
    );
}

#[test]
fn policy_distance_on_standard_streams() {
    // The thesis's 3σ rule on a 250-window: 0.27 % of stationary values lie
    // outside (one false alarm at 379 in 350 tested values); after a mean
    // shift the window absorbs the new level after a few alarms.
    expect(
        table("policy-distance", |k| row_stream(k, 1, 1)),
        &[
            ("stationary", &[379]),
            ("mean", &[323, 379]),
            (
                "variance",
                &[
                    301, 304, 307, 309, 313, 320, 323, 327, 330, 335, 348, 361, 368, 371, 379, 392,
                    412,
                ],
            ),
            ("shape", &[]),
        ],
    );
}

#[test]
fn bocpd_on_standard_streams() {
    expect(
        table("bocpd", |k| row_stream(k, 1, 1)),
        &[
            ("stationary", &[]),
            ("mean", &[311]),
            ("variance", &[304]),
            ("shape", &[]),
        ],
    );
    expect(
        table("bocpd", |k| row_stream(k, 2, 2)),
        &[
            ("stationary", &[]),
            ("mean", &[304]),
            ("variance", &[302]),
            ("shape", &[]),
        ],
    );
}

#[test]
fn windowed_two_sample_detectors_on_standard_streams() {
    // Tests every 25 rows of 50 vs 50: the first test with a fully changed
    // recent window is at 349; WMMD's recency weights see it at 324.
    expect(
        table("wmmd", |k| row_stream(k, 2, 2)),
        &[
            ("stationary", &[]),
            ("mean", &[324]),
            ("variance", &[324]),
            ("shape", &[]),
        ],
    );
    // k-NN KL also sees the bimodal shape shift.
    expect(
        table("perm-kl", |k| row_stream(k, 2, 2)),
        &[
            ("stationary", &[]),
            ("mean", &[349]),
            ("variance", &[349]),
            ("shape", &[349]),
        ],
    );
    expect(
        table("odcp", |k| row_stream(k, 2, 2)),
        &[
            ("stationary", &[]),
            ("mean", &[308]),
            ("variance", &[308]),
            ("shape", &[]),
        ],
    );
}

#[test]
fn thesis_p_value_detectors_on_standard_streams() {
    // Faithful rules (α = 0.05 at every update): on stationary streams they
    // fire at about the nominal 5 % of tests (2/50, 3/59, 4/59 here); each
    // sees the mean shift at episode 30–31.
    expect(
        table("mmd", |k| episode_stream(k, 2, 20, 3)),
        &[
            ("stationary", &[16, 50]),
            ("mean", &[16, 31, 50]),
            ("variance", &[16, 30, 50]),
            ("shape", &[16, 51]),
        ],
    );
    expect(
        table("behaviour-w1", |k| episode_stream(k, 3, 16, 3)),
        &[
            ("stationary", &[10, 42, 57]),
            ("mean", &[10, 30, 42, 57]),
            ("variance", &[10, 30, 42, 57]),
            ("shape", &[10]),
        ],
    );
    expect(
        table("surprise-welch", |k| episode_stream(k, 1, 32, 3)),
        &[
            ("stationary", &[8, 9, 21, 36]),
            ("mean", &[8, 9, 21, 30, 36]),
            ("variance", &[8, 9, 21, 36]),
            ("shape", &[8, 9, 21, 49]),
        ],
    );
}

#[test]
fn dynamics_residual_on_dynamics_streams() {
    let run = |rule: &str| -> Table {
        KINDS
            .iter()
            .map(|k| {
                (
                    *k,
                    alarms(
                        "dynamics-residual",
                        &["state_dim=2", rule],
                        &dynamics_stream(k, 4),
                    ),
                )
            })
            .collect()
    };
    // The F-test rule catches every change at its first episode (30) and
    // stays quiet on the stationary stream (variance ×16 gives q ≈ 16 > 10).
    expect(
        run("rule=f-test"),
        &[
            ("stationary", &[]),
            ("mean", &[30]),
            ("variance", &[30]),
            ("shape", &[30]),
        ],
    );
    // The fixed log10 q > 4 rule of the noise-free study cannot fire on noisy
    // transitions: q is capped near 1 + δ²/σ² (findings: "F1 0 on every one").
    expect(
        run("rule=threshold"),
        &[
            ("stationary", &[]),
            ("mean", &[]),
            ("variance", &[]),
            ("shape", &[]),
        ],
    );
}

#[test]
fn bocpd_window_max_rule_is_quiet_on_iid_and_mean_shift_streams() {
    // Alg. 6 reacts only to *growth* of the MAP run length. On an i.i.d.
    // stream every window's maximum is the window length, so it never fires;
    // a mean shift shortens the run length, which this rule ignores (the
    // `map-drop` default is for that). See bocpd.rs for the streams on which
    // no synthetic positive case was found.
    for kind in ["stationary", "mean"] {
        assert_eq!(
            alarms(
                "bocpd",
                &["rule=window-max", "window=20"],
                &row_stream(kind, 1, 1)
            ),
            Vec::<usize>::new(),
            "{kind}"
        );
    }
}

#[test]
fn reset_restores_the_initial_state_and_runs_repeat_bit_for_bit() {
    // Every detector: the same seed gives the same decisions, and reset()
    // makes a used detector behave like a fresh one.
    for id in nsrl_detect::registry::IDS {
        let (opts, rows): (Vec<String>, Vec<Vec<f64>>) = match id {
            "mmd" => (vec![], episode_stream("mean", 2, 20, 3)),
            "behaviour-w1" => (vec![], episode_stream("mean", 3, 16, 3)),
            "surprise-welch" => (vec![], episode_stream("mean", 1, 32, 3)),
            "dynamics-residual" => (vec!["state_dim=2".into()], dynamics_stream("mean", 4)),
            "transition-table" => (vec!["confirm=2".into()], ring_stream(4)),
            // The action as an index (0, 1); the noise quadruples at episode 30.
            "cell-residual" => (
                vec!["group=4".into()],
                dynamics_stream("variance", 4)
                    .into_iter()
                    .map(|mut r| {
                        r[3] = f64::from(r[3] > 0.0);
                        r
                    })
                    .collect(),
            ),
            "odcp" => (vec![], row_stream("mean", 2, 2)[200..400].to_vec()),
            "bocpd" | "wmmd" | "perm-kl" => (vec![], row_stream("mean", 2, 2)),
            // CRL-Unsup reacts to reward drops only.
            "crl-unsup" => (vec![], row_stream("variance", 1, 1)),
            _ => (vec![], row_stream("mean", 1, 1)),
        };
        let o = parse_options(&opts).unwrap();
        let mut d = build_detector(id, &o, 11).unwrap();
        let first = run_rows(d.as_mut(), &rows).unwrap();
        d.reset();
        let again = run_rows(d.as_mut(), &rows).unwrap();
        assert_eq!(first, again, "{id}: reset");
        let mut fresh = build_detector(id, &o, 11).unwrap();
        assert_eq!(
            run_rows(fresh.as_mut(), &rows).unwrap(),
            first,
            "{id}: same seed"
        );
        assert!(!first.is_empty(), "{id} saw no change");
    }
}
