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
//!
//! By default the schedule counts each sub-environment's own episodes (as
//! `nsrl train` wants). [`GymVectorEnv::share_schedule`] makes it count the
//! episodes of all sub-environments together instead, exactly as
//! [`crate::vector::SyncVectorEnv::share_schedule`] does for copies stepped
//! one after the other: the resets of one step take the shared count in
//! sub-environment order (sub-env `i`'s reset sees the episodes started by
//! sub-envs `0..i` on the same step), and the stage of each reset is decided
//! here in that order. A worker resets a finished sub-env within its step
//! answer only when every count that reset could take maps to the stage
//! already in force there; otherwise nsrl sets the new stage and resets it
//! with one more request. [`GymVectorEnv::set_time_limit`] and
//! [`GymVectorEnv::set_param_all`] apply an experiment's time limit and
//! fixed parameters as [`crate::registry::make_with`] does for one copy, so
//! [`super::make_vector_with`] gives the same observations, rewards and
//! stages as a `SyncVectorEnv` of `make_with` copies with a shared schedule.

use super::config::GymConfig;
use super::env::{make_in, set_attr_in};
use super::protocol::{self, op, MadeInfo, Reader};
use super::worker::Worker;
use crate::env::{check_action, Action, EnvError, Info};
use crate::params::check_param;
use crate::schedule::{Schedule, Unit};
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
    /// Episodes started by all sub-envs together, when the schedule is
    /// shared ([`GymVectorEnv::share_schedule`]).
    shared: Option<u64>,
    /// A time limit nsrl applies on top of Gymnasium's own.
    time_limit: Option<u64>,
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
            shared: None,
            time_limit: None,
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

    /// Makes the schedule count the episodes of all sub-environments
    /// together (see the module docs), as
    /// [`crate::vector::SyncVectorEnv::share_schedule`] does. Call it before
    /// the first `reset`; the schedule must count episodes.
    pub fn share_schedule(&mut self) -> Result<(), EnvError> {
        if self.started {
            return Err(EnvError::Config(
                "share_schedule must be called before the vector env's first reset".into(),
            ));
        }
        match &self.schedule {
            None => Err(EnvError::Config(format!(
                "'{}' has no schedule to share",
                self.id
            ))),
            Some(s) if s.unit != Unit::Episodes => Err(EnvError::Unsupported(format!(
                "'{}': a shared schedule counted in {} is not supported by the worker vector env",
                self.id, s.unit
            ))),
            Some(_) => {
                self.shared = Some(0);
                Ok(())
            }
        }
    }

    /// Truncates every episode after `max_episode_steps` steps (on top of
    /// Gymnasium's own limit), as [`crate::wrappers::TimeLimit`] does.
    pub fn set_time_limit(&mut self, max_episode_steps: u64) -> Result<(), EnvError> {
        if max_episode_steps == 0 {
            return Err(EnvError::Config(
                "max_episode_steps must be >= 1, got 0".into(),
            ));
        }
        self.time_limit = Some(max_episode_steps);
        Ok(())
    }

    /// Sets hidden parameter `name` in every sub-environment (it persists
    /// until a stage that names it comes into force), as
    /// [`crate::env::Env::set_param`] does on one.
    pub fn set_param_all(&mut self, name: &str, value: f64) -> Result<(), EnvError> {
        let k = check_param(&self.id, &self.made.params, name, value)?;
        let mut stored = value;
        for w in 0..self.workers.len() {
            stored = set_attr_in(&mut self.workers[w], None, name, value)?;
        }
        self.made.params[k].value = stored;
        Ok(())
    }

    /// The stage the next episode of sub-env `i` starts under, counting
    /// that episode (on the shared counter, or the sub-env's own count).
    fn next_episode_stage(&mut self, i: usize) -> usize {
        let index = match &mut self.shared {
            Some(c) => {
                *c += 1;
                *c - 1
            }
            None => self.episodes[i],
        };
        self.schedule.as_ref().map_or(0, |s| s.stage_at(index))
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

    /// Starts a new episode in sub-envs `envs` under the given stages
    /// (applying those not in force yet), with the given seeds; returns
    /// their first observations.
    fn reset_some(
        &mut self,
        envs: &[usize],
        seeds: &[Option<u64>],
        targets: &[usize],
    ) -> Result<Vec<Vec<f32>>, EnvError> {
        let mut per_worker: Vec<Vec<(usize, usize, Option<u64>)>> =
            vec![Vec::new(); self.workers.len()];
        for ((&i, &seed), &target) in envs.iter().zip(seeds).zip(targets) {
            let (w, j) = self.slot(i);
            if target != self.stage[i] {
                self.apply_stage(w, Some(j), target)?;
                self.stage[i] = target;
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
        let targets: Vec<usize> = all.iter().map(|&i| self.next_episode_stage(i)).collect();
        let obs = self.reset_some(&all, &seeds, &targets)?;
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
        // Autoreset in the worker unless the next episode starts a new stage
        // (or may: with a shared count, sub-env i's reset on this step takes
        // one of the counts c ..= c + i).
        let autoreset: Vec<bool> = (0..n)
            .map(|i| match (&self.schedule, self.shared) {
                (Some(s), Some(c)) => {
                    s.stage_at(c) == self.stage[i] && s.stage_at(c + i as u64) == self.stage[i]
                }
                (Some(s), None) => s.stage_at(self.episodes[i]) == self.stage[i],
                (None, _) => true,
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
        let mut ended = Vec::new();
        for (w, a) in answers {
            let mut r = Reader::new(&a, 1);
            for &i in &self.members[w] {
                let reward = r.f64()?;
                let term = r.u8()? != 0;
                let mut trunc = r.u8()? != 0;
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
                if self.time_limit.is_some_and(|m| self.lengths[i] >= m) {
                    trunc = true;
                }
                out.reward[i] = reward;
                out.terminated[i] = term;
                out.truncated[i] = trunc;
                if term || trunc {
                    out.episode[i] = Some(EpisodeEnd {
                        ret: self.returns[i],
                        length: self.lengths[i],
                        stage: self.stage[i],
                    });
                    ended.push((i, reset_done));
                }
            }
        }
        // The next episodes start in sub-env order (the answers came in
        // worker order, and each worker holds consecutive sub-envs).
        ended.sort_unstable_by_key(|&(i, _)| i);
        let (mut to_reset, mut targets) = (Vec::new(), Vec::new());
        for (i, reset_done) in ended {
            let target = self.next_episode_stage(i);
            if reset_done {
                debug_assert_eq!(target, self.stage[i], "autoreset across a stage change");
                self.episodes[i] += 1;
                self.returns[i] = 0.0;
                self.lengths[i] = 0;
            } else {
                to_reset.push(i);
                targets.push(target);
            }
        }
        if !to_reset.is_empty() {
            let seeds = vec![None; to_reset.len()];
            let first = self.reset_some(&to_reset, &seeds, &targets)?;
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
