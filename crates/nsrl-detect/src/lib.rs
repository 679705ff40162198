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
//!
//! Behind `dyn`, by command-line id, fed rows (as `nsrl detect` does):
//!
//! ```
//! use nsrl_detect::{build_detector, registry::parse_options, run_rows};
//! let opts = parse_options(&["state_dim=1".to_string()]).unwrap();
//! let mut det = build_detector("dynamics-residual", &opts, 0).unwrap();
//! // Rows `episode, s, a, s'`: s' = 0.5 s + a, then s' = 0.5 s − a from episode 8.
//! let mut rows = Vec::new();
//! for ep in 0..12 {
//!     let mut s = 0.1;
//!     for t in 0..80 {
//!         let a = if (t * 7 + ep) % 3 == 0 { 1.0 } else { -1.0 };
//!         let s2 = 0.5 * s + if ep < 8 { a } else { -a } + 0.001 * ((t % 5) as f64 - 2.0);
//!         rows.push(vec![ep as f64, s, a, s2]);
//!         s = s2;
//!     }
//! }
//! let alarms = run_rows(det.as_mut(), &rows).unwrap();
//! assert_eq!(alarms.iter().map(|a| a.episode).collect::<Vec<_>>(), vec![Some(8)]);
//! ```
//!
//! Defaults are chosen for a standardised stream. The faithful thesis rules
//! that test a p-value at every update (`mmd`, `behaviour-w1`,
//! `surprise-welch` at α = 0.05, and `policy-distance`'s 3σ band) raise false
//! alarms on stationary streams at about their nominal rate; the tests in
//! `tests/streams.rs` pin those numbers.
#![warn(missing_docs)]

pub mod decision;
pub mod detectors;
pub mod error;
pub mod limits;
pub mod registry;
pub mod stats;
mod util;

pub use decision::{run_rows, Alarm, Decision, Detector, Structure};
pub use error::DetectError;
pub use registry::{build_detector, list_detectors, DetectorInfo};
