//! Cutting rollouts into whole episodes with their transitions.
//!
//! Episodes span rollouts, so [`EpisodeSplitter`] keeps each env's partial
//! episode between calls. For each finished episode it returns the states
//! the actions were taken in, the actions, and the transitions
//! `(s_t, a_t, s_{t+1})` inside the episode (the last step's next state is
//! not in the rollout, so an episode of length L has L − 1 transitions).

use nsrl_agents::rollout::{FinishedEpisode, Rollout};

/// One finished episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// Index of the episode in the run (from 0).
    pub index: u64,
    /// Undiscounted return.
    pub ret: f64,
    /// Length in steps.
    pub length: u64,
    /// Hidden stage (ground truth; logs only).
    pub stage: usize,
    /// Env steps of the run when it finished.
    pub env_step: u64,
    /// States (observations at which actions were taken).
    pub states: Vec<Vec<f64>>,
    /// Actions (as stored by the rollout).
    pub actions: Vec<Vec<f64>>,
}

impl EpisodeRecord {
    /// The transitions `(s, a, s')` inside the episode as rows
    /// `s…, a…, s'…`.
    pub fn transitions(&self) -> Vec<Vec<f64>> {
        (0..self.states.len().saturating_sub(1))
            .map(|t| {
                let mut r = self.states[t].clone();
                r.extend_from_slice(&self.actions[t]);
                r.extend_from_slice(&self.states[t + 1]);
                r
            })
            .collect()
    }
}

/// An episode's states and actions, being collected.
type Partial = (Vec<Vec<f64>>, Vec<Vec<f64>>);

/// Keeps partial episodes between rollouts.
#[derive(Debug, Clone, Default)]
pub struct EpisodeSplitter {
    partial: Vec<Partial>,
    next_index: u64,
}

impl EpisodeSplitter {
    /// Episodes finished so far.
    pub fn episodes(&self) -> u64 {
        self.next_index
    }

    /// Cuts `rollout` (step-major, `n_envs` envs) into the episodes that
    /// finished in it, in the order of `rollout.episodes`.
    pub fn split(&mut self, rollout: &Rollout) -> Vec<EpisodeRecord> {
        let n = rollout.n_envs.max(1);
        if self.partial.len() < n {
            self.partial.resize(n, (Vec::new(), Vec::new()));
        }
        let (od, ad) = (rollout.obs_dim, rollout.act_dim);
        let mut finished: Vec<Vec<Partial>> = vec![Vec::new(); n];
        for t in 0..rollout.n_steps {
            for (e, done) in finished.iter_mut().enumerate() {
                let i = t * n + e;
                let s: Vec<f64> = rollout.obs[i * od..(i + 1) * od]
                    .iter()
                    .map(|x| *x as f64)
                    .collect();
                let a: Vec<f64> = rollout.actions[i * ad..(i + 1) * ad]
                    .iter()
                    .map(|x| *x as f64)
                    .collect();
                self.partial[e].0.push(s);
                self.partial[e].1.push(a);
                if rollout.terminated[i] || rollout.truncated[i] {
                    done.push(std::mem::take(&mut self.partial[e]));
                }
            }
        }
        let mut cursor = vec![0usize; n];
        rollout
            .episodes
            .iter()
            .map(|ep: &FinishedEpisode| {
                let e = ep.env.min(n - 1);
                let (states, actions) = finished[e]
                    .get_mut(cursor[e])
                    .map(std::mem::take)
                    .unwrap_or_default();
                cursor[e] += 1;
                let rec = EpisodeRecord {
                    index: self.next_index,
                    ret: ep.ret,
                    length: ep.length,
                    stage: ep.stage,
                    env_step: ep.env_step,
                    states,
                    actions,
                };
                self.next_index += 1;
                rec
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_spanning_rollouts_are_joined() {
        // One env, 1-d obs; episode boundaries after steps 2 and 6 (0-based
        // over the two rollouts of 4 steps).
        let mk = |obs: Vec<f32>, done: Vec<bool>, eps: Vec<FinishedEpisode>| Rollout {
            n_envs: 1,
            n_steps: 4,
            obs_dim: 1,
            act_dim: 1,
            actions: obs.iter().map(|x| x * 10.0).collect(),
            obs,
            terminated: done,
            truncated: vec![false; 4],
            episodes: eps,
            ..Default::default()
        };
        let fe = |len| FinishedEpisode {
            env: 0,
            ret: len as f64,
            length: len,
            stage: 0,
            env_step: 0,
            states: vec![],
        };
        let mut sp = EpisodeSplitter::default();
        let a = sp.split(&mk(
            vec![0., 1., 2., 3.],
            vec![false, false, true, false],
            vec![fe(3)],
        ));
        let b = sp.split(&mk(
            vec![4., 5., 6., 7.],
            vec![false, false, true, false],
            vec![fe(4)],
        ));
        assert_eq!(a.len(), 1);
        assert_eq!(a[0].states, vec![vec![0.0], vec![1.0], vec![2.0]]);
        assert_eq!(b[0].index, 1);
        assert_eq!(
            b[0].states,
            vec![vec![3.0], vec![4.0], vec![5.0], vec![6.0]]
        );
        assert_eq!(b[0].transitions()[0], vec![3.0, 30.0, 4.0]);
        assert_eq!(b[0].transitions().len(), 3);
    }
}
