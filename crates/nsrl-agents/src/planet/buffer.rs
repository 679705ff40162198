//! PlaNet's experience replay: whole episodes of quantised image
//! observations with their actions and rewards, sampled as fixed-length
//! sequences that lie within one episode.
//!
//! An observation in nsrl's convention (`H × W × C`, values in [0, 1]) is
//! stored channel-first as `bit_depth`-bit integers, as PlaNet stores
//! them (`floor(255 x / 2^{8−bits})`, one byte each); [`EpisodeBuffer::sample`]
//! returns them as PlaNet feeds its model: `q / 2^bits − 0.5` plus uniform
//! dequantisation noise in `[0, 2^{−bits})`.
//!
//! Kaixhin/PlaNet samples chunks from one flat ring buffer, so a chunk may
//! cross into the next episode (its non-terminal mask then resets the
//! state); here a chunk never crosses an episode boundary: a start is drawn
//! uniformly among all positions whose chunk fits in its episode.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// One stored episode: `steps + 1` observations, `steps` actions and rewards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// Quantised observations, channel-first, one after another.
    pub observations: Vec<u8>,
    /// Actions, `action_dim` each.
    pub actions: Vec<f32>,
    /// Rewards (`rewards[t]` follows `actions[t]`).
    pub rewards: Vec<f32>,
}

impl Episode {
    /// Agent steps in the episode.
    pub fn steps(&self) -> usize {
        self.rewards.len()
    }
}

/// A sampled batch, time-major, as flat vectors.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledBatch {
    /// `(L, B, C, H, W)` model-ready observations.
    pub observations: Vec<f32>,
    /// `(L − 1, B, A)` actions.
    pub actions: Vec<f32>,
    /// `(L − 1, B)` rewards.
    pub rewards: Vec<f32>,
}

/// The replay of whole episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeBuffer {
    /// Channel-first image shape `(c, h, w)`.
    pub image: (usize, usize, usize),
    /// Action dimensions.
    pub action_dim: usize,
    /// Bits kept per channel.
    pub bit_depth: u32,
    /// Capacity in agent steps; the oldest episodes go first.
    pub capacity: usize,
    /// The episodes, oldest first.
    pub episodes: Vec<Episode>,
    /// The episode being written.
    pub current: Option<Episode>,
}

impl EpisodeBuffer {
    /// An empty buffer.
    pub fn new(
        image: (usize, usize, usize),
        action_dim: usize,
        bit_depth: u32,
        capacity: usize,
    ) -> Self {
        EpisodeBuffer {
            image,
            action_dim,
            bit_depth,
            capacity,
            episodes: Vec::new(),
            current: None,
        }
    }

    fn frame_len(&self) -> usize {
        self.image.0 * self.image.1 * self.image.2
    }

    /// Quantises an `H × W × C` observation in [0, 1] to channel-first
    /// `bit_depth`-bit integers.
    pub fn quantise(&self, obs: &[f32]) -> Vec<u8> {
        let (c, h, w) = self.image;
        let shift = 8 - self.bit_depth;
        let mut out = vec![0u8; c * h * w];
        for y in 0..h {
            for x in 0..w {
                for ch in 0..c {
                    let v = (obs[(y * w + x) * c + ch].clamp(0.0, 1.0) * 255.0).floor() as u32;
                    out[(ch * h + y) * w + x] = (v.min(255) >> shift) as u8;
                }
            }
        }
        out
    }

    /// A quantised frame as the model sees it: `q / 2^bits − 0.5 + U[0, 2^−bits)`.
    pub fn dequantise(&self, q: &[u8], rng: &mut ChaCha8Rng, out: &mut Vec<f32>) {
        let scale = 1.0 / (1u32 << self.bit_depth) as f32;
        out.extend(q.iter().map(|&v| {
            let u: f32 = rng.random::<f32>();
            (v as f32 + u) * scale - 0.5
        }));
    }

    /// Starts an episode at its first observation.
    pub fn start(&mut self, obs: &[f32]) {
        self.current = Some(Episode {
            observations: self.quantise(obs),
            actions: Vec::new(),
            rewards: Vec::new(),
        });
    }

    /// Appends one step (the action taken, its reward, the next observation).
    pub fn push(&mut self, action: &[f32], reward: f32, next_obs: &[f32]) {
        let q = self.quantise(next_obs);
        let ep = self
            .current
            .as_mut()
            .expect("EpisodeBuffer::push before start");
        ep.actions.extend_from_slice(action);
        ep.rewards.push(reward);
        ep.observations.extend_from_slice(&q);
    }

    /// Ends the episode being written, dropping the oldest ones beyond the
    /// capacity.
    pub fn finish(&mut self) {
        if let Some(ep) = self.current.take() {
            if ep.steps() > 0 {
                self.episodes.push(ep);
            }
        }
        while self.steps() > self.capacity && self.episodes.len() > 1 {
            self.episodes.remove(0);
        }
    }

    /// Agent steps stored in finished episodes.
    pub fn steps(&self) -> usize {
        self.episodes.iter().map(Episode::steps).sum()
    }

    /// Chunk starts available for sequences of `len` observations.
    pub fn starts(&self, len: usize) -> usize {
        self.episodes
            .iter()
            .map(|e| (e.steps() + 1).saturating_sub(len - 1))
            .sum()
    }

    /// `batch` sequences of `len` observations, each within one episode,
    /// starts uniform over all that fit; `None` if no episode is long enough.
    pub fn sample(&self, batch: usize, len: usize, rng: &mut ChaCha8Rng) -> Option<SampledBatch> {
        let total = self.starts(len);
        if total == 0 || len < 2 {
            return None;
        }
        let (f, a) = (self.frame_len(), self.action_dim);
        let picks: Vec<(usize, usize)> = (0..batch)
            .map(|_| {
                let mut k = rng.random_range(0..total);
                for (i, e) in self.episodes.iter().enumerate() {
                    let n = (e.steps() + 1).saturating_sub(len - 1);
                    if k < n {
                        return (i, k);
                    }
                    k -= n;
                }
                unreachable!("start index within the total")
            })
            .collect();
        let mut obs = Vec::with_capacity(len * batch * f);
        for t in 0..len {
            for &(e, s) in &picks {
                let ep = &self.episodes[e];
                self.dequantise(
                    &ep.observations[(s + t) * f..(s + t + 1) * f],
                    rng,
                    &mut obs,
                );
            }
        }
        let mut actions = Vec::with_capacity((len - 1) * batch * a);
        let mut rewards = Vec::with_capacity((len - 1) * batch);
        for t in 0..len - 1 {
            for &(e, s) in &picks {
                let ep = &self.episodes[e];
                actions.extend_from_slice(&ep.actions[(s + t) * a..(s + t + 1) * a]);
                rewards.push(ep.rewards[s + t]);
            }
        }
        Some(SampledBatch {
            observations: obs,
            actions,
            rewards,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn quantises_like_planet_and_samples_within_episodes() {
        // 1 channel, 1×2 image; bit depth 5: 255·0.5 = 127 → 127 >> 3 = 15,
        // and 1.0 → 255 >> 3 = 31 (PlaNet's postprocess: floor(x / 8)).
        let mut b = EpisodeBuffer::new((1, 1, 2), 1, 5, 100);
        assert_eq!(b.quantise(&[0.5, 1.0]), vec![15, 31]);
        // Two episodes of 3 and 1 steps; observations tagged by step.
        let frame = |k: usize| [k as f32 * 32.0 / 255.0 + 1e-3, 0.0];
        b.start(&frame(0));
        for k in 1..=3 {
            b.push(&[k as f32], k as f32 * 10.0, &frame(k));
        }
        b.finish();
        b.start(&frame(0));
        b.push(&[9.0], 90.0, &frame(1));
        b.finish();
        // Chunks of 3 observations fit only the first episode (2 starts).
        assert_eq!(b.starts(3), 2);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let s = b.sample(4, 3, &mut rng).unwrap();
        assert_eq!(s.observations.len(), 3 * 4 * 2);
        for j in 0..4 {
            let a0 = s.actions[j];
            // Consecutive steps of the same episode: action k+1 after k,
            // reward 10 × action, and observation t+1 carries tag a0 + t.
            assert_eq!(s.actions[4 + j], a0 + 1.0);
            assert_eq!(s.rewards[j], a0 * 10.0);
            let tag = |t: usize| ((s.observations[(t * 4 + j) * 2] + 0.5) * 32.0 / 4.0).floor();
            assert_eq!(tag(1), a0, "o_1 of the chunk is the observation after a_0");
            assert_eq!(tag(0), a0 - 1.0);
        }
        // Dequantised values lie in [q/32 − 0.5, (q+1)/32 − 0.5).
        assert!(s.observations.iter().all(|&v| (-0.5..0.5).contains(&v)));
        assert!(b.sample(1, 6, &mut rng).is_none());
    }
}
