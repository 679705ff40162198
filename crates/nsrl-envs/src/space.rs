//! Observation and action spaces (`Discrete`, `Box`, `MultiDiscrete`) with
//! Gymnasium's meaning, seeded sampling and membership tests, and the
//! [`Action`]s that are their elements.
//!
//! This module is the bottom of the crate: it depends on no other module
//! (the [`env`](crate::env) module re-exports [`Action`]).

use rand::Rng;
use serde::{Deserialize, Serialize};

/// An action: an integer for `Discrete`, floats for `Box`, integers for
/// `MultiDiscrete`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Action {
    /// An element of a `Discrete` space.
    Discrete(i64),
    /// An element of a `Box` space (flat).
    Continuous(Vec<f32>),
    /// An element of a `MultiDiscrete` space.
    MultiDiscrete(Vec<u64>),
}

/// A space, as in `gymnasium.spaces`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Space {
    /// `{start, start + 1, …, start + n − 1}` (Gymnasium's `Discrete(n, start)`).
    Discrete {
        /// Number of elements.
        n: u64,
        /// Smallest element.
        start: i64,
    },
    /// A box of `f32` values with per-element bounds (Gymnasium's `Box`);
    /// bounds may be infinite.
    Box {
        /// Lower bound per element (flat, row-major).
        low: Vec<f32>,
        /// Upper bound per element (flat, row-major).
        high: Vec<f32>,
        /// Shape; the product of its entries equals `low.len()`.
        shape: Vec<usize>,
    },
    /// Several discrete spaces, element `i` in `{0, …, nvec[i] − 1}`.
    MultiDiscrete {
        /// Number of values per element.
        nvec: Vec<u64>,
    },
}

impl Space {
    /// A `Discrete(n)` space starting at 0.
    pub fn discrete(n: u64) -> Self {
        Space::Discrete { n, start: 0 }
    }

    /// A one-dimensional box with the given per-element bounds.
    pub fn box1(low: Vec<f32>, high: Vec<f32>) -> Self {
        assert_eq!(low.len(), high.len(), "box bounds must have equal length");
        let shape = vec![low.len()];
        Space::Box { low, high, shape }
    }

    /// A box with one bound for every element and the given shape.
    pub fn box_uniform(low: f32, high: f32, shape: Vec<usize>) -> Self {
        let n = shape.iter().product();
        Space::Box {
            low: vec![low; n],
            high: vec![high; n],
            shape,
        }
    }

    /// Number of `f32` values an element of this space occupies when flattened
    /// (a `Discrete` element occupies one value).
    pub fn flat_dim(&self) -> usize {
        match self {
            Space::Discrete { .. } => 1,
            Space::Box { low, .. } => low.len(),
            Space::MultiDiscrete { nvec } => nvec.len(),
        }
    }

    /// The shape of an element (`[]` for `Discrete`).
    pub fn shape(&self) -> Vec<usize> {
        match self {
            Space::Discrete { .. } => vec![],
            Space::Box { shape, .. } => shape.clone(),
            Space::MultiDiscrete { nvec } => vec![nvec.len()],
        }
    }

    /// Whether a flat observation lies in this space (finite where the bounds
    /// are finite, within bounds, of the right length; integral for the
    /// discrete kinds).
    pub fn contains_obs(&self, x: &[f32]) -> bool {
        match self {
            Space::Discrete { n, start } => {
                x.len() == 1
                    && x[0].fract() == 0.0
                    && (x[0] as i64) >= *start
                    && ((x[0] as i64 - start) as u64) < *n
            }
            Space::Box { low, high, .. } => {
                x.len() == low.len()
                    && x.iter()
                        .zip(low.iter().zip(high))
                        .all(|(v, (l, h))| !v.is_nan() && v >= l && v <= h)
            }
            Space::MultiDiscrete { nvec } => {
                x.len() == nvec.len()
                    && x.iter()
                        .zip(nvec)
                        .all(|(v, n)| v.fract() == 0.0 && *v >= 0.0 && (*v as u64) < *n)
            }
        }
    }

    /// Whether an action lies in this space.
    pub fn contains(&self, a: &Action) -> bool {
        match (self, a) {
            (Space::Discrete { n, start }, Action::Discrete(i)) => {
                *i >= *start && ((*i - start) as u64) < *n
            }
            (Space::Box { low, high, .. }, Action::Continuous(v)) => {
                v.len() == low.len()
                    && v.iter()
                        .zip(low.iter().zip(high))
                        .all(|(x, (l, h))| !x.is_nan() && x >= l && x <= h)
            }
            (Space::MultiDiscrete { nvec }, Action::MultiDiscrete(v)) => {
                v.len() == nvec.len() && v.iter().zip(nvec).all(|(x, n)| *x < *n)
            }
            _ => false,
        }
    }

    /// Draws a uniform element of the space as an action (for unbounded box
    /// elements, a standard normal draw, as Gymnasium does; half-bounded ones
    /// use a shifted exponential).
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Action {
        match self {
            Space::Discrete { n, start } => {
                Action::Discrete(start + rng.random_range(0..*n) as i64)
            }
            Space::Box { low, high, .. } => Action::Continuous(
                low.iter()
                    .zip(high)
                    .map(|(&l, &h)| sample_interval(rng, l, h))
                    .collect(),
            ),
            Space::MultiDiscrete { nvec } => {
                Action::MultiDiscrete(nvec.iter().map(|n| rng.random_range(0..*n)).collect())
            }
        }
    }

    /// A short human-readable description, e.g. `Discrete(2)` or
    /// `Box([-2.0..2.0], shape [1])`.
    pub fn describe(&self) -> String {
        match self {
            Space::Discrete { n, start } if *start == 0 => format!("Discrete({n})"),
            Space::Discrete { n, start } => format!("Discrete({n}, start={start})"),
            Space::Box { low, high, shape } => {
                let lo = low.iter().cloned().fold(f32::INFINITY, f32::min);
                let hi = high.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
                format!("Box({lo}..{hi}, shape {shape:?})")
            }
            Space::MultiDiscrete { nvec } => format!("MultiDiscrete({nvec:?})"),
        }
    }
}

fn sample_interval<R: Rng + ?Sized>(rng: &mut R, l: f32, h: f32) -> f32 {
    use rand_distr::{Distribution, Exp, StandardNormal};
    match (l.is_finite(), h.is_finite()) {
        (true, true) => l + (h - l) * rng.random::<f32>(),
        (false, false) => StandardNormal.sample(rng),
        (true, false) => l + Exp::new(1.0f32).expect("rate 1 is valid").sample(rng),
        (false, true) => h - Exp::new(1.0f32).expect("rate 1 is valid").sample(rng),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn samples_lie_in_their_space() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let spaces = [
            Space::discrete(3),
            Space::Discrete { n: 2, start: -1 },
            Space::box1(vec![-1.0, f32::NEG_INFINITY], vec![1.0, f32::INFINITY]),
            Space::MultiDiscrete { nvec: vec![2, 5] },
        ];
        for s in &spaces {
            for _ in 0..100 {
                assert!(s.contains(&s.sample(&mut rng)), "{s:?}");
            }
        }
        assert!(!Space::discrete(3).contains(&Action::Discrete(3)));
        assert!(!Space::discrete(3).contains(&Action::Continuous(vec![0.0])));
    }
}
