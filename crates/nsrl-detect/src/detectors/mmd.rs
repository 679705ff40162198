//! DARL's episodic detector (thesis Eq. 3.10, SPEC §3): a two-sample test on
//! states, unbiased MMD² with an RBF kernel (median-heuristic bandwidth)
//! between the states of the last `window` episodes and the `window` before
//! them; p-value by permutation; alarm at p < α.
//!
//! * Each side is subsampled (seeded) to at most `max_per_side` states so
//!   the cost stays fixed.
//! * Permutations move whole episodes by default (`grouped = true`): states
//!   within an episode are not exchangeable (findings/darl-cartpole-study.md:
//!   58 % stationary rejections permuting states, 14 % permuting episodes).
//! * After an alarm the history is cleared, so the next test needs
//!   2 × `window` new episodes (nsrl's choice; SPEC's refractory period of the
//!   joint DARL decision is the runner's).
//!
//! ```
//! use nsrl_detect::detectors::mmd::EpisodicMmdConfig;
//! let mut det = EpisodicMmdConfig::default().build(0).unwrap();
//! let mut alarms = Vec::new();
//! for ep in 0..30 {
//!     // 20 states per episode on a deterministic grid; shifted by 3 from episode 20.
//!     let shift = if ep >= 20 { 3.0 } else { 0.0 };
//!     let states: Vec<Vec<f64>> = (0..20)
//!         .map(|i| vec![((ep * 20 + i) as f64 * 0.618).fract() + shift])
//!         .collect();
//!     det.update(&states).unwrap();
//!     if det.drift_detected() {
//!         alarms.push(ep);
//!     }
//! }
//! // Permuting whole episodes, 5 + 5 groups give p ≥ 2/252 only when all 5
//! // recent episodes are shifted: the first alarm is at episode 24.
//! assert_eq!(alarms, vec![24]);
//! ```

use crate::decision::Decision;
use crate::error::{bad, DetectError, Result};
use crate::limits::{at_most, Limit};
use crate::stats::mmd::{mmd_test, Bandwidth};
use crate::stats::permutation::Groups;
use crate::util::rng;
use rand::seq::index::sample;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Configuration of [`EpisodicMmd`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodicMmdConfig {
    /// Episodes per side, w ≥ 1.
    pub window: usize,
    /// States kept per side after subsampling (≥ 2).
    pub max_per_side: usize,
    /// Permutations (≥ 1).
    pub permutations: usize,
    /// Significance level α in (0, 1).
    pub alpha: f64,
    /// Permute whole episodes (true) or single states.
    pub grouped: bool,
    /// Kernel σ; `null` = median heuristic.
    pub bandwidth: Option<f64>,
}

impl Default for EpisodicMmdConfig {
    fn default() -> Self {
        Self {
            window: 5,
            max_per_side: 250,
            permutations: 200,
            alpha: 0.05,
            grouped: true,
            bandwidth: None,
        }
    }
}

impl EpisodicMmdConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[
            (
                "window",
                self.window,
                Limit::Custom(1000, "an integer in 1..=1000"),
            ),
            ("max_per_side", self.max_per_side, Limit::TestWindow),
            ("permutations", self.permutations, Limit::Permutations),
        ])?;
        if self.window < 1 {
            return Err(bad("window", self.window, "an integer >= 1"));
        }
        if self.max_per_side < 2 {
            return Err(bad("max_per_side", self.max_per_side, "an integer >= 2"));
        }
        if self.permutations < 1 {
            return Err(bad("permutations", self.permutations, "an integer >= 1"));
        }
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(bad("alpha", self.alpha, "a number in (0, 1)"));
        }
        if let Some(b) = self.bandwidth {
            if !(b > 0.0 && b.is_finite()) {
                return Err(bad(
                    "bandwidth",
                    b,
                    "a finite number > 0, or null for the median heuristic",
                ));
            }
        }
        Ok(())
    }

    /// Builds the detector; `seed` drives subsampling and permutations.
    pub fn build(&self, seed: u64) -> Result<EpisodicMmd> {
        self.check()?;
        Ok(EpisodicMmd {
            cfg: self.clone(),
            seed,
            tests: 0,
            dim: None,
            history: VecDeque::new(),
            last: Decision::NONE,
        })
    }
}

/// The DARL episodic MMD detector.
#[derive(Debug, Clone)]
pub struct EpisodicMmd {
    cfg: EpisodicMmdConfig,
    seed: u64,
    tests: u64,
    dim: Option<usize>,
    history: VecDeque<Vec<Vec<f64>>>,
    last: Decision,
}

/// Pools episodes into rows and group labels, subsampled to `max` rows.
fn pool(
    eps: &[&Vec<Vec<f64>>],
    max: usize,
    r: &mut rand_chacha::ChaCha8Rng,
) -> (Vec<Vec<f64>>, Vec<i64>) {
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    for (g, e) in eps.iter().enumerate() {
        for s in e.iter() {
            rows.push(s.clone());
            labels.push(g as i64);
        }
    }
    if rows.len() > max {
        let mut idx = sample(r, rows.len(), max).into_vec();
        idx.sort_unstable();
        let rows2 = idx.iter().map(|&i| rows[i].clone()).collect();
        let labels2 = idx.iter().map(|&i| labels[i]).collect();
        return (rows2, labels2);
    }
    (rows, labels)
}

impl EpisodicMmd {
    /// Feeds one episode's states (rows of equal width); tests once 2w
    /// episodes are held. Score = MMD²_u, p-value from permutations.
    pub fn update(&mut self, states: &[Vec<f64>]) -> Result<Decision> {
        if states.is_empty() {
            return Err(DetectError::Input("mmd: an episode with no states".into()));
        }
        let d = *self.dim.get_or_insert(states[0].len());
        crate::util::check_rows("mmd", states, d)?;
        if self.last.changed {
            self.history.clear();
        }
        self.history.push_back(states.to_vec());
        let w = self.cfg.window;
        if self.history.len() > 2 * w {
            self.history.pop_front();
        }
        let mut dec = Decision::NONE;
        if self.history.len() == 2 * w {
            let seed = crate::util::next_test_seed(self.seed, &mut self.tests);
            let mut r = rng(seed);
            let old: Vec<&Vec<Vec<f64>>> = self.history.iter().take(w).collect();
            let new: Vec<&Vec<Vec<f64>>> = self.history.iter().skip(w).collect();
            let (xa, ga) = pool(&old, self.cfg.max_per_side, &mut r);
            let (xb, gb) = pool(&new, self.cfg.max_per_side, &mut r);
            let groups = self.cfg.grouped.then_some(Groups { a: &ga, b: &gb });
            let bw = self
                .cfg
                .bandwidth
                .map_or(Bandwidth::Median, Bandwidth::Fixed);
            if xa.len() >= 2 && xb.len() >= 2 {
                let res = mmd_test(&xa, &xb, bw, self.cfg.permutations, seed ^ 1, groups)?;
                dec = Decision::from_test(&res.test, self.cfg.alpha);
            }
        }
        self.last = dec;
        Ok(dec)
    }

    /// Forgets everything seen.
    pub fn reset(&mut self) {
        self.history.clear();
        self.dim = None;
        self.tests = 0;
        self.last = Decision::NONE;
    }
}

decision_accessors!(EpisodicMmd);

per_episode_detector!(EpisodicMmd, "mmd");
