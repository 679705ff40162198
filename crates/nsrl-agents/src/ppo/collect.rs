//! Rollout collection: how a [`Ppo`] learner steps its vector env between
//! updates (episodes span rollouts; truncation-aware bootstrap values).

use nsrl_envs::VectorEnv;

use super::Ppo;
use crate::error::{AgentError, Result};
use crate::rollout::{FinishedEpisode, Rollout};

impl Ppo {
    /// The current observations of the vector env `[N · obs_dim]` (None
    /// before the first [`Ppo::collect`]).
    pub fn current_obs(&self) -> Option<&[f32]> {
        self.obs.as_deref()
    }

    /// Forgets the current observations, so the next [`Ppo::collect`]
    /// resets the envs (with [`Ppo::env_seed`]).
    pub fn forget_envs(&mut self) {
        self.obs = None;
        self.ep_states.clear();
    }

    /// Collects `n_steps` steps in each of the vector env's `n_envs` envs
    /// with the current policy and computes GAE. The first call resets the
    /// envs with [`Ppo::env_seed`]; later calls continue where the previous
    /// one stopped (episodes span rollouts).
    pub fn collect(&mut self, envs: &mut dyn VectorEnv) -> Result<Rollout> {
        let n = envs.num_envs();
        if n != self.cfg.n_envs {
            return Err(AgentError::config(
                "ppo.n_envs",
                self.cfg.n_envs,
                &format!("the vector env's number of envs ({n})"),
            ));
        }
        if envs.single_observation_space() != &self.obs_space
            || envs.single_action_space() != &self.act_space
        {
            return Err(AgentError::UnsupportedSpace(format!(
                "the vector env has spaces {} / {}, the learner was built for {} / {}",
                envs.single_observation_space().describe(),
                envs.single_action_space().describe(),
                self.obs_space.describe(),
                self.act_space.describe()
            )));
        }
        let od = self.net().obs_dim();
        let ad = self.net().action_kind().stored_dim();
        if self.obs.is_none() {
            let first = envs.reset(Some(self.env_seed()))?;
            self.obs = Some(flatten(first, od)?);
            self.ep_states = vec![Vec::new(); n];
        }
        let t_max = self.cfg.n_steps;
        let total = t_max * n;
        let mut r = Rollout {
            n_envs: n,
            n_steps: t_max,
            obs_dim: od,
            act_dim: ad,
            obs: Vec::with_capacity(total * od),
            actions: Vec::with_capacity(total * ad),
            rewards: Vec::with_capacity(total),
            terminated: Vec::with_capacity(total),
            truncated: Vec::with_capacity(total),
            values: Vec::with_capacity(total),
            log_probs: Vec::with_capacity(total),
            final_values: Vec::with_capacity(total),
            last_values: Vec::with_capacity(n),
            stages: Vec::with_capacity(total),
            ..Rollout::default()
        };
        let mut env_actions = Vec::with_capacity(n);
        for _ in 0..t_max {
            let cur = self.obs.take().expect("observations are set above");
            env_actions.clear();
            let net = self.loss.net();
            let out = net.act_batch(&self.theta, &cur, n, false, &mut self.rng)?;
            for (e, a) in out.actions.iter().enumerate() {
                env_actions.push(net.action_kind().to_env_action(a));
                r.actions.extend_from_slice(a);
                if self.record_states {
                    self.ep_states[e].extend_from_slice(&cur[e * od..(e + 1) * od]);
                }
            }
            r.log_probs.extend_from_slice(&out.log_probs);
            r.values.extend_from_slice(&out.values);
            r.obs.extend_from_slice(&cur);
            let step = envs.step(&env_actions)?;
            self.env_steps += n as u64;
            for e in 0..n {
                r.rewards
                    .push((step.reward[e] * self.cfg.reward_scale) as f32);
                r.terminated.push(step.terminated[e]);
                r.truncated.push(step.truncated[e]);
                r.stages.push(step.info[e].stage);
                let fv = match (&step.final_obs[e], step.truncated[e] && !step.terminated[e]) {
                    (Some(fo), true) => {
                        check_len(fo, od)?;
                        self.loss.net().value_batch(&self.theta, fo, 1)?[0]
                    }
                    _ => 0.0,
                };
                r.final_values.push(fv);
                if let Some(ep) = step.episode[e] {
                    self.episodes += 1;
                    let states = if self.record_states {
                        std::mem::take(&mut self.ep_states[e])
                    } else {
                        Vec::new()
                    };
                    r.episodes.push(FinishedEpisode {
                        env: e,
                        ret: ep.ret,
                        length: ep.length,
                        stage: ep.stage,
                        env_step: self.env_steps,
                        states,
                    });
                }
            }
            self.obs = Some(flatten(step.obs, od)?);
        }
        let last = self.obs.as_deref().expect("set in the loop");
        for e in 0..n {
            r.last_values.push(
                self.loss
                    .net()
                    .value(&self.theta, &last[e * od..(e + 1) * od]),
            );
        }
        r.compute_advantages(self.cfg.gamma, self.cfg.gae_lambda);
        Ok(r)
    }
}

pub(super) fn check_len(o: &[f32], od: usize) -> Result<()> {
    if o.len() != od {
        return Err(AgentError::Length {
            what: "observation".into(),
            expected: od,
            got: o.len(),
        });
    }
    Ok(())
}

fn flatten(obs: Vec<Vec<f32>>, od: usize) -> Result<Vec<f32>> {
    let mut out = Vec::with_capacity(obs.len() * od);
    for o in obs {
        check_len(&o, od)?;
        out.extend_from_slice(&o);
    }
    Ok(out)
}
