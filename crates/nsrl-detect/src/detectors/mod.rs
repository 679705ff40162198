//! Every detector, one file each. Each has a config `XConfig` (serde,
//! `deny_unknown_fields`, `Default` = the documented defaults, `check()`
//! naming the bad field and its range, `build(seed)`), a typed `update`, the
//! river-style `drift_detected()` / `last_decision()` / `reset()`, and the
//! row-based [`crate::Detector`] interface.
//!
//! | id | type | input (typed / rows) |
//! |---|---|---|
//! | `policy-distance` | [`policy_distance::PolicyDistance`] | d_c per update / one column |
//! | `mmd` | [`mmd::EpisodicMmd`] | one episode's states / `episode, s…` |
//! | `behaviour-w1` | [`behaviour_w1::BehaviourW1`] | one update's trajectory embeddings / `update, z…` |
//! | `surprise-welch` | [`surprise_welch::SurpriseWelch`] | one update's surprise samples / `update, S` |
//! | `bocpd` | [`bocpd::BocpdDetector`] | a vector per step / `x…` |
//! | `crl-unsup` | [`crl_unsup::CrlUnsup`] | reward per update / one column |
//! | `odcp` | [`odcp::Odcp`] | a vector per step / `x…` |
//! | `wmmd` | [`wmmd::Wmmd`] | a vector per step / `x…` |
//! | `perm-kl` | [`perm_kl::PermKl`] | a vector per step / `x…` |
//! | `cusum` | [`cusum::Cusum`] | a scalar / one column |
//! | `page-hinkley` | [`page_hinkley::PageHinkley`] | a scalar / one column |
//! | `adwin` | [`adwin::Adwin`] | a scalar / one column |
//! | `dynamics-residual` | [`dynamics_residual::DynamicsResidual`] | one episode's transitions / `episode, s…, a…, s′…` |

pub mod adwin;
pub mod behaviour_w1;
pub mod bocpd;
pub mod crl_unsup;
pub mod cusum;
pub mod dynamics_residual;
pub mod mmd;
pub mod odcp;
pub mod page_hinkley;
pub mod perm_kl;
pub mod policy_distance;
pub mod surprise_welch;
mod two_window;
pub mod wmmd;
