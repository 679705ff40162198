//! Which one-step model darl-plus tests transitions against, by the
//! observation and action spaces ([`ObsModel::resolve`]).

use nsrl_detect::detectors::cell_residual::MAX_FLAGS;
use nsrl_envs::Space;
use serde::{Deserialize, Serialize};

/// The one-step model darl-plus tests transitions against (`model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ObsModel {
    /// Chosen by the observation space ([`ObsModel::resolve`]).
    #[default]
    Auto,
    /// The linear residual model (`dynamics-residual`): state vectors.
    Linear,
    /// The transition table (`transition-table`): discrete observations.
    Table,
    /// A least-squares model per cell (the discrete action and the flag
    /// bits of s and s′: `cell-residual`): state vectors whose dynamics
    /// switch with contacts (LunarLander's legs).
    Cells,
    /// The linear residual model on a fixed conv encoder's features,
    /// episodes pooled ([`EncodedDetector`]): images.
    Image,
}

/// A box of shape h × w × c with at least this many pixels (h·w) is an
/// image, not a grid of symbols (32 × 32: CIFAR's size; MiniGrid's view has
/// 49, ViZDoom's frames 5 120).
pub const IMAGE_MIN_PIXELS: usize = 32 * 32;

/// Whether `obs` holds discrete observations: a `Discrete` or
/// `MultiDiscrete` space, or a box of shape h × w × c with h·w <
/// [`IMAGE_MIN_PIXELS`] whose bounds are finite integers.
pub fn discrete_observations(obs: &Space) -> bool {
    match obs {
        Space::Discrete { .. } | Space::MultiDiscrete { .. } => true,
        Space::Box { low, high, shape } => {
            shape.len() == 3
                && shape[0] * shape[1] < IMAGE_MIN_PIXELS
                && low
                    .iter()
                    .chain(high)
                    .all(|v| v.is_finite() && v.fract() == 0.0)
        }
    }
}

/// The flag components of a state vector: those whose bounds are exactly
/// [0, 1] (LunarLander's two leg contacts); empty for other spaces, and
/// when there are more than [`MAX_FLAGS`] (a box of fractions, not flags).
pub fn flag_components(obs: &Space) -> Vec<usize> {
    let Space::Box { low, high, shape } = obs else {
        return Vec::new();
    };
    if shape.len() != 1 {
        return Vec::new();
    }
    let flags: Vec<usize> = (0..low.len())
        .filter(|&i| low[i] == 0.0 && high[i] == 1.0)
        .collect();
    if flags.len() > MAX_FLAGS {
        Vec::new()
    } else {
        flags
    }
}

impl ObsModel {
    /// The model for `obs` and `act`: `auto` is `table` on
    /// [`discrete_observations`], `image` on other boxes of shape
    /// h × w × c, `cells` on state vectors with [`flag_components`] and a
    /// discrete action (a hybrid system: its dynamics switch with the
    /// flags and the action), `linear` otherwise (CartPole).
    pub fn resolve(self, obs: &Space, act: &Space) -> ObsModel {
        match (self, obs) {
            (ObsModel::Auto, _) if discrete_observations(obs) => ObsModel::Table,
            (ObsModel::Auto, Space::Box { shape, .. }) if shape.len() == 3 => ObsModel::Image,
            (ObsModel::Auto, _)
                if matches!(act, Space::Discrete { .. }) && !flag_components(obs).is_empty() =>
            {
                ObsModel::Cells
            }
            (ObsModel::Auto, _) => ObsModel::Linear,
            (m, _) => m,
        }
    }
}
