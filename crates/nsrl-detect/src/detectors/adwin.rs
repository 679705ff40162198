//! ADWIN (Bifet & Gavaldà 2007) with river's semantics (`river.drift.ADWIN`;
//! a port of river 0.21's Cython `adwin_c.pyx`): an exponential histogram of buckets (at most `max_buckets`
//! per size 2^i), a cut check every `clock` updates once the window is longer
//! than `grace_period`, the Hoeffding/Bernstein bound
//! ε = √(2 m⁻¹ σ²_W δ′) + ⅔ δ′ m⁻¹ with δ′ = ln(2 ln|W| / δ) and
//! m⁻¹ = 1/(n₀ − ℓ + 1) + 1/(n₁ − ℓ + 1) (ℓ = `min_window_length`); on a
//! cut the oldest buckets are dropped; after a drift the detector starts
//! afresh at the next update (as river does). Alarm indices agree with
//! river 0.21 on committed streams (`tests/data/river_streams.json`);
//! river 0.27 rewrote ADWIN in Rust and cuts earlier on some of them (see
//! `tests/river.rs`).
//!
//! ```
//! use nsrl_detect::detectors::adwin::AdwinConfig;
//! let mut ad = AdwinConfig::default().build(0).unwrap();
//! let mut alarms = Vec::new();
//! for t in 0..400 {
//!     ad.update(if t < 200 { 0.0 } else { 1.0 });
//!     if ad.drift_detected() {
//!         alarms.push(t);
//!     }
//! }
//! assert_eq!(alarms, vec![223]);
//! ```

use crate::decision::Decision;
use crate::error::{bad, Result};
use crate::limits::{at_most, Limit};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Configuration of [`Adwin`] (river's parameters and defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdwinConfig {
    /// Confidence δ in (0, 1).
    pub delta: f64,
    /// How often (in updates) cuts are checked, ≥ 1.
    pub clock: usize,
    /// Buckets of one size kept before merging, ≥ 1.
    pub max_buckets: usize,
    /// Minimum length of each sub-window, ≥ 1.
    pub min_window_length: usize,
    /// Window length before any check.
    pub grace_period: usize,
}

impl Default for AdwinConfig {
    fn default() -> Self {
        Self {
            delta: 0.002,
            clock: 32,
            max_buckets: 5,
            min_window_length: 5,
            grace_period: 10,
        }
    }
}

impl AdwinConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[
            ("clock", self.clock, Limit::Window),
            ("max_buckets", self.max_buckets, Limit::Window),
            ("min_window_length", self.min_window_length, Limit::Window),
            ("grace_period", self.grace_period, Limit::Window),
        ])?;
        if !(self.delta > 0.0 && self.delta < 1.0) {
            return Err(bad("delta", self.delta, "a number in (0, 1)"));
        }
        if self.clock < 1 {
            return Err(bad("clock", self.clock, "an integer >= 1"));
        }
        if self.max_buckets < 1 {
            return Err(bad("max_buckets", self.max_buckets, "an integer >= 1"));
        }
        if self.min_window_length < 1 {
            return Err(bad(
                "min_window_length",
                self.min_window_length,
                "an integer >= 1",
            ));
        }
        Ok(())
    }

    /// Builds the detector (no randomness; the seed is unused).
    pub fn build(&self, _seed: u64) -> Result<Adwin> {
        self.check()?;
        let mut a = Adwin {
            cfg: self.clone(),
            rows: VecDeque::new(),
            total: 0.0,
            variance: 0.0,
            width: 0.0,
            tick: 0,
            last: Decision::NONE,
        };
        a.reset();
        Ok(a)
    }
}

/// One row of the histogram: up to `max_buckets + 1` buckets of size 2^i,
/// newest last... stored oldest first as in river (index 0 oldest).
#[derive(Debug, Clone, Default)]
struct Row {
    total: Vec<f64>,
    variance: Vec<f64>,
}

/// The ADWIN detector.
#[derive(Debug, Clone)]
pub struct Adwin {
    cfg: AdwinConfig,
    /// rows[i] holds buckets of size 2^i.
    rows: VecDeque<Row>,
    total: f64,
    variance: f64,
    width: f64,
    tick: u64,
    last: Decision,
}

impl Adwin {
    /// Feeds one value; the score is the current window length.
    pub fn update(&mut self, x: f64) -> Decision {
        if self.last.changed {
            self.reset();
        }
        self.insert(x);
        let changed = self.detect_change();
        self.last = Decision {
            changed,
            p_value: None,
            score: Some(self.width),
            extent: None,
        };
        self.last
    }

    fn insert(&mut self, x: f64) {
        let r = &mut self.rows[0];
        r.total.push(x);
        r.variance.push(0.0);
        self.width += 1.0;
        if self.width > 1.0 {
            let w1 = self.width - 1.0;
            let d = x - self.total / w1;
            self.variance += w1 * d * d / self.width;
        }
        self.total += x;
        self.compress();
    }

    fn compress(&mut self) {
        let maxb = self.cfg.max_buckets;
        let mut idx = 0;
        while idx < self.rows.len() {
            if self.rows[idx].total.len() == maxb + 1 {
                if idx + 1 == self.rows.len() {
                    self.rows.push_back(Row::default());
                }
                let n1 = 2f64.powi(idx as i32);
                let (t0, t1) = (self.rows[idx].total[0], self.rows[idx].total[1]);
                let (v0, v1) = (self.rows[idx].variance[0], self.rows[idx].variance[1]);
                let (mu1, mu2) = (t0 / n1, t1 / n1);
                let temp = n1 * n1 * (mu1 - mu2) * (mu1 - mu2) / (n1 + n1);
                let row = &mut self.rows[idx];
                row.total.drain(0..2);
                row.variance.drain(0..2);
                let next = &mut self.rows[idx + 1];
                next.total.push(t0 + t1);
                next.variance.push(v0 + v1 + temp);
                if next.total.len() <= maxb {
                    break;
                }
            } else {
                break;
            }
            idx += 1;
        }
    }

    fn delete_element(&mut self) -> f64 {
        let last = self.rows.len() - 1;
        let n = 2f64.powi(last as i32);
        let u = self.rows[last].total[0];
        let v = self.rows[last].variance[0];
        let mu = u / n;
        self.width -= n;
        self.total -= u;
        let mu_w = self.total / self.width;
        self.variance -= v + n * self.width * (mu - mu_w) * (mu - mu_w) / (n + self.width);
        self.rows[last].total.remove(0);
        self.rows[last].variance.remove(0);
        if self.rows[last].total.is_empty() {
            self.rows.pop_back();
        }
        n
    }

    fn evaluate_cut(&self, n0: f64, n1: f64, delta_mean: f64) -> bool {
        let l = self.cfg.min_window_length as f64;
        let delta_prime = (2.0 * self.width.ln() / self.cfg.delta).ln();
        let m_recip = 1.0 / (n0 - l + 1.0) + 1.0 / (n1 - l + 1.0);
        let eps = (2.0 * m_recip * (self.variance / self.width) * delta_prime).sqrt()
            + 2.0 / 3.0 * delta_prime * m_recip;
        delta_mean.abs() > eps
    }

    fn detect_change(&mut self) -> bool {
        let mut change = false;
        self.tick += 1;
        let l = self.cfg.min_window_length as f64;
        if self.tick.is_multiple_of(self.cfg.clock as u64)
            && self.width > self.cfg.grace_period as f64
        {
            let mut reduce = true;
            while reduce {
                reduce = false;
                let mut exit = false;
                let (mut n0, mut n1) = (0.0, self.width);
                let (mut u0, mut u1) = (0.0, self.total);
                // Oldest sizes first (largest index), oldest bucket first.
                let mut idx = self.rows.len();
                while idx > 0 && !exit {
                    idx -= 1;
                    let size = 2f64.powi(idx as i32);
                    let count = self.rows[idx].total.len();
                    for k in 0..count.saturating_sub(1) {
                        let u2 = self.rows[idx].total[k];
                        n0 += size;
                        n1 -= size;
                        u0 += u2;
                        u1 -= u2;
                        if idx == 0 && k == count - 1 {
                            exit = true;
                            break;
                        }
                        let delta_mean = u0 / n0 - u1 / n1;
                        if n1 >= l && n0 >= l && self.evaluate_cut(n0, n1, delta_mean) {
                            reduce = true;
                            change = true;
                            if self.width > 0.0 {
                                self.delete_element();
                                exit = true;
                                break;
                            }
                        }
                    }
                }
            }
        }
        change
    }

    /// The current window length.
    pub fn width(&self) -> f64 {
        self.width
    }

    /// Forgets everything seen.
    pub fn reset(&mut self) {
        self.rows = VecDeque::from(vec![Row::default()]);
        self.total = 0.0;
        self.variance = 0.0;
        self.width = 0.0;
        self.tick = 0;
        self.last = Decision::NONE;
    }
}

decision_accessors!(Adwin);

per_row_detector!(Adwin, "adwin", scalar);
