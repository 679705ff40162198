//! FDA's functional regulariser (thesis Eq. 5.14; FROMP's form, SOURCES.md):
//!
//! ```text
//! R(w) = δ · ½ Σ_d (m_{t,d}(w) − m_{c−1,d})ᵀ K_{c−1,d}⁻¹ (m_{t,d}(w) − m_{c−1,d})
//! ```
//!
//! over the M states of a representative memory: m_{t,d}(w) the current
//! policy's probabilities of action d there (a candle graph, so autodiff
//! gives ∇R exactly — SPEC.md §4: Eq. 5.15 is only its approximation),
//! m_{c−1,d} and K_{c−1,d} = (ΛJ)_d Σ (ΛJ)_dᵀ + εI the pre-change policy's
//! means and kernel ([`crate::dnn2gp`]), Σ its diagonal Laplace posterior
//! from the same memory states. No trace term: the thesis's Eq. 5.13 has
//! one, FROMP's regulariser (and Eq. 5.14, which the thesis optimises) has
//! not, and its derivative is ignored anyway.
//!
//! Added to every minibatch's loss through [`UpdateHook::extra_loss`]
//! (PPO minimises −F, so +R).

use candle_core::{DType, Tensor};

use crate::dnn2gp::linalg::spd_inverse;
use crate::dnn2gp::Dnn2Gp;
use crate::error::{AgentError, Result};
use crate::hook::{LossContext, UpdateHook};
use crate::policy::ActorCritic;

/// The regulariser's fixed part: the memory states, the pre-change means
/// and inverse kernels, and δ.
#[derive(Debug, Clone)]
pub struct FunctionalPrior {
    obs: Vec<f32>,
    points: usize,
    classes: usize,
    /// m_{c−1}, `[M·D]` row-major.
    mean: Vec<f32>,
    /// K_{c−1,d}⁻¹, one `M × M` row-major matrix per class.
    kinv: Vec<Vec<f32>>,
    weight: f64,
}

impl FunctionalPrior {
    /// The prior of the policy with flat parameters `theta_prev` on the
    /// `points` memory states `obs` (flat): its posterior precision from
    /// those states with prior precision `prior_precision`, kernels with
    /// `jitter`·I, regulariser weight δ = `weight`.
    pub fn new(
        gp: &Dnn2Gp,
        theta_prev: &[f32],
        obs: &[f32],
        points: usize,
        prior_precision: f64,
        jitter: f64,
        weight: f64,
    ) -> Result<Self> {
        if points == 0 {
            return Err(AgentError::Config {
                field: "memory".into(),
                value: "0 states".into(),
                allowed: "at least one state".into(),
            });
        }
        if !(weight.is_finite() && weight >= 0.0) {
            return Err(AgentError::Config {
                field: "delta".into(),
                value: weight.to_string(),
                allowed: "a finite number ≥ 0".into(),
            });
        }
        let j = gp.jacobians(theta_prev, obs, points)?;
        let prec = j.posterior_precision(prior_precision);
        let kinv = j
            .kernels(&prec, jitter)
            .iter()
            .map(|k| Ok(spd_inverse(k, points)?.iter().map(|&v| v as f32).collect()))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            obs: obs.to_vec(),
            points,
            classes: gp.classes(),
            mean: j.probs.iter().map(|&p| p as f32).collect(),
            kinv,
            weight,
        })
    }

    /// δ.
    pub fn weight(&self) -> f64 {
        self.weight
    }

    /// Memory states M.
    pub fn points(&self) -> usize {
        self.points
    }

    /// R(w) as a candle graph of `vars` (the network's variables).
    pub fn loss(&self, net: &ActorCritic, vars: &[candle_core::Var]) -> Result<Tensor> {
        let dev = net.device();
        let x = net.obs_tensor(&self.obs, self.points)?;
        let logits = net.actor_forward(vars, &x)?;
        let p = candle_nn::ops::softmax(&logits, candle_core::D::Minus1)?;
        let prev = Tensor::from_slice(&self.mean, (self.points, self.classes), dev)?;
        let r = (p - prev)?;
        let mut total = Tensor::zeros((), DType::F32, dev)?;
        for (d, kinv) in self.kinv.iter().enumerate() {
            let rd = r.narrow(1, d, 1)?.contiguous()?;
            let k = Tensor::from_slice(kinv, (self.points, self.points), dev)?;
            let q = rd.t()?.matmul(&k.matmul(&rd)?)?.reshape(())?;
            total = (total + q)?;
        }
        Ok((total * (0.5 * self.weight))?)
    }
}

impl UpdateHook for FunctionalPrior {
    fn adds_loss(&self) -> bool {
        true
    }

    fn extra_loss(&mut self, ctx: &LossContext<'_>) -> Result<Option<Tensor>> {
        Ok(Some(self.loss(ctx.net, ctx.vars)?))
    }
}
