//! The action distribution of a policy ([`ActionKind`]): a categorical over
//! `Discrete` actions or a diagonal Gaussian (state-independent `log_std`)
//! over `Box` actions, with its two heads — sampling and log-probability on
//! the plain `f32` path, log-probability and entropy as a candle graph.

use candle_core::Tensor;
use nsrl_envs::{Action, Space};
use rand::Rng;
use rand_distr::StandardNormal;

use crate::error::{AgentError, Result};

/// `½ ln 2π`.
const HALF_LN_2PI: f32 = 0.918_938_5;

/// The action distribution a policy outputs.
#[derive(Debug, Clone, PartialEq)]
pub enum ActionKind {
    /// Categorical over `n` actions; the env action is `start + index`.
    Categorical {
        /// Number of actions.
        n: usize,
        /// The env's smallest action.
        start: i64,
    },
    /// Diagonal Gaussian; env actions are clipped to `[low, high]`.
    Gaussian {
        /// Action dimension.
        dim: usize,
        /// Lower bounds.
        low: Vec<f32>,
        /// Upper bounds.
        high: Vec<f32>,
    },
}

impl ActionKind {
    /// From an action space (`Discrete` or `Box`).
    pub fn from_space(space: &Space) -> Result<Self> {
        match space {
            Space::Discrete { n, start } if *n >= 1 => Ok(ActionKind::Categorical {
                n: *n as usize,
                start: *start,
            }),
            Space::Box { low, high, .. } if !low.is_empty() => Ok(ActionKind::Gaussian {
                dim: low.len(),
                low: low.clone(),
                high: high.clone(),
            }),
            other => Err(AgentError::UnsupportedSpace(format!(
                "action space {}; allowed: Discrete(n >= 1) or a non-empty Box",
                other.describe()
            ))),
        }
    }

    /// Number of floats one stored action occupies (1 for a categorical).
    pub fn stored_dim(&self) -> usize {
        match self {
            ActionKind::Categorical { .. } => 1,
            ActionKind::Gaussian { dim, .. } => *dim,
        }
    }

    /// Width of the actor's output layer.
    pub fn output_dim(&self) -> usize {
        match self {
            ActionKind::Categorical { n, .. } => *n,
            ActionKind::Gaussian { dim, .. } => *dim,
        }
    }

    /// The env action for a stored action (index for a categorical, clipped
    /// to the bounds for a Gaussian).
    pub fn to_env_action(&self, stored: &[f32]) -> Action {
        match self {
            ActionKind::Categorical { start, .. } => Action::Discrete(start + stored[0] as i64),
            ActionKind::Gaussian { low, high, .. } => Action::Continuous(
                stored
                    .iter()
                    .zip(low.iter().zip(high))
                    .map(|(&a, (&l, &h))| a.clamp(l, h))
                    .collect(),
            ),
        }
    }

    /// Samples (or takes the mode of) the action distribution with raw actor
    /// output `out`; returns `(stored action, log-prob)`.
    /// `log_std` is the Gaussian's (ignored for a categorical).
    pub(super) fn sample<R: Rng + ?Sized>(
        &self,
        out: &[f32],
        log_std: Option<&[f32]>,
        deterministic: bool,
        rng: &mut R,
    ) -> (Vec<f32>, f32) {
        match self {
            ActionKind::Categorical { .. } => {
                let m = out.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
                let lse = m + out.iter().map(|&z| (z - m).exp()).sum::<f32>().ln();
                let idx = if deterministic {
                    out.iter()
                        .enumerate()
                        .fold(
                            (0, f32::NEG_INFINITY),
                            |acc, (i, &z)| if z > acc.1 { (i, z) } else { acc },
                        )
                        .0
                } else {
                    let u: f32 = rng.random();
                    let mut c = 0.0;
                    let mut pick = out.len() - 1;
                    for (i, &z) in out.iter().enumerate() {
                        c += (z - lse).exp();
                        if u < c {
                            pick = i;
                            break;
                        }
                    }
                    pick
                };
                (vec![idx as f32], out[idx] - lse)
            }
            ActionKind::Gaussian { .. } => {
                let ls = log_std.expect("gaussian has log_std");
                let mut logp = 0.0;
                let a: Vec<f32> = out
                    .iter()
                    .zip(ls)
                    .map(|(&mu, &l)| {
                        let eps: f32 = if deterministic {
                            0.0
                        } else {
                            rng.sample(StandardNormal)
                        };
                        logp += -0.5 * eps * eps - l - HALF_LN_2PI;
                        mu + l.exp() * eps
                    })
                    .collect();
                (a, logp)
            }
        }
    }

    /// Log-probabilities of `actions` and entropies (each `[B]`) of the
    /// distributions with raw actor outputs `out` (`[B, output_dim]`) as a
    /// candle graph; `log_std` is the Gaussian's variable (ignored for a
    /// categorical), `batch` is `B`.
    pub(super) fn log_prob_entropy(
        &self,
        out: &Tensor,
        log_std: Option<&Tensor>,
        actions: &Tensor,
        batch: usize,
    ) -> Result<(Tensor, Tensor)> {
        Ok(match self {
            ActionKind::Categorical { .. } => {
                let logp_all = candle_nn::ops::log_softmax(out, 1)?;
                let log_prob = logp_all.gather(actions, 1)?.squeeze(1)?;
                let entropy = (logp_all.exp()? * &logp_all)?.sum(1)?.neg()?;
                (log_prob, entropy)
            }
            ActionKind::Gaussian { dim, .. } => {
                let ls = log_std.expect("gaussian has log_std");
                let z = actions.broadcast_sub(out)?.broadcast_div(&ls.exp()?)?;
                let norm = (ls.sum_all()? + (*dim as f64 * HALF_LN_2PI as f64))?;
                let log_prob = (z.sqr()? * -0.5)?.sum(1)?.broadcast_sub(&norm)?;
                let ent_scalar = (ls.sum_all()? + (*dim as f64 * (0.5 + HALF_LN_2PI as f64)))?;
                let entropy = ent_scalar.broadcast_as(batch)?;
                (log_prob, entropy)
            }
        })
    }
}
