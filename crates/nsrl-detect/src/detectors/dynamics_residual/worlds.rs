//! Past worlds of `dynamics-residual` (`remember_worlds` > 0): the
//! references of the worlds left at declared changes, and, after each
//! declared change, the search for a return to one of them.
//!
//! Worlds are numbered in the order they are met (0 from the start); a
//! declared change starts a new number, which a recognised return replaces
//! by the old world's. A post-change episode is *consistent* with a past
//! world when the detector's own rule would not call it anomalous against
//! that world's reference (the same test, [`super::rule::test`], that
//! declares changes); a past world is recognised when `confirm` consecutive
//! post-change episodes are consistent with it, within `match_window`
//! episodes of the change's onset. Where several are, the one with the
//! smallest mean log₁₀ q wins. A recognised world's reference becomes the
//! detector's reference again, with the post-change episodes added, so a
//! world seen twice is tested against all the transitions seen in it.

use super::rule::test;
use super::{DynamicsModel, DynamicsResidualConfig, Transition};

/// The past worlds and the search after a change.
#[derive(Debug)]
pub(super) struct Worlds {
    /// At most this many past worlds (the oldest left is dropped first).
    cap: usize,
    /// Episodes after a change's onset in which a return is looked for.
    window: u64,
    /// (world number, its reference), in the order they were left.
    archive: Vec<(usize, Box<dyn DynamicsModel>)>,
    /// The world in force.
    live: usize,
    next_id: usize,
    search: Option<Search>,
}

/// The search for a return after one declared change.
#[derive(Debug)]
struct Search {
    onset: i64,
    /// Post-change episodes so far (encoded).
    episodes: Vec<Vec<Transition>>,
    /// Per archived world: consecutive consistent episodes and their summed
    /// log₁₀ q.
    runs: Vec<(usize, f64)>,
}

/// A recognised return: the world's number, its reference and the
/// post-change episodes to add to it.
pub(super) type Return = (usize, Box<dyn DynamicsModel>, Vec<Vec<Transition>>);

impl Worlds {
    /// No past world yet; world 0 in force.
    pub(super) fn new(cap: usize, window: u64) -> Self {
        Self {
            cap,
            window,
            archive: Vec::new(),
            live: 0,
            next_id: 1,
            search: None,
        }
    }

    /// The number of the world in force.
    pub(super) fn live(&self) -> usize {
        self.live
    }

    /// A change was declared, its onset episode `onset`: `left` (the
    /// reference of the world left) is kept under that world's number and
    /// a new world begins.
    pub(super) fn declared(&mut self, left: Box<dyn DynamicsModel>, onset: i64) {
        if left.episodes() > 0 {
            self.archive.push((self.live, left));
            while self.archive.len() > self.cap {
                self.archive.remove(0);
            }
        }
        self.live = self.next_id;
        self.next_id += 1;
        self.search = Some(Search {
            onset,
            episodes: Vec::new(),
            runs: vec![(0, 0.0); self.archive.len()],
        });
    }

    /// Whether a search for a return is under way (episodes fed now are
    /// post-change episodes to [`Worlds::observe`]).
    pub(super) fn searching(&self) -> bool {
        self.search.is_some()
    }

    /// Tests post-change episode `index` against every past world; on a
    /// recognised return, that world leaves the archive and is returned
    /// with the search's episodes (this one included).
    pub(super) fn observe(
        &mut self,
        cfg: &DynamicsResidualConfig,
        index: i64,
        episode: Vec<Transition>,
    ) -> Option<Return> {
        let s = self.search.as_mut()?;
        if i128::from(index) - i128::from(s.onset) >= i128::from(self.window) {
            self.search = None;
            return None;
        }
        for (run, (_, m)) in s.runs.iter_mut().zip(&self.archive) {
            match test(cfg, m.as_ref(), index, &episode, false) {
                Some(t) if !t.anomalous => *run = (run.0 + 1, run.1 + t.log_q),
                _ => *run = (0, 0.0),
            }
        }
        s.episodes.push(episode);
        let best = s
            .runs
            .iter()
            .enumerate()
            .filter(|(_, r)| r.0 >= cfg.confirm)
            .min_by(|a, b| (a.1 .1 / a.1 .0 as f64).total_cmp(&(b.1 .1 / b.1 .0 as f64)))
            .map(|(k, _)| k)?;
        let episodes = std::mem::take(&mut s.episodes);
        self.search = None;
        let (id, model) = self.archive.remove(best);
        self.live = id;
        Some((id, model, episodes))
    }

    /// Forgets every past world; world 0 in force.
    pub(super) fn reset(&mut self) {
        *self = Self::new(self.cap, self.window);
    }
}

#[cfg(test)]
mod tests {
    use super::super::Transition;
    use super::super::{ActionEncoding, DynamicsResidualConfig};

    /// 2-d states, s′ = A s + b·g·(2a − 1) + a small deterministic wobble,
    /// with the action gain g of the world; 49 transitions an episode.
    fn episode(i: u64, g: f64) -> Vec<Transition> {
        let mut s = [0.1f64, -0.1];
        (0..49u64)
            .map(|t| {
                let a = f64::from(u8::from(!(t * 5 + i * 7).is_multiple_of(3)));
                let w = 1e-3 * (((t * 11 + i * 13) % 7) as f64 - 3.0);
                let u = 0.1 * g * (2.0 * a - 1.0);
                let n = [
                    0.9 * s[0] + 0.1 * s[1] + u + w,
                    -0.2 * s[0] + 0.8 * s[1] + 0.5 * u,
                ];
                let tr = Transition {
                    s: s.to_vec(),
                    a: vec![a],
                    s_next: n.to_vec(),
                };
                s = n;
                tr
            })
            .collect()
    }

    #[test]
    fn a_return_to_a_past_world_is_recognised_and_a_new_one_is_not() {
        // Worlds by gain: 1, 3, 1, 3, then 2 (never seen), 40 episodes each.
        let g = |i: u64| [1.0, 3.0, 1.0, 3.0, 2.0][(i / 40) as usize];
        let cfg = DynamicsResidualConfig {
            state_dim: 2,
            action_encoding: ActionEncoding::Sign,
            confirm: 3,
            null_margin: 0.9,
            refractory_episodes: 30,
            remember_worlds: 8,
            ..Default::default()
        };
        let mut d = cfg.build(0).unwrap();
        let (mut changes, mut returns, mut live) = (vec![], vec![], vec![]);
        for i in 0..200 {
            let dec = d.update_episode(i, &episode(i, g(i))).unwrap();
            if dec.changed {
                changes.push((i, d.last_onset()));
            }
            if let Some(w) = d.recognised() {
                returns.push((i, w));
            }
            if i % 40 == 39 {
                live.push(d.world());
            }
        }
        // Each change is declared at its third episode, onset at its first.
        let want: Vec<_> = [40, 80, 120, 160]
            .iter()
            .map(|&c| (c + 2, Some(c as i64)))
            .collect();
        assert_eq!(changes, want);
        // The returns to gain 1 (world 0) and gain 3 (world 1) are recognised
        // as soon as the change is declared (its three episodes are
        // consistent with the past world); gain 2 is a new world (4).
        assert_eq!(returns, vec![(82, 0), (122, 1)]);
        assert_eq!(live, vec![0, 1, 0, 1, 4]);
        // Without remember_worlds nothing is recognised and the world is 0.
        let mut plain = DynamicsResidualConfig {
            remember_worlds: 0,
            ..cfg
        }
        .build(0)
        .unwrap();
        for i in 0..200 {
            plain.update_episode(i, &episode(i, g(i))).unwrap();
            assert_eq!((plain.recognised(), plain.world()), (None, 0));
        }
    }
}
