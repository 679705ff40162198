//! BADA's behaviour detector (Alg. 2) on the runner's episodes: the
//! episodes finished since the last test form one window once there are
//! at least `min_episodes` of them (an update of the thesis's CartPole PPO,
//! 128 steps, finishes 0–1 episodes of a trained policy: a test of one
//! episode against one cannot reach p ≤ 0.05), and each window is tested
//! against the one before.

use nsrl_agents::bgpg::embedding::{BehaviourEmbedding, Trajectory};
use nsrl_agents::bgpg::embedding_seed;
use nsrl_detect::stats::ot::wasserstein_test;

use crate::episodes::EpisodeRecord;
use crate::error::Result;
use crate::gradient::{det_err, learner_err, ChangeDetector, Evidence};
use crate::method::{Declared, RunContext};
use crate::methods::bada::BadaOptions;

/// W₁ permutation test between consecutive updates' episode embeddings.
pub struct BadaDetector {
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
    /// The detector of one run: Φ as the run's BGPG learner's.
    pub fn new(o: &BadaOptions, ctx: &RunContext<'_>) -> Result<Self> {
        let phi = BehaviourEmbedding::new(
            o.bgpg.embedding.clone(),
            ctx.obs_space,
            ctx.act_space,
            embedding_seed(ctx.seed),
        )
        .map_err(learner_err)?;
        Ok(Self {
            phi,
            alpha: o.alpha,
            permutations: o.permutations,
            refractory: o.refractory_windows,
            quiet: 0,
            seed: ctx.seed,
            tests: 0,
            min_episodes: o.min_episodes,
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
            let t = wasserstein_test(
                &self.phi.embed(prev),
                &self.phi.embed(&cur),
                1,
                self.permutations,
                seed,
                None,
            )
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
