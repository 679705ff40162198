//! A helper shared by the windowed vector-stream tests (`wmmd`, `perm-kl`):
//! the last 2w rows, split into a reference half (older) and a recent half,
//! offered for a test every `stride` rows with that test's seed.

use crate::error::{bad, DetectError, Result};
use std::collections::VecDeque;

/// The reference (older) and recent halves of the window, and the seed of
/// the test on them.
pub(crate) type Halves = (Vec<Vec<f64>>, Vec<Vec<f64>>, u64);

/// Checks the options every windowed test shares: rows between tests (≥ 1),
/// permutations (≥ 1) and the level α in (0, 1).
pub(crate) fn check_test_options(stride: usize, permutations: usize, alpha: f64) -> Result<()> {
    if stride < 1 {
        return Err(bad("stride", stride, "an integer >= 1"));
    }
    if permutations < 1 {
        return Err(bad("permutations", permutations, "an integer >= 1"));
    }
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(bad("alpha", alpha, "a number in (0, 1)"));
    }
    Ok(())
}

#[derive(Debug, Clone)]
pub(crate) struct TwoWindow {
    w: usize,
    stride: usize,
    buf: VecDeque<Vec<f64>>,
    since: usize,
    dim: Option<usize>,
    seed: u64,
    tests: u64,
}

impl TwoWindow {
    /// A window of 2 × `w` rows tested every `stride` rows; the tests' seeds
    /// derive from `seed` ([`crate::util::next_test_seed`]).
    pub(crate) fn new(w: usize, stride: usize, seed: u64) -> Self {
        Self {
            w,
            stride,
            buf: VecDeque::new(),
            since: 0,
            dim: None,
            seed,
            tests: 0,
        }
    }

    /// Adds a row, after emptying the window when `restart` (the last test
    /// declared a change); returns (reference, recent, seed) when a test is
    /// due.
    pub(crate) fn push(&mut self, id: &str, x: &[f64], restart: bool) -> Result<Option<Halves>> {
        if restart {
            self.clear();
        }
        let d = *self.dim.get_or_insert(x.len());
        if x.len() != d || d == 0 || x.iter().any(|v| !v.is_finite()) {
            return Err(DetectError::Input(format!(
                "{id}: a point of {} finite values was expected, got {:?}",
                d, x
            )));
        }
        self.buf.push_back(x.to_vec());
        if self.buf.len() > 2 * self.w {
            self.buf.pop_front();
        }
        self.since += 1;
        if self.buf.len() == 2 * self.w && self.since >= self.stride {
            self.since = 0;
            let a: Vec<Vec<f64>> = self.buf.iter().take(self.w).cloned().collect();
            let b: Vec<Vec<f64>> = self.buf.iter().skip(self.w).cloned().collect();
            let seed = crate::util::next_test_seed(self.seed, &mut self.tests);
            return Ok(Some((a, b, seed)));
        }
        Ok(None)
    }

    fn clear(&mut self) {
        self.buf.clear();
        self.since = 0;
    }

    /// Forgets everything seen; the tests' seeds start again.
    pub(crate) fn reset(&mut self) {
        self.clear();
        self.dim = None;
        self.tests = 0;
    }
}
