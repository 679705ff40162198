//! `nsrl._nsrl.mmd`, `wasserstein`, `welch`: `nsrl stat`'s statistics on
//! NumPy arrays, with its options and its checks (bandwidth, order,
//! permutations, groups, seed). The samples are read in place when they are
//! float64 arrays; the GIL is released while the statistic is computed.

use numpy::PyArrayMethods;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use nsrl_detect::limits::MAX_PERMUTATIONS;
use nsrl_detect::stats::{
    mmd::{mmd_test, Bandwidth},
    ot::wasserstein_test,
    welch::welch as welch_test,
    Groups,
};

use crate::array::{rows, view};
use crate::convert::value_error;

/// One sample: rows of values.
type Rows = Vec<Vec<f64>>;

/// Two samples of rows with the same number of columns, checked finite
/// and non-empty with `nsrl stat`'s words (`a`/`b` stand for its files).
fn pair(a: &Bound<'_, PyAny>, b: &Bound<'_, PyAny>) -> PyResult<(Rows, Rows)> {
    let x = sample("a", a)?;
    let y = sample("b", b)?;
    let (da, db) = (x[0].len(), y[0].len());
    if da != db {
        return Err(PyValueError::new_err(format!(
            "mismatched dimensions: `a` has {da} columns, `b` has {db}"
        )));
    }
    Ok((x, y))
}

fn sample(what: &str, x: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
    let r = rows(what, x, false)?;
    if r.is_empty() || r[0].is_empty() {
        return Err(PyValueError::new_err(format!(
            "`{what}`: no data rows (empty input)"
        )));
    }
    for (i, row) in r.iter().enumerate() {
        if let Some(j) = row.iter().position(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "`{what}`: row {i} column {}: `{}` is not a finite number",
                j + 1,
                row[j]
            )));
        }
    }
    Ok(r)
}

fn check_permutations(p: u64) -> PyResult<usize> {
    if p > MAX_PERMUTATIONS as u64 {
        return Err(PyValueError::new_err(format!(
            "invalid value '{p}' for 'permutations': {p} is not in 0..={MAX_PERMUTATIONS}"
        )));
    }
    Ok(p as usize)
}

fn check_groups(groups: &Option<(Vec<i64>, Vec<i64>)>, n_a: usize, n_b: usize) -> PyResult<()> {
    if let Some((ga, gb)) = groups {
        for (what, g, n) in [("a", ga, n_a), ("b", gb, n_b)] {
            if g.len() != n {
                return Err(PyValueError::new_err(format!(
                    "groups of `{what}`: {} group labels for {n} data rows",
                    g.len()
                )));
            }
        }
    }
    Ok(())
}

/// Unbiased MMD² (RBF kernel; σ by the median heuristic unless
/// `bandwidth` > 0 is given) and, with `permutations` > 0, its permutation
/// p-value. Returns `(statistic, p_value or None, bandwidth)`.
#[pyfunction]
#[pyo3(signature = (a, b, bandwidth=None, permutations=0, seed=0, groups=None))]
fn mmd(
    py: Python<'_>,
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
    bandwidth: Option<f64>,
    permutations: u64,
    seed: u64,
    groups: Option<(Vec<i64>, Vec<i64>)>,
) -> PyResult<(f64, Option<f64>, f64)> {
    let bw = match bandwidth {
        None => Bandwidth::Median,
        Some(s) if s > 0.0 && s.is_finite() => Bandwidth::Fixed(s),
        Some(s) => {
            return Err(PyValueError::new_err(format!(
                "bandwidth must be a finite number > 0, got {s}"
            )))
        }
    };
    let perms = check_permutations(permutations)?;
    let (x, y) = pair(a, b)?;
    check_groups(&groups, x.len(), y.len())?;
    let r = py
        .detach(|| {
            let g = groups.as_ref().map(|(a, b)| Groups { a, b });
            mmd_test(&x, &y, bw, perms, seed, g)
        })
        .map_err(value_error)?;
    Ok((r.test.statistic, r.test.p_value, r.sigma))
}

/// Wasserstein distance W_p (exact optimal transport, Euclidean cost) of
/// order 1 or 2 and, with `permutations` > 0, its permutation p-value.
/// Returns `(statistic, p_value or None)`.
#[pyfunction]
#[pyo3(signature = (a, b, order=1, permutations=0, seed=0, groups=None))]
fn wasserstein(
    py: Python<'_>,
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
    order: u32,
    permutations: u64,
    seed: u64,
    groups: Option<(Vec<i64>, Vec<i64>)>,
) -> PyResult<(f64, Option<f64>)> {
    if order != 1 && order != 2 {
        return Err(PyValueError::new_err(format!(
            "order must be 1 or 2, got {order}"
        )));
    }
    let perms = check_permutations(permutations)?;
    let (x, y) = pair(a, b)?;
    check_groups(&groups, x.len(), y.len())?;
    let r = py
        .detach(|| {
            let g = groups.as_ref().map(|(a, b)| Groups { a, b });
            wasserstein_test(&x, &y, order, perms, seed, g)
        })
        .map_err(value_error)?;
    Ok((r.statistic, r.p_value))
}

/// Welch's t-test (two-sided) between two 1-D samples. Returns
/// `(statistic, p_value, df)`. Float64 C-contiguous input is read in place.
#[pyfunction]
fn welch(a: &Bound<'_, PyAny>, b: &Bound<'_, PyAny>) -> PyResult<(f64, f64, f64)> {
    let one = |what: &str, x: &Bound<'_, PyAny>| -> PyResult<()> {
        let v = view(what, x, 2)?;
        if v.as_array().ndim() == 2 && v.as_array().shape()[1] != 1 {
            return Err(PyValueError::new_err(format!(
                "welch takes one column per sample, got {}",
                v.as_array().shape()[1]
            )));
        }
        Ok(())
    };
    one("a", a)?;
    one("b", b)?;
    // Zero-copy where the layout allows: contiguous float64 vectors.
    let fa = crate::array::float_array("a", a)?;
    let fb = crate::array::float_array("b", b)?;
    let ra = fa.try_readonly().map_err(crate::convert::value_error)?;
    let rb = fb.try_readonly().map_err(crate::convert::value_error)?;
    let (sa, sb) = (ra.as_slice().ok(), rb.as_slice().ok());
    let r = match (sa, sb) {
        (Some(sa), Some(sb)) if !sa.is_empty() && !sb.is_empty() => {
            for (what, s) in [("a", sa), ("b", sb)] {
                if let Some(i) = s.iter().position(|v| !v.is_finite()) {
                    return Err(PyValueError::new_err(format!(
                        "`{what}`: row {i} column 1: `{}` is not a finite number",
                        s[i]
                    )));
                }
            }
            welch_test(sa, sb)
        }
        _ => {
            let (x, y) = pair(a, b)?;
            let xa: Vec<f64> = x.iter().map(|r| r[0]).collect();
            let xb: Vec<f64> = y.iter().map(|r| r[0]).collect();
            welch_test(&xa, &xb)
        }
    }
    .map_err(value_error)?;
    Ok((r.statistic, r.p_value, r.df))
}

/// Adds this module's items to `m`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(mmd, m)?)?;
    m.add_function(wrap_pyfunction!(wasserstein, m)?)?;
    m.add_function(wrap_pyfunction!(welch, m)?)?;
    Ok(())
}
