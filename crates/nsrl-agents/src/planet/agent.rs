//! The PlaNet agent: PlaNet's training loop (Kaixhin/PlaNet's `main.py`)
//! over an nsrl [`Env`] with image observations and continuous actions.
//!
//! * `seed_episodes` episodes of uniformly random actions fill the replay;
//! * then, per episode: `updates_per_episode` world-model updates (Adam,
//!   global gradient-norm clip), then one episode collected by filtering the
//!   belief with each observation and planning with CEM, plus Gaussian
//!   exploration noise, each action repeated `action_repeat` times (rewards
//!   summed).
//!
//! Every random draw (initial weights, replay sampling, dequantisation,
//! posterior and prior noise, CEM candidates, exploration) comes from the
//! agent's ChaCha8 generator seeded by its seed, so a run repeats bit for
//! bit on CPU.

use candle_core::{DType, Device, Tensor};
use nsrl_envs::{Action, Env, Space, VectorEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::buffer::EpisodeBuffer;
use super::config::PlanetConfig;
use super::model::{LatentAnchor, SequenceBatch, WorldModel};
use super::planner::Cem;
use super::rollout::LatentRollout;
use super::LatentImagination;
use crate::adam::Adam;
use crate::error::{AgentError, Result};

/// The losses of one model update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelLosses {
    /// Observation loss.
    pub observation: f64,
    /// Reward loss (unscaled).
    pub reward: f64,
    /// KL loss after free nats (unscaled).
    pub kl: f64,
    /// Gradient norm before clipping.
    pub grad_norm: f64,
}

/// How an episode's actions are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActMode {
    /// Uniformly random in the action bounds (seed episodes).
    Random,
    /// The planner's action plus exploration noise (training).
    Explore,
    /// The planner's action (evaluation).
    Plan,
}

/// One episode's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeStats {
    /// Sum of the env's rewards.
    pub ret: f64,
    /// Env steps taken.
    pub env_steps: u64,
    /// Model updates done before the episode.
    pub updates: usize,
    /// Mean losses of those updates (`None` if none).
    pub losses: Option<ModelLosses>,
}

/// The PlaNet agent (module docs).
pub struct Planet {
    pub(super) cfg: PlanetConfig,
    pub(super) obs_space: Space,
    pub(super) act_space: Space,
    pub(super) model: WorldModel,
    pub(super) adam: Adam,
    pub(super) buffer: EpisodeBuffer,
    pub(super) rng: ChaCha8Rng,
    low: f32,
    high: f32,
    pub(super) seed: u64,
    pub(super) reset_seeded: bool,
    /// The filter's belief, state and last action (reset per episode).
    belief: Tensor,
    state: Tensor,
    last_action: Vec<f32>,
    /// The planner's weights; `None` after an update changed them.
    rollout: Option<LatentRollout>,
    /// Posterior means `E[s_t | h_t, o_t]` of the episode being (or last)
    /// collected, one per agent step (none in random episodes).
    latents: Vec<Vec<f32>>,
    /// The mean pixel value of each observation the filter took in
    /// (beside `latents`).
    frame_means: Vec<f32>,
    /// LLCD's anchor for the posterior in the loss, while set.
    anchor: Option<LatentAnchor>,
    pub(super) env_steps: u64,
    pub(super) episodes: u64,
    pub(super) updates: u64,
}

impl Planet {
    /// The image shape `(h, w, c)` and the action bounds and dimension
    /// `(low, high, dim)` PlaNet reads from the spaces, or why it cannot
    /// run on them: observations a Box of shape `[h, w, c]` with h = w = 64
    /// or 32, actions a bounded Box with the same bounds in every dimension.
    #[allow(clippy::type_complexity)]
    pub fn check_spaces(
        obs_space: &Space,
        act_space: &Space,
    ) -> Result<((usize, usize, usize), (f32, f32, usize))> {
        let image = match obs_space {
            Space::Box { shape, .. }
                if shape.len() == 3
                    && shape[0] == shape[1]
                    && (shape[0] == 64 || shape[0] == 32) =>
            {
                (shape[0], shape[1], shape[2])
            }
            other => {
                return Err(AgentError::UnsupportedSpace(format!(
                    "planet needs image observations of shape [64, 64, c] or [32, 32, c], got {}",
                    other.describe()
                )))
            }
        };
        let action = match act_space {
            Space::Box { low, high, .. }
                if !low.is_empty()
                    && low.iter().all(|&l| l == low[0] && l.is_finite())
                    && high.iter().all(|&h| h == high[0] && h.is_finite())
                    && low[0] < high[0] =>
            {
                (low[0], high[0], low.len())
            }
            other => {
                return Err(AgentError::UnsupportedSpace(format!(
                    "planet needs a bounded continuous action Box with equal bounds in every dimension, got {}",
                    other.describe()
                )))
            }
        };
        Ok((image, action))
    }

    /// An agent for `obs_space` and `act_space` (see
    /// [`Planet::check_spaces`]).
    pub fn new(cfg: PlanetConfig, obs_space: &Space, act_space: &Space, seed: u64) -> Result<Self> {
        cfg.check()?;
        let (env_image, (low, high, action_dim)) = Self::check_spaces(obs_space, act_space)?;
        let image = (env_image.2, env_image.0, env_image.1);
        let model = WorldModel::new(&cfg, image, action_dim, seed)?;
        let adam = Adam::new(model.num_params(), cfg.adam_eps);
        let buffer = EpisodeBuffer::new(image, action_dim, cfg.bit_depth, cfg.buffer_size);
        let dev = Device::Cpu;
        Ok(Planet {
            obs_space: obs_space.clone(),
            act_space: act_space.clone(),
            belief: Tensor::zeros((1, cfg.belief_size), DType::F32, &dev)?,
            state: Tensor::zeros((1, cfg.state_size), DType::F32, &dev)?,
            last_action: vec![0.0; action_dim],
            rollout: None,
            latents: Vec::new(),
            frame_means: Vec::new(),
            anchor: None,
            model,
            adam,
            buffer,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x706c_616e_6574),
            low,
            high,
            seed,
            reset_seeded: false,
            env_steps: 0,
            episodes: 0,
            updates: 0,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PlanetConfig {
        &self.cfg
    }

    /// The world model.
    pub fn model(&self) -> &WorldModel {
        &self.model
    }

    /// The replay.
    pub fn buffer(&self) -> &EpisodeBuffer {
        &self.buffer
    }

    /// Env steps taken.
    pub fn env_steps(&self) -> u64 {
        self.env_steps
    }

    /// Episodes collected.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// Model updates done.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    fn normals(&mut self, n: usize) -> Vec<f32> {
        (0..n).map(|_| self.rng.sample(StandardNormal)).collect()
    }

    /// One world-model update on a sampled batch; `None` while no stored
    /// episode is as long as a chunk.
    pub fn update(&mut self) -> Result<Option<ModelLosses>> {
        let (b, l) = (self.cfg.batch_size, self.cfg.chunk_size);
        let Some(s) = self.buffer.sample(b, l, &mut self.rng) else {
            return Ok(None);
        };
        let (c, h, w) = self.model.image();
        let dev = Device::Cpu;
        let a = self.model.action_dim();
        let batch = SequenceBatch {
            observations: Tensor::from_vec(s.observations, (l, b, c, h, w), &dev)?,
            actions: Tensor::from_vec(s.actions, (l - 1, b, a), &dev)?,
            rewards: Tensor::from_vec(s.rewards, (l - 1, b), &dev)?,
        };
        let noise = self.normals((l - 1) * b * self.cfg.state_size);
        let noise = Tensor::from_vec(noise, (l - 1, b, self.cfg.state_size), &dev)?;
        let parts = self.model.loss_with(&batch, &noise, self.anchor.as_ref())?;
        let grads = parts.total.backward()?;
        let vars = self.model.vars();
        let mut flat_grad = Vec::with_capacity(self.adam.m.len());
        let mut flat = Vec::with_capacity(self.adam.m.len());
        for (_, v) in &vars {
            flat.extend(v.as_tensor().flatten_all()?.to_vec1::<f32>()?);
            match grads.get(v.as_tensor()) {
                Some(g) => flat_grad.extend(g.flatten_all()?.to_vec1::<f32>()?),
                None => flat_grad.extend(std::iter::repeat_n(0f32, v.elem_count())),
            }
        }
        let norm = flat_grad
            .iter()
            .map(|&g| (g as f64) * (g as f64))
            .sum::<f64>()
            .sqrt();
        if !norm.is_finite() {
            return Err(AgentError::NonFinite(format!(
                "planet's world-model gradient (update {})",
                self.updates + 1
            )));
        }
        // torch.nn.utils.clip_grad_norm_: scale by max_norm / (norm + 1e-6) when above.
        if norm > self.cfg.grad_clip {
            let k = (self.cfg.grad_clip / (norm + 1e-6)) as f32;
            flat_grad.iter_mut().for_each(|g| *g *= k);
        }
        self.adam
            .step(&mut flat, &flat_grad, self.cfg.learning_rate);
        let mut off = 0;
        for (_, v) in &vars {
            let n = v.elem_count();
            let t = Tensor::from_slice(&flat[off..off + n], v.shape(), &dev)?;
            v.set(&t)?;
            off += n;
        }
        self.updates += 1;
        self.rollout = None;
        let scalar =
            |t: &Tensor| -> Result<f64> { Ok(t.to_dtype(DType::F64)?.to_scalar::<f64>()?) };
        Ok(Some(ModelLosses {
            observation: scalar(&parts.observation)?,
            reward: scalar(&parts.reward)?,
            kl: scalar(&parts.kl)?,
            grad_norm: norm,
        }))
    }

    /// An observation (env layout) as the model's `(1, c, h, w)` input,
    /// quantised and dequantised as the replay does.
    fn model_obs(&mut self, obs: &[f32]) -> Result<Tensor> {
        let q = self.buffer.quantise(obs);
        let mut out = Vec::with_capacity(q.len());
        self.buffer.dequantise(&q, &mut self.rng, &mut out);
        let (c, h, w) = self.model.image();
        Ok(Tensor::from_vec(out, (1, c, h, w), &Device::Cpu)?)
    }

    /// Starts a new episode of the filter: belief, state and last action
    /// back to zero (PlaNet's start of an episode).
    pub fn reset_filter(&mut self) -> Result<()> {
        let dev = Device::Cpu;
        self.belief = Tensor::zeros((1, self.cfg.belief_size), DType::F32, &dev)?;
        self.state = Tensor::zeros((1, self.cfg.state_size), DType::F32, &dev)?;
        self.last_action.iter_mut().for_each(|a| *a = 0.0);
        Ok(())
    }

    /// The posterior means `E[s_t | h_t, o_t]` of the last collected
    /// episode, one per agent step (empty for a random episode): the stream
    /// LLCD's detector reads.
    pub fn episode_latents(&self) -> &[Vec<f32>] {
        &self.latents
    }

    /// The mean pixel value (in [0, 1]) of each observation behind
    /// [`Planet::episode_latents`], one per agent step: the raw-pixel view
    /// of the same stream (thesis Fig. 6.10).
    pub fn episode_frame_means(&self) -> &[f32] {
        &self.frame_means
    }

    /// Sets (or, with `None`, clears) an anchor for the posterior: while
    /// set, every update adds its KL term ([`LatentAnchor`]).
    pub fn set_anchor(&mut self, anchor: Option<LatentAnchor>) {
        self.anchor = anchor;
    }

    /// The anchor in force.
    pub fn anchor(&self) -> Option<&LatentAnchor> {
        self.anchor.as_ref()
    }

    /// The filter's current belief `h_t` and state `s_t` (`(1, ·)` each).
    pub fn latent(&self) -> (&Tensor, &Tensor) {
        (&self.belief, &self.state)
    }

    /// The action for observation `obs` (env layout): the filter takes in
    /// `obs` with the last action, then (unless `mode` is
    /// [`ActMode::Random`]) CEM plans from the new latent; exploration
    /// noise is added in [`ActMode::Explore`]; the action is clipped to the
    /// bounds and remembered as the last action.
    pub fn act(&mut self, obs: &[f32], mode: ActMode) -> Result<Vec<f32>> {
        let (c, h, w) = self.model.image();
        let expect = c * h * w;
        if obs.len() != expect {
            return Err(AgentError::UnsupportedSpace(format!(
                "planet: observation of {} values, expected {expect}",
                obs.len()
            )));
        }
        let a_dim = self.model.action_dim();
        let mut action = vec![0f32; a_dim];
        if mode == ActMode::Random {
            for a in action.iter_mut() {
                *a = self.rng.random_range(self.low..=self.high);
            }
        } else {
            let dev = Device::Cpu;
            let ss = self.cfg.state_size;
            let x = self.model_obs(obs)?;
            let a_t = Tensor::from_slice(&self.last_action, (1, a_dim), &dev)?;
            self.belief = self
                .model
                .rssm
                .transition(&self.state, &a_t, &self.belief)?;
            let post = self
                .model
                .rssm
                .posterior(&self.belief, &self.model.embed(&x)?)?;
            self.latents.push(post.mean.flatten_all()?.to_vec1()?);
            self.frame_means
                .push(obs.iter().map(|&v| v as f64).sum::<f64>() as f32 / obs.len().max(1) as f32);
            let noise = Tensor::from_vec(self.normals(ss), (1, ss), &dev)?;
            self.state = post.sample(&noise)?;
            if self.rollout.is_none() {
                self.rollout = Some(LatentRollout::new(&self.model)?);
            }
            let cem = self.planner();
            let imagination = LatentImagination {
                rollout: self.rollout.as_ref().expect("set above"),
                belief: self.belief.flatten_all()?.to_vec1()?,
                state: self.state.flatten_all()?.to_vec1()?,
            };
            action = cem.plan(&imagination, &mut self.rng)?.action;
            if mode == ActMode::Explore {
                let noise = self.normals(a_dim);
                for (a, e) in action.iter_mut().zip(noise) {
                    *a += self.cfg.explore_noise as f32 * e;
                }
            }
        }
        action
            .iter_mut()
            .for_each(|a| *a = a.clamp(self.low, self.high));
        self.last_action.clone_from(&action);
        Ok(action)
    }

    /// The CEM planner with this agent's settings.
    pub fn planner(&self) -> Cem {
        Cem {
            horizon: self.cfg.planning_horizon,
            iters: self.cfg.optimisation_iters,
            candidates: self.cfg.candidates,
            top: self.cfg.top_candidates,
            action_dim: self.model.action_dim(),
            low: self.low,
            high: self.high,
        }
    }

    /// Runs one episode in `env` (each action repeated `action_repeat`
    /// times), storing it in the replay; returns the sum of the env's
    /// rewards. The first call resets `env` with the agent's seed, later
    /// ones without a seed (the env's own generator goes on).
    pub fn collect(&mut self, env: &mut dyn Env, mode: ActMode) -> Result<f64> {
        let seed = if self.reset_seeded {
            None
        } else {
            Some(self.seed)
        };
        self.reset_seeded = true;
        let (obs, _) = env.reset(seed)?;
        self.collect_with(obs, mode, |a| {
            let s = env.step(&Action::Continuous(a.to_vec()))?;
            Ok((s.obs, s.reward, s.terminated || s.truncated))
        })
    }

    /// [`Planet::collect`] through a vector env of one sub-environment
    /// (the experiment runner's interface): `obs` is the episode's first
    /// observation (from the reset, or the autoreset that ended the last
    /// episode); returns the return and the next episode's first observation.
    pub fn collect_vec(
        &mut self,
        envs: &mut dyn VectorEnv,
        obs: Vec<f32>,
        mode: ActMode,
    ) -> Result<(f64, Vec<f32>)> {
        if envs.num_envs() != 1 {
            return Err(AgentError::UnsupportedSpace(format!(
                "planet steps one environment, got a vector env of {}",
                envs.num_envs()
            )));
        }
        let mut next_first = None;
        let ret = self.collect_with(obs, mode, |a| {
            let mut s = envs.step(&[Action::Continuous(a.to_vec())])?;
            let done = s.terminated[0] || s.truncated[0];
            let obs = std::mem::take(&mut s.obs[0]);
            if done {
                next_first = Some(obs);
                let last = s.final_obs[0].take().ok_or_else(|| {
                    AgentError::UnsupportedSpace("vector env gave no final observation".into())
                })?;
                return Ok((last, s.reward[0], true));
            }
            Ok((obs, s.reward[0], false))
        })?;
        Ok((ret, next_first.expect("an episode ends with done")))
    }

    /// The episode loop of [`Planet::collect`] over any stepping function
    /// `step(action) -> (next observation, reward, episode over)`.
    fn collect_with(
        &mut self,
        first: Vec<f32>,
        mode: ActMode,
        mut step: impl FnMut(&[f32]) -> Result<(Vec<f32>, f64, bool)>,
    ) -> Result<f64> {
        let mut obs = first;
        self.reset_filter()?;
        self.latents.clear();
        self.frame_means.clear();
        self.buffer.start(&obs);
        let mut ret = 0.0;
        loop {
            let action = self.act(&obs, mode)?;
            let mut reward = 0.0;
            let mut done = false;
            for _ in 0..self.cfg.action_repeat {
                let (o, r, d) = step(&action)?;
                self.env_steps += 1;
                reward += r;
                obs = o;
                if d {
                    done = true;
                    break;
                }
            }
            ret += reward;
            self.buffer.push(&action, reward as f32, &obs);
            if done {
                break;
            }
        }
        self.buffer.finish();
        self.episodes += 1;
        Ok(ret)
    }

    /// One step of PlaNet's loop: a random episode while fewer than
    /// `seed_episodes` were collected, else `updates_per_episode` updates
    /// and one exploring episode.
    pub fn train_episode(&mut self, env: &mut dyn Env) -> Result<EpisodeStats> {
        let before = self.env_steps;
        let (mode, updates, losses) = self.before_episode()?;
        let ret = self.collect(env, mode)?;
        Ok(EpisodeStats {
            ret,
            env_steps: self.env_steps - before,
            updates,
            losses,
        })
    }

    /// [`Planet::train_episode`] through a vector env of one
    /// sub-environment (see [`Planet::collect_vec`]); returns the next
    /// episode's first observation too.
    pub fn train_episode_vec(
        &mut self,
        envs: &mut dyn VectorEnv,
        obs: Vec<f32>,
    ) -> Result<(EpisodeStats, Vec<f32>)> {
        let before = self.env_steps;
        let (mode, updates, losses) = self.before_episode()?;
        let (ret, next) = self.collect_vec(envs, obs, mode)?;
        let stats = EpisodeStats {
            ret,
            env_steps: self.env_steps - before,
            updates,
            losses,
        };
        Ok((stats, next))
    }

    /// The mode of the next episode, after its model updates (none in the
    /// seed phase) with their count and mean losses.
    fn before_episode(&mut self) -> Result<(ActMode, usize, Option<ModelLosses>)> {
        if (self.episodes as usize) < self.cfg.seed_episodes {
            return Ok((ActMode::Random, 0, None));
        }
        let mut sum = [0f64; 4];
        let mut n = 0usize;
        for _ in 0..self.cfg.updates_per_episode {
            if let Some(l) = self.update()? {
                sum[0] += l.observation;
                sum[1] += l.reward;
                sum[2] += l.kl;
                sum[3] += l.grad_norm;
                n += 1;
            }
        }
        let losses = (n > 0).then(|| {
            let k = n as f64;
            ModelLosses {
                observation: sum[0] / k,
                reward: sum[1] / k,
                kl: sum[2] / k,
                grad_norm: sum[3] / k,
            }
        });
        Ok((ActMode::Explore, n, losses))
    }
}
