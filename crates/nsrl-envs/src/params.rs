//! Named hidden parameters with checked ranges: the tables the native
//! environments declare, and the checks every `set_param` goes through
//! (the native environments' tables, the ranges a Gymnasium worker
//! reports and a schedule's stages are all checked by [`check_param`]).

use crate::env::{EnvError, HiddenParam};

/// A named parameter with an allowed range: a [`ParamSpec`] or a
/// [`HiddenParam`].
pub trait Ranged {
    /// The parameter's name.
    fn name(&self) -> &str;
    /// Smallest and largest allowed value (inclusive).
    fn range(&self) -> (f64, f64);
}

impl Ranged for ParamSpec {
    fn name(&self) -> &str {
        self.name
    }
    fn range(&self) -> (f64, f64) {
        (self.min, self.max)
    }
}

impl Ranged for HiddenParam {
    fn name(&self) -> &str {
        &self.name
    }
    fn range(&self) -> (f64, f64) {
        (self.min, self.max)
    }
}

/// The declaration of one hidden parameter: its name, allowed range and
/// what it means.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// Name, e.g. `gravity`.
    pub name: &'static str,
    /// Smallest allowed value (inclusive).
    pub min: f64,
    /// Largest allowed value (inclusive).
    pub max: f64,
    /// One-line meaning, with the unit.
    pub doc: &'static str,
}

/// The allowed names with their ranges, e.g. `gravity [0, 100], masspole
/// [0.001, 100]` (`(none)` for an empty table).
pub fn describe_allowed<P: Ranged>(specs: &[P]) -> String {
    if specs.is_empty() {
        return "(none)".to_string();
    }
    specs
        .iter()
        .map(|s| {
            let (min, max) = s.range();
            format!("{} [{min}, {max}]", s.name())
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Finds `name` in `specs` and checks that `value` is finite and in range.
/// Returns the index of the parameter in `specs`.
pub fn check_param<P: Ranged>(
    env: &str,
    specs: &[P],
    name: &str,
    value: f64,
) -> Result<usize, EnvError> {
    let idx =
        specs
            .iter()
            .position(|s| s.name() == name)
            .ok_or_else(|| EnvError::UnknownParam {
                env: env.to_string(),
                name: name.to_string(),
                allowed: describe_allowed(specs),
            })?;
    let (min, max) = specs[idx].range();
    if !value.is_finite() || value < min || value > max {
        return Err(EnvError::ParamOutOfRange {
            name: name.to_string(),
            value,
            min,
            max,
        });
    }
    Ok(idx)
}

/// Builds the `hidden_params()` answer from a table and the current values
/// (in the table's order).
pub fn hidden_params(specs: &[ParamSpec], values: &[f64]) -> Vec<HiddenParam> {
    specs
        .iter()
        .zip(values)
        .map(|(s, &v)| HiddenParam {
            name: s.name.to_string(),
            value: v,
            min: s.min,
            max: s.max,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPECS: [ParamSpec; 2] = [
        ParamSpec {
            name: "gravity",
            min: 0.0,
            max: 100.0,
            doc: "m/s^2",
        },
        ParamSpec {
            name: "mass",
            min: 0.5,
            max: 2.0,
            doc: "kg",
        },
    ];

    #[test]
    fn names_and_ranges_are_checked() {
        assert_eq!(check_param("e", &SPECS, "mass", 2.0).unwrap(), 1);
        let e = check_param("e", &SPECS, "gravty", 1.0).unwrap_err();
        assert!(
            e.to_string().contains("gravity [0, 100], mass [0.5, 2]"),
            "{e}"
        );
        let e = check_param("e", &SPECS, "mass", 2.5).unwrap_err();
        assert!(e.to_string().contains("[0.5, 2]"), "{e}");
        assert!(check_param("e", &SPECS, "mass", f64::NAN).is_err());
    }
}
