//! The cross-entropy-method planner of PlaNet (Hafner et al. 2019, §4;
//! Kaixhin/PlaNet's `MPCPlanner`): a time-dependent diagonal Gaussian over
//! action sequences, starting at N(0, I); each iteration draws `candidates`
//! sequences, clips them to the action bounds, scores each by the return a
//! model imagines for it, and refits the mean and the (population) standard
//! deviation to the `top_candidates` best. The plan's first mean action is
//! returned (model-predictive control: re-planned at every step).
//!
//! The planner only needs imagined returns, so any model can be planned
//! with ([`Imagination`]): PlaNet's latent model ([`super::LatentImagination`])
//! scores all candidates of an iteration in one batched roll-out, and the
//! tests use a known quadratic reward.

use candle_core::Result;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// A model that scores action sequences by their imagined return.
pub trait Imagination {
    /// Imagined returns of `n` candidate sequences; `actions` is
    /// time-major, `(horizon, n, action_dim)` flattened. `rng` drives any
    /// sampling the model does.
    fn returns(&self, actions: &[f32], n: usize, rng: &mut ChaCha8Rng) -> Result<Vec<f32>>;
}

/// CEM's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Cem {
    /// Steps planned ahead.
    pub horizon: usize,
    /// Refitting iterations.
    pub iters: usize,
    /// Sequences drawn per iteration.
    pub candidates: usize,
    /// Best sequences refitted.
    pub top: usize,
    /// Action dimensions.
    pub action_dim: usize,
    /// Lower action bound (every dimension).
    pub low: f32,
    /// Upper action bound (every dimension).
    pub high: f32,
}

/// A plan: the first action and the final distribution's mean and std.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The action to take now (the mean of the first step).
    pub action: Vec<f32>,
    /// Mean of the final distribution, `(horizon, action_dim)` flattened.
    pub mean: Vec<f32>,
    /// Its standard deviation.
    pub std: Vec<f32>,
    /// The best imagined return of the last iteration.
    pub best_return: f32,
}

impl Cem {
    /// Plans with `model`; candidates drawn from `rng`.
    pub fn plan(&self, model: &dyn Imagination, rng: &mut ChaCha8Rng) -> Result<Plan> {
        let (hz, a, n) = (self.horizon, self.action_dim, self.candidates);
        let top = self.top.min(n).max(1);
        let mut mean = vec![0f32; hz * a];
        let mut std = vec![1f32; hz * a];
        let mut best_return = f32::NEG_INFINITY;
        let mut actions = vec![0f32; hz * n * a];
        for _ in 0..self.iters {
            for t in 0..hz {
                for j in 0..n {
                    for d in 0..a {
                        let eps: f32 = rng.sample(StandardNormal);
                        let v = mean[t * a + d] + std[t * a + d] * eps;
                        actions[(t * n + j) * a + d] = v.clamp(self.low, self.high);
                    }
                }
            }
            let returns = model.returns(&actions, n, rng)?;
            if returns.len() != n {
                candle_core::bail!(
                    "planner: model returned {} returns for {n} candidates",
                    returns.len()
                );
            }
            // Best first; NaN returns last; ties by index (deterministic).
            let mut order: Vec<usize> = (0..n).collect();
            order.sort_by(|&x, &y| {
                let (rx, ry) = (returns[x], returns[y]);
                match (rx.is_nan(), ry.is_nan()) {
                    (true, false) => std::cmp::Ordering::Greater,
                    (false, true) => std::cmp::Ordering::Less,
                    _ => ry.partial_cmp(&rx).unwrap_or(std::cmp::Ordering::Equal),
                }
                .then(x.cmp(&y))
            });
            let elite = &order[..top];
            best_return = returns[elite[0]];
            for t in 0..hz {
                for d in 0..a {
                    let vals = elite.iter().map(|&j| actions[(t * n + j) * a + d] as f64);
                    let m = vals.clone().sum::<f64>() / top as f64;
                    let v = vals.map(|x| (x - m) * (x - m)).sum::<f64>() / top as f64;
                    mean[t * a + d] = m as f32;
                    std[t * a + d] = v.sqrt() as f32;
                }
            }
        }
        Ok(Plan {
            action: mean[..a].to_vec(),
            mean,
            std,
            best_return,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Imagined return `−Σ_t Σ_d (a_td − c_td)²` of a known target sequence
    /// `c`: the optimum is `a = c` with return 0.
    struct Quadratic {
        target: Vec<f32>,
        action_dim: usize,
    }

    impl Imagination for Quadratic {
        fn returns(&self, actions: &[f32], n: usize, _rng: &mut ChaCha8Rng) -> Result<Vec<f32>> {
            let a = self.action_dim;
            let hz = self.target.len() / a;
            let mut out = vec![0f32; n];
            for t in 0..hz {
                for (j, r) in out.iter_mut().enumerate() {
                    for d in 0..a {
                        let e = actions[(t * n + j) * a + d] - self.target[t * a + d];
                        *r -= e * e;
                    }
                }
            }
            Ok(out)
        }
    }

    #[test]
    fn cem_finds_the_optimum_of_a_quadratic_reward() {
        // Horizon 12, 2-d actions, targets inside [−1, 1] except one beyond
        // the bound (0.9 → clipped optimum 1.0 for 1.4).
        let target: Vec<f32> = (0..24)
            .map(|i| {
                if i == 5 {
                    1.4
                } else {
                    ((i as f32) * 0.37).sin() * 0.8
                }
            })
            .collect();
        let model = Quadratic {
            target: target.clone(),
            action_dim: 2,
        };
        let cem = Cem {
            horizon: 12,
            iters: 10,
            candidates: 1000,
            top: 100,
            action_dim: 2,
            low: -1.0,
            high: 1.0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let plan = cem.plan(&model, &mut rng).unwrap();
        for (i, (&m, &c)) in plan.mean.iter().zip(&target).enumerate() {
            let want = c.clamp(-1.0, 1.0);
            assert!(
                (m - want).abs() < 0.05,
                "step {i}: mean {m} vs optimum {want}"
            );
        }
        assert_eq!(plan.action, plan.mean[..2].to_vec());
        // The best return approaches the optimum −(1.4 − 1)² = −0.16.
        assert!(plan.best_return > -0.16 - 0.05, "{}", plan.best_return);
        // Same seed, same plan.
        let again = cem.plan(&model, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
        assert_eq!(plan, again);
    }
}
