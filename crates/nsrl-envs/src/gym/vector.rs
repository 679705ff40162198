//! [`GymVectorEnv`]: many Gymnasium environments over several worker
//! processes, stepped in parallel, as a [`VectorEnv`] with same-step
//! autoreset (see [`crate::vector`]).
//!
//! Sub-environment `i` lives in worker `i * num_workers / num_envs`; one
//! step sends every worker its actions first and then collects the answers,
//! so the workers compute at the same time (one per core). Each worker
//! resets its finished sub-environments within the same answer, except when
//! the sub-environment's next episode starts a new schedule stage: then nsrl
//! sets the stage's parameters and resets it with one more request, so the
//! change applies exactly at the episode the schedule names.

use super::config::GymConfig;
use super::env::{make_in, set_attr_in};
use super::protocol::{self, op, MadeInfo, Reader};
use super::worker::Worker;
use crate::env::{check_action, Action, EnvError, Info};
use crate::schedule::Schedule;
use crate::space::Space;
use crate::vector::{EpisodeEnd, VecStep, VectorEnv};

/// Gymnasium environments in worker processes, stepped together.
pub struct GymVectorEnv {
    id: String,
    workers: Vec<Worker>,
    /// Sub-env indices held by each worker, in the worker's order.
    members: Vec<Vec<usize>>,
    made: MadeInfo,
    obs_len: usize,
    schedule: Option<Schedule>,
    episodes: Vec<u64>,
    stage: Vec<usize>,
    returns: Vec<f64>,
    lengths: Vec<u64>,
    first_seed: Option<u64>,
    started: bool,
    broken: Option<String>,
}

impl GymVectorEnv {
    /// Starts `num_workers` workers holding `num_envs` copies of `cfg`'s
    /// environment between them; `schedule` (optional) is applied to every
    /// sub-environment by its own episode count. A first `reset(None)` seeds
    /// sub-environment `i` with `seed + i`.
    pub fn new(
        cfg: &GymConfig,
        schedule: Option<Schedule>,
        num_envs: usize,
        num_workers: usize,
        seed: u64,
    ) -> Result<Self, EnvError> {
        cfg.check()?;
        if num_envs == 0 {
            return Err(EnvError::Config("num_envs must be >= 1, got 0".into()));
        }
        if num_workers == 0 || num_workers > num_envs {
            return Err(EnvError::Config(format!(
                "num_workers must be in [1, num_envs = {num_envs}], got {num_workers}"
            )));
        }
        let mut members = vec![Vec::new(); num_workers];
        for i in 0..num_envs {
            members[i * num_workers / num_envs].push(i);
        }
        // Start the workers side by side: each pays Python's start-up once.
        let spawned: Vec<Result<Worker, EnvError>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..num_workers)
                .map(|w| {
                    let label = format!("gym worker {w} for '{}'", cfg.id);
                    s.spawn(move || Worker::spawn(cfg, label))
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("worker start-up thread"))
                .collect()
        });
        let mut workers = spawned.into_iter().collect::<Result<Vec<_>, _>>()?;
        let mut made = None;
        for (w, m) in workers.iter_mut().zip(&members) {
            made = Some(make_in(w, cfg, m.len())?);
        }
        let made = made.expect("at least one worker");
        let id = format!("gym:{}", cfg.id);
        if let Some(s) = &schedule {
            s.check_against(&id, &made.params)?;
        }
        let mut v = GymVectorEnv {
            id,
            obs_len: made.obs_space.flat_dim(),
            workers,
            members,
            made,
            schedule,
            episodes: vec![0; num_envs],
            stage: vec![0; num_envs],
            returns: vec![0.0; num_envs],
            lengths: vec![0; num_envs],
            first_seed: Some(seed),
            started: false,
            broken: None,
        };
        if v.schedule.is_some() {
            for w in 0..v.workers.len() {
                v.apply_stage(w, None, 0)?;
            }
        }
        Ok(v)
    }

    /// The environment id (`gym:<ID>`).
    pub fn id(&self) -> &str {
        &self.id
    }

    /// Number of worker processes.
    pub fn num_workers(&self) -> usize {
        self.workers.len()
    }

    /// The process ids of the workers (tests use them to kill one).
    pub fn worker_pids(&self) -> Vec<u32> {
        self.workers.iter().map(Worker::pid).collect()
    }

    /// Episodes started so far by each sub-environment.
    pub fn episodes_started(&self) -> &[u64] {
        &self.episodes
    }

    /// Sets the parameters of `stage` on one sub-env (`Some(local index)`)
    /// or all of worker `w`'s.
    fn apply_stage(
        &mut self,
        w: usize,
        local: Option<usize>,
        stage: usize,
    ) -> Result<(), EnvError> {
        let Some(s) = &self.schedule else {
            return Ok(());
        };
        for (name, &v) in &s.stages[stage].params {
            set_attr_in(&mut self.workers[w], local, name, v)?;
        }
        Ok(())
    }

    /// Sends each worker its request, then collects every answer (also
    /// after a failure, so no answer is left in a pipe). The first error
    /// wins and makes the vector env refuse further use: a bridged rollout
    /// that failed once stops.
    fn exchange(
        &mut self,
        opcode: u8,
        reqs: Vec<(usize, Vec<u8>)>,
    ) -> Result<Vec<(usize, Vec<u8>)>, EnvError> {
        if let Some(msg) = &self.broken {
            return Err(EnvError::Bridge(format!(
                "an earlier error stopped this vector env: {msg}"
            )));
        }
        let mut first_err = None;
        let mut sent = Vec::with_capacity(reqs.len());
        for (w, body) in &reqs {
            match self.workers[*w].send(opcode, body) {
                Ok(()) => sent.push(*w),
                Err(e) => {
                    first_err.get_or_insert(e);
                    break;
                }
            }
        }
        let mut answers = Vec::with_capacity(sent.len());
        for w in sent {
            match self.workers[w].recv() {
                Ok(a) => answers.push((w, a)),
                Err(e) => {
                    first_err.get_or_insert(e);
                }
            }
        }
        match first_err {
            Some(e) => {
                self.broken = Some(e.to_string());
                Err(e)
            }
            None => Ok(answers),
        }
    }

    /// Where sub-env `i` lives: (worker, local index).
    fn slot(&self, i: usize) -> (usize, usize) {
        for (w, m) in self.members.iter().enumerate() {
            if let Some(j) = m.iter().position(|&x| x == i) {
                return (w, j);
            }
        }
        unreachable!("every sub-env has a worker")
    }

    /// Starts a new episode in sub-envs `envs` (applying due stage changes),
    /// with the given seeds; returns their first observations.
    fn reset_some(
        &mut self,
        envs: &[usize],
        seeds: &[Option<u64>],
    ) -> Result<Vec<Vec<f32>>, EnvError> {
        let mut per_worker: Vec<Vec<(usize, usize, Option<u64>)>> =
            vec![Vec::new(); self.workers.len()];
        for (&i, &seed) in envs.iter().zip(seeds) {
            let (w, j) = self.slot(i);
            if let Some(s) = &self.schedule {
                let target = s.stage_at(self.episodes[i]);
                if target != self.stage[i] {
                    self.apply_stage(w, Some(j), target)?;
                    self.stage[i] = target;
                }
            }
            per_worker[w].push((i, j, seed));
        }
        let mut reqs = Vec::new();
        for (w, items) in per_worker.iter().enumerate() {
            if items.is_empty() {
                continue;
            }
            let mut body = Vec::with_capacity(4 + 13 * items.len());
            body.extend_from_slice(&(items.len() as u32).to_le_bytes());
            for &(_, j, seed) in items {
                body.extend_from_slice(&(j as u32).to_le_bytes());
                body.push(seed.is_some() as u8);
                body.extend_from_slice(&seed.unwrap_or(0).to_le_bytes());
            }
            reqs.push((w, body));
        }
        let answers = self.exchange(op::RESET, reqs)?;
        let mut out = vec![Vec::new(); self.episodes.len()];
        for (w, a) in answers {
            let items = &per_worker[w];
            let mut r = Reader::new(&a, 1);
            for &(i, _, _) in items {
                r.obs(self.made.obs_dtype, self.obs_len, &mut out[i])?;
                r.extras()?;
                self.episodes[i] += 1;
                self.returns[i] = 0.0;
                self.lengths[i] = 0;
            }
        }
        Ok(envs.iter().map(|&i| std::mem::take(&mut out[i])).collect())
    }
}

impl VectorEnv for GymVectorEnv {
    fn num_envs(&self) -> usize {
        self.episodes.len()
    }

    fn single_observation_space(&self) -> &Space {
        &self.made.obs_space
    }

    fn single_action_space(&self) -> &Space {
        &self.made.act_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<Vec<f32>>, EnvError> {
        let seed = seed.or(self.first_seed.take());
        self.first_seed = None;
        let all: Vec<usize> = (0..self.num_envs()).collect();
        let seeds: Vec<Option<u64>> = all
            .iter()
            .map(|&i| seed.map(|s| s.wrapping_add(i as u64)))
            .collect();
        let obs = self.reset_some(&all, &seeds)?;
        self.started = true;
        Ok(obs)
    }

    fn step(&mut self, actions: &[Action]) -> Result<VecStep, EnvError> {
        if !self.started {
            return Err(EnvError::NotReset);
        }
        let n = self.num_envs();
        if actions.len() != n {
            return Err(EnvError::Config(format!(
                "vector env step needs {n} actions, got {}",
                actions.len()
            )));
        }
        for a in actions {
            check_action(&self.made.act_space, a)?;
        }
        // Autoreset in the worker unless the next episode starts a new stage.
        let autoreset: Vec<bool> = (0..n)
            .map(|i| match &self.schedule {
                Some(s) => s.stage_at(self.episodes[i]) == self.stage[i],
                None => true,
            })
            .collect();
        let mut reqs = Vec::with_capacity(self.workers.len());
        for w in 0..self.workers.len() {
            let m = &self.members[w];
            let mut body = Vec::with_capacity(4 + 5 * m.len() + 8 * m.len());
            body.extend_from_slice(&(m.len() as u32).to_le_bytes());
            for j in 0..m.len() {
                body.extend_from_slice(&(j as u32).to_le_bytes());
            }
            body.extend(m.iter().map(|&i| autoreset[i] as u8));
            for &i in m {
                protocol::put_action(&mut body, &actions[i]);
            }
            reqs.push((w, body));
        }
        let answers = self.exchange(op::STEP, reqs)?;
        let mut out = VecStep {
            obs: vec![Vec::new(); n],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            final_obs: vec![None; n],
            episode: vec![None; n],
            info: vec![Info::default(); n],
        };
        let mut to_reset = Vec::new();
        for (w, a) in answers {
            let mut r = Reader::new(&a, 1);
            for &i in &self.members[w] {
                let reward = r.f64()?;
                let term = r.u8()? != 0;
                let trunc = r.u8()? != 0;
                let reset_done = r.u8()? != 0;
                r.obs(self.made.obs_dtype, self.obs_len, &mut out.obs[i])?;
                if reset_done {
                    let mut fin = Vec::with_capacity(self.obs_len);
                    r.obs(self.made.obs_dtype, self.obs_len, &mut fin)?;
                    out.final_obs[i] = Some(fin);
                }
                out.info[i].extra = r.extras()?;
                out.info[i].stage = self.stage[i];
                if !reward.is_finite() {
                    return Err(EnvError::NonFinite(format!(
                        "reward {reward} in sub-env {i}"
                    )));
                }
                self.returns[i] += reward;
                self.lengths[i] += 1;
                out.reward[i] = reward;
                out.terminated[i] = term;
                out.truncated[i] = trunc;
                if term || trunc {
                    out.episode[i] = Some(EpisodeEnd {
                        ret: self.returns[i],
                        length: self.lengths[i],
                        stage: self.stage[i],
                    });
                    if reset_done {
                        self.episodes[i] += 1;
                        self.returns[i] = 0.0;
                        self.lengths[i] = 0;
                    } else {
                        to_reset.push(i);
                    }
                }
            }
        }
        if !to_reset.is_empty() {
            let seeds = vec![None; to_reset.len()];
            let first = self.reset_some(&to_reset, &seeds)?;
            for (&i, o) in to_reset.iter().zip(first) {
                out.final_obs[i] = Some(std::mem::replace(&mut out.obs[i], o));
            }
        }
        Ok(out)
    }

    fn stages(&self) -> Vec<usize> {
        self.stage.clone()
    }
}
