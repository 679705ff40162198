//! CartPole seen through pixels: a wrapper that renders CartPole's state to a
//! small greyscale image and stacks the last few frames, so an image-based
//! learner (the conv encoders of `nsrl_agents::conv`) can be trained and
//! tested without ViZDoom or a GPU renderer.
//!
//! The picture is drawn natively (no window, no Pygame): black background, the
//! cart as a white rectangle whose horizontal position maps `x ∈ [−2.4, 2.4]`
//! onto the image width, and the pole as a grey two-pixel-wide segment from
//! the cart's top at angle `θ` from vertical (positive θ leans right). Only
//! positions are drawn; velocities are visible through the frame stack.
//!
//! Observation: a `Box` in `[0, 1]` of shape `[height, width, frames]`
//! (H × W × C, nsrl's image convention), newest frame last. Rewards,
//! termination, hidden parameters and schedules are the wrapped env's.
//!
//! ```
//! use nsrl_envs::classic::cartpole::CartPole;
//! use nsrl_envs::pixels::CartPolePixels;
//! use nsrl_envs::{Action, Env};
//! let mut env = CartPolePixels::new(CartPole::new(0), 32, 48, 2).unwrap();
//! let (obs, _) = env.reset(Some(1)).unwrap();
//! assert_eq!(obs.len(), 32 * 48 * 2);
//! let step = env.step(&Action::Discrete(1)).unwrap();
//! assert_eq!(step.reward, 1.0);
//! ```

use crate::env::{forward_env, Action, Env, EnvError, Info, Step};
use crate::space::Space;
use std::collections::VecDeque;

/// Pixel value of the cart.
const CART: f32 = 1.0;
/// Pixel value of the pole.
const POLE: f32 = 0.6;
/// Half the cart-position range drawn across the width, m (CartPole's
/// termination threshold).
const X_RANGE: f64 = 2.4;

/// A CartPole (any env whose observation is `[x, ẋ, θ, θ̇]`) rendered to a
/// stack of greyscale frames.
#[derive(Debug, Clone)]
pub struct CartPolePixels<E> {
    inner: E,
    id: String,
    height: usize,
    width: usize,
    frames: VecDeque<Vec<f32>>,
    n_frames: usize,
    space: Space,
}

impl<E: Env> CartPolePixels<E> {
    /// Wraps `inner`, rendering `height × width` frames (each in 16..=256)
    /// and stacking the last `frames` (1..=8) of them.
    pub fn new(inner: E, height: usize, width: usize, frames: usize) -> Result<Self, EnvError> {
        let bad = |what: &str, v: usize, allowed: &str| {
            Err(EnvError::Config(format!(
                "pixels: {what} = {v}; allowed {allowed}"
            )))
        };
        if !(16..=256).contains(&height) {
            return bad("height", height, "16..=256");
        }
        if !(16..=256).contains(&width) {
            return bad("width", width, "16..=256");
        }
        if !(1..=8).contains(&frames) {
            return bad("frames", frames, "1..=8");
        }
        match inner.observation_space() {
            Space::Box { low, .. } if low.len() == 4 => {}
            other => {
                return Err(EnvError::Config(format!(
                    "pixels: the wrapped env must observe CartPole's 4-vector [x, x_dot, theta, theta_dot], got {}",
                    other.describe()
                )))
            }
        }
        let id = format!("{}-pixels", inner.id());
        let space = Space::box_uniform(0.0, 1.0, vec![height, width, frames]);
        Ok(Self {
            inner,
            id,
            height,
            width,
            frames: VecDeque::new(),
            n_frames: frames,
            space,
        })
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.inner
    }

    /// Draws one `height × width` frame (row-major, row 0 at the top) of
    /// the state observation `[x, ẋ, θ, θ̇]`.
    pub fn render(&self, state: &[f32]) -> Vec<f32> {
        let (h, w) = (self.height as f64, self.width as f64);
        let mut img = vec![0f32; self.height * self.width];
        let mut put = |r: f64, c: f64, v: f32| {
            let (r, c) = (r.round(), c.round());
            if r >= 0.0 && c >= 0.0 && r < h && c < w {
                img[r as usize * self.width + c as usize] = v;
            }
        };
        let x = (state[0] as f64).clamp(-X_RANGE, X_RANGE);
        let theta = state[2] as f64;
        // Cart centre: x ∈ [−2.4, 2.4] onto columns [0.1 w, 0.9 w].
        let cx = 0.5 * w + x / X_RANGE * 0.4 * w;
        let cart_top = 0.8 * h;
        let (half_w, cart_h) = ((w / 16.0).max(2.0), (h / 12.0).max(2.0));
        let (c0, c1) = ((cx - half_w).round() as i64, (cx + half_w).round() as i64);
        for r in cart_top.round() as i64..(cart_top + cart_h).round() as i64 {
            for c in c0..=c1 {
                put(r as f64, c as f64, CART);
            }
        }
        // Pole: from the cart's top centre, length 0.6 h, two pixels wide.
        let len = 0.6 * h;
        let n = (2.0 * len).ceil() as usize;
        for k in 0..=n {
            let t = k as f64 / n as f64 * len;
            let (r, c) = (cart_top - 1.0 - t * theta.cos(), cx + t * theta.sin());
            put(r, c, POLE);
            put(r, c + 1.0, POLE);
        }
        img
    }

    /// The stacked observation: `[h, w, frames]`, newest frame last.
    fn stacked(&self) -> Vec<f32> {
        let mut out = vec![0f32; self.height * self.width * self.n_frames];
        for (f, frame) in self.frames.iter().enumerate() {
            for (i, &v) in frame.iter().enumerate() {
                out[i * self.n_frames + f] = v;
            }
        }
        out
    }

    /// Starts a stack filled with copies of the first frame.
    fn restart(&mut self, state: &[f32]) -> Vec<f32> {
        let frame = self.render(state);
        self.frames = std::iter::repeat_n(frame, self.n_frames).collect();
        self.stacked()
    }
}

impl<E: Env> Env for CartPolePixels<E> {
    fn id(&self) -> &str {
        &self.id
    }
    fn observation_space(&self) -> &Space {
        &self.space
    }
    forward_env!(inner => action_space, hidden_params, set_param, stage, change_points,
        episodes_started, max_episode_steps, share_schedule_counter);
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
        let (state, info) = self.inner.reset(seed)?;
        Ok((self.restart(&state), info))
    }
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        let step = self.inner.step(action)?;
        let frame = self.render(&step.obs);
        self.frames.pop_front();
        self.frames.push_back(frame);
        Ok(Step {
            obs: self.stacked(),
            ..step
        })
    }
    fn set_state(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        let obs = self.inner.set_state(state)?;
        Ok(self.restart(&obs))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classic::cartpole::CartPole;

    fn env() -> CartPolePixels<CartPole> {
        CartPolePixels::new(CartPole::new(0), 32, 48, 2).unwrap()
    }

    #[test]
    fn upright_pole_is_a_vertical_line_above_the_centred_cart() {
        // Hand calculation for 32×48: cart centre column 24, cart top row
        // 25.6 → rows 26..29; pole from row 24.6 up 19.2 px, columns 24-25.
        let e = env();
        let img = e.render(&[0.0, 0.0, 0.0, 0.0]);
        let at = |r: usize, c: usize| img[r * 48 + c];
        assert_eq!(at(27, 24), CART);
        assert_eq!(at(27, 21), CART);
        assert_eq!(at(20, 24), POLE);
        assert_eq!(at(10, 25), POLE);
        assert_eq!(at(10, 30), 0.0);
        assert_eq!(at(2, 24), 0.0, "pole ends near row 5");
    }

    #[test]
    fn cart_moves_right_and_pole_tilts_with_the_state() {
        let e = env();
        let centre = e.render(&[0.0, 0.0, 0.0, 0.0]);
        let right = e.render(&[1.2, 0.0, 0.0, 0.0]);
        // x = 1.2 → centre column 24 + 0.5·0.4·48 = 33.6.
        assert_eq!(right[27 * 48 + 34], CART);
        assert_eq!(centre[27 * 48 + 34], 0.0);
        // θ = 0.2 rad: tip 19.2 px up the pole is 19.2·sin 0.2 ≈ 3.8 px right.
        let tilt = e.render(&[0.0, 0.0, 0.2, 0.0]);
        let tip_row = (25.6f64 - 1.0 - 19.2 * 0.2f64.cos()).round() as usize;
        assert_eq!(tilt[tip_row * 48 + 28], POLE);
        assert_eq!(centre[tip_row * 48 + 28], 0.0);
    }

    #[test]
    fn frames_stack_newest_last_and_forward_the_inner_env() {
        let mut e = env();
        let (obs, _) = e.reset(Some(3)).unwrap();
        assert!(e.observation_space().contains_obs(&obs));
        // After reset both frames are the same picture.
        assert!(obs.chunks(2).all(|p| p[0] == p[1]));
        let mut differs = false;
        for _ in 0..5 {
            let s = e.step(&Action::Discrete(1)).unwrap();
            assert_eq!(s.reward, 1.0);
            assert!(!s.terminated);
            differs |= s.obs.chunks(2).any(|p| p[0] != p[1]);
        }
        assert!(differs, "pushing right for 5 steps moves the picture");
        assert_eq!(e.hidden_params(), e.inner().hidden_params());
        assert_eq!(e.id(), "cartpole-pixels");
    }

    #[test]
    fn the_schedule_of_the_wrapped_env_is_forwarded_and_shared() {
        use crate::schedule::{Schedule, ScheduledEnv, Stage};
        let s = Schedule::episodes(
            vec![
                Stage::new(&[("gravity", 9.8)]),
                Stage::new(&[("gravity", 20.0)]),
            ],
            vec![2],
            None,
        );
        let inner = ScheduledEnv::new(CartPole::new(0), s).unwrap();
        let mut e = CartPolePixels::new(inner, 32, 48, 1).unwrap();
        assert_eq!(e.change_points(), vec![2]);
        let counter = crate::SharedCounter::new();
        assert!(e.share_schedule_counter(&counter));
        for _ in 0..3 {
            e.reset(None).unwrap();
        }
        assert_eq!(
            (counter.get(), e.stage(), e.episodes_started()),
            (3, 1, Some(3))
        );
    }

    #[test]
    fn bad_sizes_are_config_errors() {
        assert!(CartPolePixels::new(CartPole::new(0), 8, 48, 2).is_err());
        assert!(CartPolePixels::new(CartPole::new(0), 32, 48, 0).is_err());
        assert!(CartPolePixels::new(CartPole::new(0), 32, 512, 2).is_err());
    }
}
