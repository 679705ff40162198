//! Cutting a rollout into trajectories (each episode's stretch inside it)
//! and spreading each trajectory's score shaping over its steps' advantages.

use crate::bgpg::embedding::{BehaviourEmbedding, Trajectory};
use crate::rollout::Rollout;

/// The trajectories of a (step-major) rollout: for each env in turn, the
/// flat indices `t · n_envs + e` of each stretch of steps that ends where
/// an episode ended (terminated or truncated) or at the rollout's end.
pub fn segments(r: &Rollout) -> Vec<Vec<usize>> {
    let (n, t_max) = (r.n_envs, r.n_steps);
    let mut out = Vec::new();
    for e in 0..n {
        let mut cur = Vec::new();
        for t in 0..t_max {
            let i = t * n + e;
            cur.push(i);
            if r.terminated[i] || r.truncated[i] || t + 1 == t_max {
                out.push(std::mem::take(&mut cur));
            }
        }
    }
    out
}

/// Φ's raw features of each segment (observations, actions, reward sum).
pub(crate) fn features(
    phi: &BehaviourEmbedding,
    r: &Rollout,
    segs: &[Vec<usize>],
) -> Vec<Vec<f64>> {
    let (d, k) = (r.obs_dim, r.act_dim);
    let mut obs = Vec::new();
    let mut act = Vec::new();
    segs.iter()
        .map(|s| {
            obs.clear();
            act.clear();
            let mut ret = 0.0;
            for &i in s {
                obs.extend_from_slice(&r.obs[i * d..(i + 1) * d]);
                act.extend_from_slice(&r.actions[i * k..(i + 1) * k]);
                ret += r.rewards[i] as f64;
            }
            phi.features(&Trajectory {
                obs: &obs,
                actions: &act,
                ret,
            })
        })
        .collect()
}

/// `score_i += weight · (u_i − mean(u))`.
pub(crate) fn add_centred(score: &mut [f64], u: &[f64], weight: f64) {
    let mean = u.iter().sum::<f64>() / u.len().max(1) as f64;
    for (s, &ui) in score.iter_mut().zip(u) {
        *s += weight * (ui - mean);
    }
}

/// Adds `σ_A · score_i` to the advantage of every step of segment i, σ_A
/// the (population) standard deviation of the advantages before shaping.
pub(crate) fn apply(adv: &mut [f32], segs: &[Vec<usize>], score: &[f64]) {
    let n = adv.len().max(1) as f64;
    let mean = adv.iter().map(|&a| a as f64).sum::<f64>() / n;
    let sd = (adv.iter().map(|&a| (a as f64 - mean).powi(2)).sum::<f64>() / n).sqrt();
    for (s, &v) in segs.iter().zip(score) {
        for &i in s {
            adv[i] = (adv[i] as f64 + sd * v) as f32;
        }
    }
}
