//! TRPO's minibatch loss as hooks and adapters see it ([`TrpoLoss`]): the
//! policy loss `−mean(Â · r)` and its gradient on the actor's entries.

use super::natural::{critic_loss, PolicyBatch};
use crate::error::{AgentError, Result};
use crate::loss::{LossGrad, MinibatchLoss};
use crate::policy::ActorCritic;
use crate::rollout::Minibatch;

/// The loss a TRPO learner exposes through [`MinibatchLoss`] (for
/// adapters that evaluate "the learner's loss" at other parameters or on
/// other minibatches: DARL's `g_k`, GEM's memories).
///
/// `loss` = `policy_loss` = `−mean(Â · π(a|s)/π_old(a|s))` (advantages
/// normalised over the minibatch when `normalize_advantage`), and `grad` is
/// its gradient: the critic's entries are 0, as in the gradient the hook
/// sees during [`super::Trpo::update`] (the critic is trained by its own
/// Adam steps, which no hook sees). `value_loss` (the critic's squared
/// error), `entropy` and `approx_kl` (`mean((r − 1) − ln r)`) are reported
/// for information; `clip_fraction` is 0 (TRPO does not clip).
#[derive(Debug, Clone)]
pub struct TrpoLoss {
    net: ActorCritic,
    normalize_advantage: bool,
    image: Option<(usize, usize, usize)>,
}

impl TrpoLoss {
    /// The loss of `net`; `image` is the observations' `(H, W, C)` when
    /// `net` has an image encoder.
    pub fn new(
        net: ActorCritic,
        normalize_advantage: bool,
        image: Option<(usize, usize, usize)>,
    ) -> Self {
        TrpoLoss {
            net,
            normalize_advantage,
            image,
        }
    }

    /// The network.
    pub fn net(&self) -> &ActorCritic {
        &self.net
    }
}

impl MinibatchLoss for TrpoLoss {
    fn loss_and_grad(&self, params: &[f32], mb: &Minibatch) -> Result<LossGrad> {
        let n = self.net.layout().len();
        if params.len() != n {
            return Err(AgentError::Length {
                what: "parameter vector".into(),
                expected: n,
                got: params.len(),
            });
        }
        if mb.is_empty() {
            return Err(AgentError::Length {
                what: "minibatch".into(),
                expected: 1,
                got: 0,
            });
        }
        let pb = PolicyBatch::new(&self.net, mb, self.normalize_advantage, self.image);
        let d = pb.dists(params)?;
        let lp = pb.log_probs(&d);
        let surrogate = pb.surrogate(&lp);
        let grad = pb.surrogate_loss_grad(params, &d, &lp)?;
        let r = pb.ratios(&lp);
        let approx_kl = r.iter().map(|&x| (x - 1.0) - x.ln()).sum::<f64>() / r.len() as f64;
        Ok(LossGrad {
            loss: -surrogate,
            policy_loss: -surrogate,
            value_loss: critic_loss(&self.net, params, mb)?,
            entropy: pb.entropy(&d),
            approx_kl,
            clip_fraction: 0.0,
            grad,
        })
    }
}
