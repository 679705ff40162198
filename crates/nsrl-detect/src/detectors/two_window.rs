//! A helper shared by the windowed vector-stream tests (`wmmd`, `perm-kl`):
//! the last 2w rows, split into a reference half (older) and a recent half,
//! offered for a test every `stride` rows.

use crate::error::{DetectError, Result};
use std::collections::VecDeque;

/// The reference (older) and recent halves of the window.
pub(crate) type Halves = (Vec<Vec<f64>>, Vec<Vec<f64>>);

#[derive(Debug, Clone)]
pub(crate) struct TwoWindow {
    w: usize,
    stride: usize,
    buf: VecDeque<Vec<f64>>,
    since: usize,
    dim: Option<usize>,
}

impl TwoWindow {
    pub(crate) fn new(w: usize, stride: usize) -> Self {
        Self {
            w,
            stride,
            buf: VecDeque::new(),
            since: 0,
            dim: None,
        }
    }

    /// Adds a row; returns (reference, recent) when a test is due.
    pub(crate) fn push(&mut self, id: &str, x: &[f64]) -> Result<Option<Halves>> {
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
            return Ok(Some((a, b)));
        }
        Ok(None)
    }

    pub(crate) fn clear(&mut self) {
        self.buf.clear();
        self.since = 0;
    }

    pub(crate) fn reset(&mut self) {
        self.clear();
        self.dim = None;
    }
}
