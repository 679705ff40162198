//! darl-plus's default adapter, `reuse`: remember the best learner each
//! world had, and resume it when the detector recognises a return to that
//! world, on trial.
//!
//! Why not DARL's constraints: a change to a world never seen calls for
//! plasticity, and on schedules nobody tuned to the direction constraints
//! cost reward after a detection (issue 18: 0.83× PPO on a five-change
//! schedule). What a stored policy is good for is a world it was trained
//! in. So:
//!
//! * during a visit to a world, after every update, the mean return of the
//!   visit's last `GUARD_EPISODES` episodes scores the learner (its
//!   parameters, value function included, and its optimiser's state); each
//!   time the score beats the visit's best so far, that learner is kept as
//!   a candidate (the best, not the last: a constant-rate PPO on CartPole
//!   often collapses and recovers within a visit, and on the dev schedules
//!   the last learner before a change was at times mid-collapse);
//! * at a declared change with onset episode o, the visit's best candidate
//!   from before o is stored for the world left (if none, the learner from
//!   the last update with at most o episodes done, scored by the mean of
//!   the last `GUARD_EPISODES` returns before o);
//! * when the detector recognises a return to a world with a stored
//!   learner, that learner is resumed if its score beats the current
//!   learner's mean return on the episodes since the change's onset and is
//!   at least the score the current learner reached in the world it just
//!   left (a stored learner is trusted only if it was no less skilled in
//!   its world than the current one in its own: PPO keeps improving across
//!   visits, and on `cartpole-ns-5` resuming a learner from an early, weak
//!   visit cost reward), and only on trial: after `GUARD_EPISODES` episodes, if it did worse than
//!   the current learner had done since the onset, the current learner is
//!   put back;
//! * a change to a world never seen changes nothing (with
//!   `reset_optimizer`, the optimiser starts afresh): the learner goes on
//!   as plain PPO would.
//!
//! Up to a recognised return a darl-plus run is therefore step for step
//! PPO's run with the same seed (detection consumes no random numbers).

use std::collections::{BTreeMap, VecDeque};

use nsrl_agents::hook::UpdateHook;
use nsrl_agents::learner::{Learner, OptimizerState};

use crate::error::Result;
use crate::gradient::{learner_err, Adapter, ChangeContext, StepEnd};

/// Updates kept in the ring of recent learners.
const RING: usize = 64;
/// Episodes whose mean return stands for a learner.
const GUARD_EPISODES: usize = 10;
/// Recent episode returns kept.
const RETURNS: usize = 512;

/// A learner's state after one update.
#[derive(Debug, Clone)]
struct Saved {
    episodes_done: u64,
    params: Vec<f32>,
    optimizer: OptimizerState,
}

/// A learner and its score (a mean return).
#[derive(Debug, Clone)]
struct Scored {
    score: f64,
    saved: Saved,
}

/// A resumed learner on trial: the learner it replaced, that learner's
/// mean return since the onset, and the first episode the resumed one
/// plays.
#[derive(Debug, Clone)]
struct Trial {
    replaced: Scored,
    from: u64,
}

/// Candidates kept per visit (the oldest dropped first).
const CANDIDATES: usize = 16;

/// The `reuse` adapter.
pub struct ReuseAdapter {
    ring: VecDeque<Saved>,
    /// This visit's candidates, by increasing score.
    best: Vec<Scored>,
    /// World number → the learner stored for it.
    stored: BTreeMap<usize, Scored>,
    max_worlds: usize,
    returns: VecDeque<(u64, f64)>,
    live: usize,
    /// The first episode of the current visit (the last onset).
    onset: u64,
    /// The score of the learner stored for the world left last (how good
    /// the current learner was there).
    left_score: f64,
    trial: Option<Trial>,
    reset_optimizer: bool,
    counters: BTreeMap<String, u64>,
}

impl ReuseAdapter {
    /// An adapter storing at most `max_worlds` learners (the oldest stored
    /// is dropped first); with `reset_optimizer`, every declared change
    /// starts the optimiser afresh (a resumed learner brings its own).
    pub fn new(max_worlds: usize, reset_optimizer: bool) -> Self {
        let counters = [
            "changes",
            "returns_recognised",
            "resumed",
            "kept_current",
            "put_back",
        ]
        .iter()
        .map(|k| (k.to_string(), 0))
        .collect();
        Self {
            ring: VecDeque::new(),
            best: Vec::new(),
            stored: BTreeMap::new(),
            max_worlds,
            returns: VecDeque::new(),
            live: 0,
            onset: 0,
            left_score: f64::NEG_INFINITY,
            trial: None,
            reset_optimizer,
            counters,
        }
    }

    fn count(&mut self, key: &str) {
        *self.counters.entry(key.to_string()).or_default() += 1;
    }

    /// Mean of the last `n` returns of episodes in `range` (`None` if
    /// fewer than `min`).
    fn mean(&self, range: std::ops::Range<u64>, n: usize, min: usize) -> Option<f64> {
        let r: Vec<f64> = self
            .returns
            .iter()
            .rev()
            .filter(|(i, _)| range.contains(i))
            .take(n)
            .map(|(_, r)| *r)
            .collect();
        (r.len() >= min.max(1)).then(|| r.iter().sum::<f64>() / r.len() as f64)
    }

    fn resume(learner: &mut dyn Learner, s: &Saved) -> Result<()> {
        learner.restore(&s.params).map_err(learner_err)?;
        learner
            .set_optimizer_state(&s.optimizer)
            .map_err(learner_err)
    }

    fn saved(learner: &dyn Learner, episodes_done: u64) -> Saved {
        Saved {
            episodes_done,
            params: learner.snapshot(),
            optimizer: learner.optimizer_state(),
        }
    }

    /// A declared change with onset `onset`: the visit's learner is stored
    /// for the world left.
    fn left(&mut self, learner: &mut dyn Learner, onset: u64) -> Result<()> {
        let best = self
            .best
            .iter()
            .rev()
            .find(|c| c.saved.episodes_done <= onset)
            .cloned();
        let last = || {
            let saved = self
                .ring
                .iter()
                .rev()
                .find(|s| s.episodes_done <= onset)
                .or(self.ring.front())
                .cloned()?;
            let score = self.mean(0..onset, GUARD_EPISODES, 1)?;
            Some(Scored { score, saved })
        };
        let chosen = best.or_else(last);
        self.left_score = f64::NEG_INFINITY;
        if let Some(c) = chosen {
            self.left_score = c.score;
            self.stored.insert(self.live, c);
            while self.stored.len() > self.max_worlds {
                let oldest = self
                    .stored
                    .iter()
                    .min_by_key(|(_, c)| c.saved.episodes_done)
                    .map(|(k, _)| *k);
                if let Some(k) = oldest {
                    self.stored.remove(&k);
                }
            }
        }
        self.best.clear();
        self.trial = None;
        self.onset = onset;
        if self.reset_optimizer {
            let n = learner.optimizer_state().moments.len();
            let fresh = OptimizerState {
                step: 0,
                moments: vec![0.0; n],
            };
            learner.set_optimizer_state(&fresh).map_err(learner_err)?;
        }
        Ok(())
    }

    /// A recognised return to world `k` after `episodes_done` episodes.
    fn returned(&mut self, learner: &mut dyn Learner, k: usize, episodes_done: u64) -> Result<()> {
        self.count("returns_recognised");
        let Some(stored) = self.stored.get(&k).cloned() else {
            return Ok(());
        };
        let now = self.mean(self.onset..u64::MAX, usize::MAX, 1);
        if now.is_some_and(|now| stored.score <= now) || stored.score < self.left_score {
            self.count("kept_current");
            return Ok(());
        }
        self.trial = Some(Trial {
            replaced: Scored {
                score: now.unwrap_or(f64::NEG_INFINITY),
                saved: Self::saved(learner, episodes_done),
            },
            from: episodes_done,
        });
        Self::resume(learner, &stored.saved)?;
        self.count("resumed");
        Ok(())
    }
}

impl UpdateHook for ReuseAdapter {}

impl Adapter for ReuseAdapter {
    fn on_change(&mut self, _: &mut dyn Learner, _: &ChangeContext<'_>) -> Result<()> {
        Ok(())
    }

    fn after_step(&mut self, learner: &mut dyn Learner, end: &StepEnd<'_>) -> Result<()> {
        for e in end.new_episodes {
            self.returns.push_back((e.index, e.ret));
        }
        while self.returns.len() > RETURNS {
            self.returns.pop_front();
        }
        if let Some(t) = &self.trial {
            let (from, replaced) = (t.from, t.replaced.clone());
            if let Some(m) = self.mean(from..u64::MAX, GUARD_EPISODES, GUARD_EPISODES) {
                self.trial = None;
                if m < replaced.score {
                    Self::resume(learner, &replaced.saved)?;
                    self.count("put_back");
                }
            }
        }
        if end.declared.is_some() {
            self.count("changes");
            self.left(learner, end.onset.unwrap_or(end.episodes_done))?;
        }
        if let Some(w) = end.world {
            if let Some(k) = w.recognised {
                self.returned(learner, k, end.episodes_done)?;
            }
            self.live = w.live;
        }
        let score = self.mean(self.onset..u64::MAX, GUARD_EPISODES, GUARD_EPISODES);
        if let Some(score) = score {
            if self.best.last().is_none_or(|b| score > b.score) {
                let saved = Self::saved(learner, end.episodes_done);
                self.best.push(Scored { score, saved });
                if self.best.len() > CANDIDATES {
                    self.best.remove(0);
                }
            }
        }
        self.ring.push_back(Self::saved(learner, end.episodes_done));
        while self.ring.len() > RING {
            self.ring.pop_front();
        }
        Ok(())
    }

    fn counters(&self) -> BTreeMap<String, u64> {
        self.counters.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episodes::EpisodeRecord;
    use crate::gradient::WorldView;
    use crate::method::Declared;
    use nsrl_agents::ppo::{Ppo, PpoConfig};
    use nsrl_envs::Space;

    fn episodes(from: u64, n: u64, ret: f64) -> Vec<EpisodeRecord> {
        (from..from + n)
            .map(|index| EpisodeRecord {
                index,
                ret,
                length: ret as u64,
                stage: 0,
                env_step: 0,
                states: Vec::new(),
                actions: Vec::new(),
            })
            .collect()
    }

    /// One step's end: `eps`, a change with `onset` if given, the world.
    fn step(
        a: &mut ReuseAdapter,
        l: &mut Ppo,
        eps: &[EpisodeRecord],
        onset: Option<u64>,
        world: WorldView,
    ) {
        let done = eps.last().map_or(0, |e| e.index + 1);
        let d = Declared::default();
        let end = StepEnd {
            episodes_done: done,
            new_episodes: eps,
            declared: onset.map(|_| &d),
            onset,
            world: Some(world),
        };
        a.after_step(l, &end).unwrap();
    }

    fn params(l: &mut Ppo, v: f32) -> Vec<f32> {
        let p = vec![v; l.params().len()];
        l.restore(&p).unwrap();
        p
    }

    #[test]
    fn the_best_learner_of_a_world_is_resumed_on_a_return_and_put_back_if_worse() {
        let (o, act) = (Space::box_uniform(-1.0, 1.0, vec![4]), Space::discrete(2));
        let mut l = Ppo::new(PpoConfig::thesis(), &o, &act, 0).unwrap();
        let mut a = ReuseAdapter::new(8, false);
        let w = |live, recognised| WorldView { live, recognised };
        // World 0: learner p0 scores 200 over ten episodes, then p1 only 50.
        let p0 = params(&mut l, 0.1);
        step(&mut a, &mut l, &episodes(0, 10, 200.0), None, w(0, None));
        let _p1 = params(&mut l, 0.2);
        step(&mut a, &mut l, &episodes(10, 10, 50.0), None, w(0, None));
        // A change at episode 20 to a new world 1: nothing changes.
        let p2 = params(&mut l, 0.3);
        step(&mut a, &mut l, &episodes(20, 3, 10.0), Some(20), w(1, None));
        assert_eq!(l.params(), &p2[..]);
        step(&mut a, &mut l, &episodes(23, 8, 10.0), None, w(1, None));
        // Back to world 0 at episode 31: the current learner made 20 since
        // then, world 0's best (p0, 200) is resumed, not its last (p1).
        step(
            &mut a,
            &mut l,
            &episodes(31, 3, 20.0),
            Some(31),
            w(0, Some(0)),
        );
        assert_eq!(l.params(), &p0[..]);
        // On trial it makes 5 over ten episodes (< 20): p2 is put back.
        step(&mut a, &mut l, &episodes(34, 10, 5.0), None, w(0, None));
        assert_eq!(l.params(), &p2[..]);
        let c = a.counters();
        assert_eq!(
            [
                c["changes"],
                c["returns_recognised"],
                c["resumed"],
                c["put_back"]
            ],
            [2, 1, 1, 1]
        );
        // Back to world 1 at 44, where the current learner already makes
        // more (30 > 10 stored for world 1): it is kept.
        step(
            &mut a,
            &mut l,
            &episodes(44, 3, 30.0),
            Some(44),
            w(1, Some(1)),
        );
        assert_eq!(l.params(), &p2[..]);
        assert_eq!(a.counters()["kept_current"], 1);
    }
}
