//! NumPy input: any array-like of numbers, read as `f64` without a copy
//! when it already is a float64 array; anything else numeric is converted
//! once by NumPy. Non-numeric dtypes are a `TypeError`, a wrong number of
//! dimensions a `ValueError`.

use numpy::prelude::*;
use numpy::{PyArrayDyn, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// `x` as a float64 NumPy array (the same object when it already is one).
pub(crate) fn float_array<'py>(
    what: &str,
    x: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if let Ok(a) = x.cast::<PyArrayDyn<f64>>() {
        return Ok(a.clone());
    }
    let np = x.py().import("numpy")?;
    let arr = np.call_method1("asarray", (x,))?;
    let dtype = arr.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "b" | "i" | "u" | "f") {
        return Err(PyTypeError::new_err(format!(
            "{what}: expected numbers (a bool, int or float array), got dtype {}",
            dtype.str()?
        )));
    }
    let arr = arr.call_method1("astype", ("float64",))?;
    Ok(arr.cast_into::<PyArrayDyn<f64>>()?)
}

/// A read-only view of `x` with one or two dimensions.
pub(crate) fn view<'py>(
    what: &str,
    x: &Bound<'py, PyAny>,
    max_ndim: usize,
) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    let a = float_array(what, x)?;
    if a.ndim() == 0 || a.ndim() > max_ndim {
        return Err(PyValueError::new_err(format!(
            "{what}: expected {} array, got shape {:?}",
            if max_ndim == 1 {
                "a 1-D"
            } else {
                "a 1-D or 2-D"
            },
            a.shape()
        )));
    }
    a.try_readonly().map_err(crate::convert::value_error)
}

/// The rows of a 1-D (one column) or 2-D array; with `finite`, each value
/// checked finite (errors name the row and column as `nsrl detect` does,
/// from 0 and 1).
pub(crate) fn rows(what: &str, x: &Bound<'_, PyAny>, finite: bool) -> PyResult<Vec<Vec<f64>>> {
    let v = view(what, x, 2)?;
    let a = v.as_array();
    let rows: Vec<Vec<f64>> = if a.ndim() == 1 {
        a.iter().map(|&x| vec![x]).collect()
    } else {
        a.outer_iter()
            .map(|r| r.iter().copied().collect())
            .collect()
    };
    if finite {
        check_finite(what, &rows)?;
    }
    Ok(rows)
}

/// Refuses a non-finite value, naming its row (from 0) and column (from 1).
pub(crate) fn check_finite(what: &str, rows: &[Vec<f64>]) -> PyResult<()> {
    for (i, r) in rows.iter().enumerate() {
        if let Some(j) = r.iter().position(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "bad input: {what}: row t={i}, column {}: not a finite number",
                j + 1
            )));
        }
    }
    Ok(())
}
