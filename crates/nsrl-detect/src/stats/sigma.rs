//! The ±kσ sliding-window outlier test (DARL's policy detector, Eq. 3.9):
//! keep the last S values in a FIFO window; a new value is an outlier when
//! it lies outside (μ − kσ, μ + kσ), μ and σ the mean and population
//! standard deviation of the S previous values (the new one excluded). No
//! decision until the window is full; the new value then enters the window.
//!
//! ```
//! use nsrl_detect::stats::sigma::SigmaWindow;
//! let mut w = SigmaWindow::new(4, 3.0);
//! for x in [1.0, 2.0, 1.0, 2.0] {
//!     assert_eq!(w.push(x), None); // filling
//! }
//! // μ = 1.5, σ = 0.5: 3.0 is exactly 3σ away, not outside; 3.1 is.
//! assert_eq!(w.push(3.0).map(|o| o.outside), Some(false));
//! ```

use std::collections::VecDeque;

/// The verdict on one new value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outlier {
    /// Whether the value lies outside (μ − kσ, μ + kσ).
    pub outside: bool,
    /// (x − μ) / σ (±∞ when σ = 0 and x ≠ μ, 0 when x = μ).
    pub z: f64,
}

/// A FIFO window of the last `size` values.
#[derive(Debug, Clone)]
pub struct SigmaWindow {
    size: usize,
    k: f64,
    values: VecDeque<f64>,
}

impl SigmaWindow {
    /// A window of `size` ≥ 2 values and a `k`σ band.
    pub fn new(size: usize, k: f64) -> Self {
        Self {
            size,
            k,
            values: VecDeque::with_capacity(size + 1),
        }
    }

    /// Tests `x` against the window (once full), then adds it.
    pub fn push(&mut self, x: f64) -> Option<Outlier> {
        let out = if self.values.len() == self.size {
            let n = self.size as f64;
            let mu = self.values.iter().sum::<f64>() / n;
            let var = self.values.iter().map(|v| (v - mu) * (v - mu)).sum::<f64>() / n;
            let sd = var.sqrt();
            let dev = x - mu;
            let z = if sd > 0.0 {
                dev / sd
            } else if dev == 0.0 {
                0.0
            } else {
                dev.signum() * f64::INFINITY
            };
            Some(Outlier {
                outside: dev.abs() > self.k * sd,
                z,
            })
        } else {
            None
        };
        self.values.push_back(x);
        if self.values.len() > self.size {
            self.values.pop_front();
        }
        out
    }

    /// Empties the window.
    pub fn clear(&mut self) {
        self.values.clear();
    }

    /// Number of values held.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether the window is empty.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}
