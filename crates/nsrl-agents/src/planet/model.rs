//! PlaNet's world model: the conv encoder, the [`Rssm`], the conv decoder
//! and the reward model, their variables in one `VarMap`, and the training
//! loss of one batch of sequences (Kaixhin/PlaNet's `main.py`):
//!
//! * observation loss: squared error summed over the pixels of each
//!   reconstructed `o_t` from `(h_t, s_t)`, averaged over steps and sequences;
//! * reward loss: squared error of `r̂(h_t, s_t)` against `r_{t−1}`, averaged,
//!   times `reward_scale`;
//! * KL loss: `max(KL(q(s_t | h_t, e_t) ‖ p(s_t | h_t)), free_nats)` per step
//!   (summed over the state's dimensions), averaged, times `kl_scale`.

use candle_core::{DType, Device, Module, Result, Tensor, Var, D};
use candle_nn::{linear, Linear, VarBuilder, VarMap};

use super::config::PlanetConfig;
use super::rssm::{Gaussian, Observed, Rssm};
use crate::conv::{seeded_var_builder, PlanetDecoder, PlanetEncoder};

/// The reward model: ReLU dense layers on `[h, s]`, then one output.
/// Variables `fc1`..`fc{layers+1}`.
#[derive(Clone, Debug)]
pub struct RewardModel {
    layers: Vec<Linear>,
}

impl RewardModel {
    /// `layers` hidden layers of `units` from `input` features.
    pub fn new(vb: VarBuilder, input: usize, layers: usize, units: usize) -> Result<Self> {
        let mut out = Vec::with_capacity(layers + 1);
        let mut width = input;
        for i in 0..layers {
            out.push(linear(width, units, vb.pp(format!("fc{}", i + 1)))?);
            width = units;
        }
        out.push(linear(width, 1, vb.pp(format!("fc{}", layers + 1)))?);
        Ok(RewardModel { layers: out })
    }
}

impl Module for RewardModel {
    /// `(b, input)` → `(b,)`.
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let last = self.layers.len() - 1;
        let mut h = x.clone();
        for (i, l) in self.layers.iter().enumerate() {
            h = l.forward(&h)?;
            if i < last {
                h = h.relu()?;
            }
        }
        h.squeeze(1)
    }
}

/// A batch of `B` sequences of `L` observations for one update.
#[derive(Clone, Debug)]
pub struct SequenceBatch {
    /// Model-ready observations `o_0..o_{L−1}`, `(L, B, C, H, W)`.
    pub observations: Tensor,
    /// Actions `a_0..a_{L−2}`, `(L−1, B, A)`.
    pub actions: Tensor,
    /// Rewards `r_0..r_{L−2}` (`r_t` follows `a_t`), `(L−1, B)`.
    pub rewards: Tensor,
}

/// A fixed diagonal Gaussian the posterior is pulled towards (LLCD's
/// adaptation term, thesis Eq. 6.12–6.14): `weight · KL(q(s_t | h_t, o_t) ‖
/// N(mean, std²))` averaged over steps is added to the loss.
#[derive(Clone, Debug, PartialEq)]
pub struct LatentAnchor {
    /// Mean, one per state dimension.
    pub mean: Vec<f32>,
    /// Standard deviation, one per state dimension (positive).
    pub std: Vec<f32>,
    /// Weight β of the term.
    pub weight: f64,
}

/// The loss of one batch and its parts (scalars).
#[derive(Clone, Debug)]
pub struct LossParts {
    /// `observation + reward_scale · reward + kl_scale · kl`.
    pub total: Tensor,
    /// Observation loss (summed over pixels, averaged over steps).
    pub observation: Tensor,
    /// Reward loss (mean squared error, unscaled).
    pub reward: Tensor,
    /// KL loss after free nats (unscaled).
    pub kl: Tensor,
    /// The anchor term (unweighted; 0 without an anchor).
    pub anchor: Tensor,
    /// The filtered latents (for detectors reading the posterior).
    pub observed: Observed,
}

/// PlaNet's world model (module docs).
pub struct WorldModel {
    /// Observation encoder.
    pub encoder: PlanetEncoder,
    /// Recurrent state-space model.
    pub rssm: Rssm,
    /// Observation decoder.
    pub decoder: PlanetDecoder,
    /// Reward model.
    pub reward: RewardModel,
    map: VarMap,
    image: (usize, usize, usize),
    action_dim: usize,
    cfg: PlanetConfig,
}

impl WorldModel {
    /// A model for `image = (c, h, w)` observations (64×64 or 32×32) and
    /// `action_dim` continuous actions, its weights drawn from `seed`
    /// (PyTorch's default initialisation, in the order the layers are built).
    pub fn new(
        cfg: &PlanetConfig,
        image: (usize, usize, usize),
        action_dim: usize,
        seed: u64,
    ) -> Result<Self> {
        let (map, vb) = seeded_var_builder(seed, DType::F32, &Device::Cpu);
        let encoder = PlanetEncoder::with_depth(vb.pp("encoder"), image, cfg.cnn_depth)?;
        let rssm = Rssm::new(
            vb.pp("transition"),
            cfg.belief_size,
            cfg.state_size,
            cfg.hidden_size,
            action_dim,
            encoder.out_dim(),
            cfg.min_std,
        )?;
        let latent = cfg.belief_size + cfg.state_size;
        let decoder = PlanetDecoder::with_depth(
            vb.pp("observation"),
            latent,
            image.0,
            cfg.cnn_depth,
            image.1,
        )?;
        let reward =
            RewardModel::new(vb.pp("reward"), latent, cfg.reward_layers, cfg.reward_units)?;
        Ok(WorldModel {
            encoder,
            rssm,
            decoder,
            reward,
            map,
            image,
            action_dim,
            cfg: cfg.clone(),
        })
    }

    /// The image shape `(c, h, w)`.
    pub fn image(&self) -> (usize, usize, usize) {
        self.image
    }

    /// Action dimensions.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// The configuration the model was built with.
    pub fn config(&self) -> &PlanetConfig {
        &self.cfg
    }

    /// The variables sorted by name (the flat parameter order).
    pub fn vars(&self) -> Vec<(String, Var)> {
        let data = self.map.data().lock().expect("var map poisoned");
        let mut v: Vec<(String, Var)> = data.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }

    /// The variable map (for saving and loading with safetensors).
    pub fn var_map(&self) -> &VarMap {
        &self.map
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.vars().iter().map(|(_, v)| v.elem_count()).sum()
    }

    /// Embeddings of `(n, c, h, w)` observations, `(n, E)`.
    pub fn embed(&self, obs: &Tensor) -> Result<Tensor> {
        self.encoder.forward(obs)
    }

    /// Rewards predicted for latents `[h, s]` of shape `(n, ·)` each.
    pub fn predict_reward(&self, belief: &Tensor, state: &Tensor) -> Result<Tensor> {
        self.reward.forward(&Tensor::cat(&[belief, state], 1)?)
    }

    /// The loss of one batch; `noise (L−1, B, S)` are the posterior draws.
    pub fn loss(&self, batch: &SequenceBatch, noise: &Tensor) -> Result<LossParts> {
        self.loss_with(batch, noise, None)
    }

    /// [`WorldModel::loss`] plus, with `anchor`, its weighted KL term.
    pub fn loss_with(
        &self,
        batch: &SequenceBatch,
        noise: &Tensor,
        anchor: Option<&LatentAnchor>,
    ) -> Result<LossParts> {
        let (l, b) = (batch.observations.dim(0)?, batch.observations.dim(1)?);
        let t = l - 1;
        let (c, h, w) = self.image;
        let target = batch.observations.narrow(0, 1, t)?;
        let flat = target.reshape((t * b, c, h, w))?;
        let embeds = self.embed(&flat)?;
        let e = embeds.dim(1)?;
        let embeds = embeds.reshape((t, b, e))?;
        let zeros_s = Tensor::zeros((b, self.cfg.state_size), DType::F32, &Device::Cpu)?;
        let zeros_h = Tensor::zeros((b, self.cfg.belief_size), DType::F32, &Device::Cpu)?;
        let observed = self
            .rssm
            .observe(&zeros_s, &zeros_h, &batch.actions, &embeds, noise)?;
        let beliefs = observed.beliefs.reshape((t * b, self.cfg.belief_size))?;
        let states = observed.states.reshape((t * b, self.cfg.state_size))?;
        let latent = Tensor::cat(&[&beliefs, &states], 1)?;
        let recon = self.decoder.forward(&latent)?;
        let observation = (recon - flat)?
            .sqr()?
            .reshape((t * b, c * h * w))?
            .sum(1)?
            .mean(0)?;
        let r = self.reward.forward(&latent)?;
        let reward = (r - batch.rewards.reshape(t * b)?)?.sqr()?.mean(0)?;
        let kl = observed
            .posterior
            .kl_to(&observed.prior)?
            .maximum(self.cfg.free_nats)?
            .flatten_all()?
            .mean(D::Minus1)?;
        let mut total =
            ((&observation + (&reward * self.cfg.reward_scale)?)? + (&kl * self.cfg.kl_scale)?)?;
        let anchor_term = match anchor {
            Some(a) => {
                let dev = Device::Cpu;
                let s = self.cfg.state_size;
                let target = Gaussian {
                    mean: Tensor::from_slice(&a.mean, s, &dev)?.broadcast_as((t, b, s))?,
                    std: Tensor::from_slice(&a.std, s, &dev)?.broadcast_as((t, b, s))?,
                };
                let term = observed
                    .posterior
                    .kl_to(&target)?
                    .flatten_all()?
                    .mean(D::Minus1)?;
                total = (total + (&term * a.weight)?)?;
                term
            }
            None => Tensor::zeros((), DType::F32, &Device::Cpu)?,
        };
        Ok(LossParts {
            total,
            observation,
            reward,
            kl,
            anchor: anchor_term,
            observed,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planet::PlanetConfig;

    #[test]
    fn the_anchor_adds_its_weighted_kl_written_out() {
        let cfg = PlanetConfig {
            belief_size: 6,
            state_size: 3,
            hidden_size: 5,
            cnn_depth: 1,
            reward_layers: 1,
            reward_units: 4,
            ..PlanetConfig::planet()
        };
        let model = WorldModel::new(&cfg, (3, 32, 32), 1, 4).unwrap();
        let dev = Device::Cpu;
        let (l, b) = (3, 2);
        let obs: Vec<f32> = (0..l * b * 3 * 32 * 32)
            .map(|k| ((k * 37 % 101) as f32) / 101.0 - 0.5)
            .collect();
        let batch = SequenceBatch {
            observations: Tensor::from_vec(obs, (l, b, 3, 32, 32), &dev).unwrap(),
            actions: Tensor::from_vec(vec![0.5f32, -0.25, 1.0, 0.0], (l - 1, b, 1), &dev).unwrap(),
            rewards: Tensor::from_vec(vec![1.0f32, 0.0, 0.5, 2.0], (l - 1, b), &dev).unwrap(),
        };
        let noise: Vec<f32> = (0..(l - 1) * b * 3)
            .map(|k| (k as f32 * 0.7).sin())
            .collect();
        let noise = Tensor::from_vec(noise, (l - 1, b, 3), &dev).unwrap();
        let anchor = LatentAnchor {
            mean: vec![0.1, -0.2, 0.3],
            std: vec![0.5, 1.0, 2.0],
            weight: 0.7,
        };
        let base = model.loss(&batch, &noise).unwrap();
        let with = model.loss_with(&batch, &noise, Some(&anchor)).unwrap();
        // KL(N(μ, σ²) ‖ N(m, s²)) = ln(s/σ) + (σ² + (μ − m)²) / (2s²) − ½ per
        // dimension, summed over dimensions, averaged over the 4 (t, b).
        let mu = base
            .observed
            .posterior
            .mean
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let sd = base
            .observed
            .posterior
            .std
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let mut kl = 0f64;
        for (i, (&m, &s)) in mu.iter().zip(&sd).enumerate() {
            let (am, asd) = (anchor.mean[i % 3] as f64, anchor.std[i % 3] as f64);
            let (m, s) = (m as f64, s as f64);
            kl += (asd / s).ln() + (s * s + (m - am).powi(2)) / (2.0 * asd * asd) - 0.5;
        }
        kl /= 4.0;
        let term = with.anchor.to_scalar::<f32>().unwrap() as f64;
        assert!(
            (term - kl).abs() < 1e-5 * kl.abs().max(1.0),
            "{term} vs {kl}"
        );
        let diff = with.total.to_scalar::<f32>().unwrap() as f64
            - base.total.to_scalar::<f32>().unwrap() as f64;
        assert!((diff - 0.7 * kl).abs() < 1e-3, "{diff} vs {}", 0.7 * kl);
        assert_eq!(base.anchor.to_scalar::<f32>().unwrap(), 0.0);
    }
}
