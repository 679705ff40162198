//! BADA's behaviour detector (thesis Alg. 2, Eq. 4.7; SPEC §3): the
//! statistic T = W₁ between the trajectory embeddings of the previous and the
//! current update (exact optimal transport, Euclidean cost), a p-value from
//! `permutations` random relabellings of the trajectories (each embedding is
//! one trajectory, so this permutes whole episodes), an alarm at p ≤ α, and
//! extent δ = W₁(P_{c−1}, P_c) (reported at every update; the adapter uses
//! it after a change).
//!
//! `rule = magnitude` is nsrl's variant from findings/bada-fda-cartpole-study.md
//! (the p-value floors at 1/(E + 1) for ordinary policy drift as for a 20×
//! jump, while T itself jumps 16–52× at changes): alarm when T exceeds
//! `factor` × the median of the previous `history` statistics (no alarm
//! until `history` are held), then no alarm for `refractory` updates and the
//! history restarts. There it reached F1 0.73–0.77 on the seeds it was tuned
//! on and 0.29–0.49 on held-out seeds (the dynamics-residual detector is the
//! one that held up).
//!
//! [`trajectory_features`] and [`RandomEmbedding`] give SPEC's Φ: a fixed,
//! seeded MLP over per-trajectory features (mean state, action histogram,
//! return, length). findings/bada-fda-cartpole-study.md found the raw
//! features do as well.
//!
//! ```
//! use nsrl_detect::detectors::behaviour_w1::BehaviourW1Config;
//! let mut det = BehaviourW1Config::default().build(0).unwrap();
//! let mut alarms = Vec::new();
//! for update in 0..6 {
//!     let shift = if update >= 4 { 2.0 } else { 0.0 };
//!     // 16 trajectory embeddings of dimension 2 per update.
//!     let z: Vec<Vec<f64>> = (0..16)
//!         .map(|i| {
//!             let u = ((update * 16 + i) as f64 * 0.618).fract();
//!             vec![u + shift, 1.0 - u]
//!         })
//!         .collect();
//!     det.update(&z).unwrap();
//!     if det.drift_detected() {
//!         alarms.push(update);
//!     }
//! }
//! assert_eq!(alarms, vec![4]);
//! ```
//!
//! The magnitude rule on the same kind of stream, with a short history:
//!
//! ```
//! use nsrl_detect::detectors::behaviour_w1::{BehaviourW1Config, W1Rule};
//! let cfg = BehaviourW1Config { rule: W1Rule::Magnitude, history: 5, refractory: 3, ..Default::default() };
//! let mut det = cfg.build(0).unwrap();
//! let mut alarms = Vec::new();
//! for update in 0..15 {
//!     let shift = if update >= 10 { 2.0 } else { 0.0 };
//!     let z: Vec<Vec<f64>> = (0..16)
//!         .map(|i| vec![((update * 16 + i) as f64 * 0.618).fract() + shift])
//!         .collect();
//!     det.update(&z).unwrap();
//!     if det.drift_detected() {
//!         alarms.push(update);
//!     }
//! }
//! // W1 jumps from ~0.03 to 2 at update 10; the refractory period keeps the
//! // following updates (back to small W1 within the new level) quiet.
//! assert_eq!(alarms, vec![10]);
//! ```

use crate::decision::Decision;
use crate::error::{bad, DetectError, Result};
use crate::limits::{at_most, Limit};
use crate::stats::ot::wasserstein_test;
use crate::util::rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Per-trajectory features: the mean state, the action histogram over
/// `n_actions` discrete actions (fractions), the return and the length.
pub fn trajectory_features(
    states: &[Vec<f64>],
    actions: &[usize],
    n_actions: usize,
    ret: f64,
) -> Vec<f64> {
    let d = states.first().map_or(0, |s| s.len());
    let mut f = vec![0.0; d];
    for s in states {
        for (a, b) in f.iter_mut().zip(s) {
            *a += b / states.len() as f64;
        }
    }
    let mut h = vec![0.0; n_actions];
    for &a in actions {
        if a < n_actions {
            h[a] += 1.0 / actions.len() as f64;
        }
    }
    f.extend(h);
    f.push(ret);
    f.push(states.len() as f64);
    f
}

/// A fixed random MLP `input → hidden (tanh) → output`, weights N(0, 1/fan_in)
/// drawn from a seed.
#[derive(Debug, Clone)]
pub struct RandomEmbedding {
    w1: Vec<Vec<f64>>,
    w2: Vec<Vec<f64>>,
}

impl RandomEmbedding {
    /// A seeded embedding.
    pub fn new(input: usize, hidden: usize, output: usize, seed: u64) -> Self {
        let mut r = rng(seed);
        let mut layer = |i: usize, o: usize| -> Vec<Vec<f64>> {
            (0..o)
                .map(|_| {
                    (0..=i)
                        .map(|k| {
                            if k == i {
                                0.0
                            } else {
                                let z: f64 = StandardNormal.sample(&mut r);
                                z / (i as f64).sqrt()
                            }
                        })
                        .collect()
                })
                .collect()
        };
        let w1 = layer(input, hidden);
        let w2 = layer(hidden, output);
        Self { w1, w2 }
    }

    /// Embeds one feature vector.
    pub fn embed(&self, x: &[f64]) -> Vec<f64> {
        let apply = |w: &Vec<Vec<f64>>, x: &[f64], tanh: bool| -> Vec<f64> {
            w.iter()
                .map(|row| {
                    let n = row.len() - 1;
                    let v: f64 = row[..n].iter().zip(x).map(|(a, b)| a * b).sum::<f64>() + row[n];
                    if tanh {
                        v.tanh()
                    } else {
                        v
                    }
                })
                .collect()
        };
        let h = apply(&self.w1, x, true);
        apply(&self.w2, &h, false)
    }
}

/// The decision rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum W1Rule {
    /// Thesis Alg. 2: permutation p-value ≤ α.
    PValue,
    /// T > factor × median of the previous `history` values.
    Magnitude,
}

/// Configuration of [`BehaviourW1`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BehaviourW1Config {
    /// Permutations E (≥ 1).
    pub permutations: usize,
    /// Significance level α in (0, 1); alarm at p ≤ α.
    pub alpha: f64,
    /// `p-value` (thesis) or `magnitude`.
    pub rule: W1Rule,
    /// `magnitude`: the multiple of the median that alarms (> 1).
    pub factor: f64,
    /// `magnitude`: previous statistics the median is taken over (≥ 1).
    pub history: usize,
    /// `magnitude`: updates without alarms after an alarm.
    pub refractory: usize,
}

impl Default for BehaviourW1Config {
    fn default() -> Self {
        Self {
            permutations: 200,
            alpha: 0.05,
            rule: W1Rule::PValue,
            factor: 3.0,
            history: 100,
            refractory: 100,
        }
    }
}

impl BehaviourW1Config {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[
            ("permutations", self.permutations, Limit::Permutations),
            ("history", self.history, Limit::Window),
            ("refractory", self.refractory, Limit::Window),
        ])?;
        if self.permutations < 1 {
            return Err(bad("permutations", self.permutations, "an integer >= 1"));
        }
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(bad("alpha", self.alpha, "a number in (0, 1)"));
        }
        if !(self.factor > 1.0 && self.factor.is_finite()) {
            return Err(bad("factor", self.factor, "a finite number > 1"));
        }
        if self.history < 1 {
            return Err(bad("history", self.history, "an integer >= 1"));
        }
        Ok(())
    }

    /// Builds the detector; `seed` drives the permutations.
    pub fn build(&self, seed: u64) -> Result<BehaviourW1> {
        self.check()?;
        Ok(BehaviourW1 {
            cfg: self.clone(),
            seed,
            tests: 0,
            prev: None,
            past: std::collections::VecDeque::new(),
            quiet: 0,
            last: Decision::NONE,
        })
    }
}

/// The BADA behaviour detector.
#[derive(Debug, Clone)]
pub struct BehaviourW1 {
    cfg: BehaviourW1Config,
    seed: u64,
    tests: u64,
    prev: Option<Vec<Vec<f64>>>,
    past: std::collections::VecDeque<f64>,
    quiet: usize,
    last: Decision,
}

impl BehaviourW1 {
    /// Feeds one update's trajectory embeddings (≥ 1 rows of equal width);
    /// tests against the previous update's.
    pub fn update(&mut self, embeddings: &[Vec<f64>]) -> Result<Decision> {
        if embeddings.is_empty() {
            return Err(DetectError::Input(
                "behaviour-w1: an update with no embeddings".into(),
            ));
        }
        if let Some(p) = &self.prev {
            if p[0].len() != embeddings[0].len() {
                return Err(DetectError::Input(format!(
                    "behaviour-w1: embeddings of width {} after width {}",
                    embeddings[0].len(),
                    p[0].len()
                )));
            }
        }
        let mut dec = Decision::NONE;
        if let Some(prev) = &self.prev {
            let seed = crate::util::next_test_seed(self.seed, &mut self.tests);
            match self.cfg.rule {
                W1Rule::PValue => {
                    let t =
                        wasserstein_test(prev, embeddings, 1, self.cfg.permutations, seed, None)?;
                    let p = t.p_value.unwrap_or(1.0);
                    dec = Decision {
                        changed: p <= self.cfg.alpha,
                        p_value: Some(p),
                        score: Some(t.statistic),
                        extent: Some(t.statistic),
                    };
                }
                W1Rule::Magnitude => {
                    let w = wasserstein_test(prev, embeddings, 1, 0, seed, None)?.statistic;
                    let mut changed = false;
                    if self.quiet > 0 {
                        self.quiet -= 1;
                    } else if self.past.len() >= self.cfg.history {
                        let mut v: Vec<f64> = self.past.iter().copied().collect();
                        let med = crate::util::median_in_place(&mut v);
                        changed = w > self.cfg.factor * med;
                    }
                    if changed {
                        self.past.clear();
                        self.quiet = self.cfg.refractory;
                    } else {
                        self.past.push_back(w);
                        if self.past.len() > self.cfg.history {
                            self.past.pop_front();
                        }
                    }
                    dec = Decision {
                        changed,
                        p_value: None,
                        score: Some(w),
                        extent: Some(w),
                    };
                }
            }
        }
        self.prev = Some(embeddings.to_vec());
        self.last = dec;
        Ok(dec)
    }

    /// Forgets everything seen.
    pub fn reset(&mut self) {
        self.prev = None;
        self.past.clear();
        self.quiet = 0;
        self.tests = 0;
        self.last = Decision::NONE;
    }
}

decision_accessors!(BehaviourW1);

per_episode_detector!(BehaviourW1, "behaviour-w1");
