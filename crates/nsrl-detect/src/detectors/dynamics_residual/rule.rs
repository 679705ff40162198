//! The per-episode rule of `dynamics-residual` (the module doc of
//! [`super`]): the test of each episode against the reference, confirmation
//! over consecutive episodes, the refractory period, the reference's upkeep
//! and the optional per-episode trace.

use super::worlds::Worlds;
use super::{ActionEncoding, DynamicsModel, DynamicsResidualConfig, ResidualRule, Transition};
use crate::decision::{Decision, Detector, Structure};
use crate::error::{DetectError, Result};
use std::borrow::Cow;

/// One tested episode, as recorded by [`DynamicsResidual::set_trace`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeTest {
    /// The episode's number.
    pub index: i64,
    /// Whether the episode failed the test (a change is declared only after
    /// `confirm` such episodes in a row, outside the refractory period).
    pub anomalous: bool,
    /// Whether the reset test failed (`reset_test`): such an episode
    /// declares a change without waiting for `confirm`.
    pub by_reset: bool,
    /// log₁₀ q.
    pub log_q: f64,
    /// The F-test p-value min(1, p × `bonferroni_n`), under either rule
    /// (with `reset_test`, the smaller of it and the reset test's).
    pub p_value: f64,
    /// The empirical null: the reference episodes' largest
    /// leave-one-episode-out log₁₀ q; −∞ when `empirical_null` is off.
    pub null_max: f64,
}

/// The dynamics-residual detector.
#[derive(Debug)]
pub struct DynamicsResidual {
    cfg: DynamicsResidualConfig,
    model: Option<Box<dyn DynamicsModel>>,
    /// Anomalous episodes held out of the reference (encoded), with their
    /// tests.
    pending: Vec<(Vec<Transition>, EpisodeTest)>,
    /// The episode number of the last declared change.
    last_declared: Option<i64>,
    /// The number [`DynamicsResidual::update`] gives the next episode.
    next_index: i64,
    trace: Option<Vec<EpisodeTest>>,
    last: Decision,
    /// Past worlds (`remember_worlds` > 0).
    worlds: Option<Worlds>,
    /// The onset episode of the last declared change.
    onset: Option<i64>,
    /// The past world recognised by the last episode fed, if it completed
    /// a recognition.
    recognised: Option<usize>,
}

/// Adds an episode to the reference, then trims it to `max` episodes (0 =
/// no limit).
fn add(model: &mut dyn DynamicsModel, max: usize, episode: &[Transition]) {
    model.add_episode(episode);
    if max > 0 {
        while model.episodes() > max {
            model.remove_oldest();
        }
    }
}

/// `model`, wrapped to keep its reference's resets when `cfg.reset_test`.
fn with_resets(
    cfg: &DynamicsResidualConfig,
    model: Box<dyn DynamicsModel>,
) -> Box<dyn DynamicsModel> {
    if cfg.reset_test {
        Box::new(super::resets::WithResets::new(model))
    } else {
        model
    }
}

/// Checks an episode's transitions against the model's state dimension and
/// the raw action width `raw`.
fn check_episode(model: &dyn DynamicsModel, raw: usize, episode: &[Transition]) -> Result<()> {
    let d = model.output_dim();
    for (i, t) in episode.iter().enumerate() {
        if t.a.len() != raw
            || t.a
                .iter()
                .chain(&t.s)
                .chain(&t.s_next)
                .any(|v| !v.is_finite())
        {
            return Err(DetectError::Input(format!(
                "dynamics-residual: transition {i} has an action of {} values (expected {raw}) or a non-finite value",
                t.a.len()
            )));
        }
        if t.s.len() != d || t.s_next.len() != d {
            return Err(DetectError::Input(format!(
                "dynamics-residual: transition {i} has states of {} and {} values, expected {d}",
                t.s.len(),
                t.s_next.len()
            )));
        }
    }
    Ok(())
}

/// The test of `episode` (encoded) against `model`'s reference under `c`'s
/// rule; `None` while the reference is too small. The empirical null is
/// computed only where the rule needs it or `full` asks for it.
pub(super) fn test(
    c: &DynamicsResidualConfig,
    model: &dyn DynamicsModel,
    index: i64,
    episode: &[Transition],
    full: bool,
) -> Option<EpisodeTest> {
    let sc = c.score_episode(model, episode)?;
    let log_q = sc.log_q;
    let mut anomalous = match c.rule {
        ResidualRule::Threshold => log_q > c.log10_threshold,
        ResidualRule::FTest => sc.p < c.alpha / c.bonferroni_n as f64 && log_q > c.min_q.log10(),
    };
    let f_null = c.rule == ResidualRule::FTest && c.empirical_null;
    let null_max = if c.empirical_null && (full || (f_null && anomalous)) {
        sc.null_max(model)
    } else {
        f64::NEG_INFINITY
    };
    if f_null {
        anomalous = anomalous && log_q > null_max + c.null_margin;
    }
    let reset_p = if c.reset_test {
        model.reset_p(episode, c.var_floor).unwrap_or(1.0)
    } else {
        1.0
    };
    let by_reset = reset_p < c.alpha / c.bonferroni_n as f64;
    Some(EpisodeTest {
        index,
        anomalous: anomalous || by_reset,
        by_reset,
        log_q,
        p_value: (sc.p.min(reset_p) * c.bonferroni_n as f64).min(1.0),
        null_max,
    })
}

impl DynamicsResidual {
    /// A detector with a checked config and its model (`None`: made from the
    /// first episode of rows).
    pub(super) fn new(cfg: DynamicsResidualConfig, model: Option<Box<dyn DynamicsModel>>) -> Self {
        Self {
            model: model.map(|m| with_resets(&cfg, m)),
            pending: Vec::new(),
            last_declared: None,
            next_index: 0,
            trace: None,
            last: Decision::NONE,
            worlds: (cfg.remember_worlds > 0)
                .then(|| Worlds::new(cfg.remember_worlds, cfg.match_window)),
            onset: None,
            recognised: None,
            cfg,
        }
    }

    /// Values per raw action and per encoded action: from the model once
    /// made, else from the config.
    fn action_widths(&self) -> (usize, usize) {
        match &self.model {
            Some(m) => {
                let n = m.action_dim();
                match self.cfg.action_encoding {
                    ActionEncoding::Raw => (n, n),
                    _ => (1, n),
                }
            }
            None => self.cfg.action_encoding.widths(self.cfg.action_dim),
        }
    }

    /// Feeds one episode's transitions (raw actions, as in the module doc),
    /// numbered one after the last episode fed (0 first). Score and extent
    /// = log₁₀ q (module doc: of the first pending episode when a change is
    /// declared).
    pub fn update(&mut self, episode: &[Transition]) -> Result<Decision> {
        self.feed(self.next_index, episode)
    }

    /// Feeds episode number `index` (the number `refractory_episodes` counts
    /// in; darl-plus passes its episode index): its transitions with raw
    /// actions. As [`DynamicsResidual::update`] otherwise.
    pub fn update_episode(&mut self, index: u64, episode: &[Transition]) -> Result<Decision> {
        let i = i64::try_from(index).map_err(|_| {
            DetectError::Input(format!(
                "dynamics-residual: episode index {index} is above {}",
                i64::MAX
            ))
        })?;
        self.feed(i, episode)
    }

    /// Feeds one episode as rows `s…, a…, s′…` (raw actions), numbered as
    /// by [`DynamicsResidual::update`].
    pub fn update_flat(&mut self, rows: &[Vec<f64>]) -> Result<Decision> {
        self.feed_rows(self.next_index, rows)
    }

    fn feed_rows(&mut self, index: i64, rows: &[Vec<f64>]) -> Result<Decision> {
        let w = rows.first().map_or(0, |r| r.len());
        let (raw, _) = self.action_widths();
        if self.model.is_none() {
            if w <= raw || !(w - raw).is_multiple_of(2) {
                return Err(DetectError::Input(format!(
                    "dynamics-residual: rows of {w} data columns cannot be s…, a…, s′… with {raw} action column(s) (action_dim {}, action_encoding {}); set state_dim and action_dim",
                    self.cfg.action_dim,
                    self.cfg.action_encoding.name()
                )));
            }
            self.model = Some(with_resets(&self.cfg, self.cfg.linear_model((w - raw) / 2)));
        }
        let sd = self.model.as_ref().map_or(0, |m| m.output_dim());
        if w != 2 * sd + raw {
            return Err(DetectError::Input(format!(
                "dynamics-residual: rows have {w} data columns, expected 2·state_dim + action columns = {}",
                2 * sd + raw
            )));
        }
        let ep = Transition::split_rows(rows, sd, raw);
        self.feed(index, &ep)
    }

    fn feed(&mut self, index: i64, episode: &[Transition]) -> Result<Decision> {
        if episode.is_empty() {
            self.next_index = index.saturating_add(1);
            self.last = Decision::NONE;
            return Ok(self.last);
        }
        let (raw, n) = self.action_widths();
        let Some(model) = self.model.as_deref_mut() else {
            return Err(DetectError::Input(
                "dynamics-residual: state_dim is 0 and no model was given".into(),
            ));
        };
        check_episode(model, raw, episode)?;
        self.next_index = index.saturating_add(1);
        let enc = self.cfg.action_encoding;
        let episode: Cow<'_, [Transition]> = match enc {
            ActionEncoding::Raw => Cow::Borrowed(episode),
            _ => Cow::Owned(
                episode
                    .iter()
                    .map(|t| Transition {
                        s: t.s.clone(),
                        a: enc.encode(&t.a, n),
                        s_next: t.s_next.clone(),
                    })
                    .collect(),
            ),
        };
        let cfg = &self.cfg;
        let max = cfg.max_reference_episodes;
        let f_test = cfg.rule == ResidualRule::FTest;
        let t = test(cfg, model, index, &episode, self.trace.is_some());
        self.recognised = None;
        let mut dec = Decision::NONE;
        if let Some(t) = t {
            if let Some(tr) = self.trace.as_mut() {
                tr.push(t);
            }
            dec.score = Some(t.log_q);
            dec.extent = Some(t.log_q);
            dec.p_value = f_test.then_some(t.p_value);
        }
        // A post-change episode is tested against the past worlds (all but
        // those that declare the change, tested below).
        let mut post_change = self
            .worlds
            .as_ref()
            .is_some_and(Worlds::searching)
            .then(|| episode.to_vec());
        match t {
            Some(t) if t.anomalous => {
                self.pending.push((episode.into_owned(), t));
                if self.pending.len() >= cfg.confirm || t.by_reset {
                    let first = self.pending[0].1;
                    let r = i128::from(cfg.refractory_episodes);
                    let free = r == 0
                        || self
                            .last_declared
                            .is_none_or(|l| i128::from(index) - i128::from(l) >= r);
                    let pending: Vec<_> = self.pending.drain(..).collect();
                    match self.worlds.as_mut().filter(|_| free) {
                        Some(w) => {
                            let fresh = model.fresh();
                            let left = std::mem::replace(
                                self.model.as_mut().expect("the model was made above"),
                                fresh,
                            );
                            w.declared(left, first.index);
                            post_change = None;
                        }
                        None => model.clear(),
                    }
                    let model = self.model.as_deref_mut().expect("the model was made above");
                    for (ep, _) in &pending {
                        add(model, max, ep);
                    }
                    if free {
                        self.last_declared = Some(index);
                        self.onset = Some(first.index);
                        dec = Decision {
                            changed: true,
                            p_value: f_test.then_some(first.p_value),
                            score: Some(first.log_q),
                            extent: Some(first.log_q),
                        };
                        let ret = self.worlds.as_mut().and_then(|w| {
                            pending
                                .into_iter()
                                .find_map(|(ep, t)| w.observe(&self.cfg, t.index, ep))
                        });
                        if let Some(ret) = ret {
                            self.recognised = Some(ret.0);
                            self.take_back(ret);
                        }
                    }
                }
            }
            _ => {
                for (ep, _) in self.pending.drain(..) {
                    add(model, max, &ep);
                }
                add(model, max, &episode);
            }
        }
        let ret = match (post_change, self.worlds.as_mut()) {
            (Some(ep), Some(w)) => w.observe(&self.cfg, index, ep),
            _ => None,
        };
        if let Some(ret) = ret {
            self.recognised = Some(ret.0);
            self.take_back(ret);
        }
        self.last = dec;
        Ok(dec)
    }

    /// A recognised past world's reference becomes the reference again,
    /// with the post-change episodes (and any pending ones) added.
    fn take_back(&mut self, (_, mut model, episodes): super::worlds::Return) {
        let max = self.cfg.max_reference_episodes;
        self.pending.clear();
        for ep in &episodes {
            add(model.as_mut(), max, ep);
        }
        self.model = Some(model);
    }

    /// The number of the world in force (0 from the start; each declared
    /// change starts a new number, a recognised return takes the old
    /// world's); always 0 with `remember_worlds` = 0.
    pub fn world(&self) -> usize {
        self.worlds.as_ref().map_or(0, Worlds::live)
    }

    /// The past world whose return the last episode fed completed
    /// (`remember_worlds` > 0), if it did.
    pub fn recognised(&self) -> Option<usize> {
        self.recognised
    }

    /// The onset (the first anomalous episode's number) of the last
    /// declared change.
    pub fn last_onset(&self) -> Option<i64> {
        self.onset
    }

    /// Starts (`true`, with an empty trace) or stops and drops (`false`)
    /// recording an [`EpisodeTest`] for every tested episode.
    pub fn set_trace(&mut self, on: bool) {
        match (on, self.trace.is_some()) {
            (true, false) => self.trace = Some(Vec::new()),
            (false, _) => self.trace = None,
            (true, true) => {}
        }
    }

    /// The trace recorded since [`DynamicsResidual::set_trace`]`(true)` (or
    /// the last reset), in order; `None` when tracing is off.
    pub fn trace(&self) -> Option<&[EpisodeTest]> {
        self.trace.as_deref()
    }

    /// Anomalous episodes now held out of the reference, waiting for
    /// confirmation.
    pub fn pending_episodes(&self) -> usize {
        self.pending.len()
    }

    /// The model, once made.
    pub fn model(&self) -> Option<&dyn DynamicsModel> {
        self.model.as_deref()
    }

    /// Forgets everything seen (an active trace is emptied, not stopped).
    pub fn reset(&mut self) {
        if let Some(m) = self.model.as_mut() {
            m.clear();
        }
        self.pending.clear();
        self.last_declared = None;
        self.next_index = 0;
        self.onset = None;
        self.recognised = None;
        if let Some(w) = self.worlds.as_mut() {
            w.reset();
        }
        if let Some(t) = self.trace.as_mut() {
            t.clear();
        }
        self.last = Decision::NONE;
    }
}

decision_accessors!(DynamicsResidual);

impl Detector for DynamicsResidual {
    fn id(&self) -> &'static str {
        "dynamics-residual"
    }
    fn structure(&self) -> Structure {
        Structure::PerEpisode
    }
    fn width(&self) -> Option<usize> {
        let (raw, _) = self.action_widths();
        self.model.as_ref().map(|m| 2 * m.output_dim() + raw)
    }
    fn update_rows(&mut self, rows: &[Vec<f64>]) -> Result<Decision> {
        self.update_flat(rows)
    }
    fn update_episode_rows(&mut self, episode: i64, rows: &[Vec<f64>]) -> Result<Decision> {
        self.feed_rows(episode, rows)
    }
    fn last_decision(&self) -> Decision {
        self.last
    }
    fn reset(&mut self) {
        DynamicsResidual::reset(self)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{ActionEncoding, DynamicsResidualConfig, ResidualRule};
    use super::*;
    use crate::{build_detector, registry::parse_options, run_rows};

    /// darl-plus's test system (its former unit test): 1-d,
    /// s′ = s + 0.1·(2a − 1)·g + a tiny deterministic wobble, a ∈ {0, 1}
    /// cycling deterministically, 59 transitions an episode.
    fn episode(i: u64, g: f64) -> Vec<Transition> {
        let mut s = 0.0f64;
        (0..59u64)
            .map(|t| {
                let a = ((t * 7 + i * 3) % 5 > 1) as u8 as f64;
                let wobble = 1e-3 * (((t * 13 + i * 17) % 11) as f64 - 5.0);
                let s2 = s + 0.1 * (2.0 * a - 1.0) * g + wobble;
                let tr = Transition {
                    s: vec![s],
                    a: vec![a],
                    s_next: vec![s2],
                };
                s = s2;
                tr
            })
            .collect()
    }

    /// darl-plus's defaults (confirm 3, margin 0.9, refractory 50) with
    /// `confirm` and `refractory_episodes` as given.
    fn darl_plus(confirm: usize, refractory_episodes: u64) -> DynamicsResidualConfig {
        DynamicsResidualConfig {
            state_dim: 1,
            action_encoding: ActionEncoding::Sign,
            confirm,
            null_margin: 0.9,
            refractory_episodes,
            ..Default::default()
        }
    }

    /// "Episodes done" (index + 1) at each declared change over episodes
    /// 0..n with gain `g(i)`.
    fn alarms(cfg: &DynamicsResidualConfig, n: u64, g: impl Fn(u64) -> f64) -> Vec<u64> {
        let mut d = cfg.build(0).unwrap();
        (0..n)
            .filter(|&i| d.update_episode(i, &episode(i, g(i))).unwrap().changed)
            .map(|i| i + 1)
            .collect()
    }

    #[test]
    fn a_persistent_change_is_declared_after_confirmation() {
        // Episode 30 is the first changed one: with confirm = 3 the change is
        // declared when episode 32 ends (33 episodes done); with confirm = 1
        // at once (31 done). Nothing else alarms.
        let g = |i| if i >= 30 { 3.0 } else { 1.0 };
        assert_eq!(alarms(&darl_plus(3, 50), 60, g), vec![33]);
        assert_eq!(alarms(&darl_plus(1, 50), 60, g), vec![31]);
    }

    #[test]
    fn a_change_inside_the_refractory_window_is_not_declared_but_restarts_the_reference() {
        // g = 1, then 3 from episode 30, 1 from 60, 3 from 110.
        let g = |i| match i {
            0..30 => 1.0,
            30..60 => 3.0,
            60..110 => 1.0,
            _ => 3.0,
        };
        assert_eq!(alarms(&darl_plus(3, 0), 140, g), vec![33, 63, 113]);
        // 62 − 32 < 50: not declared; 112 − 32 ≥ 50: declared.
        assert_eq!(alarms(&darl_plus(3, 50), 140, g), vec![33, 113]);
        let mut d = darl_plus(3, 50).build(0).unwrap();
        for i in 0..63 {
            let dec = d.update_episode(i, &episode(i, g(i))).unwrap();
            assert!(dec.changed == (i == 32), "episode {i}");
        }
        // After the blocked confirmation at episode 62 the reference holds
        // just the three confirming episodes, as after a declared change.
        assert_eq!(d.model().unwrap().episodes(), 3);
        assert_eq!(d.pending_episodes(), 0);
    }

    #[test]
    fn a_null_margin_above_an_episodes_lead_suppresses_it() {
        let g = |i| if i >= 30 { 1.3 } else { 1.0 };
        let run = |margin: f64| {
            let mut d = DynamicsResidualConfig {
                confirm: 1,
                null_margin: margin,
                ..darl_plus(1, 0)
            }
            .build(0)
            .unwrap();
            d.set_trace(true);
            let declared: Vec<u64> = (0..40)
                .filter(|&i| d.update_episode(i, &episode(i, g(i))).unwrap().changed)
                .collect();
            let t30 = *d.trace().unwrap().iter().find(|t| t.index == 30).unwrap();
            (declared, t30)
        };
        let (declared, t30) = run(0.0);
        assert!(
            declared.contains(&30) && t30.anomalous,
            "{declared:?} {t30:?}"
        );
        // Episode 30 beats the empirical null by log10 q ≈ 1.95.
        let lead = t30.log_q - t30.null_max;
        assert!((1.9..2.0).contains(&lead), "lead {lead}");
        let (declared, t30) = run(lead - 0.01);
        assert!(
            declared.contains(&30) && t30.anomalous,
            "{declared:?} {t30:?}"
        );
        let (declared, t30) = run(lead + 0.01);
        assert!(
            !declared.contains(&30) && !t30.anomalous,
            "{declared:?} {t30:?}"
        );
    }

    /// The decisions of `cfg` over `eps`, to the bit.
    fn decisions(cfg: &DynamicsResidualConfig, eps: &[Vec<Transition>]) -> Vec<[Option<u64>; 4]> {
        let mut d = cfg.build(0).unwrap();
        eps.iter()
            .map(|e| {
                let x = d.update(e).unwrap();
                [
                    Some(u64::from(x.changed)),
                    x.p_value.map(f64::to_bits),
                    x.score.map(f64::to_bits),
                    x.extent.map(f64::to_bits),
                ]
            })
            .collect()
    }

    #[test]
    fn sign_and_one_hot_equal_the_raw_encoded_actions() {
        let g = |i| if i >= 30 { 3.0 } else { 1.0 };
        let eps: Vec<Vec<Transition>> = (0..45).map(|i| episode(i, g(i))).collect();
        let mapped = |f: &dyn Fn(f64) -> Vec<f64>| -> Vec<Vec<Transition>> {
            eps.iter()
                .map(|e| {
                    e.iter()
                        .map(|t| Transition {
                            a: f(t.a[0]),
                            ..t.clone()
                        })
                        .collect()
                })
                .collect()
        };
        let base = darl_plus(3, 50);
        let raw = DynamicsResidualConfig {
            action_encoding: ActionEncoding::Raw,
            ..base.clone()
        };
        let pm1 = mapped(&|a| vec![2.0 * a - 1.0]);
        let sign = decisions(&base, &eps);
        assert_eq!(sign, decisions(&raw, &pm1));
        assert!(sign.iter().any(|d| d[0] == Some(1)));
        // Three actions, the third never taken: index 2.0 · a.
        let idx = mapped(&|a| vec![2.0 * a]);
        let hot = mapped(&|a| {
            let mut v = vec![0.0; 3];
            v[2 * a as usize] = 1.0;
            v
        });
        let one_hot = DynamicsResidualConfig {
            action_encoding: ActionEncoding::OneHot,
            action_dim: 3,
            ..base.clone()
        };
        let raw3 = DynamicsResidualConfig {
            action_dim: 3,
            ..raw.clone()
        };
        assert_eq!(decisions(&one_hot, &idx), decisions(&raw3, &hot));
    }

    #[test]
    fn rows_count_the_refractory_period_in_their_episode_labels() {
        // Changes at episodes 30 and 60 (confirmed at 32 and 62); the labels
        // jump by `gap` after episode 45.
        let g = |i| match i {
            0..30 => 1.0,
            30..60 => 3.0,
            _ => 1.0,
        };
        let run = |gap: u64| {
            let mut rows = Vec::new();
            for i in 0..80 {
                let label = if i > 45 { i + gap } else { i } as f64;
                for t in episode(i, g(i)) {
                    rows.push(vec![label, t.s[0], t.a[0], t.s_next[0]]);
                }
            }
            let set = [
                "confirm=3",
                "null_margin=0.9",
                "refractory_episodes=50",
                "action_encoding=sign",
            ];
            let opts = parse_options(&set.map(String::from)).unwrap();
            let mut det = build_detector("dynamics-residual", &opts, 0).unwrap();
            let al = run_rows(det.as_mut(), &rows).unwrap();
            al.iter().map(|a| a.episode.unwrap()).collect::<Vec<_>>()
        };
        assert_eq!(run(0), vec![32]);
        assert_eq!(run(30), vec![32, 92]);
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let mut d = darl_plus(3, 50).build(0).unwrap();
        let e = d.update_episode(u64::MAX, &episode(0, 1.0)).unwrap_err();
        assert!(e.to_string().contains("episode index"), "{e}");
        let mut two = episode(0, 1.0);
        two[3].a.push(1.0);
        let e = d.update(&two).unwrap_err();
        assert!(e.to_string().contains("expected 1"), "{e}");
        // A threshold rule needs no null: the margin is refused.
        let e = DynamicsResidualConfig {
            rule: ResidualRule::Threshold,
            ..darl_plus(3, 50)
        }
        .build(0)
        .unwrap_err();
        assert!(e.to_string().contains("`null_margin`"), "{e}");
    }
}
