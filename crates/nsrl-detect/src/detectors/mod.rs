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
//! | `cell-residual` | [`cell_residual::CellResidual`] | one episode's transitions (a discrete action) / `episode, s…, a, s′…` |
//! | `transition-table` | [`transition_table::TransitionTable`] | one episode's transitions (discrete observations) / `episode, s…, a…, s′…` |

/// Adds the river-style inherent `drift_detected()` and `last_decision()`
/// (both documented) to a detector type that keeps its last decision in a
/// `last: Decision` field.
macro_rules! decision_accessors {
    ($ty:ident) => {
        impl $ty {
            /// Whether the last update declared a change.
            pub fn drift_detected(&self) -> bool {
                self.last.changed
            }

            /// The last decision.
            pub fn last_decision(&self) -> $crate::decision::Decision {
                self.last
            }
        }
    };
}

/// Implements [`crate::Detector`] for a detector type that has a
/// `last: Decision` field and an inherent `reset`: `$id` is the command-line
/// id, `$structure` a [`crate::Structure`] variant, `$width` the
/// [`crate::Detector::width`], and `|this, rows| update` feeds one update's
/// rows to the typed `update`.
macro_rules! impl_detector {
    ($ty:ident, $id:literal, $structure:ident, $width:expr, |$this:ident, $rows:ident| $update:expr) => {
        impl $crate::decision::Detector for $ty {
            fn id(&self) -> &'static str {
                $id
            }
            fn structure(&self) -> $crate::decision::Structure {
                $crate::decision::Structure::$structure
            }
            fn width(&self) -> Option<usize> {
                $width
            }
            fn update_rows(
                &mut self,
                $rows: &[Vec<f64>],
            ) -> $crate::error::Result<$crate::decision::Decision> {
                let $this = self;
                $update
            }
            fn last_decision(&self) -> $crate::decision::Decision {
                self.last
            }
            fn reset(&mut self) {
                $ty::reset(self)
            }
        }
    };
}

/// Implements [`crate::Detector`] for a [`crate::Structure::PerRow`] detector
/// that has a `last: Decision` field and inherent `update` and `reset`
/// methods; `$id` is the command-line id.
///
/// * `per_row_detector!(Type, "id", scalar)`: one column per row (width 1),
///   fed to `update(&mut self, x: f64) -> Decision`.
/// * `per_row_detector!(Type, "id", vector)`: any width (fixed by the first
///   row), fed to `update(&mut self, x: &[f64]) -> Result<Decision>`.
macro_rules! per_row_detector {
    ($ty:ident, $id:literal, scalar) => {
        impl_detector!($ty, $id, PerRow, Some(1), |this, rows| Ok(
            this.update($crate::decision::scalar($id, rows)?)
        ));
    };
    ($ty:ident, $id:literal, vector) => {
        impl_detector!($ty, $id, PerRow, None, |this, rows| this
            .update($crate::decision::one_row($id, rows)?));
    };
}

/// Implements [`crate::Detector`] for a [`crate::Structure::PerEpisode`]
/// detector of any width that has a `last: Decision` field and an inherent
/// `reset`; `$id` is the command-line id.
///
/// * `per_episode_detector!(Type, "id")`: an update's rows are fed to
///   `update(&mut self, rows: &[Vec<f64>]) -> Result<Decision>`.
/// * `per_episode_detector!(Type, "id", |this, rows| update)`: fed as the
///   expression says.
macro_rules! per_episode_detector {
    ($ty:ident, $id:literal) => {
        impl_detector!($ty, $id, PerEpisode, None, |this, rows| this.update(rows));
    };
    ($ty:ident, $id:literal, |$this:ident, $rows:ident| $update:expr) => {
        impl_detector!($ty, $id, PerEpisode, None, |$this, $rows| $update);
    };
}

pub mod adwin;
pub mod behaviour_w1;
pub mod bocpd;
pub mod cell_residual;
pub mod crl_unsup;
pub mod cusum;
pub mod dynamics_residual;
pub mod mmd;
pub mod odcp;
pub mod page_hinkley;
pub mod perm_kl;
pub mod policy_distance;
pub mod surprise_welch;
pub mod transition_table;
mod two_window;
pub mod wmmd;
