//! Conversions between Python objects and the JSON values that nsrl's
//! configurations are deserialised from, and the error mapping.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::{Map, Value};

/// A `ValueError` carrying `e`'s message (nsrl's own words, as the command
/// line prints them).
pub(crate) fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Converts a Python value (None, bool, int, float, str, list/tuple, dict
/// with str keys) into JSON; `what` names it in errors. Non-finite floats
/// are refused with the command line's words.
pub(crate) fn to_json(what: &str, v: &Bound<'_, PyAny>) -> PyResult<Value> {
    if v.is_none() {
        return Ok(Value::Null);
    }
    let type_name = v.get_type().name()?.to_string();
    if v.is_instance_of::<PyBool>() || matches!(type_name.as_str(), "bool" | "bool_") {
        return Ok(Value::Bool(v.extract::<bool>()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(Value::String(v.extract::<String>()?));
    }
    if v.is_instance_of::<PyInt>() || (!v.is_instance_of::<PyFloat>() && v.hasattr("__index__")?) {
        if let Ok(i) = v.extract::<i64>() {
            return Ok(Value::from(i));
        }
        if let Ok(u) = v.extract::<u64>() {
            return Ok(Value::from(u));
        }
        return Err(PyValueError::new_err(format!(
            "option `{what}`: {} is out of the 64-bit integer range",
            v.repr()?
        )));
    }
    if let Ok(f) = v.extract::<f64>() {
        return match serde_json::Number::from_f64(f) {
            Some(n) => Ok(Value::Number(n)),
            None => Err(PyValueError::new_err(format!(
                "option `{what}`: {} is not a finite number",
                v.repr()?
            ))),
        };
    }
    if let Ok(d) = v.cast::<PyDict>() {
        return Ok(Value::Object(dict_to_map(what, d)?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for item in v.try_iter()? {
            out.push(to_json(what, &item?)?);
        }
        return Ok(Value::Array(out));
    }
    Err(PyTypeError::new_err(format!(
        "option `{what}`: a value of type {} is not accepted (allowed: None, bool, int, float, str, list, dict)",
        v.get_type().name()?
    )))
}

/// Converts a dict with string keys into a JSON object.
pub(crate) fn dict_to_map(what: &str, d: &Bound<'_, PyDict>) -> PyResult<Map<String, Value>> {
    let mut m = Map::new();
    for (k, v) in d.iter() {
        let key: String = k.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "{what}: option names must be str, got {}",
                k.repr().map(|r| r.to_string()).unwrap_or_default()
            ))
        })?;
        let val = to_json(&key, &v)?;
        m.insert(key, val);
    }
    Ok(m)
}
