//! FDA's representative memory M_R (thesis §5.3.2.2, Eq. 5.16; SPEC.md §4)
//! and the selection strategies it is compared with (Fig. 5.5).
//!
//! Each update the memory is refilled with the top `capacity` states of
//! M_R ∪ (this rollout's states) by a score C(s):
//!
//! | strategy | C(s) |
//! |---|---|
//! | `boundary_reward` (FDA) | Λ(s) + \|R(s)\| |
//! | `boundary` | Λ(s) |
//! | `reward` | \|R(s)\| |
//! | `reservoir` | a random key drawn once per state: the top keys are a uniform sample of all states seen (the thesis draws N(0, 1) keys; any continuous i.i.d. keys select alike) |
//! | `td` | −\|δ(s)\| (low TD error first) |
//!
//! Λ(s) = tr(diag(p) − ppᵀ) = 1 − Σ_d p_d², the scalar noise precision,
//! from the *current* policy (recomputed for stored states every update);
//! R(s) the critic's λ-return target at s (the rollout's discounted return
//! estimate; an exact return-to-go is unknown for episodes still running
//! at the rollout's end); δ(s) = r + γV(s′) − V(s), the rollout's one-step
//! TD error. Ties keep the earlier state. The thesis selects
//! "trajectories" but scores and regularises on their states: nsrl keeps
//! states.

use nsrl_agents::dnn2gp::action_probabilities;
use nsrl_agents::policy::ActorCritic;
use nsrl_agents::rollout::{compute_gae, Rollout};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::gradient::learner_err;

/// How states are scored for the memory (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Selection {
    /// Λ + |R| (FDA, Eq. 5.16).
    BoundaryReward,
    /// Λ (closest to the decision boundary).
    Boundary,
    /// |R|.
    Reward,
    /// Random keys: a uniform sample.
    Reservoir,
    /// Lowest |TD error|.
    Td,
}

/// One stored state.
#[derive(Debug, Clone)]
struct Entry {
    obs: Vec<f32>,
    ret: f64,
    td: f64,
    key: f64,
}

/// The representative memory.
#[derive(Debug)]
pub struct Memory {
    capacity: usize,
    selection: Selection,
    gamma: f64,
    entries: Vec<Entry>,
    rng: ChaCha8Rng,
}

impl Memory {
    /// An empty memory of `capacity` states scored by `selection`; `gamma`
    /// for the TD errors, `seed` for the reservoir keys.
    pub fn new(capacity: usize, selection: Selection, gamma: f64, seed: u64) -> Self {
        Self {
            capacity,
            selection,
            gamma,
            entries: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// States held.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The states, flat.
    pub fn obs(&self) -> Vec<f32> {
        self.entries
            .iter()
            .flat_map(|e| e.obs.iter().copied())
            .collect()
    }

    /// Forgets every state (after a change: the memory then represents the
    /// new environment).
    pub fn clear(&mut self) {
        self.entries.clear();
    }

    /// Refills the memory from itself and `rollout`'s states, scored with
    /// the policy `theta` of `net`.
    pub fn refresh(&mut self, net: &ActorCritic, theta: &[f32], rollout: &Rollout) -> Result<()> {
        let (td, _) = compute_gae(
            &rollout.rewards,
            &rollout.values,
            &rollout.terminated,
            &rollout.truncated,
            &rollout.final_values,
            &rollout.last_values,
            rollout.n_envs,
            self.gamma,
            0.0,
        );
        let d = rollout.obs_dim;
        let mut cands = std::mem::take(&mut self.entries);
        for ((obs, &ret), &td) in rollout.obs.chunks(d).zip(&rollout.returns).zip(&td) {
            cands.push(Entry {
                obs: obs.to_vec(),
                ret: f64::from(ret),
                td: f64::from(td),
                key: self.rng.random::<f64>(),
            });
        }
        let lambda = if matches!(
            self.selection,
            Selection::BoundaryReward | Selection::Boundary
        ) {
            let flat: Vec<f32> = cands.iter().flat_map(|e| e.obs.iter().copied()).collect();
            let p = action_probabilities(net, theta, &flat, cands.len()).map_err(learner_err)?;
            let k = p.len() / cands.len().max(1);
            p.chunks(k.max(1))
                .map(|r| 1.0 - r.iter().map(|v| v * v).sum::<f64>())
                .collect()
        } else {
            vec![0.0; cands.len()]
        };
        let score: Vec<f64> = cands
            .iter()
            .zip(&lambda)
            .map(|(e, &l)| match self.selection {
                Selection::BoundaryReward => l + e.ret.abs(),
                Selection::Boundary => l,
                Selection::Reward => e.ret.abs(),
                Selection::Reservoir => e.key,
                Selection::Td => -e.td.abs(),
            })
            .collect();
        let mut order: Vec<usize> = (0..cands.len()).collect();
        // Stable: ties keep the earlier state.
        order.sort_by(|&a, &b| score[b].total_cmp(&score[a]));
        order.truncate(self.capacity);
        order.sort_unstable();
        let mut keep = vec![false; cands.len()];
        for &i in &order {
            keep[i] = true;
        }
        self.entries = cands
            .into_iter()
            .zip(keep)
            .filter_map(|(e, k)| k.then_some(e))
            .collect();
        Ok(())
    }
}
