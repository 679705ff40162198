//! The largest inputs and counts nsrl-detect accepts, and what happens past
//! them (issue 16: every count has a stated upper bound; inputs whose memory
//! or time would be absurd are refused with the limit and the figure named).
//!
//! | what | limit | past it |
//! |---|---|---|
//! | permutations of any test | [`MAX_PERMUTATIONS`] | `check()` error naming the field |
//! | streaming windows, warm-ups, histories, run lengths | [`MAX_WINDOW`] | `check()` error naming the field |
//! | rows per side of a pairwise test window (`wmmd`, `perm-kl`, `mmd`'s `max_per_side`, ODCP's `max_window`) | [`MAX_TEST_WINDOW`] | `check()` error naming the field |
//! | pooled rows of an MMD / WMMD / k-NN KL call (an n × n matrix) | [`MAX_PAIRWISE_ROWS`] | [`crate::DetectError::Input`] naming the rows and the memory |
//! | pooled rows of a Wasserstein call (an n × n matrix, O(n³) exact OT) | [`MAX_OT_ROWS`] | [`crate::DetectError::Input`] naming the rows |
//! | dimensions (`state_dim`, `action_dim`) | [`MAX_DIM`] | `check()` error naming the field |
//!
//! Values: every finite f64 is accepted; the distance-based statistics scale
//! their input by its largest magnitude before computing (they are scale
//! equivariant), so ±1e308 and subnormal inputs give correct results; a
//! result that itself exceeds the f64 range is an error, never ±inf or NaN
//! passed on silently.

use crate::error::{DetectError, Result};

/// Most permutations of one permutation test.
pub const MAX_PERMUTATIONS: usize = 100_000;
/// Most values in a streaming window, warm-up, history or run length.
pub const MAX_WINDOW: usize = 1_000_000;
/// Most rows per side of a detector's pairwise test window.
pub const MAX_TEST_WINDOW: usize = 5_000;
/// Most pooled rows of one MMD, WMMD or k-NN KL computation: its n × n
/// kernel or distance matrix then takes at most 800 MB.
pub const MAX_PAIRWISE_ROWS: usize = 10_000;
/// Most pooled rows of one Wasserstein computation (n × n distances, an
/// O(n³) exact solver per permutation).
pub const MAX_OT_ROWS: usize = 4_000;
/// Most state or action dimensions of a detector's model.
pub const MAX_DIM: usize = 10_000;

/// Refuses a pooled sample of `n` rows above `max` for statistic `name`,
/// naming the limit and the memory an n × n matrix of f64 would take.
pub(crate) fn check_pooled(name: &str, n: usize, max: usize) -> Result<()> {
    if n > max {
        let bytes = (n as f64) * (n as f64) * 8.0;
        return Err(DetectError::Input(format!(
            "{name}: {n} pooled rows exceed the limit of {max} (an {n} x {n} matrix would take {:.1} GB); subsample the input",
            bytes / 1e9
        )));
    }
    Ok(())
}

/// The largest power of two no larger than the rows' largest magnitude (0
/// when all are 0 or there are none): the scale statistics divide by.
pub(crate) fn max_abs(rows: &[&[f64]]) -> f64 {
    pow2_floor(
        rows.iter()
            .flat_map(|r| r.iter())
            .fold(0.0f64, |m, v| m.max(v.abs())),
    )
}

/// The largest power of two ≤ `x` (0, NaN and ∞ unchanged). Scaling by a
/// power of two is exact in floating point, so a statistic computed on
/// scaled rows gives the same bits as on the rows themselves wherever the
/// unscaled computation neither overflowed nor underflowed: the scaling
/// protects the extremes without moving any ordinary result (DARL's MMD
/// tests and adapter give the same numbers as before it).
pub(crate) fn pow2_floor(x: f64) -> f64 {
    if !(x > 0.0 && x.is_finite()) {
        return x;
    }
    if x >= f64::MIN_POSITIVE {
        // A normal number: keep its exponent bits, clear the mantissa.
        return f64::from_bits(x.to_bits() & 0x7FF0_0000_0000_0000);
    }
    // Subnormal: the top set bit of the mantissa is the power of two.
    let bits = x.to_bits();
    f64::from_bits(1u64 << (63 - bits.leading_zeros()))
}

/// The rows divided by `s` (unchanged when `s` is 0).
pub(crate) fn scaled(rows: &[&[f64]], s: f64) -> Vec<Vec<f64>> {
    rows.iter()
        .map(|r| {
            if s > 0.0 {
                r.iter().map(|v| v / s).collect()
            } else {
                r.to_vec()
            }
        })
        .collect()
}

#[cfg(test)]
mod limit_tests {
    use super::*;

    #[test]
    fn limit_texts_name_their_constants() {
        for l in [
            Limit::Window,
            Limit::TestWindow,
            Limit::Permutations,
            Limit::Dim,
        ] {
            assert!(l.allowed().contains(&l.max().to_string()), "{l:?}");
        }
        let e = at_most(&[("x", MAX_WINDOW + 1, Limit::Window)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("MAX_WINDOW") && e.contains("1000001"), "{e}");
        assert!(at_most(&[("x", MAX_WINDOW, Limit::Window)]).is_ok());
    }
}

#[cfg(test)]
mod pow2_tests {
    use super::pow2_floor;

    #[test]
    fn powers_of_two_below_each_value() {
        assert_eq!(pow2_floor(3.0), 2.0);
        assert_eq!(pow2_floor(0.3), 0.25);
        assert_eq!(pow2_floor(1.0), 1.0);
        assert_eq!(pow2_floor(f64::MAX), 2f64.powi(1023));
        assert_eq!(pow2_floor(3e-320), f64::from_bits(1 << 12));
        assert_eq!(pow2_floor(0.0), 0.0);
        assert!(pow2_floor(f64::NAN).is_nan());
        // Dividing by it is exact: the quotient times it gives the value back.
        for x in [0.7, 123.456, 1e300, 1e-300] {
            let s = pow2_floor(x);
            assert_eq!((x / s) * s, x);
        }
    }
}

/// Refuses a non-finite result of statistic `name`.
pub(crate) fn finite(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(DetectError::Input(format!(
            "{name}: the result ({v}) is outside the f64 range; rescale the input"
        )))
    }
}

/// Checks each `(field, value, max, allowed)` upper bound of a config.
pub(crate) fn at_most(bounds: &[(&'static str, usize, Limit)]) -> Result<()> {
    for &(field, v, limit) in bounds {
        if v > limit.max() {
            return Err(crate::error::bad(field, v, limit.allowed()));
        }
    }
    Ok(())
}

/// Which upper bound a count has (its largest value and how errors name it).
#[derive(Debug, Clone, Copy)]
pub(crate) enum Limit {
    /// [`MAX_WINDOW`].
    Window,
    /// [`MAX_TEST_WINDOW`].
    TestWindow,
    /// [`MAX_PERMUTATIONS`].
    Permutations,
    /// [`MAX_DIM`].
    Dim,
    /// A bound of the option's own, with its allowed range as text.
    Custom(usize, &'static str),
}

impl Limit {
    fn max(self) -> usize {
        match self {
            Limit::Window => MAX_WINDOW,
            Limit::TestWindow => MAX_TEST_WINDOW,
            Limit::Permutations => MAX_PERMUTATIONS,
            Limit::Dim => MAX_DIM,
            Limit::Custom(m, _) => m,
        }
    }

    /// The allowed range as errors name it (the numbers are the constants';
    /// `limit_texts_name_their_constants` checks them).
    fn allowed(self) -> &'static str {
        match self {
            Limit::Window => "an integer <= 1000000 (limits::MAX_WINDOW)",
            Limit::TestWindow => "an integer <= 5000 (limits::MAX_TEST_WINDOW)",
            Limit::Permutations => "an integer in 1..=100000 (limits::MAX_PERMUTATIONS)",
            Limit::Dim => "an integer <= 10000 (limits::MAX_DIM)",
            Limit::Custom(_, text) => text,
        }
    }
}
