//! DNN2GP for categorical policies (Khan et al. 2019; thesis §5.3.1,
//! Eq. 5.4–5.8; SPEC.md §3; SOURCES.md "DNN2GP", "FROMP"): the policy
//! network as a Gaussian process through its linearisation.
//!
//! * [`Dnn2Gp::jacobians`]: per-sample Jacobians J_i = ∂logits(x_i)/∂w of
//!   the actor (MLP, or the thesis's conv encoder + MLP), in `f64`
//!   (`jacobian.rs`);
//! * Λ_i = diag(p_i) − p_i p_iᵀ; the diagonal GGN posterior precision
//!   δ₀ + Σ_i diag(J_iᵀ Λ_i J_i) ([`Jacobians::posterior_precision`]);
//! * the per-class marginals: mean m_d = p_d, kernel variance
//!   k_d = (ΛJ)_d Σ (ΛJ)_dᵀ, and the predictive noise p_d (1 − p_d)
//!   ([`Jacobians::marginals`]);
//! * the per-class kernels K_d(x_i, x_j) = (ΛJ)_d(x_i) Σ (ΛJ)_d(x_j)ᵀ
//!   (FROMP's form: (ΛJ)_d is the Jacobian of softmax output d)
//!   ([`Jacobians::kernels`]);
//! * the surprise between two 1-D Gaussian marginals ([`Surprise`]):
//!   2-Wasserstein (FDA), symmetrised KL (FRCL), Euclidean (FROMP).
//!
//! Choices where the thesis is loose: all D classes are kept (DNN2GP's
//! code; the thesis's D − 1 is the identifiable parametrisation, not what
//! its Eq. 5.6 computes); Eq. 5.6's "+ Λ^(d,d)" is the predictive noise,
//! kept apart from the kernel ([`Marginals::noise`]) so a caller chooses.
//! Checked against PyTorch autograd on committed vectors
//! (`tests/dnn2gp_reference.rs`, `scripts/gen_dnn2gp_reference.py`).

mod jacobian;
pub mod linalg;
#[cfg(test)]
mod tests;

use serde::{Deserialize, Serialize};

use crate::conv::kernels::matmul;
use crate::error::Result;
use crate::policy::ActorCritic;
use jacobian::Plan;

/// Softmax probabilities `[n·D]` of `n` observations (flat) under the
/// network's flat parameters `theta` (the candle forward, in chunks of 256).
pub fn action_probabilities(
    net: &ActorCritic,
    theta: &[f32],
    obs: &[f32],
    n: usize,
) -> Result<Vec<f64>> {
    let vars = net.vars(theta)?;
    let d = net.obs_dim();
    let mut out = Vec::with_capacity(n);
    for start in (0..n).step_by(256) {
        let m = 256.min(n - start);
        let x = net.obs_tensor(&obs[start * d..(start + m) * d], m)?;
        let logits = net.actor_forward(&vars, &x)?;
        let p = candle_nn::ops::softmax(&logits, candle_core::D::Minus1)?
            .flatten_all()?
            .to_vec1::<f32>()?;
        out.extend(p.into_iter().map(f64::from));
    }
    Ok(out)
}

/// DNN2GP for one network's actor (categorical actions).
#[derive(Debug, Clone)]
pub struct Dnn2Gp {
    plan: Plan,
}

impl Dnn2Gp {
    /// For `net`'s actor; an error for a Gaussian policy.
    pub fn new(net: &ActorCritic) -> Result<Self> {
        Ok(Self {
            plan: Plan::new(net)?,
        })
    }

    /// Actor parameters P (a Jacobian's columns): the range
    /// [`Dnn2Gp::param_range`] of the flat vector.
    pub fn params(&self) -> usize {
        self.plan.params()
    }

    /// The actor's range of the network's flat parameter vector.
    pub fn param_range(&self) -> std::ops::Range<usize> {
        self.plan.range.clone()
    }

    /// Classes D (actions).
    pub fn classes(&self) -> usize {
        self.plan.classes
    }

    /// Observation length.
    pub fn obs_dim(&self) -> usize {
        self.plan.obs_dim
    }

    /// Per-sample Jacobians of the logits of `batch` observations `obs`
    /// (flat, `batch · obs_dim`) at the network's flat parameters `theta`.
    pub fn jacobians(&self, theta: &[f32], obs: &[f32], batch: usize) -> Result<Jacobians> {
        let (logits, jac) = self.plan.jacobians(theta, obs, batch)?;
        let d = self.plan.classes;
        let mut probs = logits.clone();
        for row in probs.chunks_mut(d) {
            let mx = row.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let mut s = 0.0;
            for v in row.iter_mut() {
                *v = (*v - mx).exp();
                s += *v;
            }
            for v in row.iter_mut() {
                *v /= s;
            }
        }
        let mut out = Jacobians {
            batch,
            classes: d,
            params: self.plan.params(),
            logits,
            probs,
            jac,
            out_jac: Vec::new(),
        };
        out.out_jac = out.compute_output_jacobians();
        Ok(out)
    }
}

/// Per-sample Jacobians of a batch, with the logits and probabilities.
#[derive(Debug, Clone)]
pub struct Jacobians {
    /// Samples B.
    pub batch: usize,
    /// Classes D.
    pub classes: usize,
    /// Parameters P.
    pub params: usize,
    /// Logits `[B·D]`.
    pub logits: Vec<f64>,
    /// Softmax probabilities `[B·D]`.
    pub probs: Vec<f64>,
    /// ∂logit_d(x_i)/∂w, row `i·D + d` of `[B·D·P]`.
    pub jac: Vec<f64>,
    /// ∂p_d(x_i)/∂w = (Λ_i J_i)_d, the same layout.
    out_jac: Vec<f64>,
}

/// The per-class GP marginals of a batch (each `[B·D]`, row-major).
#[derive(Debug, Clone, PartialEq)]
pub struct Marginals {
    /// Classes D.
    pub classes: usize,
    /// Means m_d(x_i) = p_d(x_i).
    pub mean: Vec<f64>,
    /// Kernel variances k_d(x_i, x_i) = (ΛJ)_d Σ (ΛJ)_dᵀ.
    pub var: Vec<f64>,
    /// Predictive noise Λ^(d,d) = p_d (1 − p_d) (Eq. 5.6's added term).
    pub noise: Vec<f64>,
}

impl Jacobians {
    /// ∂logit_d(x_i)/∂w.
    pub fn row(&self, i: usize, d: usize) -> &[f64] {
        let q = i * self.classes + d;
        &self.jac[q * self.params..(q + 1) * self.params]
    }

    /// ∂p_d(x_i)/∂w = (Λ_i J_i)_d = p_d (J_d − Σ_k p_k J_k).
    pub fn output_row(&self, i: usize, d: usize) -> &[f64] {
        let q = i * self.classes + d;
        &self.out_jac[q * self.params..(q + 1) * self.params]
    }

    fn compute_output_jacobians(&self) -> Vec<f64> {
        let (d, p) = (self.classes, self.params);
        let mut out = vec![0f64; self.jac.len()];
        let mut mean = vec![0f64; p];
        for i in 0..self.batch {
            let pr = &self.probs[i * d..(i + 1) * d];
            mean.fill(0.0);
            for (k, &pk) in pr.iter().enumerate() {
                for (m, &j) in mean.iter_mut().zip(self.row(i, k)) {
                    *m += pk * j;
                }
            }
            for (k, &pk) in pr.iter().enumerate() {
                let q = i * d + k;
                for ((o, &j), &m) in out[q * p..(q + 1) * p]
                    .iter_mut()
                    .zip(self.row(i, k))
                    .zip(&mean)
                {
                    *o = pk * (j - m);
                }
            }
        }
        out
    }

    /// Σ_i diag(J_iᵀ Λ_i J_i) (the diagonal generalised Gauss–Newton):
    /// Σ_i [Σ_d p_d J_d² − (Σ_d p_d J_d)²] per parameter.
    pub fn ggn_diagonal(&self) -> Vec<f64> {
        let (d, p) = (self.classes, self.params);
        let mut g = vec![0f64; p];
        let mut mean = vec![0f64; p];
        for i in 0..self.batch {
            let pr = &self.probs[i * d..(i + 1) * d];
            mean.fill(0.0);
            for (k, &pk) in pr.iter().enumerate() {
                for ((gv, m), &j) in g.iter_mut().zip(mean.iter_mut()).zip(self.row(i, k)) {
                    *gv += pk * j * j;
                    *m += pk * j;
                }
            }
            for (gv, m) in g.iter_mut().zip(&mean) {
                *gv -= m * m;
            }
        }
        g
    }

    /// The diagonal posterior precision δ₀ + Σ_i diag(J_iᵀ Λ_i J_i) (Eq. 5.4)
    /// with prior precision `delta0`.
    pub fn posterior_precision(&self, delta0: f64) -> Vec<f64> {
        self.ggn_diagonal()
            .into_iter()
            .map(|g| g + delta0)
            .collect()
    }

    /// The per-class marginals under the diagonal posterior with precision
    /// `precision` (from [`Jacobians::posterior_precision`], of this batch
    /// or another).
    pub fn marginals(&self, precision: &[f64]) -> Marginals {
        let n = self.batch * self.classes;
        let var = (0..n)
            .map(|q| {
                self.out_jac[q * self.params..(q + 1) * self.params]
                    .iter()
                    .zip(precision)
                    .map(|(g, s)| g * g / s)
                    .sum()
            })
            .collect();
        Marginals {
            classes: self.classes,
            mean: self.probs.clone(),
            var,
            noise: self.probs.iter().map(|p| p * (1.0 - p)).collect(),
        }
    }

    /// The per-class kernel matrices K_d (`D` matrices of `B × B`,
    /// row-major) under the diagonal posterior with precision `precision`,
    /// plus `jitter`·I.
    pub fn kernels(&self, precision: &[f64], jitter: f64) -> Vec<Vec<f64>> {
        let (b, d, p) = (self.batch, self.classes, self.params);
        (0..d)
            .map(|k| {
                // K = (G Σ) Gᵀ with G's rows the class-k rows of out_jac.
                let mut scaled = vec![0f64; b * p];
                for i in 0..b {
                    for ((s, g), v) in scaled[i * p..(i + 1) * p]
                        .iter_mut()
                        .zip(self.output_row(i, k))
                        .zip(precision)
                    {
                        *s = g / v;
                    }
                }
                let mut m = vec![0f64; b * b];
                matmul(
                    b,
                    b,
                    p,
                    &mut m,
                    b,
                    false,
                    &scaled,
                    (p, 1),
                    &self.out_jac[k * p..],
                    (1, d * p),
                );
                // Exactly symmetric (the product's rounding need not be).
                for i in 0..b {
                    for j in 0..i {
                        let v = 0.5 * (m[i * b + j] + m[j * b + i]);
                        m[i * b + j] = v;
                        m[j * b + i] = v;
                    }
                    m[i * b + i] += jitter;
                }
                m
            })
            .collect()
    }
}

/// How the surprise between two GP marginals N(m₀, v₀) and N(m₁, v₁) is
/// measured (per sample and class).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Surprise {
    /// 2-Wasserstein, squared: (m₁ − m₀)² + (√v₁ − √v₀)² (FDA, Eq. 5.8 in 1-D).
    Wasserstein,
    /// Symmetrised KL: KL(0‖1) + KL(1‖0) (FRCL's surprise).
    SymmetricKl,
    /// Euclidean between the means, squared: (m₁ − m₀)² (FROMP's surprise).
    Euclidean,
}

impl Surprise {
    /// The names in config files.
    pub const NAMES: &'static str = "wasserstein, symmetric_kl, euclidean";

    /// The surprise between N(m0, v0) and N(m1, v1) (variances ≥ 0; the
    /// KL takes them floored at 1e-12).
    pub fn between(self, m0: f64, v0: f64, m1: f64, v1: f64) -> f64 {
        match self {
            Surprise::Wasserstein => {
                (m1 - m0).powi(2) + (v1.max(0.0).sqrt() - v0.max(0.0).sqrt()).powi(2)
            }
            Surprise::SymmetricKl => {
                let (a, b) = (v0.max(1e-12), v1.max(1e-12));
                let dm = (m1 - m0).powi(2);
                // KL(N0‖N1) + KL(N1‖N0) = ½[(a + dm)/b + (b + dm)/a] − 1.
                0.5 * ((a + dm) / b + (b + dm) / a) - 1.0
            }
            Surprise::Euclidean => (m1 - m0).powi(2),
        }
    }
}
