//! PlaNet (Hafner et al. 2019), the model-based learner of the thesis's
//! Chapter 6 (§6.3, Table 6.1) on which LLCD detects changes: a recurrent
//! state-space world model learned from pixels and a cross-entropy-method
//! planner over its latent space.
//!
//! * [`config`]: hyperparameters with PlaNet's defaults ([`PlanetConfig`]);
//! * [`rssm`]: the recurrent state-space model ([`Rssm`], its GRU cell);
//! * [`model`]: encoder, RSSM, decoder and reward model with the training
//!   loss ([`WorldModel`]);
//! * [`planner`]: CEM over any model that imagines returns ([`Cem`]);
//! * [`rollout`]: the planner's graph-free latent roll-out ([`LatentRollout`]);
//! * [`buffer`]: the episode replay ([`EpisodeBuffer`]);
//! * [`agent`]: PlaNet's training loop over an nsrl env ([`Planet`]).
//!
//! The networks run on candle (autodiff for the update, the same tensors
//! without a graph for planning); the convolutions are nsrl's
//! (`crate::conv`). `tests/planet_reference.rs` checks one update's loss
//! and gradients against PyTorch.

pub mod agent;
pub mod buffer;
pub mod checkpoint;
pub mod config;
pub mod model;
pub mod planner;
pub mod rollout;
pub mod rssm;

pub use agent::{ActMode, EpisodeStats, ModelLosses, Planet};
pub use buffer::EpisodeBuffer;
pub use config::PlanetConfig;
pub use model::{LatentAnchor, LossParts, SequenceBatch, WorldModel};
pub use planner::{Cem, Imagination, Plan};
pub use rollout::LatentRollout;
pub use rssm::{Gaussian, GruCell, Observed, Rssm};

use candle_core::Result;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// PlaNet's imagination for the planner: from one filtered `(h, s)`, all
/// candidates roll the prior forward together (one batched step per
/// planning step, prior states sampled), scoring each by the sum of its
/// predicted rewards.
pub struct LatentImagination<'a> {
    /// The model's roll-out weights.
    pub rollout: &'a LatentRollout,
    /// The current belief `h_t`.
    pub belief: Vec<f32>,
    /// The current state `s_t`.
    pub state: Vec<f32>,
}

impl Imagination for LatentImagination<'_> {
    fn returns(&self, actions: &[f32], n: usize, rng: &mut ChaCha8Rng) -> Result<Vec<f32>> {
        Ok(self
            .rollout
            .returns(&self.belief, &self.state, actions, n, |eps| {
                eps.iter_mut().for_each(|e| *e = rng.sample(StandardNormal));
            }))
    }
}
