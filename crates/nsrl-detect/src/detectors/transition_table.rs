//! `transition-table`: the count-based sibling of `dynamics-residual` for
//! environments whose observations are discrete (a grid of symbols, an
//! index, anything whose values repeat exactly). An environment change is a
//! change of P(s′ | s, a) (or of the first state's distribution, which no
//! policy can move); where states repeat, the empirical transition table of
//! the current world *is* its model, and a change shows as *contradictions*:
//! a state–action pair the world has produced before leading to a state it
//! never led to (a moved wall: a view that used to lead through the gap now
//! leads into the wall), or an episode starting from a first state never
//! seen. A state–action pair never seen before is not evidence either way:
//! it is where a learning policy explores, and it is left out of the test.
//!
//! The reference is the table of every transition since the last declared
//! change (exact keys: hashes of the bit patterns of s, a and s′). Each
//! episode is read as its transitions plus one from the reset to its first
//! state (with `initial_state`, the default). Of its transitions, n have a
//! pair (s, a) the reference knows, and k of those a successor that never
//! followed it. Under the null (the same world) a visit to a pair seen
//! m times with d distinct successors yields a new successor with
//! probability about d / (m + 1) (the Chinese-restaurant estimate of the
//! mass not yet seen; 0.5 for a pair seen once, 0.001 for the reset after a
//! thousand episodes that all started alike), so k is a sum of independent
//! Bernoulli(d_t / (m_t + 1)) and the episode's p-value is the
//! Poisson-binomial tail P(K ≥ k), computed exactly. A contradiction on a
//! pair seen once is no evidence; one on a pair the world has always
//! answered alike is. The episode is *anomalous* when
//! p < (α / `bonferroni_n`)^(1 / `confirm`) **and** k / n ≥ `min_rate`: under
//! the null, `confirm` consecutive independent episodes are all anomalous
//! with probability below α / `bonferroni_n` (Bonferroni over a run of that
//! many episodes), so each needs less evidence than a declaration does; the
//! minimum effect (off by default) can keep a handful of contradictions in a
//! long episode from counting.
//!
//! An ordinary episode joins the reference only `lag_episodes` episodes
//! later (5 by default). Without the lag, one ordinary-looking episode right
//! after a change (a MiniGrid agent whose path crosses few views the two
//! layouts share) would bring the new world's first state into the
//! reference, and the later episodes' strongest evidence, a first state
//! never seen, would be gone: on a study seed the first change was missed
//! that way.
//!
//! No test until the reference holds `min_transitions` transitions from
//! `min_episodes` episodes. `confirm`, `refractory_episodes`,
//! `remember_worlds` and `match_window` work as in `dynamics-residual`
//! (its module docs): anomalous episodes are held out until `confirm` in a
//! row declare a change (outside the refractory period), the reference then
//! restarts from them; with `remember_worlds` the tables of the worlds left
//! are kept and, for `match_window` episodes after a change's onset, each
//! episode is tested against them too: `confirm` episodes in a row that a
//! kept table explains (not anomalous against it, and at least half of the
//! episode's pairs known there) recognise a return to that world, whose
//! table becomes the reference again with the new episodes added. Only a
//! world that also explains the episodes that declared the change can be
//! recognised: they are the change's evidence, and a world they contradict
//! (always the one just left) is not the one returned to, however many
//! later episodes it fails to contradict (a MiniGrid path that avoids the
//! moved wall contradicts nothing of the old layout; on three seeds of a
//! full MiniGrid run such episodes "recognised" the layout just left). The decision's score and extent are the episode's contradiction
//! rate k / n, its p-value min(1, p × `bonferroni_n`).
//!
//! Rows (`nsrl detect`): `episode, s_1 … s_D, a_1 … a_K, s′_1 … s′_D` as
//! for `dynamics-residual` (K = `action_dim`, D = `state_dim` or inferred
//! from the width).
//!
//! ```
//! use nsrl_detect::detectors::transition_table::TransitionTableConfig;
//! use nsrl_detect::detectors::dynamics_residual::Transition;
//! // A ring of 6 cells; action 1 steps forward, action 0 stays; from
//! // episode 40 on, forward steps two cells.
//! let mut det = TransitionTableConfig { confirm: 2, ..Default::default() }.build(0).unwrap();
//! let mut alarms = Vec::new();
//! for ep in 0..60i64 {
//!     let step = if ep >= 40 { 2 } else { 1 };
//!     let mut s = 0i64;
//!     let mut episode = Vec::new();
//!     for t in 0..30i64 {
//!         let a = ((t * 5 + ep * 3) % 7 > 2) as i64;
//!         let s2 = (s + a * step) % 6;
//!         episode.push(Transition { s: vec![s as f64], a: vec![a as f64], s_next: vec![s2 as f64] });
//!         s = s2;
//!     }
//!     if det.update_episode(ep, &episode).unwrap().changed {
//!         alarms.push(ep);
//!     }
//! }
//! assert_eq!(alarms, vec![41]);
//! ```

use super::dynamics_residual::{check_episode_rule, Transition};
use crate::decision::{Decision, Detector, Structure};
use crate::error::{bad, DetectError, Result};
use crate::limits::{at_most, Limit};
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, VecDeque};
use std::hash::{BuildHasherDefault, DefaultHasher, Hash, Hasher};

/// Configuration of [`TransitionTable`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransitionTableConfig {
    /// State dimension; 0 = infer from the row width (rows only) as
    /// (width − `action_dim`) / 2.
    pub state_dim: usize,
    /// Values per action (≥ 1; a discrete action is its index, one value).
    pub action_dim: usize,
    /// Significance level α in (0, 1).
    pub alpha: f64,
    /// Episodes per run for the Bonferroni correction (≥ 1).
    pub bonferroni_n: usize,
    /// Minimum effect: the episode's contradiction rate k / n, in [0, 1].
    pub min_rate: f64,
    /// Episodes an ordinary episode waits before it joins the reference,
    /// 0..=1000000.
    pub lag_episodes: usize,
    /// Also test each episode's first state (a transition from the reset).
    pub initial_state: bool,
    /// Reference transitions needed before testing (≥ 1).
    pub min_transitions: usize,
    /// Reference episodes needed before testing (≥ 1).
    pub min_episodes: usize,
    /// Consecutive anomalous episodes that declare a change, 1..=100.
    pub confirm: usize,
    /// Episodes after a declared change in which no change is declared,
    /// 0..=100000.
    pub refractory_episodes: u64,
    /// Keep the tables of up to this many past worlds and recognise a
    /// return to one, 0..=64 (0 = off).
    pub remember_worlds: usize,
    /// With `remember_worlds`: episodes after a change's onset in which a
    /// return is looked for, 1..=100000.
    pub match_window: u64,
}

impl Default for TransitionTableConfig {
    fn default() -> Self {
        Self {
            state_dim: 0,
            action_dim: 1,
            alpha: 0.05,
            bonferroni_n: 1000,
            min_rate: 0.0,
            lag_episodes: 5,
            initial_state: true,
            min_transitions: 200,
            min_episodes: 5,
            confirm: 1,
            refractory_episodes: 0,
            remember_worlds: 0,
            match_window: 30,
        }
    }
}

impl TransitionTableConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[
            ("state_dim", self.state_dim, Limit::Dim),
            ("action_dim", self.action_dim, Limit::Dim),
            ("min_transitions", self.min_transitions, Limit::Window),
            ("min_episodes", self.min_episodes, Limit::Window),
            ("lag_episodes", self.lag_episodes, Limit::Window),
        ])?;
        if self.action_dim < 1 {
            return Err(bad("action_dim", self.action_dim, "an integer >= 1"));
        }
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(bad("alpha", self.alpha, "a number in (0, 1)"));
        }
        if self.bonferroni_n < 1 {
            return Err(bad("bonferroni_n", self.bonferroni_n, "an integer >= 1"));
        }
        if !(0.0..=1.0).contains(&self.min_rate) {
            return Err(bad("min_rate", self.min_rate, "a number in [0, 1]"));
        }
        if self.min_transitions < 1 {
            return Err(bad(
                "min_transitions",
                self.min_transitions,
                "an integer >= 1",
            ));
        }
        if self.min_episodes < 1 {
            return Err(bad("min_episodes", self.min_episodes, "an integer >= 1"));
        }
        check_episode_rule(
            self.confirm,
            self.refractory_episodes,
            self.remember_worlds,
            self.match_window,
        )
    }

    /// Builds the detector (no randomness: `seed` is unused).
    pub fn build(&self, _seed: u64) -> Result<TransitionTable> {
        self.check()?;
        Ok(TransitionTable {
            cfg: self.clone(),
            table: Table::default(),
            pending: Vec::new(),
            queue: VecDeque::new(),
            last_declared: None,
            next_index: 0,
            past: Vec::new(),
            world: 0,
            next_world: 1,
            onset: None,
            streaks: Vec::new(),
            fits_onset: Vec::new(),
            since_change: Vec::new(),
            recognised: None,
            trace: None,
            last: Decision::NONE,
        })
    }
}

/// A fixed hasher (std's SipHash with zero keys): the keys never depend on
/// a random seed, so runs repeat bit for bit.
type Fixed = BuildHasherDefault<DefaultHasher>;

/// A hash of the bit patterns of some value slices (64 bits; two different
/// inputs share a hash with probability about 2⁻⁶⁴ per pair).
fn hash(parts: &[&[f64]]) -> u64 {
    let mut h = DefaultHasher::new();
    for part in parts {
        part.len().hash(&mut h);
        for v in part.iter() {
            // +0.0 and −0.0 are one value.
            (if *v == 0.0 { 0.0f64 } else { *v }).to_bits().hash(&mut h);
        }
    }
    h.finish()
}

/// The key of a transition's pair (s, a) and of its successor s′.
type Keys = (u64, u64);

/// The pair key of the reset (the virtual transition to an episode's first
/// state): no state hashes to it but by a 2⁻⁶⁴ chance.
const RESET: u64 = 0x7e5e_7000_0000_0001;

/// An episode's keys: the reset's (with `initial_state`) and then each
/// transition's.
fn episode_keys(episode: &[Transition], initial_state: bool) -> Vec<Keys> {
    let first = episode
        .first()
        .filter(|_| initial_state)
        .map(|t| (RESET, hash(&[&t.s])));
    first
        .into_iter()
        .chain(
            episode
                .iter()
                .map(|t| (hash(&[&t.s, &t.a]), hash(&[&t.s_next]))),
        )
        .collect()
}

/// A world's transition table: per pair (s, a) its visits and the
/// successors seen.
#[derive(Debug, Clone, Default)]
struct Table {
    pairs: HashMap<u64, (u64, Vec<u64>), Fixed>,
    transitions: u64,
    episodes: usize,
}

impl Table {
    /// The null probabilities d / (m + 1) of the episode's transitions with
    /// a known pair, and whether each is a contradiction.
    fn probe(&self, keys: &[Keys]) -> Vec<(f64, bool)> {
        keys.iter()
            .filter_map(|(sa, next)| {
                self.pairs
                    .get(sa)
                    .map(|(m, seen)| (seen.len() as f64 / (*m as f64 + 1.0), !seen.contains(next)))
            })
            .collect()
    }

    fn add(&mut self, keys: &[Keys]) {
        for &(sa, next) in keys {
            let (m, seen) = self.pairs.entry(sa).or_default();
            *m += 1;
            if !seen.contains(&next) {
                seen.push(next);
            }
        }
        self.transitions += keys.len() as u64;
        self.episodes += 1;
    }
}

/// P(K ≥ k) for K a sum of independent Bernoulli(p_i) (Poisson-binomial),
/// by dynamic programming over the counts 0 … k − 1 with k absorbing, so
/// the upper tail is summed directly (no 1 − cdf cancellation).
fn poisson_binomial_sf(p: &[f64], k: usize) -> f64 {
    if k == 0 {
        return 1.0;
    }
    let mut dist = vec![0.0; k + 1];
    dist[0] = 1.0;
    for &q in p {
        dist[k] += dist[k - 1] * q;
        for j in (1..k).rev() {
            dist[j] = dist[j] * (1.0 - q) + dist[j - 1] * q;
        }
        dist[0] *= 1.0 - q;
    }
    dist[k]
}

/// One tested episode, as recorded by [`TransitionTable::set_trace`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableTest {
    /// The episode's number.
    pub index: i64,
    /// Its transitions with a pair (s, a) the reference knows, n (the
    /// reset's included).
    pub known: u64,
    /// The contradictions among them, k.
    pub contradictions: u64,
    /// The mean null probability of a contradiction over its known
    /// transitions (0 with none).
    pub null_rate: f64,
    /// min(1, p × `bonferroni_n`).
    pub p_value: f64,
    /// Whether the episode failed the test.
    pub anomalous: bool,
}

/// The `transition-table` detector (module docs).
#[derive(Debug)]
pub struct TransitionTable {
    cfg: TransitionTableConfig,
    table: Table,
    /// Anomalous episodes held out of the reference: index and keys.
    pending: Vec<(i64, Vec<Keys>)>,
    /// Accepted episodes waiting to join the reference (`lag_episodes`).
    queue: VecDeque<Vec<Keys>>,
    last_declared: Option<i64>,
    next_index: i64,
    /// Past worlds: number and table, oldest first.
    past: Vec<(usize, Table)>,
    world: usize,
    next_world: usize,
    onset: Option<i64>,
    /// Per past world, the episodes in a row it has explained since the
    /// last change.
    streaks: Vec<usize>,
    /// Per past world, whether it explains every episode that declared the
    /// last change (only such a world can be recognised).
    fits_onset: Vec<bool>,
    /// The episodes since the last declared change (while a return may
    /// still be recognised).
    since_change: Vec<Vec<Keys>>,
    recognised: Option<usize>,
    trace: Option<Vec<TableTest>>,
    last: Decision,
}

impl TransitionTable {
    /// The test of `keys` against `table`; `None` while it is too small.
    fn test(&self, table: &Table, index: i64, keys: &[Keys]) -> Option<TableTest> {
        let c = &self.cfg;
        if (table.transitions as usize) < c.min_transitions || table.episodes < c.min_episodes {
            return None;
        }
        let probe = table.probe(keys);
        let n = probe.len() as u64;
        let k = probe.iter().filter(|(_, c)| *c).count();
        let q: Vec<f64> = probe.iter().map(|(q, _)| *q).collect();
        let r = if n > 0 {
            q.iter().sum::<f64>() / n as f64
        } else {
            0.0
        };
        let p = poisson_binomial_sf(&q, k);
        let level = (c.alpha / c.bonferroni_n as f64).powf(1.0 / c.confirm as f64);
        let anomalous = p < level && k as f64 >= c.min_rate * n as f64 && n > 0;
        let k = k as u64;
        Some(TableTest {
            index,
            known: n,
            contradictions: k,
            null_rate: r,
            p_value: (p * c.bonferroni_n as f64).min(1.0),
            anomalous,
        })
    }

    /// Feeds one episode's transitions (numbered on from the last episode).
    pub fn update(&mut self, episode: &[Transition]) -> Result<Decision> {
        self.update_episode(self.next_index, episode)
    }

    /// Feeds one episode's transitions with its episode number (the number
    /// `refractory_episodes` and `match_window` count in).
    pub fn update_episode(&mut self, index: i64, episode: &[Transition]) -> Result<Decision> {
        self.check_episode(episode)?;
        self.next_index = index + 1;
        self.recognised = None;
        let keys = episode_keys(episode, self.cfg.initial_state);
        self.look_for_return(index, &keys);
        if self.recognised.is_some() {
            self.last = Decision::NONE;
            return Ok(self.last);
        }
        let Some(t) = self.test(&self.table, index, &keys) else {
            self.table.add(&keys);
            self.remember_since_change(&keys);
            self.last = Decision::NONE;
            return Ok(self.last);
        };
        if let Some(tr) = self.trace.as_mut() {
            tr.push(t);
        }
        let rate = t.contradictions as f64 / (t.known.max(1)) as f64;
        let mut d = Decision {
            changed: false,
            p_value: Some(t.p_value),
            score: Some(rate),
            extent: Some(rate),
        };
        if !t.anomalous {
            for (_, ep) in std::mem::take(&mut self.pending) {
                self.accept(ep);
            }
            self.accept(keys);
            self.last = d;
            return Ok(d);
        }
        self.pending.push((index, keys));
        if self.pending.len() < self.cfg.confirm {
            self.last = d;
            return Ok(d);
        }
        let pending = std::mem::take(&mut self.pending);
        let declared = self
            .last_declared
            .is_none_or(|i| (index - i) as u64 >= self.cfg.refractory_episodes);
        let mut old = std::mem::take(&mut self.table);
        let onset = pending[0].0;
        // Accepted episodes still waiting are the old world's: an accepted
        // episode ends a pending run, so all of them came before this one.
        for ep in std::mem::take(&mut self.queue) {
            old.add(&ep);
        }
        for (_, ep) in &pending {
            self.table.add(ep);
        }
        if declared {
            d.changed = true;
            self.last_declared = Some(index);
            self.onset = Some(onset);
            if self.cfg.remember_worlds > 0 {
                self.past.push((self.world, old));
                if self.past.len() > self.cfg.remember_worlds {
                    self.past.remove(0);
                }
                self.streaks = vec![0; self.past.len()];
                self.fits_onset = (0..self.past.len())
                    .map(|w| {
                        pending
                            .iter()
                            .all(|(i, k)| self.explains(&self.past[w].1, *i, k))
                    })
                    .collect();
                self.since_change = pending.into_iter().map(|(_, k)| k).collect();
            }
            self.world = self.next_world;
            self.next_world += 1;
        }
        self.last = d;
        Ok(d)
    }

    /// An episode that joins the reference: it waits `lag_episodes`
    /// episodes in the queue first.
    fn accept(&mut self, keys: Vec<Keys>) {
        self.remember_since_change(&keys);
        self.queue.push_back(keys);
        while self.queue.len() > self.cfg.lag_episodes {
            if let Some(ep) = self.queue.pop_front() {
                self.table.add(&ep);
            }
        }
    }

    /// Keeps the episode for a recognised return, while one may come.
    fn remember_since_change(&mut self, keys: &[Keys]) {
        if !self.streaks.is_empty() {
            self.since_change.push(keys.to_vec());
        }
    }

    /// Whether `table` explains the episode: not anomalous against it, and
    /// most of the episode's pairs known there (an episode of pairs no
    /// world knows is explained by none).
    fn explains(&self, table: &Table, index: i64, keys: &[Keys]) -> bool {
        self.test(table, index, keys)
            .is_some_and(|t| !t.anomalous && 2 * t.known >= keys.len() as u64)
    }

    /// Tests the episode against the kept worlds while a return may be
    /// recognised; on a recognition the world's table becomes the reference.
    fn look_for_return(&mut self, index: i64, keys: &[Keys]) {
        let Some(onset) = self.onset else { return };
        if self.streaks.is_empty() {
            return;
        }
        if (index - onset) as u64 >= self.cfg.match_window {
            self.streaks.clear();
            self.since_change.clear();
            return;
        }
        let mut best = None;
        for w in 0..self.past.len() {
            let explained = self.fits_onset[w] && self.explains(&self.past[w].1, index, keys);
            self.streaks[w] = if explained { self.streaks[w] + 1 } else { 0 };
            if self.streaks[w] >= self.cfg.confirm && best.is_none() {
                best = Some(w);
            }
        }
        let Some(w) = best else { return };
        let (number, mut table) = self.past.remove(w);
        // The episodes since the change (those still queued among them).
        self.queue.clear();
        for ep in std::mem::take(&mut self.since_change) {
            table.add(&ep);
        }
        for (_, ep) in std::mem::take(&mut self.pending) {
            table.add(&ep);
        }
        table.add(keys);
        // The world being left (the one numbered at the change) is dropped:
        // it was the known world all along.
        self.table = table;
        self.world = number;
        self.recognised = Some(number);
        self.streaks.clear();
        self.fits_onset.clear();
    }

    fn check_episode(&self, episode: &[Transition]) -> Result<()> {
        let (sd, ad) = (self.cfg.state_dim, self.cfg.action_dim);
        for (i, t) in episode.iter().enumerate() {
            let dims_ok = (sd == 0 || (t.s.len() == sd && t.s_next.len() == sd))
                && t.s.len() == t.s_next.len()
                && t.a.len() == ad;
            if !dims_ok {
                return Err(DetectError::Input(format!(
                    "transition-table: transition {i} has states of {} and {} values and an action of {} (expected state_dim {sd}, action_dim {ad})",
                    t.s.len(),
                    t.s_next.len(),
                    t.a.len()
                )));
            }
            if t.s
                .iter()
                .chain(&t.a)
                .chain(&t.s_next)
                .any(|v| !v.is_finite())
            {
                return Err(DetectError::Input(format!(
                    "transition-table: transition {i} has a non-finite value"
                )));
            }
        }
        Ok(())
    }

    /// Feeds one episode's rows `s…, a…, s′…`.
    fn feed_rows(&mut self, index: i64, rows: &[Vec<f64>]) -> Result<Decision> {
        let w = rows.first().map_or(0, |r| r.len());
        let ad = self.cfg.action_dim;
        let sd = if self.cfg.state_dim > 0 {
            self.cfg.state_dim
        } else if w > ad && (w - ad).is_multiple_of(2) {
            (w - ad) / 2
        } else {
            return Err(DetectError::Input(format!(
                "transition-table: rows of {w} data columns cannot be s…, a…, s′… with action_dim {ad}; set state_dim and action_dim"
            )));
        };
        if let Some(r) = rows.iter().find(|r| r.len() != 2 * sd + ad) {
            return Err(DetectError::Input(format!(
                "transition-table: a row has {} data columns, expected 2·state_dim + action_dim = {}",
                r.len(),
                2 * sd + ad
            )));
        }
        self.cfg.state_dim = sd;
        let ep = Transition::split_rows(rows, sd, ad);
        self.update_episode(index, &ep)
    }

    /// The world in force: 0 first, a new number per declared change, a
    /// past world's number after a recognised return.
    pub fn world(&self) -> usize {
        self.world
    }

    /// The past world the last episode recognised, if it completed a
    /// recognition.
    pub fn recognised(&self) -> Option<usize> {
        self.recognised
    }

    /// The first anomalous episode of the last declared change.
    pub fn last_onset(&self) -> Option<i64> {
        self.onset
    }

    /// Records every tested episode's [`TableTest`] (for studies).
    pub fn set_trace(&mut self, on: bool) {
        self.trace = on.then(Vec::new);
    }

    /// The tests recorded so far.
    pub fn trace(&self) -> Option<&[TableTest]> {
        self.trace.as_deref()
    }

    /// Transitions in the reference.
    pub fn reference_transitions(&self) -> u64 {
        self.table.transitions
    }

    /// Forgets everything (the configuration stays).
    pub fn reset(&mut self) {
        let trace = self.trace.is_some();
        *self = self.cfg.build(0).expect("the config was checked");
        self.set_trace(trace);
    }
}

decision_accessors!(TransitionTable);

impl Detector for TransitionTable {
    fn id(&self) -> &'static str {
        "transition-table"
    }
    fn structure(&self) -> Structure {
        Structure::PerEpisode
    }
    fn width(&self) -> Option<usize> {
        (self.cfg.state_dim > 0).then(|| 2 * self.cfg.state_dim + self.cfg.action_dim)
    }
    fn update_rows(&mut self, rows: &[Vec<f64>]) -> Result<Decision> {
        self.feed_rows(self.next_index, rows)
    }
    fn update_episode_rows(&mut self, episode: i64, rows: &[Vec<f64>]) -> Result<Decision> {
        self.feed_rows(episode, rows)
    }
    fn last_decision(&self) -> Decision {
        self.last
    }
    fn reset(&mut self) {
        TransitionTable::reset(self)
    }
}

#[cfg(test)]
mod tests;
