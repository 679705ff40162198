//! `reset_test` of `dynamics-residual`: the distribution of the states an
//! episode starts from is the environment's alone (no policy moves it), so
//! a shift of it is evidence of a change that a learning agent's drift
//! cannot fake. [`WithResets`] wraps a [`DynamicsModel`] and keeps, beside
//! its reference, the reset states of the same reference episodes; it
//! follows the model through every upkeep (added, dropped, cleared, kept
//! as a past world's) because it *is* the model the detector holds.
//!
//! A reset is the first state of an episode's transitions and every state
//! that does not continue the transition before it (s_t ≠ s′_{t−1}): one
//! per episode fed episode by episode, one per episode in a group of
//! episodes fed as one (darl-plus's pooled frames).
//!
//! The test of a group of m resets with mean x̄ against the reference's n
//! resets (mean μ, unbiased variance s²), per state dimension k:
//! t_k = (x̄_k − μ_k) / √((s²_k + f_k)(1/m + 1/n)), f_k = `var_floor` × the
//! reference resets' mean square (a relative floor: where every reset has
//! the same value, rounding noise is not a change), p_k = 2 P(T_{n−1} > |t_k|),
//! p = min(1, D · min_k p_k) (Bonferroni over the D dimensions).

use super::{DynamicsModel, Transition};
use statrs::distribution::{ContinuousCDF, StudentsT};
use std::collections::VecDeque;

/// The reset states of an episode: the first state and every state that
/// does not continue the transition before it.
pub(super) fn resets(episode: &[Transition]) -> impl Iterator<Item = &[f64]> {
    episode
        .iter()
        .enumerate()
        .filter_map(|(t, tr)| (t == 0 || tr.s != episode[t - 1].s_next).then_some(tr.s.as_slice()))
}

/// Sums of reset states, shifted by a fixed vector (so the variance of
/// nearly constant values keeps its digits).
#[derive(Debug, Clone)]
struct Sums {
    n: f64,
    sum: Vec<f64>,
    sumsq: Vec<f64>,
}

impl Sums {
    fn zeros(d: usize) -> Self {
        Self {
            n: 0.0,
            sum: vec![0.0; d],
            sumsq: vec![0.0; d],
        }
    }

    fn add(&mut self, o: &Sums) {
        self.n += o.n;
        for k in 0..self.sum.len() {
            self.sum[k] += o.sum[k];
            self.sumsq[k] += o.sumsq[k];
        }
    }
}

/// A dynamics model with the reset states of its reference episodes
/// (module doc).
#[derive(Debug)]
pub(super) struct WithResets {
    inner: Box<dyn DynamicsModel>,
    /// Per reference episode, its resets' shifted sums (oldest first).
    episodes: VecDeque<Sums>,
    total: Sums,
    /// The first reset seen since the reference was last empty.
    shift: Option<Vec<f64>>,
}

impl WithResets {
    /// `inner` with an empty reset reference.
    pub(super) fn new(inner: Box<dyn DynamicsModel>) -> Self {
        let d = inner.output_dim();
        Self {
            inner,
            episodes: VecDeque::new(),
            total: Sums::zeros(d),
            shift: None,
        }
    }

    fn sums(&self, episode: &[Transition], shift: &[f64]) -> Sums {
        let mut s = Sums::zeros(shift.len());
        for r in resets(episode) {
            s.n += 1.0;
            for (k, (&v, &c)) in r.iter().zip(shift).enumerate() {
                let x = v - c;
                s.sum[k] += x;
                s.sumsq[k] += x * x;
            }
        }
        s
    }
}

impl DynamicsModel for WithResets {
    fn output_dim(&self) -> usize {
        self.inner.output_dim()
    }
    fn action_dim(&self) -> usize {
        self.inner.action_dim()
    }
    fn n_params(&self) -> usize {
        self.inner.n_params()
    }
    fn residuals(&self, episode: &[Transition]) -> Option<Vec<Vec<f64>>> {
        self.inner.residuals(episode)
    }
    fn add_episode(&mut self, episode: &[Transition]) {
        self.inner.add_episode(episode);
        let d = self.inner.output_dim();
        let shift = self
            .shift
            .get_or_insert_with(|| episode.first().map_or(vec![0.0; d], |t| t.s.clone()))
            .clone();
        let s = self.sums(episode, &shift);
        self.total.add(&s);
        self.episodes.push_back(s);
    }
    fn remove_oldest(&mut self) {
        self.inner.remove_oldest();
        if self.episodes.pop_front().is_some() {
            // Summed again rather than subtracted, so no rounding drifts in.
            let mut t = Sums::zeros(self.inner.output_dim());
            for e in &self.episodes {
                t.add(e);
            }
            self.total = t;
        }
    }
    fn reference_variance(&self) -> Option<(Vec<f64>, f64)> {
        self.inner.reference_variance()
    }
    fn target_mean_square(&self) -> Vec<f64> {
        self.inner.target_mean_square()
    }
    fn loo_mse(&self) -> Vec<Vec<f64>> {
        self.inner.loo_mse()
    }
    fn clear(&mut self) {
        self.inner.clear();
        self.episodes.clear();
        self.total = Sums::zeros(self.inner.output_dim());
        self.shift = None;
    }
    fn transitions(&self) -> usize {
        self.inner.transitions()
    }
    fn episodes(&self) -> usize {
        self.inner.episodes()
    }
    fn fresh(&self) -> Box<dyn DynamicsModel> {
        Box::new(WithResets::new(self.inner.fresh()))
    }
    fn reset_p(&self, episode: &[Transition], var_floor: f64) -> Option<f64> {
        let (n, shift) = (self.total.n, self.shift.as_deref()?);
        let g = self.sums(episode, shift);
        if n < 2.0 || g.n < 1.0 {
            return None;
        }
        let t_dist = StudentsT::new(0.0, 1.0, n - 1.0).ok()?;
        let d = shift.len();
        let mut p_min: f64 = 1.0;
        for (k, &c) in shift.iter().enumerate() {
            let (s, ss) = (self.total.sum[k], self.total.sumsq[k]);
            let mu = s / n;
            let var = ((ss - s * mu) / (n - 1.0)).max(0.0);
            // The mean square of the unshifted values x = y + c.
            let ms = ss / n + 2.0 * c * mu + c * c;
            let floor = var_floor * ms.max(0.0) + 1e-300;
            let t = (g.sum[k] / g.n - mu) / ((var + floor) * (1.0 / g.n + 1.0 / n)).sqrt();
            p_min = p_min.min(2.0 * t_dist.sf(t.abs()));
        }
        Some((p_min * d as f64).min(1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::super::{DynamicsResidualConfig, Features, LinearModel, Target};
    use super::*;

    fn tr(s: f64, s2: f64) -> Transition {
        Transition {
            s: vec![s, 5.0],
            a: vec![0.0],
            s_next: vec![s2, 5.0],
        }
    }

    /// An episode of `len` transitions from `s0` along s′ = s + 1.
    fn walk(s0: f64, len: usize) -> Vec<Transition> {
        (0..len)
            .map(|t| tr(s0 + t as f64, s0 + t as f64 + 1.0))
            .collect()
    }

    #[test]
    fn a_reset_is_a_first_state_or_a_break_in_the_chain() {
        assert_eq!(resets(&walk(0.0, 3)).count(), 1);
        let mut two = walk(0.0, 3);
        two.extend(walk(10.0, 2));
        let r: Vec<f64> = resets(&two).map(|s| s[0]).collect();
        assert_eq!(r, vec![0.0, 10.0]);
        assert_eq!(resets(&[]).count(), 0);
    }

    #[test]
    fn the_p_value_is_the_pooled_t_test_by_hand() {
        let lin = LinearModel::new(2, 1, Features::Linear, Target::Delta, 1e-9);
        let mut m = WithResets::new(Box::new(lin));
        assert_eq!(m.reset_p(&walk(4.0, 2), 0.0), None, "no reference yet");
        for s0 in [0.0, 1.0, 2.0, 3.0] {
            m.add_episode(&walk(s0, 2));
        }
        let mut group = walk(4.0, 1);
        group.extend(walk(6.0, 1));
        // SciPy: resets {0, 1, 2, 3} against {4, 6}: t = 3.5 / √(5/3 · 3/4)
        // = 3.1304951684997055, 2·t.sf(t, 3) = 0.0520455487437588, times
        // 2 dimensions (the constant second one has p = 1).
        let p = m.reset_p(&group, 0.0).unwrap();
        assert!((p - 0.1040910974875176).abs() < 1e-12, "{p}");
        // Dropping the oldest episode leaves {1, 2, 3}; clearing, nothing.
        m.remove_oldest();
        assert_eq!(m.total.n, 3.0);
        m.clear();
        assert_eq!(m.reset_p(&group, 1e-10), None);
    }

    /// s′ = 0.9 s + 0.1 a + a small wobble, from s0 within ±0.05 (then
    /// within 0.5 ± 0.05 from episode 40): the dynamics never change.
    fn stream(shift_at: usize) -> Vec<Vec<Transition>> {
        let mut u = 0.3_f64;
        let mut next = move || {
            u = (u * 3.7 + 0.1).fract();
            u
        };
        (0..80)
            .map(|ep| {
                let mut s = 0.1 * (next() - 0.5) + if ep >= shift_at { 0.5 } else { 0.0 };
                (0..60)
                    .map(|_| {
                        let a = if next() > 0.5 { 1.0 } else { -1.0 };
                        let s2 = 0.9 * s + 0.1 * a + 0.01 * (next() - 0.5);
                        let t = Transition {
                            s: vec![s],
                            a: vec![a],
                            s_next: vec![s2],
                        };
                        s = s2;
                        t
                    })
                    .collect()
            })
            .collect()
    }

    fn alarms(reset_test: bool, shift_at: usize, confirm: usize) -> Vec<usize> {
        let cfg = DynamicsResidualConfig {
            state_dim: 1,
            reset_test,
            confirm,
            ..Default::default()
        };
        let mut det = cfg.build(0).unwrap();
        let mut out = Vec::new();
        for (i, ep) in stream(shift_at).iter().enumerate() {
            if det.update(ep).unwrap().changed {
                out.push(i);
            }
        }
        out
    }

    #[test]
    fn a_moved_start_is_declared_where_the_residuals_see_nothing() {
        assert_eq!(alarms(false, 40, 1), Vec::<usize>::new());
        assert_eq!(alarms(true, 40, 1), vec![40]);
        // No wait for `confirm`: no policy moves the resets.
        assert_eq!(alarms(true, 40, 3), vec![40]);
        assert_eq!(alarms(true, 1000, 1), Vec::<usize>::new(), "stationary");
    }
}
