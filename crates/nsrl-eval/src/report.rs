//! Experiment reports: PNG plots drawn with plotters and a markdown page.
//!
//! [`write_report`] takes everything already computed (per-seed returns and
//! detections, scores, the thesis's numbers) in a [`Summary`] and writes,
//! into one folder:
//!
//! * `rewards.png`: per method, the mean episode return over seeds (smoothed
//!   by a trailing moving average) with its 95 % band (Student-t over seeds),
//!   the true change points as dashed vertical lines (like thesis Fig. 3.5);
//! * `detections.png`: one lane per method and seed, a mark at each detected
//!   change, true change points and their tolerance windows shaded (like
//!   Fig. 3.8);
//! * `report.md`: the F1 table with the thesis's value beside ours
//!   (Tables 3.3/3.4), detected points per seed (Table 3.5), precision,
//!   recall, false alarms, delay, cumulative reward and mean return after the
//!   first change, and the images.
//!
//! [`preset_table`] puts several experiments' numbers in one table (a
//! preset with one experiment per environment: Table 3.3's rows).
//!
//! Nothing here reads run folders or scores detections: the runner does that
//! and hands the numbers over, so the report can be rebuilt from a
//! `summary.json` alone.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::summary::{MethodSummary, Summary};
use plotters::prelude::*;

/// Errors while writing a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Writing a file failed.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Drawing a plot failed.
    #[error("drawing {path}: {message}")]
    Plot {
        /// The image file.
        path: String,
        /// The plotting library's message.
        message: String,
    },
    /// The input is unusable (no methods, no episodes).
    #[error("report input: {0}")]
    Input(String),
}

/// Trailing moving average with window `w` (shorter at the start).
fn smooth(xs: &[f64], w: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(xs.len());
    let mut sum = 0.0;
    for i in 0..xs.len() {
        sum += xs[i];
        if i >= w {
            sum -= xs[i - w];
        }
        out.push(sum / (i + 1).min(w) as f64);
    }
    out
}

/// Writes `rewards.png`, `detections.png` and `report.md` into `dir` and
/// returns the path of `report.md`.
pub fn write_report(dir: &Path, input: &Summary) -> Result<PathBuf, ReportError> {
    if input.methods.is_empty() {
        return Err(ReportError::Input("no methods to report".into()));
    }
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let rewards = dir.join("rewards.png");
    plot_rewards(&rewards, input)?;
    let detections = dir.join("detections.png");
    plot_detections(&detections, input)?;
    let md = dir.join("report.md");
    let text = markdown(input);
    std::fs::write(&md, text).map_err(|e| io_err(&md, e))?;
    Ok(md)
}

fn io_err(p: &Path, source: std::io::Error) -> ReportError {
    ReportError::Io {
        path: p.display().to_string(),
        source,
    }
}

fn plot_err<E: std::fmt::Display>(p: &Path) -> impl Fn(E) -> ReportError + '_ {
    move |e| ReportError::Plot {
        path: p.display().to_string(),
        message: e.to_string(),
    }
}

/// A fixed palette, readable on white, one colour per method.
fn colour(i: usize) -> RGBColor {
    const P: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    P[i % P.len()]
}

/// Per-episode mean and band over seeds (truncated to the shortest seed).
fn band(returns: &[Vec<f64>], w: usize) -> Vec<(f64, f64, f64)> {
    let smoothed: Vec<Vec<f64>> = returns.iter().map(|r| smooth(r, w)).collect();
    let len = smoothed.iter().map(|r| r.len()).min().unwrap_or(0);
    (0..len)
        .map(|t| {
            let xs: Vec<f64> = smoothed.iter().map(|r| r[t]).collect();
            let ci = crate::reward::mean_ci(&xs, 0.95);
            let (m, h) = (ci.mean, ci.half_width());
            (m, m - h, m + h)
        })
        .collect()
}

fn plot_rewards(path: &Path, input: &Summary) -> Result<(), ReportError> {
    let e = plot_err(path);
    let root = BitMapBackend::new(path, (1200, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let w = ((input.episodes / 50).max(1) as usize).min(25);
    let bands: Vec<Vec<(f64, f64, f64)>> =
        input.methods.iter().map(|m| band(&m.returns, w)).collect();
    // The axis spans the returns actually seen; bands are clipped to it (a
    // t-interval over few seeds can reach past what any episode can score).
    let all = || {
        input
            .methods
            .iter()
            .flat_map(|m| m.returns.iter().flatten())
            .copied()
            .filter(|x| x.is_finite())
    };
    let lo = all().fold(f64::INFINITY, f64::min);
    let hi = all().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    let ymin = lo.min(0.0);
    let ymax = hi + 0.05 * (hi - ymin);
    let xmax = input.episodes.max(1) as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: episode return (mean of {} seeds, {}-episode moving average, 95% band)",
                input.name,
                input
                    .methods
                    .iter()
                    .map(|m| m.returns.len())
                    .max()
                    .unwrap_or(0),
                w
            ),
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(0.0..xmax, ymin..ymax)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("episode")
        .y_desc("return")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .label_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(&e)?;
    for (i, (m, b)) in input.methods.iter().zip(&bands).enumerate() {
        let c = colour(i);
        if b.is_empty() {
            continue;
        }
        let mut poly: Vec<(f64, f64)> = b
            .iter()
            .enumerate()
            .map(|(t, v)| (t as f64, v.2.min(hi)))
            .collect();
        poly.extend(
            b.iter()
                .enumerate()
                .rev()
                .map(|(t, v)| (t as f64, v.1.max(lo))),
        );
        chart
            .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.12).filled())))
            .map_err(&e)?;
        let label = if m.oracle {
            format!("{} (oracle)", m.method)
        } else {
            m.method.clone()
        };
        chart
            .draw_series(LineSeries::new(
                b.iter().enumerate().map(|(t, v)| (t as f64, v.0)),
                c.stroke_width(2),
            ))
            .map_err(&e)?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
    }
    for &cp in &input.change_points {
        dashed_vline(&mut chart, cp as f64, ymin, ymax).map_err(&e)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}

fn dashed_vline<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    x: f64,
    y0: f64,
    y1: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let n = 40;
    let step = (y1 - y0) / n as f64;
    chart.draw_series((0..n).step_by(2).map(|k| {
        let a = y0 + k as f64 * step;
        PathElement::new(vec![(x, a), (x, a + step)], BLACK.stroke_width(2))
    }))?;
    Ok(())
}

fn plot_detections(path: &Path, input: &Summary) -> Result<(), ReportError> {
    let e = plot_err(path);
    let lanes: usize = input
        .methods
        .iter()
        .map(|m| m.detections.len().max(1))
        .sum();
    let height = (120 + 22 * lanes as u32).clamp(300, 1400);
    let root = BitMapBackend::new(path, (1200, height)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let xmax = input.episodes.max(1) as f64;
    let ylanes = lanes as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: detected changes per method and seed (shaded: true change + {}-episode tolerance)",
                input.name, input.tolerance
            ),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(190)
        .build_cartesian_2d(0.0..xmax, 0.0..ylanes)
        .map_err(&e)?;
    // Lane labels: method name at its first seed's lane.
    let mut labels: Vec<(f64, String)> = Vec::new();
    let mut lane = 0usize;
    for m in &input.methods {
        let n = m.detections.len().max(1);
        for s in 0..n {
            let seed = m.seeds.get(s).copied().unwrap_or(s as u64);
            labels.push((
                ylanes - lane as f64 - 0.5,
                format!("{} s{}", m.method, seed),
            ));
            lane += 1;
        }
    }
    let labels_c = labels.clone();
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(lanes * 2 + 1)
        .y_label_formatter(&move |y| {
            labels_c
                .iter()
                .find(|(c, _)| (c - y).abs() < 0.26)
                .map(|(_, s)| s.clone())
                .unwrap_or_default()
        })
        .x_desc("episode")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(&e)?;
    for &cp in &input.change_points {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(cp as f64, 0.0), ((cp + input.tolerance) as f64, ylanes)],
                RGBColor(120, 200, 120).mix(0.35).filled(),
            )))
            .map_err(&e)?;
        dashed_vline(&mut chart, cp as f64, 0.0, ylanes).map_err(&e)?;
    }
    let mut lane = 0usize;
    for (i, m) in input.methods.iter().enumerate() {
        let c = colour(i);
        let n = m.detections.len().max(1);
        // Method separators.
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, ylanes - lane as f64), (xmax, ylanes - lane as f64)],
                RGBColor(200, 200, 200),
            )))
            .map_err(&e)?;
        for s in 0..n {
            let y = ylanes - lane as f64 - 0.5;
            if let Some(d) = m.detections.get(s) {
                chart
                    .draw_series(
                        d.iter()
                            .map(|&ep| TriangleMarker::new((ep as f64, y), 7, c.filled())),
                    )
                    .map_err(&e)?;
            }
            lane += 1;
        }
    }
    root.present().map_err(&e)?;
    Ok(())
}

fn fmt_num(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "–".into()
    }
}

/// `m`'s cumulative reward against `ppo`'s, in per cent of `|ppo|` (so a
/// smaller loss than ppo's is a gain when both are negative); `–` for ppo
/// itself or without a ppo row.
fn vs_ppo(m: &MethodSummary, ppo: Option<f64>) -> String {
    match ppo {
        Some(p) if p != 0.0 && m.method != "ppo" => {
            format!("{:+.1} %", 100.0 * (m.cumulative_reward.mean - p) / p.abs())
        }
        _ => "–".into(),
    }
}

/// The markdown page (also used by the CLI to print the F1 table).
pub fn markdown(input: &Summary) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# {}\n", input.name);
    let _ = writeln!(
        s,
        "Environment `{}`, {} episodes per run, true change points {:?}, detection tolerance {} episodes (a detection in [c, c + {}] of an unmatched true change c is a hit). Wall time {:.0} s.\n",
        input.env,
        input.episodes,
        input.change_points,
        input.tolerance,
        input.tolerance,
        input.wall_s
    );
    s.push_str("## Detection (thesis Tables 3.3, 3.4)\n\n");
    s.push_str(&f1_table(input));
    s.push_str("\n## Detected points (thesis Table 3.5)\n\n");
    s.push_str("| method | thesis | ours, per seed |\n|---|---|---|\n");
    for m in &input.methods {
        let per: Vec<String> = m
            .seeds
            .iter()
            .zip(&m.detections)
            .map(|(seed, d)| format!("s{seed}: {d:?}"))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} |",
            m.method,
            m.thesis_detected.clone().unwrap_or_else(|| "–".into()),
            per.join("; ")
        );
    }
    s.push_str("\n## Reward\n\n");
    s.push_str(
        "| method | cumulative reward (mean ± 95 %) | vs ppo | mean return after the first change | env steps/s per run | time per step × ppo |\n|---|---|---|---|---|---|\n",
    );
    let ppo = input
        .methods
        .iter()
        .find(|m| m.method == "ppo")
        .map(|m| m.cumulative_reward.mean);
    for m in &input.methods {
        let vs = vs_ppo(m, ppo);
        let _ = writeln!(
            s,
            "| {} | {} ± {} | {} | {} | {} | {} |",
            m.method,
            fmt_num(m.cumulative_reward.mean, 0),
            fmt_num(m.cumulative_reward.half_width(), 0),
            vs,
            fmt_num(m.mean_return_after_first_change, 1),
            fmt_num(m.steps_per_s, 0),
            m.time_vs_ppo
                .map_or_else(|| "–".into(), |t| format!("{t:.2}"))
        );
    }
    s.push_str("\n![episode return](rewards.png)\n\n![detections](detections.png)\n");
    if !input.notes.is_empty() {
        s.push_str("\n## Notes\n\n");
        for n in &input.notes {
            let _ = writeln!(s, "* {n}");
        }
    }
    s
}

/// The F1 table alone (markdown), ours beside the thesis's.
pub fn f1_table(input: &Summary) -> String {
    let mut s = String::from(
        "| method | F1 (ours, mean) | F1 thesis | F1 per seed | precision | recall | false alarms / run | mean delay (episodes) |\n|---|---|---|---|---|---|---|---|\n",
    );
    for m in &input.methods {
        let per: Vec<String> = m.f1.per_seed.iter().map(|x| fmt_num(*x, 2)).collect();
        let name = if m.oracle {
            format!("{} (oracle)", m.method)
        } else {
            m.method.clone()
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            name,
            fmt_num(m.f1.mean, 2),
            m.thesis_f1.map_or("–".into(), |x| fmt_num(x, 2)),
            per.join(", "),
            fmt_num(m.precision, 2),
            fmt_num(m.recall, 2),
            fmt_num(m.false_alarms, 1),
            fmt_num(m.mean_delay, 1)
        );
    }
    s
}

/// One table over the experiments of a preset (e.g. Table 3.3's rows:
/// one experiment per environment): per experiment and method, F1 beside
/// the thesis's, false alarms, and reward against the experiment's own
/// `ppo`. A thesis cell is `–` where the experiment's setting is not the
/// thesis's (a cut budget, a custom schedule), so its F1 is not comparable.
pub fn preset_table(title: &str, parts: &[Summary]) -> String {
    let mut s = format!("# {title}\n\n");
    s.push_str(
        "| experiment | env | episodes | method | F1 (ours, mean) | F1 thesis | false alarms / run | cumulative reward vs ppo | mean return after the first change |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for p in parts {
        let ppo = p
            .methods
            .iter()
            .find(|m| m.method == "ppo")
            .map(|m| m.cumulative_reward.mean);
        for m in &p.methods {
            let vs = vs_ppo(m, ppo);
            let name = if m.oracle {
                format!("{} (oracle)", m.method)
            } else {
                m.method.clone()
            };
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                p.name,
                p.env,
                p.episodes,
                name,
                fmt_num(m.f1.mean, 2),
                m.thesis_f1.map_or("–".into(), |x| fmt_num(x, 2)),
                fmt_num(m.false_alarms, 1),
                vs,
                fmt_num(m.mean_return_after_first_change, 1)
            );
        }
    }
    s.push_str("\nEach experiment's own report (its folder's `report.md`) has the per-seed numbers, the detected points and the curves.\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::summary::F1Summary;

    #[test]
    fn smoothing_is_a_trailing_mean() {
        assert_eq!(smooth(&[2.0, 4.0, 6.0, 8.0], 2), vec![2.0, 3.0, 5.0, 7.0]);
    }

    fn sample() -> Summary {
        let returns: Vec<Vec<f64>> = (0..3)
            .map(|s| {
                (0..300)
                    .map(|t| if t < 150 { t as f64 + s as f64 } else { 40.0 })
                    .collect()
            })
            .collect();
        let m = |name: &str, f1: f64| MethodSummary {
            method: name.into(),
            oracle: false,
            seeds: vec![0, 1, 2],
            f1: F1Summary {
                mean: f1,
                per_seed: vec![1.0, 0.67, f64::NAN],
            },
            precision: 0.67,
            recall: 0.67,
            false_alarms: 0.33,
            mean_delay: 1.5,
            detections: vec![vec![151], vec![152, 200], vec![]],
            cumulative_reward: crate::reward::mean_ci(&[19990.0, 20000.0, 20010.0], 0.95),
            mean_return_after_first_change: 40.0,
            steps_per_s: 1000.0,
            wall_s_per_run: 1.0,
            time_vs_ppo: None,
            returns: returns.clone(),
            thesis_f1: Some(1.0),
            thesis_detected: Some("{508, 1021}".into()),
        };
        Summary {
            name: "test".into(),
            env: "cartpole-ns".into(),
            episodes: 300,
            change_points: vec![150],
            tolerance: 25,
            methods: vec![m("darl", 0.83), m("ppo", f64::NAN)],
            wall_s: 1.0,
            notes: vec!["a note".into()],
        }
    }

    #[test]
    fn writes_plots_and_markdown() {
        let dir = std::env::temp_dir().join(format!("nsrl-report-test-{}", std::process::id()));
        let md = write_report(&dir, &sample()).unwrap();
        let text = std::fs::read_to_string(&md).unwrap();
        assert!(
            text.contains("| darl | 0.83 | 1.00 | 1.00, 0.67, – |"),
            "{text}"
        );
        assert!(text.contains("{508, 1021}"));
        assert!(text.contains("s1: [152, 200]"));
        for f in ["rewards.png", "detections.png"] {
            let len = std::fs::metadata(dir.join(f)).unwrap().len();
            assert!(len > 5_000, "{f} is {len} bytes");
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn empty_input_is_an_error() {
        let mut i = sample();
        i.methods.clear();
        assert!(write_report(Path::new("/nonexistent"), &i).is_err());
    }

    #[test]
    fn preset_table_has_a_row_per_experiment_and_method() {
        let a = sample();
        let mut b = sample();
        b.name = "test-2".into();
        b.env = "lunarlander-ns".into();
        b.methods[0].thesis_f1 = None;
        b.methods[0].cumulative_reward = crate::reward::mean_ci(&[-30.0, -20.0, -10.0], 0.95);
        b.methods[1].cumulative_reward = crate::reward::mean_ci(&[-40.0, -40.0, -40.0], 0.95);
        let t = preset_table("Table 3.3", &[a, b]);
        assert!(t.starts_with("# Table 3.3\n"), "{t}");
        // darl and ppo have the same rewards in `sample()`: +0.0 %.
        assert!(
            t.contains("| test | cartpole-ns | 300 | darl | 0.83 | 1.00 | 0.3 | +0.0 % | 40.0 |"),
            "{t}"
        );
        // -20 against ppo's -40: half the loss, +50 % (relative to |ppo|).
        assert!(
            t.contains("| test-2 | lunarlander-ns | 300 | darl | 0.83 | – | 0.3 | +50.0 % |"),
            "{t}"
        );
        assert_eq!(t.matches("| ppo |").count(), 2, "{t}");
    }
}
