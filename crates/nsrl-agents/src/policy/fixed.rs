//! A fixed random image encoder (`bada-plus` on pixels): the thesis's
//! 4-conv 3×3×16 encoder ([`crate::conv::ThesisEncoder`], through
//! [`ActorCritic`]) with seeded random weights that are never trained, its
//! head giving `features` tanh values per frame.
//!
//! Why fixed: a dynamics-residual detector asks whether P(z′ | z, a) changed; a
//! feature map that learned with the policy would move by itself and look
//! like a change. A random conv net keeps what the frames show (edges,
//! textures, brightness) in a space that stays put for the whole run.
//! Byte frames are divided by 255 first (the encoder does it, as for the
//! policy) so the random features do not saturate.

use candle_core::Tensor;
use nsrl_envs::Space;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::Result;
use crate::policy::{Activation, ActorCritic, EncoderKind, NetConfig};

/// Seeded random conv features of frames.
pub struct FixedEncoder {
    net: ActorCritic,
    obs_dim: usize,
    features: usize,
}

impl FixedEncoder {
    /// An encoder for frames of `obs` (an image box) giving `features`
    /// values each, its weights drawn from `seed`.
    pub fn new(obs: &Space, act: &Space, features: usize, seed: u64) -> Result<Self> {
        let cfg = NetConfig {
            activation: Activation::Tanh,
            encoder: EncoderKind::Thesis,
            encoder_features: features,
            ..NetConfig::default()
        };
        let net = ActorCritic::new(&cfg, obs, act)?;
        let theta = net.init_params(&mut ChaCha8Rng::seed_from_u64(seed));
        // Loads the encoder's weights (they stay loaded: nothing trains them).
        net.vars(&theta)?;
        Ok(Self {
            net,
            obs_dim: obs.flat_dim(),
            features,
        })
    }

    /// The features of each frame (rows of `obs_dim` values, 0–255; each
    /// row must have `obs_dim` values).
    pub fn encode(&self, frames: &[Vec<f64>]) -> Result<Vec<Vec<f64>>> {
        if frames.is_empty() {
            return Ok(Vec::new());
        }
        let flat: Vec<f32> = frames
            .iter()
            .flat_map(|f| f.iter().map(|&x| x as f32))
            .collect();
        let x = Tensor::from_vec(flat, (frames.len(), self.obs_dim), self.net.device())?;
        let v: Vec<Vec<f32>> = self.net.torso(&x)?.to_vec2()?;
        Ok(v.into_iter()
            .map(|r| r.into_iter().map(f64::from).collect())
            .collect())
    }

    /// Values per encoded frame.
    pub fn features(&self) -> usize {
        self.features
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spaces() -> (Space, Space) {
        (
            Space::Box {
                low: vec![0.0; 64 * 80],
                high: vec![255.0; 64 * 80],
                shape: vec![64, 80, 1],
            },
            Space::Discrete { n: 3, start: 0 },
        )
    }

    /// Same seed, same features; the features tell a bright frame from a
    /// dark one; they lie in (−1, 1) (tanh).
    #[test]
    fn seeded_features_of_frames() {
        let (o, a) = spaces();
        let e = FixedEncoder::new(&o, &a, 16, 7).unwrap();
        let frames: Vec<Vec<f64>> = [200.0, 40.0]
            .iter()
            .map(|&v| (0..64 * 80).map(|i| v + (i % 7) as f64).collect())
            .collect();
        let z = e.encode(&frames).unwrap();
        assert_eq!((z.len(), z[0].len(), e.features()), (2, 16, 16));
        assert!(z.iter().flatten().all(|v| v.abs() < 1.0));
        assert_ne!(z[0], z[1]);
        let again = FixedEncoder::new(&o, &a, 16, 7).unwrap();
        assert_eq!(again.encode(&frames).unwrap(), z);
        let other = FixedEncoder::new(&o, &a, 16, 8).unwrap();
        assert_ne!(other.encode(&frames).unwrap(), z);
        assert!(e.encode(&[]).unwrap().is_empty());
    }
}
