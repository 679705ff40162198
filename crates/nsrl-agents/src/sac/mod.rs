//! Soft Actor-Critic (Haarnoja et al. 2018, "Soft Actor-Critic
//! Algorithms and Applications"), continuous and discrete, as
//! Stable-Baselines3's `SAC` (the reference for the algorithm and its
//! defaults) and, for discrete actions, Christodoulou (2019).
//!
//! Twin critics with Polyak-averaged targets, a tanh-squashed Gaussian actor
//! (discrete: a categorical one), an automatically tuned entropy temperature
//! `α = exp(log α)`, a replay buffer with truncation-aware bootstrapping, one
//! Adam per network. The update's order and formulas are in `update.rs`'s
//! docs; `tests/sac_sb3.rs` checks two gradient steps against
//! SB3's, parameter by parameter.
//!
//! ```no_run
//! use nsrl_agents::sac::{Sac, SacConfig};
//! use nsrl_envs::vector::{SyncVectorEnv, VectorEnv};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! nsrl_agents::single_threaded();
//! let cfg = SacConfig::pendulum();
//! let mut envs = SyncVectorEnv::make("pendulum", cfg.n_envs, 0)?;
//! let (obs_space, act_space) =
//!     (envs.single_observation_space().clone(), envs.single_action_space().clone());
//! let mut sac = Sac::new(cfg, &obs_space, &act_space, 0)?;
//! while sac.env_steps() < 20_000 {
//!     let step = sac.step(&mut envs)?; // one env step, then a gradient step when due
//!     for ep in &step.episodes {
//!         println!("return {}", ep.ret);
//!     }
//! }
//! # Ok(()) }
//! ```
//!
//! # Differences from SB3 (where SB3 is silent or has no counterpart)
//!
//! * Discrete actions: SB3 has no discrete SAC. nsrl follows Christodoulou
//!   (2019): critics `Q(s, ·)` with one output per action, expectations over
//!   `π(·|s)` instead of sampling, target entropy
//!   `0.98 · log |A|` ([`SacConfig::target_entropy_scale`]), and the
//!   temperature loss written with `log α` as SB3's continuous one (the
//!   paper writes `α`). With two actions 0.98 is too close to the largest
//!   entropy: on CartPole α grew from 1 to about 200 in 20 k steps;
//!   `tests/sac_cartpole.rs` uses 0.5.
//! * `target_update_interval` counts all gradient steps of the run; SB3
//!   counts the index inside one `train()` call (the same with SB3's default
//!   `gradient_steps = 1, target_update_interval = 1`).
//! * Random actions before `learning_starts` are uniform in `[−1, 1]` per
//!   dimension, then rescaled (SB3 samples the Box and scales it: the same
//!   distribution, different draws).
//! * Initial weights: PyTorch's default `nn.Linear` initialisation, drawn
//!   from nsrl's seeded RNG (the distribution SB3 uses, not its numbers).
//!
//! # Parameters
//!
//! Flat `f32` vectors in PyTorch's layout (`weight [out, in]`, then `bias`,
//! layer after layer; see [`Mlp`]):
//!
//! * actor: the hidden layers (SB3's `actor.latent_pi`, activated), then one
//!   output layer whose rows are SB3's `actor.mu` followed by
//!   `actor.log_std` (`[2 · dim(A), h]`; discrete: the logits, `[|A|, h]`);
//! * critics: `qf0` then `qf1` (SB3's `critic.qf0`, `critic.qf1`), each an
//!   MLP of `[s, a] → 1` (discrete: `s → |A|`); the targets likewise.
//!
//! Pixel observations: with `encoder = "thesis"` the actor, the critics and
//! the targets each read an `H × W × C` observation through their own conv
//! encoder ([`PixelEncoder`]; SB3's `CnnPolicy` with its default
//! `share_features_extractor = False`), whose parameters are not part of
//! the flat vectors above.
//!
//! (The encoder is the thesis's 4-layer conv net, not SB3's NatureCNN.)
//!
//! # Speed, checkpoints
//!
//! Every gradient is hand-written (`mlp.rs`, `update.rs`: `gemm` matmuls,
//! no autodiff graph; the encoders alone go through candle). One gradient
//! step of [`SacConfig::pendulum`] (batch 256, `[64, 64]`) costs about
//! 0.8 ms of one core here (1.3 ms with the machine loaded), and the
//! gradient step is all of a training step's time (an env step with acting
//! costs under 1 µs); SB3's `[256, 256]` default costs about 16× the
//! multiply-adds. [`Sac::save`] / [`Sac::load`] checkpoint everything,
//! replay buffer included, and a loaded learner continues bit for bit.
//!
//! # Files
//!
//! `config.rs` ([`SacConfig`]), `buffer.rs` ([`ReplayBuffer`]),
//! `encoder.rs` ([`PixelEncoder`]), `mlp.rs` (the MLP and its backward
//! pass), `update.rs` (the gradient step), `checkpoint.rs` (save/load),
//! `tests.rs` (finite-difference checks of every gradient), this file (the
//! learner: state, acting, the env loop).

mod buffer;
mod checkpoint;
mod config;
mod encoder;
mod mlp;
#[cfg(test)]
mod tests;
mod update;

pub use buffer::{Batch, ReplayBuffer};
pub use config::SacConfig;
pub use encoder::PixelEncoder;
pub use mlp::Mlp;

use nsrl_envs::vector::EpisodeEnd;
use nsrl_envs::{Action, Space, VectorEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::adam::Adam;
use crate::error::{AgentError, Result};
use crate::policy::EncoderKind;
use update::Net;

/// What one gradient step reports (SB3's `train/*` logs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainStats {
    /// `½ Σ_i mean((Q_i − y)²)`.
    pub critic_loss: f64,
    /// `mean(α log π − min_i Q_i)` (discrete: its expectation over π).
    pub actor_loss: f64,
    /// The temperature α used in this step (before its own update).
    pub ent_coef: f64,
    /// The temperature loss, when α is learned.
    pub ent_coef_loss: Option<f64>,
    /// The policy's entropy estimate on the batch: `−mean(log π)`
    /// (discrete: the exact mean entropy).
    pub entropy: f64,
}

/// What [`Sac::step`] reports.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SacStep {
    /// Episodes that ended on this step.
    pub episodes: Vec<EpisodeEnd>,
    /// The last gradient step's statistics, when it trained.
    pub train: Option<TrainStats>,
    /// The stored action of each env on this step (squashed to `[−1, 1]`,
    /// or the index; [`Sac::env_action`] maps it to the env's action).
    pub actions: Vec<Vec<f32>>,
}

/// The image encoders of a pixel-input learner and their optimizers.
#[derive(Debug, Clone)]
pub(crate) struct Encoders {
    pub actor: PixelEncoder,
    pub critic: PixelEncoder,
    pub target: PixelEncoder,
    pub actor_opt: Adam,
    pub critic_opt: Adam,
}

/// A SAC learner: networks, optimizers, replay buffer, RNGs and the
/// env-facing state between steps.
#[derive(Debug, Clone)]
pub struct Sac {
    pub(crate) cfg: SacConfig,
    pub(crate) obs_dim: usize,
    /// Width of the MLPs' view of an observation: `obs_dim`, or the
    /// encoder's features.
    pub(crate) feat_dim: usize,
    pub(crate) encoders: Option<Encoders>,
    /// Width of a stored action: `dim(A)`, or 1 (the index) when discrete.
    pub(crate) act_dim: usize,
    /// `|A|` when discrete, 0 when continuous.
    pub(crate) n_actions: usize,
    low: Vec<f32>,
    high: Vec<f32>,
    start: i64,
    pub(crate) actor: Mlp,
    pub(crate) critic: Mlp,
    pub(crate) actor_p: Vec<f32>,
    pub(crate) critic_p: Vec<f32>,
    pub(crate) target_p: Vec<f32>,
    pub(crate) log_alpha: f32,
    pub(crate) actor_opt: Adam,
    pub(crate) critic_opt: Adam,
    pub(crate) alpha_opt: Option<Adam>,
    pub(crate) target_entropy: f32,
    pub(crate) buffer: ReplayBuffer,
    pub(crate) rng: ChaCha8Rng,
    pub(crate) sample_rng: ChaCha8Rng,
    pub(crate) obs: Option<Vec<Vec<f32>>>,
    pub(crate) seed: u64,
    pub(crate) env_steps: u64,
    pub(crate) vec_steps: u64,
    pub(crate) episodes: u64,
    pub(crate) grad_steps: u64,
    pub(crate) obs_space: Space,
    pub(crate) act_space: Space,
}

fn stream(seed: u64, k: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(k);
    r
}

impl Sac {
    /// A learner for the given spaces (observations: a non-empty `Box`;
    /// actions: a `Box` with finite bounds, or `Discrete`), seeded by
    /// `seed` (initialisation, acting noise, batch sampling and the envs'
    /// first reset all derive from it).
    pub fn new(cfg: SacConfig, obs_space: &Space, act_space: &Space, seed: u64) -> Result<Self> {
        cfg.check()?;
        let obs_dim = match obs_space {
            Space::Box { low, .. } if !low.is_empty() => low.len(),
            other => {
                return Err(AgentError::UnsupportedSpace(format!(
                    "SAC observation space {}; allowed: a non-empty Box",
                    other.describe()
                )))
            }
        };
        let (act_dim, n_actions, low, high, start) = match act_space {
            Space::Box { low, high, .. }
                if !low.is_empty()
                    && low.iter().chain(high).all(|v| v.is_finite())
                    && low.iter().zip(high).all(|(l, h)| l < h) =>
            {
                (low.len(), 0, low.clone(), high.clone(), 0)
            }
            Space::Discrete { n, start } if *n >= 2 => (1, *n as usize, vec![], vec![], *start),
            other => {
                return Err(AgentError::UnsupportedSpace(format!(
                    "SAC action space {}; allowed: a Box with finite bounds low < high, \
                     or Discrete(n >= 2)",
                    other.describe()
                )))
            }
        };
        let discrete = n_actions > 0;
        let mut init = stream(seed, 1);
        let encoders = match cfg.encoder {
            EncoderKind::None => None,
            EncoderKind::Thesis => {
                let hwc = match obs_space.shape().as_slice() {
                    &[h, w, c] if h > 0 && w > 0 && c > 0 => (h, w, c),
                    other => {
                        return Err(AgentError::UnsupportedSpace(format!(
                            "the thesis encoder needs an H x W x C Box observation space, \
                             got shape {other:?}"
                        )))
                    }
                };
                let (f, act) = (cfg.encoder_features, cfg.activation);
                let actor = PixelEncoder::new(hwc, f, act, init.random())?;
                let critic = PixelEncoder::new(hwc, f, act, init.random())?;
                let target = critic.clone();
                let (na, nc) = (actor.params().len(), critic.params().len());
                Some(Encoders {
                    actor,
                    critic,
                    target,
                    actor_opt: Adam::new(na, cfg.adam_eps),
                    critic_opt: Adam::new(nc, cfg.adam_eps),
                })
            }
        };
        let feat_dim = encoders.as_ref().map_or(obs_dim, |e| e.actor.features());
        let mut dims = vec![feat_dim];
        dims.extend(&cfg.hidden_sizes);
        let mut actor_dims = dims.clone();
        actor_dims.push(if discrete { n_actions } else { 2 * act_dim });
        let mut critic_dims = dims;
        if !discrete {
            critic_dims[0] += act_dim;
        }
        critic_dims.push(if discrete { n_actions } else { 1 });
        let actor = Mlp::new(actor_dims, cfg.activation);
        let critic = Mlp::new(critic_dims, cfg.activation);
        let actor_p = actor.init(&mut init);
        let mut critic_p = critic.init(&mut init);
        critic_p.extend(critic.init(&mut init));
        let target_p = critic_p.clone();
        let target_entropy = match cfg.target_entropy {
            Some(h) => h as f32,
            None if discrete => (cfg.target_entropy_scale * (n_actions as f64).ln()) as f32,
            None => -(act_dim as f32),
        };
        let log_alpha = (cfg.ent_coef as f32).ln();
        Ok(Sac {
            actor_opt: Adam::new(actor_p.len(), cfg.adam_eps),
            critic_opt: Adam::new(critic_p.len(), cfg.adam_eps),
            alpha_opt: cfg.auto_ent_coef.then(|| Adam::new(1, cfg.adam_eps)),
            buffer: ReplayBuffer::new(cfg.buffer_size, obs_dim, act_dim),
            cfg,
            obs_dim,
            feat_dim,
            encoders,
            act_dim,
            n_actions,
            low,
            high,
            start,
            actor,
            critic,
            actor_p,
            critic_p,
            target_p,
            log_alpha,
            target_entropy,
            rng: stream(seed, 2),
            sample_rng: stream(seed, 3),
            obs: None,
            seed,
            env_steps: 0,
            vec_steps: 0,
            episodes: 0,
            grad_steps: 0,
            obs_space: obs_space.clone(),
            act_space: act_space.clone(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SacConfig {
        &self.cfg
    }

    /// Whether the action space is discrete.
    pub fn is_discrete(&self) -> bool {
        self.n_actions > 0
    }

    /// Env steps taken (transitions collected, all envs together).
    pub fn env_steps(&self) -> u64 {
        self.env_steps
    }

    /// Episodes finished.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// Gradient steps taken.
    pub fn grad_steps(&self) -> u64 {
        self.grad_steps
    }

    /// The seed (the envs' first reset uses it).
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Width of a stored action: `dim(A)`, or 1 (the index) when discrete.
    pub fn stored_action_dim(&self) -> usize {
        self.act_dim
    }

    /// The envs' current observations (concatenated), `None` before the
    /// first step.
    pub fn current_obs(&self) -> Option<Vec<f32>> {
        self.obs.as_ref().map(|o| o.concat())
    }

    /// The replay buffer.
    pub fn buffer(&self) -> &ReplayBuffer {
        &self.buffer
    }

    /// The target entropy H̄ of the temperature loss.
    pub fn target_entropy(&self) -> f32 {
        self.target_entropy
    }

    /// The actor's shape.
    pub fn actor_mlp(&self) -> &Mlp {
        &self.actor
    }

    /// One critic's shape (both have it).
    pub fn critic_mlp(&self) -> &Mlp {
        &self.critic
    }

    /// The actor's parameters (layout in the module docs).
    pub fn actor_params(&self) -> &[f32] {
        &self.actor_p
    }

    /// Both critics' parameters, `qf0` then `qf1`.
    pub fn critic_params(&self) -> &[f32] {
        &self.critic_p
    }

    /// Both target critics' parameters, `qf0` then `qf1`.
    pub fn target_params(&self) -> &[f32] {
        &self.target_p
    }

    /// `log α`.
    pub fn log_alpha(&self) -> f32 {
        self.log_alpha
    }

    /// Replaces the parameters (e.g. with another implementation's);
    /// optimizer states are kept. Errors on a length mismatch.
    pub fn set_params(
        &mut self,
        actor: &[f32],
        critic: &[f32],
        target: &[f32],
        log_alpha: f32,
    ) -> Result<()> {
        for (what, got, want) in [
            ("sac actor parameters", actor.len(), self.actor_p.len()),
            ("sac critic parameters", critic.len(), self.critic_p.len()),
            ("sac target parameters", target.len(), self.target_p.len()),
        ] {
            if got != want {
                return Err(AgentError::Length {
                    what: what.into(),
                    expected: want,
                    got,
                });
            }
        }
        self.actor_p.copy_from_slice(actor);
        self.critic_p.copy_from_slice(critic);
        self.target_p.copy_from_slice(target);
        self.log_alpha = log_alpha;
        Ok(())
    }

    /// The stored action (squashed to `[−1, 1]`, or the index) and the env
    /// action for each of `n` observations (`[n · obs_dim]`).
    fn policy_actions(
        &mut self,
        obs: &[f32],
        n: usize,
        deterministic: bool,
    ) -> Result<Vec<Vec<f32>>> {
        let (obs, _) = self.feats(Net::Actor, obs, n)?;
        let obs = &obs;
        let out = self.actor.forward(&self.actor_p, obs, n);
        let out = out.last().expect("the actor's output");
        let mut stored = Vec::with_capacity(n);
        if self.is_discrete() {
            let (p, _) = update::softmax_rows(out, self.n_actions);
            for row in p.chunks_exact(self.n_actions) {
                let k = if deterministic {
                    // First maximum, as torch.argmax.
                    (0..row.len()).fold(0, |b, k| if row[k] > row[b] { k } else { b })
                } else {
                    let u: f32 = self.rng.random();
                    let mut acc = 0f32;
                    let mut k = row.len() - 1;
                    for (j, &pj) in row.iter().enumerate() {
                        acc += pj;
                        if u < acc {
                            k = j;
                            break;
                        }
                    }
                    k
                };
                stored.push(vec![k as f32]);
            }
        } else {
            let ad = self.act_dim;
            let eps: Vec<f32> = if deterministic {
                vec![0.0; n * ad]
            } else {
                (0..n * ad)
                    .map(|_| self.rng.sample(StandardNormal))
                    .collect()
            };
            let s = self.squashed(&self.actor_p, obs, &eps, n);
            stored.extend(s.a.chunks_exact(ad).map(|r| r.to_vec()));
        }
        Ok(stored)
    }

    /// The env's action for a stored one (SB3's `unscale_action`:
    /// `low + ½(a + 1)(high − low)`, clipped to the bounds; discrete:
    /// `start + index`).
    pub fn env_action(&self, stored: &[f32]) -> Action {
        if self.is_discrete() {
            return Action::Discrete(self.start + stored[0] as i64);
        }
        Action::Continuous(
            stored
                .iter()
                .zip(self.low.iter().zip(&self.high))
                .map(|(&a, (&l, &h))| (l + 0.5 * (a + 1.0) * (h - l)).clamp(l, h))
                .collect(),
        )
    }

    /// The policy's action for one observation: a sample, or its mode when
    /// `deterministic` (`tanh μ`, or the most probable action).
    pub fn act(&mut self, obs: &[f32], deterministic: bool) -> Result<Action> {
        if obs.len() != self.obs_dim {
            return Err(AgentError::Length {
                what: "sac observation".into(),
                expected: self.obs_dim,
                got: obs.len(),
            });
        }
        let stored = self.policy_actions(obs, 1, deterministic)?;
        Ok(self.env_action(&stored[0]))
    }

    /// One vector-env step: act in every env (uniformly at random until
    /// `learning_starts` steps were taken, then from the policy), store the
    /// transitions, and train `gradient_steps` times when due. The first
    /// call resets the envs with the learner's seed.
    pub fn step(&mut self, envs: &mut dyn VectorEnv) -> Result<SacStep> {
        let n = envs.num_envs();
        if n != self.cfg.n_envs {
            return Err(AgentError::Length {
                what: "sac envs (sac.n_envs)".into(),
                expected: self.cfg.n_envs,
                got: n,
            });
        }
        let obs = match self.obs.take() {
            Some(o) => o,
            None => envs.reset(Some(self.seed))?,
        };
        let stored: Vec<Vec<f32>> = if self.env_steps < self.cfg.learning_starts {
            (0..n)
                .map(|_| {
                    if self.is_discrete() {
                        vec![self.rng.random_range(0..self.n_actions) as f32]
                    } else {
                        (0..self.act_dim)
                            .map(|_| self.rng.random_range(-1.0f32..1.0))
                            .collect()
                    }
                })
                .collect()
        } else {
            let flat: Vec<f32> = obs.iter().flatten().copied().collect();
            self.policy_actions(&flat, n, false)?
        };
        let actions: Vec<Action> = stored.iter().map(|a| self.env_action(a)).collect();
        let s = envs.step(&actions)?;
        let mut out = SacStep::default();
        for i in 0..n {
            let next = s.final_obs[i].as_ref().unwrap_or(&s.obs[i]);
            self.buffer.push(
                &obs[i],
                &stored[i],
                s.reward[i] as f32,
                next,
                s.terminated[i],
            );
            if let Some(e) = s.episode[i] {
                out.episodes.push(e);
                self.episodes += 1;
            }
        }
        self.obs = Some(s.obs);
        out.actions = stored;
        self.env_steps += n as u64;
        self.vec_steps += 1;
        if self.env_steps > self.cfg.learning_starts
            && self.vec_steps.is_multiple_of(self.cfg.train_freq)
        {
            for _ in 0..self.cfg.gradient_steps {
                out.train = Some(self.train_step()?);
            }
        }
        Ok(out)
    }

    /// Steps until `total_steps` env steps were taken in all; returns the
    /// episodes that finished on the way.
    pub fn learn(&mut self, envs: &mut dyn VectorEnv, total_steps: u64) -> Result<Vec<EpisodeEnd>> {
        let mut eps = Vec::new();
        while self.env_steps < total_steps {
            eps.extend(self.step(envs)?.episodes);
        }
        Ok(eps)
    }

    /// One gradient step on a batch sampled from the replay buffer (the
    /// reparameterisation noise, `ε_π` then `ε′`, from the learner's RNG).
    ///
    /// # Panics
    /// When the buffer is empty.
    pub fn train_step(&mut self) -> Result<TrainStats> {
        let batch = self
            .buffer
            .sample(self.cfg.batch_size, &mut self.sample_rng);
        if self.is_discrete() {
            return self.update_discrete(&batch);
        }
        let k = batch.len * self.act_dim;
        let eps_pi: Vec<f32> = (0..k).map(|_| self.rng.sample(StandardNormal)).collect();
        let eps_next: Vec<f32> = (0..k).map(|_| self.rng.sample(StandardNormal)).collect();
        self.update_continuous(&batch, &eps_pi, &eps_next)
    }

    /// One gradient step on the given batch with the given noise (`ε_π` for
    /// `s`, `ε′` for `s′`, each `[len · dim(A)]`; ignored for discrete
    /// actions): what [`Sac::train_step`] does after sampling.
    pub fn update_on(
        &mut self,
        batch: &Batch,
        eps_pi: &[f32],
        eps_next: &[f32],
    ) -> Result<TrainStats> {
        let b = batch.len;
        for (what, got, want) in [
            ("sac batch observations", batch.obs.len(), b * self.obs_dim),
            (
                "sac batch next observations",
                batch.next_obs.len(),
                b * self.obs_dim,
            ),
            ("sac batch actions", batch.actions.len(), b * self.act_dim),
            ("sac batch rewards", batch.rewards.len(), b),
            ("sac batch dones", batch.dones.len(), b),
        ] {
            if got != want {
                return Err(AgentError::Length {
                    what: what.into(),
                    expected: want,
                    got,
                });
            }
        }
        if self.is_discrete() {
            if let Some(&a) = batch
                .actions
                .iter()
                .find(|&&a| a < 0.0 || a as usize >= self.n_actions || a.fract() != 0.0)
            {
                return Err(AgentError::config(
                    "sac batch action",
                    a,
                    &format!("an index in 0..{}", self.n_actions),
                ));
            }
            return self.update_discrete(batch);
        }
        for (what, e) in [
            ("sac noise eps_pi", eps_pi),
            ("sac noise eps_next", eps_next),
        ] {
            if e.len() != b * self.act_dim {
                return Err(AgentError::Length {
                    what: what.into(),
                    expected: b * self.act_dim,
                    got: e.len(),
                });
            }
        }
        self.update_continuous(batch, eps_pi, eps_next)
    }
}
