//! The per-stage episodic memory of the gradient-surgery baselines
//! ([`super::pcgrad`], [`super::cagrad`]): at each change a random sample of
//! the last rollout before it is stored (with its log-probabilities and
//! advantages at the time), and for every later minibatch the learner's
//! loss gradient on each stored sample is what the method compares the
//! current gradient with. GEM ([`super::gem`]) uses the same memory; the
//! three share their adapter around it ([`super::surgery`]).

use nsrl_agents::hook::GradContext;
use nsrl_agents::rollout::Minibatch;
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::gradient::ChangeContext;

/// Stored minibatches, one per earlier stage.
pub struct StageMemory {
    batches: Vec<Minibatch>,
    size: usize,
    rng: ChaCha8Rng,
}

impl StageMemory {
    /// An empty memory keeping up to `size` transitions per stage, sampled
    /// with a generator seeded by `(seed, stream)` (a method's own stream,
    /// so that no two methods' draws coincide by construction).
    pub fn new(size: usize, seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self {
            batches: Vec::new(),
            size,
            rng,
        }
    }

    /// Stores a sample of the rollout before the change (nothing when there
    /// is none, or it is empty).
    pub fn store(&mut self, ctx: &ChangeContext<'_>) {
        if let Some(r) = ctx.previous_rollout {
            let n = r.len();
            if n > 0 {
                let k = self.size.min(n);
                let mut idx = sample(&mut self.rng, n, k).into_vec();
                idx.sort_unstable();
                self.batches.push(r.minibatch(&idx));
            }
        }
    }

    /// The number of stored stages.
    pub fn len(&self) -> usize {
        self.batches.len()
    }

    /// Whether nothing is stored yet.
    pub fn is_empty(&self) -> bool {
        self.batches.is_empty()
    }

    /// The learner's loss gradient (at the current parameters) on each
    /// stored minibatch, in storing order.
    pub fn gradients(&self, ctx: &GradContext<'_>) -> nsrl_agents::Result<Vec<Vec<f32>>> {
        self.batches
            .iter()
            .map(|m| Ok(ctx.loss.loss_and_grad(ctx.params, m)?.grad))
            .collect()
    }
}
