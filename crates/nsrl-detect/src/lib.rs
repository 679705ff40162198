//! # nsrl-detect
//!
//! Change-point statistics and streaming change detectors, usable alone on any
//! data stream (no deep-learning dependency), in the style of river's `drift`
//! module: `update`, then `drift_detected()`.
//!
//! * [`stats`]: two-sample statistics and tests, each verified against a named
//!   reference (MMD², Wasserstein-1/2 by exact optimal transport, Welch's
//!   t-test, k-NN KL divergence, the Dirichlet likelihood-ratio statistic,
//!   weighted MMD, BOCPD, the ±3σ window), and permutation p-values with
//!   optional block (group) permutation.
//! * [`detectors`]: one file per detector, each with a serde config
//!   (`deny_unknown_fields`, `check()`, `build(seed)`), a typed `update` and
//!   the uniform row-based [`Detector`] interface.
//! * [`registry`]: detectors by command-line id (`cusum`, `mmd`,
//!   `dynamics-residual`, ...), their options and defaults, `--set k=v`
//!   parsing.
//!
//! ```
//! use nsrl_detect::detectors::page_hinkley::PageHinkleyConfig;
//! // A stream that is 0 for 100 steps, then 3.
//! let mut ph = PageHinkleyConfig::default().build(0).unwrap();
//! let mut alarms = Vec::new();
//! for t in 0..200 {
//!     let x = if t < 100 { 0.0 } else { 3.0 };
//!     ph.update(x);
//!     if ph.drift_detected() {
//!         alarms.push(t);
//!     }
//! }
//! assert_eq!(alarms, vec![104]); // 5 steps of deviation ≈ 3 − δ reach λ = 10
//! ```
#![warn(missing_docs)]

pub mod decision;
pub mod detectors;
pub mod error;
pub mod registry;
pub mod stats;
mod util;

pub use decision::{run_rows, Alarm, Decision, Detector, Structure};
pub use error::DetectError;
pub use registry::{build_detector, list_detectors, DetectorInfo};
