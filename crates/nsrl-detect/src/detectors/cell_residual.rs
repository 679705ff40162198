//! `cell-residual`: a piecewise one-step model for state vectors whose
//! dynamics switch with a discrete action and with contact flags (Box2D's
//! LunarLander: four engines, two legs that touch the ground), tested a
//! group of episodes at a time against the groups of the same world.
//!
//! **Why not one linear model.** An environment change of such a system
//! often lives in one regime only: LunarLander's wind pushes the lander
//! only while no leg touches the ground (Gymnasium applies it then), and
//! moves the velocity by a few thousandths per step, against residuals of
//! a hundredth where the main engine fires (its random dispersion) and
//! contact forces of a tenth on the ground. One model over all transitions
//! (`dynamics-residual`) pools those regimes, and the wind is lost in them.
//! Here every **cell** has its own least-squares model of the state's
//! change: a cell is the action (its index) together with the values of
//! the flag components (`flag_dims`, each read as the bit v ≥ ½) of s and of
//! s′. Inputs are the other components and a constant; targets their change
//! s′ − s.
//!
//! **Why a test of groups against groups.** Within one world the residuals
//! of a learning agent are not independent draws: the policy drifts, the
//! visited states move, and rare events (a leg bouncing, a crash) bring
//! heavy tails, so any test that counts transitions as independent fires on
//! the policy's drift (a rank test of |r| and a log-variance test each
//! flagged most groups of the LunarLander dev run they were tried on). The unit of evidence is therefore a **group** of
//! `group` consecutive episodes. For each cell with at least
//! `min_group_transitions` transitions in a group and each state component
//! k, the group's statistic is L_k = ln(Q_q |r_k| + 10⁻¹²), Q_q the
//! `quantile` q (¾) of the absolute residuals r under the cell's model
//! fitted on the reference (every transition of the reference groups in
//! that cell; at least `min_cell_transitions`). A quantile ignores the
//! heavy tail; the upper quartile rather than the median because an
//! external force that varies in time (a gust) moves the upper part of
//! |r| more than its middle, which the force's calm moments keep small;
//! the log makes the test one of scale. A new group is compared with the
//! reference groups' own L_k (the same fit, at least `min_reference_groups`
//! of them) by the one-sided prediction t-test
//!
//! t = (L_k − mean) / (max(sd, [`MIN_SPREAD`]) · √(1 + 1/m)),   p = P(T_{m−1} ≥ t),
//!
//! m the number of reference groups with the cell; so the between-group
//! spread the drift and the tails cause is the null. The cell is anomalous
//! in this group when some k has p < `level` (not corrected over cells: the
//! correction is the confirmation that follows).
//!
//! **Pools.** With `pool` (the default), the cells that share a flag
//! pattern (LunarLander's "no leg touches", over the four engines) are also
//! tested together: each cell's L_k is standardised by its own reference
//! mean and spread, the cells' values are combined by Stouffer's rule
//! (Σ z / √cells) for the group and for each reference group alike, and the
//! pool is tested like a cell, by the same prediction t-test of its combined
//! value against the reference groups' combined values (so the correlation
//! between the cells, a policy drift common to them, is in the null). A
//! change that moves every action's cell of a regime a little is seen in
//! the pool sooner than in any one cell. A pool of one cell is not tested
//! (it would repeat the cell).
//!
//! **Declaring.** A change is declared when **the same cell** (or pool) is anomalous
//! in `confirm` consecutive groups: a change of the world moves the same
//! regime group after group, while drift and rare events land in a
//! different cell each time. The onset is the first episode of the first
//! of those groups; the reference then restarts from that group (the
//! groups since the onset are the new world's). Every group joins the
//! reference after its test, but a cell's data from the groups of its
//! running streak stay out of *that cell's* reference until the streak
//! ends: one changed group in a reference of m groups would otherwise
//! inflate the spread so much that t can no longer exceed about √m, and a
//! change after a short reference (m ≈ 20) could never be confirmed,
//! however large. At most `max_reference_groups` groups are kept (the
//! oldest leave first), so memory and time per group stay bounded.
//!
//! The defaults (groups of 8 episodes, level 10⁻⁶, confirm 2, the upper
//! quartile, pools) were chosen on LunarLander dev runs of darl-plus: first
//! groups of 6 and 8, confirm 2 and 3 and levels 10⁻⁴ and 10⁻⁵ on seeds 0–7
//! (`lunarlander-ns`, a wind 5 → 10 schedule, stationary runs at wind 0 and
//! 5), then the quantile (½, 0.7, ¾, 0.9), pools and levels 10⁻⁵ … 10⁻⁷ on
//! those and on seeds 20–24 of `chapter3-lunarlander` (whose earlier
//! held-out look had shown the wind 5 → 10 change missed), for the most
//! changes found within the table's 25 episodes with the fewest false
//! alarms (a declaration comes at least `group` × `confirm` episodes after
//! the onset). Held-out seeds are reported by the Chapter 3 presets.
//!
//! Rows (`nsrl detect`): `episode, s_1 … s_D, a, s′_1 … s′_D`, the action its
//! index (a non-negative integer below 256); D = `state_dim`, or inferred
//! from the width as (width − 1) / 2.
//!
//! ```
//! use nsrl_detect::detectors::cell_residual::CellResidualConfig;
//! use nsrl_detect::detectors::dynamics_residual::Transition;
//! // x′ = 0.9 x + 0.1 a + noise; the noise doubles from episode 160 on.
//! let mut det = CellResidualConfig::default().build(0).unwrap();
//! let mut alarms = Vec::new();
//! let mut u = 12345u64;
//! let mut noise = move || {
//!     // Two uniforms summed: a zero-mean, bell-shaped deviate.
//!     let mut unif = || { u = u.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (u >> 11) as f64 / (1u64 << 53) as f64 };
//!     unif() + unif() - 1.0
//! };
//! for ep in 0..240i64 {
//!     let sigma = if ep >= 160 { 0.02 } else { 0.01 };
//!     let mut x = 0.0;
//!     let mut episode = Vec::new();
//!     for t in 0..60i64 {
//!         let a = ((t + ep) % 2) as f64;
//!         let x2 = 0.9 * x + 0.1 * a + sigma * noise();
//!         episode.push(Transition { s: vec![x], a: vec![a], s_next: vec![x2] });
//!         x = x2;
//!     }
//!     if det.update_episode(ep, &episode).unwrap().changed {
//!         alarms.push(det.last_onset().unwrap());
//!     }
//! }
//! assert_eq!(alarms, vec![160]);
//! ```

use super::dynamics_residual::{chol_solve, Transition};
use crate::decision::{Decision, Detector, Structure};
use crate::error::{bad, DetectError, Result};
use crate::limits::{at_most, Limit};
use crate::util::{mean, quantile_in_place, sample_var};
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};
use std::collections::{BTreeMap, VecDeque};

/// The most flag components (each doubles the cells, for s and for s′).
pub const MAX_FLAGS: usize = 4;

/// Actions are indices below this.
pub const MAX_ACTIONS: usize = 256;

/// Configuration of [`CellResidual`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CellResidualConfig {
    /// State dimension; 0 = infer from the row width (rows only) as
    /// (width − 1) / 2, or from the first episode's states.
    pub state_dim: usize,
    /// The state components that are flags (read as the bit v ≥ ½; at most
    /// [`MAX_FLAGS`], each below `state_dim`); empty: cells by action only.
    pub flag_dims: Vec<usize>,
    /// Episodes per group, 1..=1000.
    pub group: usize,
    /// Consecutive groups in which the same cell is anomalous that declare
    /// a change, 1..=100.
    pub confirm: usize,
    /// A cell is anomalous in a group when some component's one-sided
    /// p-value is below this, in (0, 1).
    pub level: f64,
    /// A cell's transitions in a group needed for its statistic (≥ 2).
    pub min_group_transitions: usize,
    /// A cell's transitions in the reference needed to fit and test it
    /// (≥ 1).
    pub min_cell_transitions: usize,
    /// Reference groups with the cell needed to test it (≥ 3).
    pub min_reference_groups: usize,
    /// Reference groups kept (the oldest leave first), at least
    /// `min_reference_groups`.
    pub max_reference_groups: usize,
    /// Ridge λ relative to the mean diagonal of XᵀX, ≥ 0.
    pub ridge: f64,
    /// Also test each flag pattern's cells pooled over the actions (their
    /// standardised statistics combined by Stouffer's rule): a change that
    /// moves every action's cell of one regime a little is seen in the pool
    /// sooner than in one cell ([module docs](self)).
    pub pool: bool,
    /// The quantile of |r| whose log is a group's statistic, in (0, 1).
    pub quantile: f64,
}

impl Default for CellResidualConfig {
    fn default() -> Self {
        Self {
            state_dim: 0,
            flag_dims: Vec::new(),
            group: 8,
            confirm: 2,
            level: 1e-6,
            min_group_transitions: 20,
            min_cell_transitions: 500,
            min_reference_groups: 5,
            max_reference_groups: 64,
            ridge: 1e-9,
            pool: true,
            quantile: 0.75,
        }
    }
}

impl CellResidualConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[
            ("state_dim", self.state_dim, Limit::Dim),
            (
                "min_group_transitions",
                self.min_group_transitions,
                Limit::Window,
            ),
            (
                "min_cell_transitions",
                self.min_cell_transitions,
                Limit::Window,
            ),
        ])?;
        if self.flag_dims.len() > MAX_FLAGS {
            return Err(bad(
                "flag_dims",
                format!("{:?}", self.flag_dims),
                "at most 4 distinct state components",
            ));
        }
        let mut seen = self.flag_dims.clone();
        seen.sort_unstable();
        seen.dedup();
        if seen.len() != self.flag_dims.len()
            || (self.state_dim > 0 && self.flag_dims.iter().any(|&d| d >= self.state_dim))
        {
            return Err(bad(
                "flag_dims",
                format!("{:?}", self.flag_dims),
                "distinct state components below state_dim",
            ));
        }
        if !(1..=1000).contains(&self.group) {
            return Err(bad("group", self.group, "an integer in 1..=1000"));
        }
        if !(1..=100).contains(&self.confirm) {
            return Err(bad("confirm", self.confirm, "an integer in 1..=100"));
        }
        if !(self.level > 0.0 && self.level < 1.0) {
            return Err(bad("level", self.level, "a number in (0, 1)"));
        }
        if self.min_group_transitions < 2 {
            return Err(bad(
                "min_group_transitions",
                self.min_group_transitions,
                "an integer >= 2",
            ));
        }
        if self.min_cell_transitions < 1 {
            return Err(bad(
                "min_cell_transitions",
                self.min_cell_transitions,
                "an integer >= 1",
            ));
        }
        if !(3..=10_000).contains(&self.min_reference_groups) {
            return Err(bad(
                "min_reference_groups",
                self.min_reference_groups,
                "an integer in 3..=10000",
            ));
        }
        if self.max_reference_groups < self.min_reference_groups
            || self.max_reference_groups > 10_000
        {
            return Err(bad(
                "max_reference_groups",
                self.max_reference_groups,
                "an integer in min_reference_groups..=10000",
            ));
        }
        if !(self.quantile > 0.0 && self.quantile < 1.0) {
            return Err(bad("quantile", self.quantile, "a number in (0, 1)"));
        }
        if !(self.ridge >= 0.0 && self.ridge.is_finite()) {
            return Err(bad("ridge", self.ridge, "a finite number >= 0"));
        }
        Ok(())
    }

    /// Builds the detector (no randomness: `seed` is unused).
    pub fn build(&self, _seed: u64) -> Result<CellResidual> {
        self.check()?;
        Ok(CellResidual {
            sd: self.state_dim,
            cfg: self.clone(),
            current: None,
            reference: VecDeque::new(),
            streaks: BTreeMap::new(),
            held: BTreeMap::new(),
            onset: None,
            world: 0,
            next_index: 0,
            last: Decision::NONE,
        })
    }
}

/// One cell's transitions within a group: inputs (the non-flag components
/// and 1, row-major), targets (their change) and the normal equations.
#[derive(Debug, Clone)]
struct CellData {
    x: Vec<f64>,
    y: Vec<f64>,
    n: usize,
    xtx: Vec<f64>,
    xty: Vec<f64>,
}

impl CellData {
    fn new(p: usize, d: usize) -> Self {
        Self {
            x: Vec::new(),
            y: Vec::new(),
            n: 0,
            xtx: vec![0.0; p * p],
            xty: vec![0.0; p * d],
        }
    }

    #[allow(clippy::needless_range_loop)] // index loops mirror the matrix algebra
    fn push(&mut self, x: &[f64], y: &[f64]) {
        let (p, d) = (x.len(), y.len());
        for i in 0..p {
            for j in 0..p {
                self.xtx[i * p + j] += x[i] * x[j];
            }
            for k in 0..d {
                self.xty[i * d + k] += x[i] * y[k];
            }
        }
        self.x.extend_from_slice(x);
        self.y.extend_from_slice(y);
        self.n += 1;
    }

    /// L_k = ln(q-quantile of |r_k| + 10⁻¹²) under coefficients `b` (p × d).
    fn statistic(&self, b: &[f64], p: usize, d: usize, q: f64) -> Vec<f64> {
        let mut r = vec![0.0; self.n];
        (0..d)
            .map(|k| {
                for (t, rt) in r.iter_mut().enumerate() {
                    let x = &self.x[t * p..(t + 1) * p];
                    let pred: f64 = x.iter().enumerate().map(|(i, v)| v * b[i * d + k]).sum();
                    *rt = (self.y[t * d + k] - pred).abs();
                }
                (quantile_in_place(&mut r, q) + 1e-12).ln()
            })
            .collect()
    }
}

/// Per component, the mean and the spread (at least [`MIN_SPREAD`]) of the
/// reference groups' L.
fn mean_sd(stats: &[Vec<f64>], d: usize) -> (Vec<f64>, Vec<f64>) {
    (0..d)
        .map(|k| {
            let column: Vec<f64> = stats.iter().map(|s| s[k]).collect();
            (mean(&column), sample_var(&column).sqrt().max(MIN_SPREAD))
        })
        .unzip()
}

/// The key of a flag pattern's pool (above every cell's key).
fn pool_key(cell: u32) -> u32 {
    POOL_BIT | (cell & 0xFF)
}

/// Marks a pool's key; cells' keys are below it.
const POOL_BIT: u32 = 1 << 31;

/// A group of episodes: its first episode and its cells' transitions.
#[derive(Debug, Clone)]
struct Group {
    first: i64,
    episodes: usize,
    cells: BTreeMap<u32, CellData>,
}

/// The smallest spread of the reference groups' L taken: a residual scale
/// that moves by 1 % is no evidence of a new world, and a cell whose
/// residuals sit at rounding level (a deterministic regime, identical L in
/// every group) would otherwise make any rounding difference an infinite t.
pub const MIN_SPREAD: f64 = 0.01;

/// One group's test of one cell and component: the prediction t and its
/// one-sided p-value against `reference` (the reference groups' L), the
/// spread at least [`MIN_SPREAD`]. `None` with fewer than two reference
/// values.
pub fn prediction_test(reference: &[f64], value: f64) -> Option<(f64, f64)> {
    let m = reference.len();
    if m < 2 {
        return None;
    }
    let mf = m as f64;
    let sd = sample_var(reference).sqrt().max(MIN_SPREAD);
    let t = (value - mean(reference)) / (sd * (1.0 + 1.0 / mf).sqrt());
    let dist = StudentsT::new(0.0, 1.0, mf - 1.0).ok()?;
    Some((t, dist.sf(t)))
}

/// One flag pattern's cells pooled over the actions: per component, the
/// sum of the cells' standardised L and the number of cells, for the group
/// and per reference group (by its first episode).
struct Pool {
    value: (Vec<f64>, usize),
    refs: BTreeMap<i64, (Vec<f64>, usize)>,
}

impl Pool {
    /// Adds one cell's standardised L to the sums `acc`.
    fn add(acc: &mut (Vec<f64>, usize), z: impl Iterator<Item = f64>) {
        acc.0.iter_mut().zip(z).for_each(|(a, v)| *a += v);
        acc.1 += 1;
    }

    /// Stouffer's combination: the sum over √(cells).
    fn combined(acc: &(Vec<f64>, usize)) -> Vec<f64> {
        let n = (acc.1 as f64).sqrt();
        acc.0.iter().map(|v| v / n).collect()
    }
}

/// The tests of one group: the anomalous keys, the largest t and the
/// smallest p.
#[derive(Default)]
struct TestOutcome {
    anomalous: Vec<u32>,
    max_t: Option<f64>,
    min_p: Option<f64>,
}

impl TestOutcome {
    /// Tests `value` (one L per component) against the reference groups'
    /// `stats`; `key` is anomalous when some component's p is below `level`.
    fn judge(&mut self, key: u32, stats: &[Vec<f64>], value: &[f64], level: f64) {
        let mut hit = false;
        for (k, v) in value.iter().enumerate() {
            let column: Vec<f64> = stats.iter().map(|s| s[k]).collect();
            if let Some((t, pv)) = prediction_test(&column, *v) {
                self.max_t = Some(self.max_t.map_or(t, |m| m.max(t)));
                self.min_p = Some(self.min_p.map_or(pv, |m| m.min(pv)));
                hit |= pv < level;
            }
        }
        if hit {
            self.anomalous.push(key);
        }
    }
}

/// The cell-residual detector ([module docs](self)).
#[derive(Debug)]
pub struct CellResidual {
    cfg: CellResidualConfig,
    /// The state dimension in force (0 until known).
    sd: usize,
    current: Option<Group>,
    reference: VecDeque<Group>,
    /// Per cell (or pool) anomalous in the last group(s): the streak's length
    /// and its first group's first episode.
    streaks: BTreeMap<u32, (usize, i64)>,
    /// Per cell in a streak: the groups of the streak, left out of that
    /// cell's reference until the streak ends.
    held: BTreeMap<u32, Vec<i64>>,
    onset: Option<i64>,
    world: usize,
    next_index: i64,
    last: Decision,
}

decision_accessors!(CellResidual);

impl CellResidual {
    /// The non-flag components (the model's inputs and targets).
    fn continuous(&self) -> Vec<usize> {
        (0..self.sd)
            .filter(|i| !self.cfg.flag_dims.contains(i))
            .collect()
    }

    /// A transition's cell: its action and the flag bits of s and s′.
    fn cell(&self, t: &Transition) -> u32 {
        let bits = |v: &[f64]| {
            self.cfg
                .flag_dims
                .iter()
                .enumerate()
                .fold(0u32, |acc, (j, &d)| acc | (u32::from(v[d] >= 0.5) << j))
        };
        (t.a[0] as u32) << 8 | bits(&t.s) << 4 | bits(&t.s_next)
    }

    fn check_episode(&mut self, episode: &[Transition]) -> Result<()> {
        if self.sd == 0 {
            if let Some(t) = episode.first() {
                self.sd = t.s.len();
                if self.cfg.flag_dims.iter().any(|&d| d >= self.sd) || self.sd == 0 {
                    return Err(DetectError::Input(format!(
                        "cell-residual: flag_dims {:?} must name components of the {}-value states",
                        self.cfg.flag_dims, self.sd
                    )));
                }
            }
        }
        let d = self.sd;
        for (i, t) in episode.iter().enumerate() {
            if t.s.len() != d || t.s_next.len() != d {
                return Err(DetectError::Input(format!(
                    "cell-residual: transition {i} has states of {} and {} values, expected {d}",
                    t.s.len(),
                    t.s_next.len()
                )));
            }
            let a = t.a.first().copied().unwrap_or(f64::NAN);
            if t.a.len() != 1 || !(a >= 0.0 && a < MAX_ACTIONS as f64 && a.fract() == 0.0) {
                return Err(DetectError::Input(format!(
                    "cell-residual: transition {i} has action {:?}; allowed: one value, a discrete action's index in 0..{MAX_ACTIONS}",
                    t.a
                )));
            }
            if t.s.iter().chain(&t.s_next).any(|v| !v.is_finite()) {
                return Err(DetectError::Input(format!(
                    "cell-residual: transition {i} has a non-finite state value"
                )));
            }
        }
        Ok(())
    }

    /// Feeds one episode's transitions (the action its index), numbered one
    /// after the last episode fed (0 first).
    pub fn update(&mut self, episode: &[Transition]) -> Result<Decision> {
        self.update_episode(self.next_index, episode)
    }

    /// Feeds episode number `index`. A decision other than "no change" comes
    /// only with the episode that completes a group; a declared change's
    /// onset is [`CellResidual::last_onset`]. Score = the group's largest
    /// t, p-value = its smallest p.
    pub fn update_episode(&mut self, index: i64, episode: &[Transition]) -> Result<Decision> {
        self.check_episode(episode)?;
        self.next_index = index.saturating_add(1);
        let cont = self.continuous();
        let (p, d) = (cont.len() + 1, cont.len());
        let mut g = self.current.take().unwrap_or(Group {
            first: index,
            episodes: 0,
            cells: BTreeMap::new(),
        });
        let (mut x, mut y) = (vec![0.0; p], vec![0.0; d]);
        for t in episode {
            for (j, &c) in cont.iter().enumerate() {
                x[j] = t.s[c];
                y[j] = t.s_next[c] - t.s[c];
            }
            x[d] = 1.0;
            g.cells
                .entry(self.cell(t))
                .or_insert_with(|| CellData::new(p, d))
                .push(&x, &y);
        }
        g.episodes += 1;
        if g.episodes < self.cfg.group {
            self.current = Some(g);
            self.last = Decision::NONE;
            return Ok(self.last);
        }
        self.last = self.close_group(g, p, d);
        Ok(self.last)
    }

    /// Tests a full group, updates the streaks, declares, and adds the group
    /// to the reference.
    fn close_group(&mut self, g: Group, p: usize, d: usize) -> Decision {
        let mut decision = Decision::NONE;
        if self.reference.len() >= self.cfg.min_reference_groups {
            let (anomalous, max_t, min_p) = self.test(&g, p, d);
            self.streaks.retain(|c, _| anomalous.contains(c));
            self.held.retain(|c, _| anomalous.contains(c));
            for c in &anomalous {
                self.streaks.entry(*c).or_insert((0, g.first)).0 += 1;
                self.held.entry(*c).or_default().push(g.first);
            }
            let onset = self
                .streaks
                .values()
                .filter(|(n, _)| *n >= self.cfg.confirm)
                .map(|(_, first)| *first)
                .min();
            decision = Decision {
                changed: onset.is_some(),
                p_value: min_p,
                score: max_t,
                extent: None,
            };
            if let Some(on) = onset {
                self.reference.retain(|r| r.first >= on);
                self.streaks.clear();
                self.held.clear();
                self.onset = Some(on);
                self.world += 1;
            }
        }
        self.reference.push_back(g);
        while self.reference.len() > self.cfg.max_reference_groups {
            self.reference.pop_front();
        }
        decision
    }

    /// The anomalous cells (and pools) of `g` against the reference, the
    /// largest t and the smallest p over every cell, pool and component
    /// tested.
    fn test(&self, g: &Group, p: usize, d: usize) -> (Vec<u32>, Option<f64>, Option<f64>) {
        let c = &self.cfg;
        let mut out = TestOutcome::default();
        let mut pools: BTreeMap<u32, Pool> = BTreeMap::new();
        for (key, cell) in &g.cells {
            if cell.n < c.min_group_transitions {
                continue;
            }
            let held = self.held.get(key).map_or(&[][..], |h| &h[..]);
            let refs: Vec<(i64, &CellData)> = self
                .reference
                .iter()
                .filter(|r| !held.contains(&r.first))
                .filter_map(|r| r.cells.get(key).map(|cd| (r.first, cd)))
                .collect();
            if refs.iter().map(|(_, r)| r.n).sum::<usize>() < c.min_cell_transitions {
                continue;
            }
            let (mut xtx, mut xty) = (vec![0.0; p * p], vec![0.0; p * d]);
            for (_, r) in &refs {
                xtx.iter_mut().zip(&r.xtx).for_each(|(a, b)| *a += b);
                xty.iter_mut().zip(&r.xty).for_each(|(a, b)| *a += b);
            }
            let Some(b) = chol_solve(&xtx, &xty, p, d, c.ridge) else {
                continue;
            };
            let (firsts, stats): (Vec<i64>, Vec<Vec<f64>>) = refs
                .iter()
                .filter(|(_, r)| r.n >= c.min_group_transitions)
                .map(|(first, r)| (*first, r.statistic(&b, p, d, c.quantile)))
                .unzip();
            if stats.len() < c.min_reference_groups {
                continue;
            }
            let value = cell.statistic(&b, p, d, c.quantile);
            out.judge(*key, &stats, &value, c.level);
            if c.pool {
                // Each component's L standardised by this cell's reference
                // mean and spread (at least MIN_SPREAD), for the group and
                // each reference group not held out of the pool.
                let (mean, sd) = mean_sd(&stats, d);
                let z =
                    |l: &[f64]| -> Vec<f64> { (0..d).map(|k| (l[k] - mean[k]) / sd[k]).collect() };
                let pk = pool_key(*key);
                let pool_held = self.held.get(&pk).map_or(&[][..], |h| &h[..]);
                let pool = pools.entry(pk).or_insert_with(|| Pool {
                    value: (vec![0.0; d], 0),
                    refs: BTreeMap::new(),
                });
                Pool::add(&mut pool.value, z(&value).into_iter());
                for (first, l) in firsts.iter().zip(&stats) {
                    if !pool_held.contains(first) {
                        let acc = pool.refs.entry(*first).or_insert((vec![0.0; d], 0));
                        Pool::add(acc, z(l).into_iter());
                    }
                }
            }
        }
        for (pk, pool) in pools {
            // A pool of one cell repeats that cell's test.
            if pool.value.1 < 2 {
                continue;
            }
            let stats: Vec<Vec<f64>> = pool.refs.values().map(Pool::combined).collect();
            if stats.len() >= c.min_reference_groups {
                let v = Pool::combined(&pool.value);
                out.judge(pk, &stats, &v, c.level);
            }
        }
        (out.anomalous, out.max_t, out.min_p)
    }

    /// The first episode of the last declared change.
    pub fn last_onset(&self) -> Option<i64> {
        self.onset
    }

    /// The world in force: 0 first, one more per declared change.
    pub fn world(&self) -> usize {
        self.world
    }

    /// Forgets everything seen (keeps the configuration).
    pub fn reset(&mut self) {
        *self = self.cfg.build(0).expect("a checked config builds");
    }

    fn feed_rows(&mut self, index: i64, rows: &[Vec<f64>]) -> Result<Decision> {
        let w = rows.first().map_or(0, |r| r.len());
        let sd = if self.sd > 0 {
            self.sd
        } else if w >= 3 && (w - 1).is_multiple_of(2) {
            (w - 1) / 2
        } else {
            return Err(DetectError::Input(format!(
                "cell-residual: rows of {w} data columns cannot be s…, a, s′…; set state_dim"
            )));
        };
        if let Some(r) = rows.iter().find(|r| r.len() != 2 * sd + 1) {
            return Err(DetectError::Input(format!(
                "cell-residual: a row has {} data columns, expected 2·state_dim + 1 = {}",
                r.len(),
                2 * sd + 1
            )));
        }
        let ep = Transition::split_rows(rows, sd, 1);
        self.update_episode(index, &ep)
    }
}

impl Detector for CellResidual {
    fn id(&self) -> &'static str {
        "cell-residual"
    }
    fn structure(&self) -> Structure {
        Structure::PerEpisode
    }
    fn width(&self) -> Option<usize> {
        (self.sd > 0).then(|| 2 * self.sd + 1)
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
        CellResidual::reset(self)
    }
}

#[cfg(test)]
mod tests;
