//! # nsrl-detect
//!
//! Change-point statistics and streaming change detectors, usable alone on any
//! data stream (no deep-learning dependency), in the style of river's `drift`
//! module: `update`, then `drift_detected()`.
#![warn(missing_docs)]
