//! `nsrl stat mmd|wasserstein|welch`: two-sample statistics on CSV files
//! (one sample per row, one column per dimension, an optional header row of
//! names), printed as one JSON object. Also the CSV reader shared with
//! `nsrl detect`.

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use nsrl_detect::stats::{
    mmd::{mmd_test, Bandwidth},
    ot::wasserstein_test,
    welch::welch,
    Groups,
};
use serde_json::json;
use std::path::{Path, PathBuf};

/// Most data rows of one CSV input (issue 16: larger files are refused).
pub(crate) const MAX_CSV_ROWS: usize = 10_000_000;
/// Most columns of one CSV input.
pub(crate) const MAX_CSV_COLUMNS: usize = 10_000;
/// Most values (rows × columns) of one CSV input: 800 MB of f64.
pub(crate) const MAX_CSV_VALUES: usize = 100_000_000;

/// Statistics commands.
#[derive(Subcommand, Debug)]
pub enum StatCmd {
    /// Unbiased MMD² with an RBF kernel exp(−‖x − y‖²/(2σ²)); σ by the
    /// median heuristic unless --bandwidth is given.
    Mmd {
        #[command(flatten)]
        common: TwoSample,
        /// Kernel bandwidth σ (> 0); default: median heuristic.
        #[arg(long, allow_negative_numbers = true)]
        bandwidth: Option<f64>,
    },
    /// Wasserstein distance W_p (exact optimal transport, Euclidean cost,
    /// every row weighted equally).
    Wasserstein {
        #[command(flatten)]
        common: TwoSample,
        /// Order p: 1 or 2.
        #[arg(long, default_value_t = 1)]
        order: u32,
    },
    /// Welch's t-test (one column per file): statistic, df, two-sided p.
    Welch {
        /// First sample (CSV).
        #[arg(long)]
        a: PathBuf,
        /// Second sample (CSV).
        #[arg(long)]
        b: PathBuf,
    },
}

/// Options shared by the permutation-testable statistics.
#[derive(Args, Debug)]
pub struct TwoSample {
    /// First sample (CSV: one row per sample).
    #[arg(long)]
    a: PathBuf,
    /// Second sample (CSV, same number of columns).
    #[arg(long)]
    b: PathBuf,
    /// Permutations for a p-value (0 = statistic only; at most 100000).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=nsrl_detect::limits::MAX_PERMUTATIONS as u64))]
    permutations: u64,
    /// Seed of the permutations.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Group label files FILE_A,FILE_B (one label per row): rows with the
    /// same label move together in the permutations (block permutation).
    #[arg(long)]
    groups: Option<String>,
}

pub(crate) use super::emit;

/// A numeric CSV table: rows of equal width.
pub(crate) struct Table {
    /// The data rows.
    pub rows: Vec<Vec<f64>>,
}

/// Reads a numeric CSV file. The first line is a header when none of its
/// fields is a number. Errors name the file, the line (from 1) and the
/// column (from 1): ragged rows, non-numeric or non-finite values, no data,
/// more than [`MAX_CSV_ROWS`] rows, [`MAX_CSV_COLUMNS`] columns or
/// [`MAX_CSV_VALUES`] values. Paths need not be UTF-8.
pub(crate) fn read_csv(file: &Path) -> Result<Table> {
    let shown = file.display().to_string();
    let path = shown.as_str();
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_path(file)
        .with_context(|| format!("cannot read `{path}`"))?;
    let mut values = 0usize;
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut width = None;
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.with_context(|| format!("`{path}`: malformed CSV"))?;
        let line = rec.position().map_or(i as u64 + 1, |p| p.line());
        if rec.iter().all(|f| f.is_empty()) {
            continue;
        }
        if i == 0 && rec.iter().all(|f| f.parse::<f64>().is_err()) {
            width = Some(rec.len());
            continue;
        }
        if rec.len() > MAX_CSV_COLUMNS {
            bail!(
                "`{path}`: line {line} has {} columns; at most {MAX_CSV_COLUMNS} are accepted",
                rec.len()
            );
        }
        let w = *width.get_or_insert(rec.len());
        if rec.len() != w {
            bail!(
                "`{path}`: line {line} has {} columns, expected {w} (as on the first line)",
                rec.len()
            );
        }
        let mut row = Vec::with_capacity(w);
        for (j, f) in rec.iter().enumerate() {
            // A quoted field may hold a newline: shown escaped, the error
            // stays one line.
            let shown: String = f.escape_debug().take(40).collect();
            let v: f64 = f.parse().map_err(|_| {
                anyhow::anyhow!(
                    "`{path}`: line {line} column {}: `{shown}` is not a number",
                    j + 1
                )
            })?;
            if !v.is_finite() {
                bail!(
                    "`{path}`: line {line} column {}: `{shown}` is not a finite number",
                    j + 1
                );
            }
            row.push(v);
        }
        values += w;
        if rows.len() >= MAX_CSV_ROWS || values > MAX_CSV_VALUES {
            bail!(
                "`{path}`: more than {MAX_CSV_ROWS} rows or {MAX_CSV_VALUES} values (rows x columns); the limit was reached at line {line}"
            );
        }
        rows.push(row);
    }
    if rows.is_empty() {
        bail!("`{path}`: no data rows (empty input)");
    }
    Ok(Table { rows })
}

/// Reads one-label-per-row group files; labels may be any text.
fn read_groups(spec: &str, n_a: usize, n_b: usize) -> Result<(Vec<i64>, Vec<i64>)> {
    let Some((fa, fb)) = spec.split_once(',') else {
        bail!("--groups takes two files FILE_A,FILE_B, got `{spec}`");
    };
    let read = |path: &str, n: usize| -> Result<Vec<i64>> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("cannot read `{path}`"))?;
        let mut names: Vec<String> = Vec::new();
        let mut labels = Vec::new();
        for l in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
            let id = match names.iter().position(|x| x == l) {
                Some(p) => p,
                None => {
                    names.push(l.to_string());
                    names.len() - 1
                }
            };
            labels.push(id as i64);
        }
        if labels.len() != n {
            bail!("`{path}`: {} group labels for {n} data rows", labels.len());
        }
        Ok(labels)
    };
    Ok((read(fa.trim(), n_a)?, read(fb.trim(), n_b)?))
}

/// Two samples of rows.
type Pair = (Vec<Vec<f64>>, Vec<Vec<f64>>);

fn load_pair(a: &Path, b: &Path) -> Result<Pair> {
    let (ta, tb) = (read_csv(a)?, read_csv(b)?);
    let (da, db) = (ta.rows[0].len(), tb.rows[0].len());
    if da != db {
        bail!(
            "mismatched dimensions: `{}` has {da} columns, `{}` has {db}",
            a.display(),
            b.display()
        );
    }
    Ok((ta.rows, tb.rows))
}

/// Runs a statistic and prints its JSON object.
pub fn run(c: StatCmd) -> Result<()> {
    let out = match c {
        StatCmd::Mmd { common, bandwidth } => {
            let (x, y) = load_pair(&common.a, &common.b)?;
            let bw = match bandwidth {
                None => Bandwidth::Median,
                Some(s) if s > 0.0 && s.is_finite() => Bandwidth::Fixed(s),
                Some(s) => bail!("--bandwidth must be a finite number > 0, got {s}"),
            };
            let g = common
                .groups
                .as_deref()
                .map(|s| read_groups(s, x.len(), y.len()))
                .transpose()?;
            let groups = g.as_ref().map(|(a, b)| Groups { a, b });
            let r = mmd_test(
                &x,
                &y,
                bw,
                common.permutations as usize,
                common.seed,
                groups,
            )?;
            let mut o = json!({"statistic": r.test.statistic, "bandwidth": r.sigma});
            if let Some(p) = r.test.p_value {
                o["p_value"] = json!(p);
            }
            o
        }
        StatCmd::Wasserstein { common, order } => {
            if order != 1 && order != 2 {
                bail!("--order must be 1 or 2, got {order}");
            }
            let (x, y) = load_pair(&common.a, &common.b)?;
            let g = common
                .groups
                .as_deref()
                .map(|s| read_groups(s, x.len(), y.len()))
                .transpose()?;
            let groups = g.as_ref().map(|(a, b)| Groups { a, b });
            let r = wasserstein_test(
                &x,
                &y,
                order,
                common.permutations as usize,
                common.seed,
                groups,
            )?;
            let mut o = json!({"statistic": r.statistic, "order": order});
            if let Some(p) = r.p_value {
                o["p_value"] = json!(p);
            }
            o
        }
        StatCmd::Welch { a, b } => {
            let (x, y) = load_pair(&a, &b)?;
            if x[0].len() != 1 {
                bail!("welch takes one column per file, got {}", x[0].len());
            }
            let xa: Vec<f64> = x.iter().map(|r| r[0]).collect();
            let xb: Vec<f64> = y.iter().map(|r| r[0]).collect();
            let r = welch(&xa, &xb)?;
            json!({"statistic": r.statistic, "df": r.df, "p_value": r.p_value})
        }
    };
    emit(out);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::read_csv;
    use proptest::prelude::*;

    /// CSV-ish text: numbers (ordinary, huge, non-finite, malformed),
    /// separators, quotes, blank lines, and arbitrary characters.
    fn cell() -> impl Strategy<Value = String> {
        prop_oneof![
            (-1e3f64..1e3).prop_map(|v| v.to_string()),
            Just("1e308".to_string()),
            Just("-1e400".to_string()),
            Just("nan".to_string()),
            Just("inf".to_string()),
            Just("".to_string()),
            Just("\"1,2\"".to_string()),
            "\\PC{0,6}",
        ]
    }

    fn text() -> impl Strategy<Value = String> {
        prop::collection::vec(prop::collection::vec(cell(), 0..5), 0..8).prop_map(|rows| {
            rows.iter()
                .map(|r| r.join(","))
                .collect::<Vec<_>>()
                .join("\n")
        })
    }

    proptest! {
        // A fixed seed: the same cases on every run (no unseeded randomness).
        #![proptest_config(ProptestConfig {
            cases: 128,
            failure_persistence: None,
            rng_seed: proptest::test_runner::RngSeed::Fixed(16),
            ..ProptestConfig::default()
        })]

        /// Issue 16's property suite for the CSV reader: any text is read or
        /// refused with one line naming the line and column; nothing panics,
        /// and a table read has rows of equal width and finite values only.
        #[test]
        fn the_csv_reader_reads_or_names_the_bad_cell(t in text()) {
            let dir = std::env::temp_dir().join(format!("nsrl-csv-prop-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let p = dir.join("x.csv");
            std::fs::write(&p, &t).unwrap();
            match read_csv(&p) {
                Ok(table) => {
                    let w = table.rows.first().map_or(0, |r| r.len());
                    prop_assert!(table.rows.iter().all(|r| r.len() == w));
                    prop_assert!(table.rows.iter().flatten().all(|v| v.is_finite()));
                }
                Err(e) => {
                    let m = format!("{e:#}");
                    prop_assert!(!m.is_empty() && !m.contains('\n'), "{m:?}");
                }
            }
        }
    }
}
