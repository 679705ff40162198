//! The built-in methods, one folder each (options, detector, adapter,
//! presets, the thesis's numbers):
//!
//! | method | detector | adapter |
//! |---|---|---|
//! | [`ppo`] | none | none |
//! | [`darl`] (`darl`, `darl-policy-only`, `darl-episodic-only`) | policy d_c (3σ window) joined with episodic MMD within 3 updates | DARL's gradient constraint |
//! | [`darl_plus`] | nsrl-detect's dynamics-residual detector with confirmation | `reuse`: resumes a recognised world's best learner, on trial (or DARL's direction constraints, `adapter = "constraints"`) |
//! | [`gem`] | true change points (as the thesis runs it) | GEM projection |
//! | [`pcgrad`] | true change points | PCGrad projection off conflicting stored gradients |
//! | [`cagrad`] | true change points | CAGrad's conflict-averse direction |
//! | [`crl_unsup`] | reward moving averages (short − long < threshold) | EWC |
//! | [`odcp`] | Dirichlet likelihood-ratio test | restart |
//! | [`restart`] (`restart-oracle`) | true change points | restart |
//! | [`pc`] | none (continual learning) | Policy Consolidation: a cascade of hidden policies tied by KL |
//! | [`trpo`] | none | none (the TRPO learner, `[method.trpo]`; Chapter 4's baseline) |
//! | [`bgpg`] | none | none (the BGPG learner, `[method.bgpg]`; Chapter 4's baseline) |
//! | [`bada`] | behaviour W₁ permutation test (Alg. 2) | BGPG with repulsion δ·W(P_θ, P_pre) (Eq. 4.9) |
//! | [`bada_plus`] | darl-plus's dynamics-residual detector (on a fixed random conv encoder's features for pixels) | as `bada` |
//! | [`two_sample`] (`perm-kl`, `wmmd`) | k-NN KL / weighted MMD test on BADA's windows | restart |
//! | [`fda`] (`fda`, `fda-r`, `wda`, `frcl`, `fromp`) | DNN2GP surprise (W₂ / sym. KL / Euclidean) + Welch (Alg. 5) | functional regulariser on a representative memory (Eq. 5.14), restart, or weight-space regulariser; BGPG |
//! | [`fda_plus`] | bada-plus's dynamics-residual detector | as `fda` |
//! | [`llcd`] | BOCPD on PlaNet's posterior latents (Alg. 6's window rule) | KL of the posterior towards BOCPD's predictive (Eq. 6.12–6.14) |
//! | [`planet`] | none | none (the PlaNet learner, `[method.planet]`; Chapter 6's baseline) |
//!
//! Any method with a detector also runs in **oracle mode** with the suffix
//! `-oracle` (`darl-oracle`, `crl-unsup-oracle`, ...): the detector is
//! bypassed and a change is declared at every true change point. They are
//! registered in [`crate::registry::Registry::builtin`].

pub mod bada;
pub mod bada_plus;
pub mod bgpg;
pub mod cagrad;
pub mod crl_unsup;
pub mod darl;
pub mod darl_plus;
pub mod fda;
pub mod fda_plus;
pub mod gem;
pub mod llcd;
pub mod memory;
pub mod odcp;
pub mod pc;
pub mod pcgrad;
pub mod planet;
pub mod ppo;
pub mod restart;
pub mod surgery;
#[cfg(test)]
pub mod testing;
pub mod trpo;
pub mod two_sample;
