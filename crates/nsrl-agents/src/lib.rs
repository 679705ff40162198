//! # nsrl-agents
//!
//! Learners (PPO first), networks, flat-gradient plumbing, checkpoints and
//! adapters on candle.
//!
//! * [`ppo`]: PPO with SB3/CleanRL/thesis presets and the stepwise API
//!   (`collect` → `update(hook)`) that the thesis's methods build on;
//! * [`trpo`]: TRPO as sb3-contrib (natural-gradient step: analytic
//!   Fisher-vector products, conjugate gradient, KL line search);
//! * [`bgpg`]: Behaviour-Guided Policy Gradient (PPO's update with a
//!   Wasserstein trust region on trajectory embeddings, as score shaping
//!   from exact dual potentials) and the embeddings Φ;
//! * [`dnn2gp`]: the categorical policy as a Gaussian process (per-sample
//!   Jacobians, Laplace posterior, marginals, kernels, surprise; FDA);
//! * [`learner`]: the [`Learner`] trait the generic gradient-method driver
//!   runs (PPO implements it), with [`UpdateStats`] and the LR horizon;
//! * [`loss`]: [`MinibatchLoss`], a learner's loss evaluated at any
//!   parameters, and its result [`LossGrad`];
//! * [`hook`]: how an adapter sees and rewrites each minibatch's flat
//!   gradient, or adds a loss term;
//! * [`adapters`]: DARL, GEM, EWC, and a quadratic (L2/EWC) loss penalty;
//! * [`layout`]: parameters and gradients as one flat vector of named
//!   tensors; per-layer norms and DARL's `d_c`;
//! * [`policy`]: MLP actor (categorical / diagonal Gaussian) and critic;
//! * [`rollout`]: rollout buffer and GAE(λ);
//! * [`sac`]: Soft Actor-Critic (SB3's defaults; discrete actions after
//!   Christodoulou 2019) with its replay buffer and hand-written gradients;
//! * [`fused`]: the hand-written PPO gradient of an MLP (the fast engine);
//! * [`adam`], [`init`], [`fast_tanh`]: optimizer, orthogonal
//!   initialisation, a fast `tanh` op;
//! * [`checkpoint`]: safetensors weights + optimizer + RNG + config;
#![warn(missing_docs)]

pub mod adam;
pub mod adapters;
pub mod bgpg;
pub mod checkpoint;
pub mod conv;
pub mod dnn2gp;
pub mod error;
pub mod fast_tanh;
pub mod fused;
pub mod hook;
pub mod init;
pub mod layout;
pub mod learner;
pub mod loss;
pub mod planet;
pub mod policy;
pub mod ppo;
pub mod rollout;
pub mod sac;
pub mod trpo;

pub use error::{AgentError, Result};
pub use hook::{NoHook, UpdateHook};
pub use learner::Learner;
pub use loss::{LossGrad, MinibatchLoss};
pub use ppo::{Ppo, PpoConfig, UpdateStats};

/// Makes candle's CPU kernels use one thread (sets `RAYON_NUM_THREADS=1`
/// unless the user set it), so a learner's speed and numbers do not depend
/// on the machine's core count. Call once at program start, before any
/// other thread exists (the `nsrl` binary and the tests do).
///
/// candle reads `RAYON_NUM_THREADS` on every matmul to choose gemm's
/// parallelism; there is no per-call API, hence the environment variable.
pub fn single_threaded() {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY-relevant note: setting the environment is only sound while
        // no other thread reads it; callers do this first thing in `main`.
        std::env::set_var("RAYON_NUM_THREADS", "1");
    }
}
