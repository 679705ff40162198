//! `nsrl detect`: runs a change detector over the rows of a CSV file and
//! prints one JSON object per alarm, then a summary (with precision, recall,
//! F1 and delays when `--truth` is given); `nsrl detect --list` shows every
//! detector with its options and defaults. Also `nsrl bench detect`: speed
//! of each statistic and detector at the sizes the thesis uses.

use super::eval::{parse_times, score_json};
use super::stat::{emit, read_csv};
use anyhow::{bail, Result};
use clap::Args;
use nsrl_detect::registry::{build_detector, list_detectors, parse_options};
use nsrl_detect::{run_rows, Structure};
use serde_json::json;

/// `nsrl detect` arguments.
#[derive(Args, Debug)]
pub struct DetectArgs {
    /// Detector id (see --list).
    #[arg(long, required_unless_present = "list")]
    detector: Option<String>,
    /// Detector option key=value (repeatable; several comma separated in
    /// one: --set state_dim=4,action_dim=1), e.g. --set threshold=20.
    #[arg(long = "set", value_name = "K=V")]
    set: Vec<String>,
    /// Input CSV: one row per time step (row index = t, from 0); for
    /// episode-structured detectors the first column is the episode index.
    #[arg(long, required_unless_present = "list")]
    input: Option<std::path::PathBuf>,
    /// True change points, comma separated: row indices for per-row
    /// detectors, episode indices for episode-structured ones.
    #[arg(long)]
    truth: Option<String>,
    /// Tolerance of the scoring window [c − pre, c + tolerance] (≥ 0; the
    /// window saturates at the i64 range).
    #[arg(long, default_value_t = 5, allow_negative_numbers = true)]
    tolerance: i64,
    /// Early side of the scoring window (≥ 0).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    pre: i64,
    /// Seed of the detector's randomness (permutations, subsampling).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// List every detector with its options and defaults.
    #[arg(long)]
    list: bool,
}

/// `nsrl bench detect` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Fewer repetitions (a smoke run, e.g. in tests).
    #[arg(long)]
    quick: bool,
}

fn list() {
    for d in list_detectors() {
        let unit = match d.structure {
            Structure::PerRow => "one update per row",
            Structure::PerEpisode => "one update per episode",
        };
        emit(format!(
            "{}\n  {}\n  rows: {} ({unit})",
            d.id, d.summary, d.rows
        ));
        if let Some(m) = d.defaults.as_object() {
            for (k, v) in m {
                emit(format!("  --set {k}={v}"));
            }
        }
        emit("");
    }
}

/// Runs a detector.
pub fn run(a: DetectArgs) -> Result<()> {
    if a.list {
        list();
        return Ok(());
    }
    let (Some(id), Some(input)) = (a.detector.as_deref(), a.input.as_deref()) else {
        bail!("--detector and --input are required (or --list)");
    };
    if a.tolerance < 0 {
        bail!("--tolerance must be >= 0, got {}", a.tolerance);
    }
    if a.pre < 0 {
        bail!("--pre must be >= 0, got {}", a.pre);
    }
    let truth = a
        .truth
        .as_deref()
        .map(|t| parse_times("--truth", t))
        .transpose()?;
    let opts = parse_options(&a.set)?;
    let mut det = build_detector(id, &opts, a.seed)?;
    let table = read_csv(input)?;
    let alarms = run_rows(det.as_mut(), &table.rows)
        .map_err(|e| anyhow::anyhow!("`{}`: {e}", input.display()))?;
    let episodic = det.structure() == Structure::PerEpisode;
    for al in &alarms {
        let mut o = json!({
            "t": al.t,
            "p_value": al.decision.p_value,
            "score": al.decision.score,
            "extent": al.decision.extent,
        });
        if let Some(e) = al.episode {
            o["episode"] = json!(e);
        }
        emit(o);
    }
    let times: Vec<i64> = alarms
        .iter()
        .map(|al| al.episode.unwrap_or(al.t as i64))
        .collect();
    let mut summary = json!({
        "summary": true,
        "detector": id,
        "rows": table.rows.len(),
        "alarms": alarms.len(),
        "unit": if episodic { "episode" } else { "row" },
        "alarm_times": times,
    });
    if let Some(truth) = truth {
        let s = nsrl_eval::matching::score(&times, &truth, a.pre, a.tolerance);
        let sj = score_json(&s);
        for (k, v) in sj.as_object().expect("object") {
            summary[k] = v.clone();
        }
        summary["tolerance"] = json!(a.tolerance);
    }
    emit(summary);
    Ok(())
}

/// Times `f` over `reps` calls; returns seconds per call.
fn time<F: FnMut()>(reps: usize, mut f: F) -> f64 {
    f(); // warm-up
    let t0 = std::time::Instant::now();
    for _ in 0..reps {
        f();
    }
    t0.elapsed().as_secs_f64() / reps as f64
}

/// Seeded N(shift, 1) rows by Box–Muller (benchmark data only).
fn gaussian(n: usize, d: usize, shift: f64, seed: u64) -> Vec<Vec<f64>> {
    use rand::{Rng, SeedableRng};
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut z = move || {
        let (u1, u2): (f64, f64) = (r.random::<f64>().max(1e-300), r.random());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    (0..n)
        .map(|_| (0..d).map(|_| shift + z()).collect())
        .collect()
}

/// Runs the detection benchmark; prints one JSON object per measurement.
pub fn bench(a: BenchArgs) -> Result<()> {
    use nsrl_detect::detectors::*;
    use nsrl_detect::stats::{bocpd::Bocpd, mmd, ot, welch};
    let q = a.quick;
    let reps = |full: usize| if q { 1.max(full / 20) } else { full };
    // Python reference points measured on this hardware (DESIGN.md).
    let reference = |name: &str| match name {
        "mmd2 permutation test" => Some("NumPy: about 1 s"),
        "w1 permutation test" => Some("POT: about 70 ms"),
        "adwin update" => Some("river: about 0.14 us"),
        "page-hinkley update" => Some("river: about 0.8 us"),
        _ => None,
    };
    let report = |name: &str, size: &str, per_call: f64| {
        let mut o = json!({"bench": name, "size": size, "seconds": per_call, "us": per_call * 1e6});
        if let Some(r) = reference(name) {
            o["python_reference"] = json!(r);
        }
        emit(o);
    };
    let (x, y) = (gaussian(500, 4, 0.0, 1), gaussian(500, 4, 0.0, 2));
    let perms = if q { 20 } else { 200 };
    report(
        "mmd2 permutation test",
        &format!("2x500x4, {perms} permutations"),
        time(reps(5), || {
            mmd::mmd_test(&x, &y, mmd::Bandwidth::Median, perms, 0, None).unwrap();
        }),
    );
    // DARL's episodic test at MiniGrid's shape: 5 episodes of 40 states of
    // 147 values per side, whole episodes permuted.
    let (ga, gb) = (gaussian(200, 147, 0.0, 7), gaussian(200, 147, 0.0, 8));
    let labels: Vec<i64> = (0..200).map(|i| i / 40).collect();
    report(
        "mmd2 grouped permutation test",
        &format!("2x200x147 in 2x5 episodes, {perms} permutations"),
        time(reps(20), || {
            let g = nsrl_detect::stats::permutation::Groups {
                a: &labels,
                b: &labels,
            };
            mmd::mmd_test(&ga, &gb, mmd::Bandwidth::Median, perms, 0, Some(g)).unwrap();
        }),
    );
    let (ea, eb) = (gaussian(64, 8, 0.0, 3), gaussian(64, 8, 0.0, 4));
    report(
        "w1 permutation test",
        &format!("2x64x8, {perms} permutations"),
        time(reps(20), || {
            ot::wasserstein_test(&ea, &eb, 1, perms, 0, None).unwrap();
        }),
    );
    report(
        "w1 exact, equal sizes",
        "64 vs 64, dim 8",
        time(reps(500), || {
            ot::wasserstein(&ea, &eb, 1).unwrap();
        }),
    );
    let ec = gaussian(50, 8, 0.0, 5);
    report(
        "w1 exact, unequal sizes",
        "64 vs 50, dim 8",
        time(reps(200), || {
            ot::wasserstein(&ea, &ec, 1).unwrap();
        }),
    );
    let (wa, wb): (Vec<f64>, Vec<f64>) = (
        ea.iter().map(|r| r[0]).collect(),
        eb.iter().map(|r| r[0]).collect(),
    );
    report(
        "welch",
        "64 vs 64",
        time(reps(10_000), || {
            welch::welch(&wa, &wb).unwrap();
        }),
    );
    // BOCPD on a 30-dimensional stream: per update once the run-length
    // posterior holds 1000 run lengths (the detector's default cap).
    let stream = gaussian(1200, 30, 0.0, 6);
    let mut b = Bocpd::new(30, Default::default(), 1000.0, 1000);
    for p in &stream[..1000] {
        b.update(p);
    }
    let mut i = 1000;
    report(
        "bocpd update",
        "dim 30, 1000 run lengths",
        time(reps(100), || {
            b.update(&stream[i % 1200]);
            i += 1;
        }),
    );
    let scal = gaussian(100_000, 1, 0.0, 7);
    let n_scal = if q { 10_000 } else { 100_000 };
    let mut ad = adwin::AdwinConfig::default().build(0)?;
    report(
        "adwin update",
        "scalar",
        time(1, || {
            for v in &scal[..n_scal] {
                ad.update(v[0]);
            }
        }) / n_scal as f64,
    );
    let mut ph = page_hinkley::PageHinkleyConfig::default().build(0)?;
    report(
        "page-hinkley update",
        "scalar",
        time(1, || {
            for v in &scal[..n_scal] {
                ph.update(v[0]);
            }
        }) / n_scal as f64,
    );
    let mut cu = cusum::CusumConfig::default().build(0)?;
    report(
        "cusum update",
        "scalar",
        time(1, || {
            for v in &scal[..n_scal] {
                cu.update(v[0]);
            }
        }) / n_scal as f64,
    );
    // DARL episodic detector: one update = one test of 5 vs 5 episodes of
    // 100 states (dim 4), 250 states per side, 200 permutations.
    let mut det = mmd_detector(perms)?;
    let eps: Vec<Vec<Vec<f64>>> = (0..10).map(|e| gaussian(100, 4, 0.0, 100 + e)).collect();
    for e in &eps {
        det.update(e)?;
    }
    let mut k = 0;
    report(
        "mmd detector update",
        &format!("w=5 episodes x 100 states, dim 4, 250/side, {perms} permutations"),
        time(reps(5), || {
            det.update(&eps[k % 10]).unwrap();
            k += 1;
        }),
    );
    // dynamics-residual: one CartPole-sized episode (200 transitions, state 4,
    // action 1) against a reference of 50 episodes.
    let mut dr = dynamics_residual::DynamicsResidualConfig {
        state_dim: 4,
        ..Default::default()
    }
    .build(0)?;
    let trans: Vec<Vec<dynamics_residual::Transition>> = (0..60)
        .map(|e| {
            let s = gaussian(201, 4, 0.0, 1000 + e);
            let a = gaussian(200, 1, 0.0, 2000 + e);
            (0..200)
                .map(|t| dynamics_residual::Transition {
                    s: s[t].clone(),
                    a: a[t].clone(),
                    s_next: s[t + 1].clone(),
                })
                .collect()
        })
        .collect();
    for e in &trans[..50] {
        dr.update(e)?;
    }
    let mut k = 50;
    report(
        "dynamics-residual update",
        "200 transitions, state 4, action 1",
        time(reps(200), || {
            dr.update(&trans[k % 60]).unwrap();
            k += 1;
        }),
    );
    let mut od = odcp::OdcpConfig::default().build(0)?;
    let orows = gaussian(400, 3, 0.0, 8);
    report(
        "odcp update (amortised)",
        "dim 3, window 30..120, test every 9 rows, 199 permutations",
        time(1, || {
            for r in &orows[..if q { 60 } else { 400 }] {
                od.update(r).unwrap();
            }
        }) / if q { 60.0 } else { 400.0 },
    );
    Ok(())
}

fn mmd_detector(perms: usize) -> Result<nsrl_detect::detectors::mmd::EpisodicMmd> {
    Ok(nsrl_detect::detectors::mmd::EpisodicMmdConfig {
        permutations: perms,
        ..Default::default()
    }
    .build(0)?)
}
