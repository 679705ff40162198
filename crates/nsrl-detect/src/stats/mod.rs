//! Two-sample statistics and tests, each verified against a named reference
//! on committed vectors (`scripts/gen_detect_reference.py`,
//! `crates/nsrl-detect/tests/data/`).
//!
//! | module | statistic | reference |
//! |---|---|---|
//! | [`mmd`] | unbiased MMD² with an RBF kernel, median heuristic | direct NumPy evaluation |
//! | [`ot`] | Wasserstein-1 and -2 by exact optimal transport | POT `ot.emd2` |
//! | [`welch`] | Welch's t-test | `scipy.stats.ttest_ind(equal_var=False)` |
//! | [`knn_kl`] | k-NN estimate of KL divergence | NumPy/SciPy `cKDTree` evaluation |
//! | [`dirichlet`] | Dirichlet likelihood-ratio change statistic (ODCP) | NumPy fixed point + `scipy.special` |
//! | [`wmmd`] | weighted MMD² | direct NumPy evaluation |
//! | [`bocpd`] | Bayesian online change-point detection | NumPy/SciPy recursion (`scipy.stats.t`) |
//! | [`sigma`] | the ±3σ sliding-window outlier test | hand calculation |
//! | [`permutation`] | permutation p-values, plain or grouped (block) | validity tests under the null |

pub mod bocpd;
pub mod dirichlet;
pub mod knn_kl;
pub mod mmd;
pub mod ot;
pub mod permutation;
pub mod sigma;
pub mod welch;
pub mod wmmd;

pub use permutation::{Groups, TestResult};
