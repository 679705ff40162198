//! Behaviour embeddings Φ (SPEC.md §3, thesis §4.3): each trajectory's
//! per-trajectory features, standardised, then (optionally) a fixed seeded
//! random MLP on top. BGPG's trust region and BADA's detector both measure
//! Wasserstein distances between sets of these embeddings.
//!
//! The features ([`Feature`]) are chosen in the config; the defaults are
//! SPEC's (mean state, action histogram, return, length). Each feature
//! block is standardised with the running mean and standard deviation of
//! every trajectory seen so far ([`BehaviourEmbedding::observe`]); a set of
//! stored features is always embedded with the *current* statistics, so two
//! sets compared with each other (this batch and the previous one, or a
//! batch and BADA's P_pre) are mapped by the same Φ and the statistics'
//! own drift never shows up as a distance. Without standardisation the
//! return (hundreds on CartPole) would swamp the states (tenths).

use nsrl_detect::detectors::behaviour_w1::RandomEmbedding;
use nsrl_envs::Space;
use serde::{Deserialize, Serialize};

use crate::error::{AgentError, Result};

/// One per-trajectory feature.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Feature {
    /// The mean of the observations.
    MeanState,
    /// The per-element standard deviation of the observations.
    StdState,
    /// The last observation (Pacchiano et al.'s demo embedding).
    FinalState,
    /// Discrete actions: the fraction of each action; continuous: the
    /// mean action.
    Actions,
    /// The undiscounted return.
    Return,
    /// The length in steps.
    Length,
}

impl Feature {
    /// Every feature's name, for error messages.
    pub const NAMES: &'static str = "mean_state, std_state, final_state, actions, return, length";
}

/// How trajectories are embedded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EmbeddingConfig {
    /// The features, concatenated in this order.
    pub features: Vec<Feature>,
    /// Width of the random MLP's tanh hidden layer; 0 = no MLP (the
    /// standardised features are the embedding).
    pub hidden: usize,
    /// Output width of the random MLP (ignored when `hidden` is 0).
    pub output: usize,
}

impl Default for EmbeddingConfig {
    fn default() -> Self {
        Self {
            features: vec![
                Feature::MeanState,
                Feature::Actions,
                Feature::Return,
                Feature::Length,
            ],
            hidden: 32,
            output: 8,
        }
    }
}

impl EmbeddingConfig {
    /// Checks the fields; `prefix` names the table in errors.
    pub fn check(&self, prefix: &str) -> Result<()> {
        let bad = |field: &str, value: String, allowed: &str| AgentError::Config {
            field: format!("{prefix}.{field}"),
            value,
            allowed: allowed.into(),
        };
        if self.features.is_empty() {
            return Err(bad("features", "[]".into(), Feature::NAMES));
        }
        if self.hidden > 4096 {
            return Err(bad("hidden", self.hidden.to_string(), "0 … 4096"));
        }
        if self.hidden > 0 && !(1..=4096).contains(&self.output) {
            return Err(bad("output", self.output.to_string(), "1 … 4096"));
        }
        Ok(())
    }
}

/// One trajectory as Φ reads it.
pub struct Trajectory<'a> {
    /// Its observations, flat `[len, obs_dim]`.
    pub obs: &'a [f32],
    /// Its actions, flat `[len, act_dim]` (discrete: the index).
    pub actions: &'a [f32],
    /// Its undiscounted return.
    pub ret: f64,
}

/// Φ: features of trajectories, running standardisation, optional random MLP.
#[derive(Debug, Clone)]
pub struct BehaviourEmbedding {
    cfg: EmbeddingConfig,
    obs_dim: usize,
    act_dim: usize,
    /// `Some(n)` for n discrete actions.
    n_actions: Option<usize>,
    mlp: Option<RandomEmbedding>,
    count: f64,
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl BehaviourEmbedding {
    /// Φ for trajectories of these spaces; the MLP's weights come from `seed`.
    pub fn new(cfg: EmbeddingConfig, obs: &Space, act: &Space, seed: u64) -> Result<Self> {
        cfg.check("embedding")?;
        let obs_dim = obs.flat_dim();
        let (act_dim, n_actions) = match act {
            Space::Discrete { n, .. } => (1, Some(*n as usize)),
            other => (other.flat_dim(), None),
        };
        let width: usize = cfg
            .features
            .iter()
            .map(|f| match f {
                Feature::MeanState | Feature::StdState | Feature::FinalState => obs_dim,
                Feature::Actions => n_actions.unwrap_or(act_dim),
                Feature::Return | Feature::Length => 1,
            })
            .sum();
        let mlp =
            (cfg.hidden > 0).then(|| RandomEmbedding::new(width, cfg.hidden, cfg.output, seed));
        Ok(Self {
            cfg,
            obs_dim,
            act_dim,
            n_actions,
            mlp,
            count: 0.0,
            mean: vec![0.0; width],
            m2: vec![0.0; width],
        })
    }

    /// The raw (unstandardised) features of one trajectory (≥ 1 step).
    pub fn features(&self, t: &Trajectory<'_>) -> Vec<f64> {
        let d = self.obs_dim;
        let len = (t.obs.len() / d.max(1)).max(1);
        let mut out = Vec::with_capacity(self.mean.len());
        for f in &self.cfg.features {
            match f {
                Feature::MeanState | Feature::StdState => {
                    let mut m = vec![0.0; d];
                    for row in t.obs.chunks_exact(d) {
                        for (a, &b) in m.iter_mut().zip(row) {
                            *a += b as f64 / len as f64;
                        }
                    }
                    if *f == Feature::StdState {
                        let mut v = vec![0.0; d];
                        for row in t.obs.chunks_exact(d) {
                            for ((a, &b), mu) in v.iter_mut().zip(row).zip(&m) {
                                *a += (b as f64 - mu).powi(2) / len as f64;
                            }
                        }
                        m = v.into_iter().map(f64::sqrt).collect();
                    }
                    out.extend(m);
                }
                Feature::FinalState => {
                    let last = t.obs.chunks_exact(d).last();
                    out.extend((0..d).map(|k| last.map_or(0.0, |r| r[k] as f64)));
                }
                Feature::Actions => match self.n_actions {
                    Some(n) => {
                        let mut h = vec![0.0; n];
                        for &a in t.actions {
                            let a = a as usize;
                            if a < n {
                                h[a] += 1.0 / len as f64;
                            }
                        }
                        out.extend(h);
                    }
                    None => {
                        let k = self.act_dim;
                        let mut m = vec![0.0; k];
                        for row in t.actions.chunks_exact(k) {
                            for (a, &b) in m.iter_mut().zip(row) {
                                *a += b as f64 / len as f64;
                            }
                        }
                        out.extend(m);
                    }
                },
                Feature::Return => out.push(t.ret),
                Feature::Length => out.push(len as f64),
            }
        }
        out
    }

    /// Adds trajectories' raw features to the running statistics (Welford).
    pub fn observe(&mut self, features: &[Vec<f64>]) {
        for f in features {
            self.count += 1.0;
            for ((m, s), &x) in self.mean.iter_mut().zip(&mut self.m2).zip(f) {
                let d = x - *m;
                *m += d / self.count;
                *s += d * (x - *m);
            }
        }
    }

    /// Embeds raw features with the current statistics: each entry
    /// standardised (a constant entry, or none seen yet, is only centred),
    /// then the MLP when there is one.
    pub fn embed(&self, features: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let sd: Vec<f64> = self
            .m2
            .iter()
            .zip(&self.mean)
            .map(|(&s, &m)| {
                let sd = if self.count > 1.0 {
                    (s / self.count).sqrt()
                } else {
                    0.0
                };
                if sd > 1e-8 * (1.0 + m.abs()) {
                    sd
                } else {
                    1.0
                }
            })
            .collect();
        features
            .iter()
            .map(|f| {
                let z: Vec<f64> = f
                    .iter()
                    .zip(&self.mean)
                    .zip(&sd)
                    .map(|((x, m), s)| (x - m) / s)
                    .collect();
                match &self.mlp {
                    Some(mlp) => mlp.embed(&z),
                    None => z,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spaces() -> (Space, Space) {
        (
            Space::Box {
                low: vec![-1.0; 2],
                high: vec![1.0; 2],
                shape: vec![2],
            },
            Space::Discrete { n: 3, start: 0 },
        )
    }

    /// Hand-computed: obs rows (1, 2), (3, 6); actions 0, 2; return 5.
    #[test]
    fn features_by_hand() {
        let (o, a) = spaces();
        let cfg = EmbeddingConfig {
            features: vec![
                Feature::MeanState,
                Feature::StdState,
                Feature::FinalState,
                Feature::Actions,
                Feature::Return,
                Feature::Length,
            ],
            hidden: 0,
            output: 0,
        };
        let phi = BehaviourEmbedding::new(cfg, &o, &a, 0).unwrap();
        let t = Trajectory {
            obs: &[1.0, 2.0, 3.0, 6.0],
            actions: &[0.0, 2.0],
            ret: 5.0,
        };
        let f = phi.features(&t);
        assert_eq!(
            f,
            vec![2.0, 4.0, 1.0, 2.0, 3.0, 6.0, 0.5, 0.0, 0.5, 5.0, 2.0]
        );
    }

    /// Standardised with the running statistics: two trajectories with
    /// returns 0 and 2 map to −1 and +1 (population sd 1).
    #[test]
    fn standardised_with_running_statistics() {
        let (o, a) = spaces();
        let cfg = EmbeddingConfig {
            features: vec![Feature::Return],
            hidden: 0,
            output: 0,
        };
        let mut phi = BehaviourEmbedding::new(cfg, &o, &a, 0).unwrap();
        let f = vec![vec![0.0], vec![2.0]];
        phi.observe(&f);
        assert_eq!(phi.embed(&f), vec![vec![-1.0], vec![1.0]]);
        let bad = EmbeddingConfig {
            features: vec![],
            ..Default::default()
        };
        assert!(BehaviourEmbedding::new(bad, &o, &a, 0).is_err());
    }
}
