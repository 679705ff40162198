//! The replay buffer: a ring of transitions `(s, a, r, s′, terminated)`,
//! sampled uniformly with replacement by a seeded RNG (SB3's
//! `ReplayBuffer.sample`: `randint(0, size, batch_size)`).
//!
//! `s′` is the true next observation (the last one of the episode when the
//! step ended it, not the autoreset's first) and `done` is the MDP's
//! *termination* only: a time-limit truncation still bootstraps, as SB3
//! does with `handle_timeout_termination = True`.

use rand::Rng;

/// A batch of transitions, row-major.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Batch {
    /// Number of transitions.
    pub len: usize,
    /// Observations `[len · obs_dim]`.
    pub obs: Vec<f32>,
    /// Actions `[len · act_dim]`: for continuous actions the squashed action
    /// in `[−1, 1]` (before rescaling to the bounds, as SB3 stores it); for
    /// discrete actions the index `0..n` (one value per row).
    pub actions: Vec<f32>,
    /// Rewards `[len]`.
    pub rewards: Vec<f32>,
    /// Next observations `[len · obs_dim]`.
    pub next_obs: Vec<f32>,
    /// 1 where the transition terminated the episode (no bootstrap), else 0.
    pub dones: Vec<f32>,
}

/// A fixed-capacity ring of transitions.
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    pub(crate) capacity: usize,
    pub(crate) obs_dim: usize,
    pub(crate) act_dim: usize,
    pub(crate) pos: usize,
    pub(crate) len: usize,
    pub(crate) obs: Vec<f32>,
    pub(crate) actions: Vec<f32>,
    pub(crate) rewards: Vec<f32>,
    pub(crate) next_obs: Vec<f32>,
    pub(crate) dones: Vec<f32>,
}

impl ReplayBuffer {
    /// An empty buffer of `capacity` transitions (memory grows as it fills).
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        ReplayBuffer {
            capacity,
            obs_dim,
            act_dim,
            pos: 0,
            len: 0,
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            next_obs: Vec::new(),
            dones: Vec::new(),
        }
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the buffer is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Capacity in transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Adds one transition, overwriting the oldest when full.
    pub fn push(&mut self, obs: &[f32], action: &[f32], reward: f32, next_obs: &[f32], done: bool) {
        assert_eq!(obs.len(), self.obs_dim, "replay buffer: observation width");
        assert_eq!(
            next_obs.len(),
            self.obs_dim,
            "replay buffer: next obs width"
        );
        assert_eq!(action.len(), self.act_dim, "replay buffer: action width");
        let d = if done { 1.0 } else { 0.0 };
        if self.len < self.capacity {
            self.obs.extend_from_slice(obs);
            self.actions.extend_from_slice(action);
            self.rewards.push(reward);
            self.next_obs.extend_from_slice(next_obs);
            self.dones.push(d);
            self.len += 1;
        } else {
            let (i, od, ad) = (self.pos, self.obs_dim, self.act_dim);
            self.obs[i * od..(i + 1) * od].copy_from_slice(obs);
            self.actions[i * ad..(i + 1) * ad].copy_from_slice(action);
            self.rewards[i] = reward;
            self.next_obs[i * od..(i + 1) * od].copy_from_slice(next_obs);
            self.dones[i] = d;
        }
        self.pos = (self.pos + 1) % self.capacity;
    }

    /// The transitions at `indices`, in that order.
    pub fn gather(&self, indices: &[usize]) -> Batch {
        let (od, ad) = (self.obs_dim, self.act_dim);
        let mut b = Batch {
            len: indices.len(),
            ..Batch::default()
        };
        for &i in indices {
            assert!(i < self.len, "replay buffer: index {i} >= {}", self.len);
            b.obs.extend_from_slice(&self.obs[i * od..(i + 1) * od]);
            b.actions
                .extend_from_slice(&self.actions[i * ad..(i + 1) * ad]);
            b.rewards.push(self.rewards[i]);
            b.next_obs
                .extend_from_slice(&self.next_obs[i * od..(i + 1) * od]);
            b.dones.push(self.dones[i]);
        }
        b
    }

    /// `n` transitions drawn uniformly with replacement.
    ///
    /// # Panics
    /// When the buffer is empty.
    pub fn sample<R: Rng + ?Sized>(&self, n: usize, rng: &mut R) -> Batch {
        assert!(self.len > 0, "replay buffer: sampling an empty buffer");
        let idx: Vec<usize> = (0..n).map(|_| rng.random_range(0..self.len)).collect();
        self.gather(&idx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_overwrites_oldest_and_gathers_in_order() {
        let mut b = ReplayBuffer::new(3, 1, 1);
        for t in 0..5 {
            let x = t as f32;
            b.push(&[x], &[-x], x * 10.0, &[x + 0.5], t == 4);
        }
        assert_eq!(b.len(), 3);
        // Slots: 0 ← t=3, 1 ← t=4, 2 ← t=2.
        let g = b.gather(&[0, 1, 2]);
        assert_eq!(g.obs, vec![3.0, 4.0, 2.0]);
        assert_eq!(g.actions, vec![-3.0, -4.0, -2.0]);
        assert_eq!(g.rewards, vec![30.0, 40.0, 20.0]);
        assert_eq!(g.next_obs, vec![3.5, 4.5, 2.5]);
        assert_eq!(g.dones, vec![0.0, 1.0, 0.0]);
    }
}
