//! dm_control's reward for the cartpole `balance` and `swingup` tasks (the
//! smooth, non-sparse variant both tasks use), with the pieces of
//! `dm_control.utils.rewards.tolerance` it needs.
//!
//! `Balance._get_reward(sparse=False)` is the product of four factors, each
//! in `[0, 1]`:
//!
//! * `upright = (cos θ + 1) / 2`;
//! * `centered = (1 + tolerance(x, margin=2)) / 2` (Gaussian sigmoid);
//! * `small_control = (4 + tolerance(u, margin=1, value_at_margin=0,
//!   sigmoid='quadratic')) / 5`;
//! * `small_velocity = (1 + tolerance(θ̇, margin=5)) / 2` (Gaussian).
//!
//! `tolerance` here always has `bounds = (0, 0)`, so it is 1 at 0 and
//! decays with `|x| / margin`; the Gaussian reaches `value_at_margin = 0.1`
//! at the margin. The reward is evaluated after the physics step, on the new
//! state and the control just applied.

/// dm_control's default `value_at_margin` (0.1).
pub const VALUE_AT_MARGIN: f64 = 0.1;

/// `rewards.tolerance(x, bounds=(0, 0), margin, sigmoid='gaussian',
/// value_at_margin)` for `margin > 0`.
pub fn tolerance_gaussian(x: f64, margin: f64, value_at_margin: f64) -> f64 {
    if x == 0.0 {
        return 1.0;
    }
    let d = x.abs() / margin;
    let scale = (-2.0 * value_at_margin.ln()).sqrt();
    let xs = d * scale;
    (-0.5 * (xs * xs)).exp()
}

/// `rewards.tolerance(x, bounds=(0, 0), margin, sigmoid='quadratic',
/// value_at_margin)` for `margin > 0` and `value_at_margin < 1`.
pub fn tolerance_quadratic(x: f64, margin: f64, value_at_margin: f64) -> f64 {
    if x == 0.0 {
        return 1.0;
    }
    let d = x.abs() / margin;
    let scale = (1.0 - value_at_margin).sqrt();
    let xs = d * scale;
    if xs.abs() < 1.0 {
        1.0 - xs * xs
    } else {
        0.0
    }
}

/// The four factors of the smooth cartpole reward, for logging and tests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardTerms {
    /// `(cos θ + 1) / 2`.
    pub upright: f64,
    /// `(1 + tolerance(x, margin=2)) / 2`.
    pub centered: f64,
    /// `(4 + tolerance(u, margin=1, quadratic, value_at_margin=0)) / 5`.
    pub small_control: f64,
    /// `(1 + tolerance(θ̇, margin=5)) / 2`.
    pub small_velocity: f64,
}

impl RewardTerms {
    /// The terms at cart position `x`, pole-angle cosine `cos_theta`, pole
    /// angular velocity `theta_dot` and control `u`.
    pub fn new(x: f64, cos_theta: f64, theta_dot: f64, u: f64) -> Self {
        RewardTerms {
            upright: (cos_theta + 1.0) / 2.0,
            centered: (1.0 + tolerance_gaussian(x, 2.0, VALUE_AT_MARGIN)) / 2.0,
            small_control: (4.0 + tolerance_quadratic(u, 1.0, 0.0)) / 5.0,
            small_velocity: (1.0 + tolerance_gaussian(theta_dot, 5.0, VALUE_AT_MARGIN)) / 2.0,
        }
    }

    /// The reward: `upright · small_control · small_velocity · centered`
    /// (dm_control's order of multiplication).
    pub fn reward(&self) -> f64 {
        self.upright * self.small_control * self.small_velocity * self.centered
    }
}

/// dm_control's smooth cartpole reward (both `balance` and `swingup`).
pub fn smooth_reward(x: f64, cos_theta: f64, theta_dot: f64, u: f64) -> f64 {
    RewardTerms::new(x, cos_theta, theta_dot, u).reward()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tolerance_values_by_hand() {
        // Gaussian reaches value_at_margin at the margin.
        assert!((tolerance_gaussian(2.0, 2.0, 0.1) - 0.1).abs() < 1e-15);
        assert!((tolerance_gaussian(-5.0, 5.0, 0.1) - 0.1).abs() < 1e-15);
        assert_eq!(tolerance_gaussian(0.0, 2.0, 0.1), 1.0);
        // Quadratic with value 0 at the margin: 1 - u².
        assert_eq!(tolerance_quadratic(0.5, 1.0, 0.0), 0.75);
        assert_eq!(tolerance_quadratic(-1.0, 1.0, 0.0), 0.0);
    }

    #[test]
    fn upright_centred_still_and_idle_is_the_maximum() {
        assert_eq!(smooth_reward(0.0, 1.0, 0.0, 0.0), 1.0);
        // Hanging down: upright = 0.
        assert_eq!(smooth_reward(0.0, -1.0, 0.0, 0.0), 0.0);
        // Full control costs a fifth.
        assert!((smooth_reward(0.0, 1.0, 0.0, 1.0) - 0.8).abs() < 1e-15);
    }
}
