//! BADA's behaviour detector (Alg. 2) on the runner's episodes: the
//! episodes finished since the last test form one window once there are
//! at least `min_episodes` of them (an update of the thesis's CartPole PPO,
//! 128 steps, finishes 0–1 episodes of a trained policy: a test of one
//! episode against one cannot reach p ≤ 0.05), and each window is tested
//! against the one before.
//!
//! The test is BADA's W₁ (Eq. 4.7) or, for Table 4.1's detection
//! baselines on the same windows of the same embeddings, the k-NN KL
//! permutation test (`perm-kl`, D(current ‖ previous), k = 1) or weighted
//! MMD (`wmmd`: the current window's episodes weighted by recency, 0.97
//! per episode, the previous window's uniformly, median-heuristic
//! bandwidth — nsrl-detect's `wmmd` weighting).

use nsrl_agents::bgpg::embedding::{BehaviourEmbedding, EmbeddingConfig, Trajectory};
use nsrl_agents::bgpg::embedding_seed;
use nsrl_detect::stats::knn_kl::knn_kl_test;
use nsrl_detect::stats::mmd::Bandwidth;
use nsrl_detect::stats::ot::wasserstein_test;
use nsrl_detect::stats::wmmd::wmmd_test;

use crate::episodes::EpisodeRecord;
use crate::error::Result;
use crate::gradient::{det_err, learner_err, ChangeDetector, Evidence};
use crate::method::{Declared, RunContext};

/// The two-sample test between consecutive windows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WindowTest {
    /// W₁ by exact optimal transport (BADA).
    W1,
    /// k-NN KL divergence, k = 1 (Permutation (KL)).
    Kl,
    /// Weighted MMD² (WMMD).
    Wmmd,
}

/// How windows are formed and tested.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowSettings {
    /// Alarm at p ≤ alpha.
    pub alpha: f64,
    /// Permutations of the test.
    pub permutations: usize,
    /// Windows after an alarm with no new alarm.
    pub refractory_windows: u64,
    /// Episodes per window (at least).
    pub min_episodes: usize,
}

/// A permutation test between consecutive windows of episode embeddings.
pub struct BadaDetector {
    test: WindowTest,
    phi: BehaviourEmbedding,
    alpha: f64,
    permutations: usize,
    refractory: u64,
    quiet: u64,
    seed: u64,
    tests: u64,
    min_episodes: usize,
    /// The window being filled (raw features).
    filling: Vec<Vec<f64>>,
    prev: Option<Vec<Vec<f64>>>,
}

impl BadaDetector {
    /// The detector of one run; Φ from `embedding` and the run's seed (so
    /// BADA's is its BGPG learner's).
    pub fn new(
        test: WindowTest,
        w: &WindowSettings,
        embedding: &EmbeddingConfig,
        ctx: &RunContext<'_>,
    ) -> Result<Self> {
        let phi = BehaviourEmbedding::new(
            embedding.clone(),
            ctx.obs_space,
            ctx.act_space,
            embedding_seed(ctx.seed),
        )
        .map_err(learner_err)?;
        Ok(Self {
            test,
            phi,
            alpha: w.alpha,
            permutations: w.permutations,
            refractory: w.refractory_windows,
            quiet: 0,
            seed: ctx.seed,
            tests: 0,
            min_episodes: w.min_episodes,
            filling: Vec::new(),
            prev: None,
        })
    }

    /// Φ's raw features of each episode.
    pub fn features(&self, episodes: &[EpisodeRecord]) -> Vec<Vec<f64>> {
        episodes
            .iter()
            .filter(|e| !e.states.is_empty())
            .map(|e| {
                let obs: Vec<f32> = e.states.iter().flatten().map(|&x| x as f32).collect();
                let act: Vec<f32> = e.actions.iter().flatten().map(|&x| x as f32).collect();
                self.phi.features(&Trajectory {
                    obs: &obs,
                    actions: &act,
                    ret: e.ret,
                })
            })
            .collect()
    }
}

impl ChangeDetector for BadaDetector {
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>> {
        let new = self.features(ev.new_episodes);
        self.phi.observe(&new);
        self.filling.extend(new);
        if self.filling.len() < self.min_episodes.max(1) {
            return Ok(None);
        }
        let cur = std::mem::take(&mut self.filling);
        let mut out = None;
        if let Some(prev) = &self.prev {
            // One seed per test, from the run's seed and the test's number.
            let seed = self
                .seed
                .wrapping_mul(0x2545_f491_4f6c_dd1d)
                .wrapping_add(self.tests);
            self.tests += 1;
            let (a, b) = (self.phi.embed(prev), self.phi.embed(&cur));
            let e = self.permutations;
            let t = match self.test {
                WindowTest::W1 => wasserstein_test(&a, &b, 1, e, seed, None),
                WindowTest::Kl => knn_kl_test(&b, &a, 1, e, seed, None),
                WindowTest::Wmmd => {
                    let n = b.len();
                    let wb: Vec<f64> = (0..n).map(|i| 0.97f64.powi((n - 1 - i) as i32)).collect();
                    wmmd_test(&b, &wb, &a, &vec![1.0; a.len()], Bandwidth::Median, e, seed)
                        .map(|(t, _)| t)
                }
            }
            .map_err(det_err)?;
            let p = t.p_value.unwrap_or(1.0);
            if self.quiet > 0 {
                self.quiet -= 1;
            } else if p <= self.alpha {
                self.quiet = self.refractory;
                out = Some(Declared {
                    p_value: Some(p),
                    score: Some(t.statistic),
                    extent: Some(t.statistic),
                });
            }
        }
        self.prev = Some(cur);
        Ok(out)
    }
}
