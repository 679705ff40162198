//! `darl-plus`: nsrl's own detector on DARL's ideas, with DARL's adapter.
//!
//! DARL's detection reads environment change off the learner (its weight
//! updates) and the state marginal; both move when the *policy* changes, so
//! they fire while the agent is still learning and miss changes that do not
//! hurt the return (findings/darl-cartpole-study.md). An environment change
//! is a change of P(s′ | s, a); a policy change is not. darl-plus therefore
//! tests every finished episode's transitions `(s, a, s′)` against a
//! one-step dynamics model fitted on the agent's own transitions since the
//! last declared change (findings/dynamics-residual-study.md): nsrl-detect's
//! `dynamics-residual` detector with its f-test rule, confirmation over
//! `confirm` consecutive episodes, a margin over the empirical null and a
//! refractory period. The rule and the reasons for each of its settings
//! are documented there
//! ([`nsrl_detect::detectors::dynamics_residual`]); `nsrl detect --detector
//! dynamics-residual` with the same options runs exactly the rule a
//! darl-plus run runs (with `log_transitions = true` a run writes the
//! transitions it fed, `transitions.csv`, in the row layout `nsrl detect`
//! reads).
//!
//! The model class follows the observation space (`model = "auto"`, the
//! default; [`ObsModel`]): on state vectors the linear residual model
//! above; on state vectors with contact flags (components bounded in
//! [0, 1], [`flag_components`]) and a discrete action nsrl-detect's
//! `cell-residual`, a model per action and flag cell tested a group of
//! episodes at a time (LunarLander's wind acts only in the air, where one
//! model over every regime lost it); on discrete observations (a `Discrete` or `MultiDiscrete` space,
//! or a small grid of integer symbols such as MiniGrid's 7 × 7 × 3 view: a
//! box of shape h × w × c with h·w < [`IMAGE_MIN_PIXELS`] and integer
//! bounds) nsrl-detect's `transition-table`, the count-based model of
//! P(s′ | s, a) (an exact repeat of a state is informative there, a
//! residual is not: the values are symbols), with the same `confirm`,
//! `refractory_episodes` and world memory; on images (ViZDoom's frames) the
//! residual model on the features of a fixed random conv encoder, episodes
//! pooled in groups ([`EncodedDetector`], `image`, `encoder_features`:
//! bada-plus's image rule, chosen on ViZDoom `basic` dev seeds).
//!
//! At a change it does what pays on schedules nobody tuned to (issue 18):
//! by default (`adapter = "reuse"`, [`ReuseAdapter`]) the detector keeps
//! the dynamics models of the worlds it has left (`remember_worlds`) and
//! recognises a return to one of them; the learner that world ended with
//! best is then resumed (on trial, put back if it does worse), and a world
//! never seen changes nothing, so up to a recognised return a run is PPO's
//! run step for step. `adapter = "constraints"` is DARL's adapter
//! ([`super::darl::DarlAdapter`]) with the direction constraints
//! hᵀg_k ≥ d_k^(m)‖g_k‖ (Eq. 3.11), by default without the norm
//! constraint of Eq. 3.12 (`norm_constraint = false`), darl-plus's adapter
//! before issue 18: on the robustness suite's dev schedules
//! ([`crate::suite`]) it earned less than PPO on most schedules, `reuse`
//! on none by more than 3 % (issue 18's closing note has the numbers).

mod encoded;
mod model;
mod reuse;
#[cfg(test)]
mod study;

pub use encoded::{detector_for, EncodedDetector, ImageRule};
pub use model::{discrete_observations, flag_components, ObsModel, IMAGE_MIN_PIXELS};
pub use reuse::ReuseAdapter;

use nsrl_agents::learner::Learner;
use nsrl_detect::detectors::cell_residual::{CellResidual, CellResidualConfig};
use nsrl_detect::detectors::dynamics_residual::{
    ActionEncoding, DynamicsResidual, DynamicsResidualConfig, EpisodeTest, ResidualRule, Transition,
};
use nsrl_detect::detectors::transition_table::{TransitionTable, TransitionTableConfig};
use nsrl_envs::schedule::{Schedule, Stage};
use nsrl_envs::Space;
use serde::{Deserialize, Serialize};

use crate::config::{int_in, real, ExperimentConfig};
use crate::error::{ExperimentError, Result};
use crate::gradient::{
    det_err, Adapter, ChangeDetector, Evidence, GradientMethodDef, MethodOptions, WorldView,
};
use crate::method::{Declared, RunContext};
use crate::methods::darl::{check_memory, DarlAdapter};
use crate::presets::{base, Preset};
use crate::run::folder::ReplayLog;
use crate::suite::change_sizes;
use nsrl_envs::registry::schedule_of;

/// What darl-plus does at a change (`adapter`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AdapterKind {
    /// Resume the learner a recognised past world ended with; nothing on a
    /// new world ([`ReuseAdapter`]).
    Reuse,
    /// DARL's direction constraints (Eq. 3.11, Eq. 3.12 with
    /// `norm_constraint`) from the stored policies ([`DarlAdapter`]).
    Constraints,
}

/// The largest state vector the linear residual model takes (CartPole 4,
/// LunarLander 8).
pub const MAX_STATE_DIM: usize = 256;

/// darl-plus's options (`[method.darl-plus]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DarlPlusOptions {
    /// Consecutive anomalous episodes needed to declare a change (1 = the
    /// single-episode rule). 1..=100.
    pub confirm: usize,
    /// An anomalous episode's log₁₀ q must exceed the empirical null by
    /// this much. 0..=10.
    pub null_margin: f64,
    /// Episodes after a declared change before a new one may be declared.
    /// 0..=100_000.
    pub refractory_episodes: u64,
    /// `reuse` (the default) or `constraints`.
    pub adapter: AdapterKind,
    /// `reuse`: episodes after a change's onset in which a return to a
    /// past world is looked for. 1..=100_000.
    pub match_window: u64,
    /// `reuse`: start the optimiser afresh at every declared change.
    pub reset_optimizer: bool,
    /// `constraints`: DARL's adapter with (true) or without (false, the
    /// default) the norm constraint of Eq. 3.12.
    pub norm_constraint: bool,
    /// `constraints`: states stored per old policy (M_k). 1..=100_000.
    pub memory_states: usize,
    /// At most this many stored policies (`reuse`: past worlds remembered).
    /// 1..=64.
    pub max_memories: usize,
    /// Write the transitions fed to the detector to the run's
    /// `transitions.csv` (rows `episode, s…, a…, s′…`, raw actions), for
    /// `nsrl detect`.
    pub log_transitions: bool,
    /// The per-episode test's other options (nsrl-detect's
    /// `dynamics-residual` config and defaults; the dimensions and the
    /// action encoding come from the environment, the rule is the f-test,
    /// and `confirm`, `null_margin`, `refractory_episodes` are the ones
    /// above).
    pub detector: DynamicsResidualConfig,
    /// `auto` (by the observation space), `linear`, `table` or `image`.
    pub model: ObsModel,
    /// Features per frame of the fixed encoder on image observations.
    /// 1 … 256.
    pub encoder_features: usize,
    /// The rule on image observations (replaces `confirm`, `null_margin`,
    /// `detector.min_q` and `detector.reset_test` there).
    pub image: ImageRule,
    /// The transition table's other options (nsrl-detect's
    /// `transition-table`; the dimensions, `confirm`,
    /// `refractory_episodes`, `remember_worlds` and `match_window` come
    /// from darl-plus).
    pub table: TransitionTableConfig,
    /// The cell model's options (nsrl-detect's `cell-residual`, its own
    /// `group`, `confirm` and `level`; `state_dim` comes from the space, and
    /// `flag_dims`, when empty, too: [`flag_components`]).
    pub cells: CellResidualConfig,
}

impl Default for DarlPlusOptions {
    fn default() -> Self {
        Self {
            confirm: 3,
            null_margin: 0.9,
            refractory_episodes: 50,
            adapter: AdapterKind::Reuse,
            match_window: 30,
            reset_optimizer: false,
            norm_constraint: false,
            memory_states: 256,
            max_memories: 8,
            log_transitions: false,
            detector: DynamicsResidualConfig::default(),
            model: ObsModel::Auto,
            encoder_features: 16,
            image: ImageRule::default(),
            table: TransitionTableConfig {
                min_episodes: 20,
                ..TransitionTableConfig::default()
            },
            cells: CellResidualConfig::default(),
        }
    }
}

impl DarlPlusOptions {
    /// The detector's full config for the given spaces.
    pub fn detector_config(&self, obs: &Space, act: &Space) -> DynamicsResidualConfig {
        let (action_encoding, action_dim) = match act {
            Space::Discrete { n: 2, .. } => (ActionEncoding::Sign, 1),
            Space::Discrete { n, .. } => (ActionEncoding::OneHot, *n as usize),
            other => (ActionEncoding::Raw, other.flat_dim()),
        };
        DynamicsResidualConfig {
            state_dim: obs.flat_dim(),
            action_dim,
            action_encoding,
            rule: ResidualRule::FTest,
            confirm: self.confirm,
            null_margin: self.null_margin,
            refractory_episodes: self.refractory_episodes,
            remember_worlds: self.remember_worlds(),
            match_window: self.match_window,
            ..self.detector.clone()
        }
    }

    /// The past worlds the detector keeps: `max_memories` with `reuse`,
    /// none with `constraints`.
    fn remember_worlds(&self) -> usize {
        match self.adapter {
            AdapterKind::Reuse => self.max_memories,
            AdapterKind::Constraints => 0,
        }
    }

    /// The cell model's full config for the given observation space.
    pub fn cells_config(&self, obs: &Space) -> CellResidualConfig {
        let flags = if self.cells.flag_dims.is_empty() {
            flag_components(obs)
        } else {
            self.cells.flag_dims.clone()
        };
        CellResidualConfig {
            state_dim: obs.flat_dim(),
            flag_dims: flags,
            ..self.cells.clone()
        }
    }

    /// The transition table's full config for the given spaces.
    pub fn table_config(&self, obs: &Space, act: &Space) -> TransitionTableConfig {
        TransitionTableConfig {
            state_dim: obs.flat_dim(),
            action_dim: act.flat_dim().max(1),
            confirm: self.confirm,
            refractory_episodes: self.refractory_episodes,
            remember_worlds: self.remember_worlds(),
            match_window: self.match_window,
            ..self.table.clone()
        }
    }
}

/// Refuses a field of `[method.<key>.<section>]` that darl-plus sets
/// itself (`set`: the field differs from its default).
fn owned_by_darl_plus(key: &str, section: &str, fields: &[(&str, bool)]) -> Result<()> {
    match fields.iter().find(|(_, set)| *set) {
        Some((name, _)) => Err(ExperimentError::Invalid(format!(
            "method.{key}.{section}.{name} is set by darl-plus itself; set method.{key}.{name} (where it exists) instead"
        ))),
        None => Ok(()),
    }
}

impl MethodOptions for DarlPlusOptions {
    fn check(&self, key: &str) -> Result<()> {
        let f = |n: &str| format!("method.{key}.{n}");
        int_in(&f("confirm"), self.confirm, 1, 100)?;
        let m = self.null_margin;
        real(&f("null_margin"), m, (0.0..=10.0).contains(&m), "0..=10")?;
        int_in(
            &f("refractory_episodes"),
            self.refractory_episodes,
            0,
            100_000,
        )?;
        int_in(&f("match_window"), self.match_window, 1, 100_000)?;
        check_memory(key, self.memory_states, self.max_memories)?;
        let d = DynamicsResidualConfig::default();
        let own = &self.detector;
        let owned = [
            ("confirm", own.confirm != d.confirm),
            ("null_margin", own.null_margin != d.null_margin),
            (
                "refractory_episodes",
                own.refractory_episodes != d.refractory_episodes,
            ),
            ("rule", own.rule != d.rule),
            ("action_encoding", own.action_encoding != d.action_encoding),
            ("remember_worlds", own.remember_worlds != d.remember_worlds),
            ("match_window", own.match_window != d.match_window),
        ];
        owned_by_darl_plus(key, "detector", &owned)?;
        own.check()
            .map_err(|e| ExperimentError::Invalid(format!("method.{key}.detector: {e}")))?;
        let d = TransitionTableConfig::default();
        let t = &self.table;
        let owned = [
            ("state_dim", t.state_dim != d.state_dim),
            ("action_dim", t.action_dim != d.action_dim),
            ("confirm", t.confirm != d.confirm),
            (
                "refractory_episodes",
                t.refractory_episodes != d.refractory_episodes,
            ),
            ("remember_worlds", t.remember_worlds != d.remember_worlds),
            ("match_window", t.match_window != d.match_window),
        ];
        owned_by_darl_plus(key, "table", &owned)?;
        t.check()
            .map_err(|e| ExperimentError::Invalid(format!("method.{key}.table: {e}")))?;
        let d = CellResidualConfig::default();
        let c = &self.cells;
        let owned = [("state_dim", c.state_dim != d.state_dim)];
        owned_by_darl_plus(key, "cells", &owned)?;
        c.check()
            .map_err(|e| ExperimentError::Invalid(format!("method.{key}.cells: {e}")))?;
        self.image.check(key)?;
        int_in(
            &format!("method.{key}.encoder_features"),
            self.encoder_features,
            1,
            MAX_STATE_DIM,
        )
    }
}

/// The test behind darl-plus's detector.
enum Inner {
    Residual(DynamicsResidual),
    Table(TransitionTable),
    Cells(CellResidual),
}

impl Inner {
    fn update_episode(
        &mut self,
        index: u64,
        tr: &[Transition],
    ) -> std::result::Result<nsrl_detect::Decision, nsrl_detect::DetectError> {
        match self {
            Inner::Residual(d) => d.update_episode(index, tr),
            Inner::Table(d) => d.update_episode(i64::try_from(index).unwrap_or(i64::MAX), tr),
            Inner::Cells(d) => d.update_episode(i64::try_from(index).unwrap_or(i64::MAX), tr),
        }
    }
    fn recognised(&self) -> Option<usize> {
        match self {
            Inner::Residual(d) => d.recognised(),
            Inner::Table(d) => d.recognised(),
            // The cell model keeps no past worlds.
            Inner::Cells(_) => None,
        }
    }
    fn last_onset(&self) -> Option<i64> {
        match self {
            Inner::Residual(d) => d.last_onset(),
            Inner::Table(d) => d.last_onset(),
            Inner::Cells(d) => d.last_onset(),
        }
    }
    fn world(&self) -> usize {
        match self {
            Inner::Residual(d) => d.world(),
            Inner::Table(d) => d.world(),
            Inner::Cells(d) => d.world(),
        }
    }
}

/// darl-plus's detector: nsrl-detect's `dynamics-residual` (state vectors)
/// or `transition-table` (discrete observations) fed one episode's
/// transitions at a time.
pub struct DarlPlusDetector {
    det: Inner,
    state_dim: usize,
    log: Option<ReplayLog>,
    onset: Option<u64>,
    recognised: Option<usize>,
}

impl DarlPlusDetector {
    /// A detector for the given spaces; with `log`, the transitions fed are
    /// written there.
    pub fn new(
        o: &DarlPlusOptions,
        obs: &Space,
        act: &Space,
        seed: u64,
        log: Option<ReplayLog>,
    ) -> Result<Self> {
        let det = match o.model.resolve(obs, act) {
            ObsModel::Table => Inner::Table(o.table_config(obs, act).build(seed).map_err(det_err)?),
            ObsModel::Cells => {
                if !matches!(act, Space::Discrete { .. }) {
                    return Err(ExperimentError::Invalid(format!(
                        "darl-plus's model = \"cells\" needs a discrete action (its cells are the action's values), this environment's actions are {}; allowed: model = \"auto\" or \"linear\"",
                        act.describe()
                    )));
                }
                Inner::Cells(o.cells_config(obs).build(seed).map_err(det_err)?)
            }
            _ => {
                let d = obs.flat_dim();
                if d > MAX_STATE_DIM {
                    return Err(ExperimentError::Invalid(format!(
                        "darl-plus's linear model reads state vectors of at most {MAX_STATE_DIM} values; this environment's observations are {d} values; allowed: state vectors, discrete observations (model = \"table\"), images (model = \"image\", through detector_for)"
                    )));
                }
                Inner::Residual(o.detector_config(obs, act).build(seed).map_err(det_err)?)
            }
        };
        Ok(Self {
            det,
            state_dim: obs.flat_dim(),
            log,
            onset: None,
            recognised: None,
        })
    }

    /// Records every episode's test (studies; the residual model's, a no-op
    /// for the others).
    pub fn set_trace(&mut self, on: bool) {
        match &mut self.det {
            Inner::Residual(d) => d.set_trace(on),
            Inner::Table(d) => d.set_trace(on),
            Inner::Cells(_) => {}
        }
    }

    /// The residual model's tests recorded so far (`None` with the table).
    pub fn trace(&self) -> Option<&[EpisodeTest]> {
        match &self.det {
            Inner::Residual(d) => d.trace(),
            Inner::Table(_) | Inner::Cells(_) => None,
        }
    }
}

/// The header of `transitions.csv` for states of `sd` and raw actions of
/// `ad` values.
pub fn transitions_header(sd: usize, ad: usize) -> String {
    let mut h = vec!["episode".to_string()];
    h.extend((0..sd).map(|i| format!("s{i}")));
    h.extend((0..ad).map(|i| format!("a{i}")));
    h.extend((0..sd).map(|i| format!("next_s{i}")));
    h.join(",")
}

impl DarlPlusDetector {
    /// Tests one group of transitions (an episode's, or several episodes'
    /// pooled, `index` = its first episode), logging them when asked;
    /// `Some` when this group completes a declared change.
    pub fn observe_transitions(
        &mut self,
        index: u64,
        tr: &[Transition],
    ) -> Result<Option<Declared>> {
        if let Some(t) = tr.iter().find(|t| t.s.len() != self.state_dim) {
            return Err(ExperimentError::Invalid(format!(
                "darl-plus: states have {} values, the model expects {}",
                t.s.len(),
                self.state_dim
            )));
        }
        if let Some(log) = self.log.as_mut() {
            for t in tr {
                let mut row = index.to_string();
                for v in t.s.iter().chain(&t.a).chain(&t.s_next) {
                    row.push_str(&format!(",{v}"));
                }
                log.row(&row)?;
            }
            log.flush()?;
        }
        let d = self.det.update_episode(index, tr).map_err(det_err)?;
        if let Some(w) = self.det.recognised() {
            self.recognised = Some(w);
        }
        if !d.changed {
            return Ok(None);
        }
        self.onset = self.det.last_onset().and_then(|o| u64::try_from(o).ok());
        Ok(Some(Declared {
            p_value: d.p_value,
            score: d.score,
            extent: d.extent,
        }))
    }

    /// Forgets which world the last update recognised (at each update).
    pub fn start_update(&mut self) {
        self.recognised = None;
    }
}

/// The transitions `(s_t, a_t, s_{t+1})` of one episode's states and
/// actions (`states` as given: raw, or encoded as bada-plus's frames).
pub fn transitions(states: &[Vec<f64>], actions: &[Vec<f64>]) -> Vec<Transition> {
    (0..states.len().saturating_sub(1))
        .map(|t| Transition {
            s: states[t].clone(),
            a: actions[t].clone(),
            s_next: states[t + 1].clone(),
        })
        .collect()
}

impl ChangeDetector for DarlPlusDetector {
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>> {
        let mut out = None;
        self.start_update();
        for ep in ev.new_episodes {
            if ep.states.len() < 2 {
                continue;
            }
            // The onset reported is the update's first declared change's.
            let onset = self.onset;
            let d = self.observe_transitions(ep.index, &transitions(&ep.states, &ep.actions))?;
            if out.is_none() {
                out = d;
            } else {
                self.onset = onset;
            }
        }
        Ok(out)
    }
    fn onset(&self) -> Option<u64> {
        self.onset
    }
    fn world(&self) -> Option<WorldView> {
        Some(WorldView {
            live: self.det.world(),
            recognised: self.recognised,
        })
    }
}

/// The `darl-plus` method.
pub struct DarlPlus;

fn three_stage(param: &str, values: [f64; 3]) -> Schedule {
    Schedule::episodes(
        values.iter().map(|v| Stage::new(&[(param, *v)])).collect(),
        vec![500, 1000],
        Some(1500),
    )
}

impl GradientMethodDef for DarlPlus {
    type Options = DarlPlusOptions;
    fn name(&self) -> &'static str {
        "darl-plus"
    }
    fn summary(&self) -> &'static str {
        "nsrl: a one-step dynamics-model detector by observation space (residuals, transition table, encoded frames; 3-episode confirmation); resumes a recognised world's best learner"
    }
    fn detector(
        &self,
        o: &DarlPlusOptions,
        ctx: &RunContext<'_>,
    ) -> Result<Box<dyn ChangeDetector>> {
        detector_for(o, ctx)
    }
    fn check_config(&self, o: &DarlPlusOptions, config: &ExperimentConfig) -> Result<()> {
        encoded::check_model(o, config)
    }
    fn adapter(
        &self,
        o: &DarlPlusOptions,
        ctx: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        match o.adapter {
            AdapterKind::Reuse => Ok(Box::new(ReuseAdapter::new(
                o.max_memories,
                o.reset_optimizer,
            ))),
            AdapterKind::Constraints => {
                DarlAdapter::boxed(o.memory_states, o.max_memories, o.norm_constraint, ctx.seed)
            }
        }
    }
    fn presets(&self) -> Vec<Preset> {
        let with_noise = |name: &str, env: &str, methods: &[&str], s: &str, v: f64| {
            let mut c = base(&format!("{name}-{s}"), env, methods);
            c.velocity_noise = v;
            c
        };
        let small = |name: &str, param: &str, values: [f64; 3]| {
            let mut c = base(name, "cartpole", &["ppo", "darl-plus", "darl-plus-oracle"]);
            c.env_overrides.schedule = Some(three_stage(param, values));
            c
        };
        let noisy = ["ppo", "darl", "darl-plus"];
        vec![
            Preset {
                name: "darl-plus-noise",
                description: "cartpole-ns with velocity noise 0.01 and 0.05",
                experiments: vec![
                    with_noise("darl-plus-noise", "cartpole-ns", &noisy, "0.01", 0.01),
                    with_noise("darl-plus-noise", "cartpole-ns", &noisy, "0.05", 0.05),
                ],
            },
            Preset {
                name: "darl-plus-stationary",
                description: "stationary CartPole, noise 0 and 0.05: false alarms",
                experiments: vec![
                    with_noise(
                        "darl-plus-stationary",
                        "cartpole",
                        &["darl", "darl-plus"],
                        "0",
                        0.0,
                    ),
                    with_noise(
                        "darl-plus-stationary",
                        "cartpole",
                        &["darl", "darl-plus"],
                        "0.05",
                        0.05,
                    ),
                ],
            },
            Preset {
                name: "darl-plus-small",
                description: "smaller changes: pole length and gravity +-25 %",
                experiments: vec![
                    small("darl-plus-small-length", "length", [0.5, 0.7, 0.4]),
                    small("darl-plus-small-gravity", "gravity", [9.8, 12.25, 7.35]),
                ],
            },
        ]
    }
    fn notes(&self, config: &ExperimentConfig, _: &DarlPlusOptions) -> Vec<String> {
        // Each change's size (crate::suite, "Change size"), on native
        // CartPole schedules, so recall can be read per size.
        let schedule = match schedule_of(&config.env, &config.env_overrides) {
            Ok(Some(s)) if config.env.starts_with("cartpole") => s,
            _ => return Vec::new(),
        };
        match change_sizes(&schedule) {
            Ok(sizes) => vec![format!(
                "change sizes (relative change of the one-step dynamics on a balancing controller's states, crate::suite): {}",
                sizes
                    .iter()
                    .map(|s| format!("{s:.3}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )],
            Err(_) => Vec::new(),
        }
    }
    fn est_run_s(&self) -> f64 {
        30.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cell_model_needs_a_discrete_action() {
        let o = DarlPlusOptions {
            model: ObsModel::Cells,
            ..DarlPlusOptions::default()
        };
        let obs = Space::box_uniform(0.0, 1.0, vec![3]);
        let thrust = Space::box_uniform(-1.0, 1.0, vec![2]);
        let e = DarlPlusDetector::new(&o, &obs, &thrust, 0, None)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("needs a discrete action"), "{e}");
        assert!(DarlPlusDetector::new(&o, &obs, &Space::discrete(4), 0, None).is_ok());
    }

    #[test]
    fn the_model_follows_the_observation_space() {
        let auto = ObsModel::Auto;
        // MiniGrid's view: 7 x 7 x 3 bytes of symbols.
        let grid = Space::box_uniform(0.0, 255.0, vec![7, 7, 3]);
        let two = Space::discrete(2);
        assert_eq!(auto.resolve(&grid, &two), ObsModel::Table);
        assert_eq!(auto.resolve(&Space::discrete(16), &two), ObsModel::Table);
        // CartPole's state; a ViZDoom frame (64 x 80: an image, not a grid).
        let state = Space::box_uniform(-1.0, 1.0, vec![4]);
        assert_eq!(auto.resolve(&state, &two), ObsModel::Linear);
        // LunarLander's state: six bounded reals and two leg contacts in
        // [0, 1] (Gymnasium's bounds), four discrete actions: cells.
        let mut low = vec![-2.5, -2.5, -10.0, -10.0, -6.2831855, -10.0, -0.0, -0.0];
        let mut high = vec![2.5, 2.5, 10.0, 10.0, 6.2831855, 10.0, 1.0, 1.0];
        let lander = Space::Box {
            low: low.clone(),
            high: high.clone(),
            shape: vec![8],
        };
        assert_eq!(flag_components(&lander), vec![6, 7]);
        assert_eq!(auto.resolve(&lander, &Space::discrete(4)), ObsModel::Cells);
        let c = DarlPlusOptions::default().cells_config(&lander);
        assert_eq!((c.state_dim, c.flag_dims, c.confirm), (8, vec![6, 7], 2));
        // Continuous actions: no cells.
        let thrust = Space::box_uniform(-1.0, 1.0, vec![2]);
        assert_eq!(auto.resolve(&lander, &thrust), ObsModel::Linear);
        // Five components in [0, 1] are fractions, not flags.
        low.truncate(3);
        high.truncate(3);
        low.extend([0.0; 5]);
        high.extend([1.0; 5]);
        let fractions = Space::Box {
            low,
            high,
            shape: vec![8],
        };
        assert!(flag_components(&fractions).is_empty());
        assert!(!discrete_observations(&Space::box_uniform(
            0.0,
            255.0,
            vec![64, 80, 1]
        )));
        // A grid with real-valued bounds is not one of symbols.
        assert!(!discrete_observations(&Space::box_uniform(
            0.0,
            0.5,
            vec![7, 7, 3]
        )));
        assert_eq!(ObsModel::Linear.resolve(&grid, &two), ObsModel::Linear);
        let o = DarlPlusOptions::default();
        let t = o.table_config(&grid, &Space::discrete(3));
        assert_eq!(
            (t.state_dim, t.action_dim, t.confirm, t.refractory_episodes),
            (147, 1, 3, 50)
        );
        assert_eq!(t.remember_worlds, o.max_memories);
        // Too many values for the linear model: a clear error.
        let frame = Space::box_uniform(0.0, 255.0, vec![64, 80, 1]);
        let e = DarlPlusDetector::new(&o, &frame, &Space::discrete(3), 0, None)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("at most 256 values") && e.contains("5120"),
            "{e}"
        );
    }

    #[test]
    fn its_options_and_the_detectors_own_are_kept_apart() {
        let o = DarlPlusOptions::default();
        o.check("darl-plus").unwrap();
        let c = o.detector_config(&Space::box_uniform(-1.0, 1.0, vec![4]), &Space::discrete(2));
        assert_eq!(
            (c.confirm, c.null_margin, c.refractory_episodes),
            (3, 0.9, 50)
        );
        assert_eq!(
            (c.state_dim, c.action_dim, c.action_encoding),
            (4, 1, ActionEncoding::Sign)
        );
        let c = o.detector_config(&Space::box_uniform(-1.0, 1.0, vec![2]), &Space::discrete(3));
        assert_eq!(
            (c.action_dim, c.action_encoding),
            (3, ActionEncoding::OneHot)
        );
        let mut bad = DarlPlusOptions::default();
        bad.detector.confirm = 2;
        let e = bad.check("darl-plus").unwrap_err().to_string();
        assert!(e.contains("method.darl-plus.confirm"), "{e}");
        let mut bad = DarlPlusOptions::default();
        bad.table.confirm = 2;
        let e = bad.check("darl-plus").unwrap_err().to_string();
        assert!(e.contains("method.darl-plus.table.confirm"), "{e}");
        let mut bad = DarlPlusOptions::default();
        bad.table.min_rate = -0.5;
        let e = bad.check("darl-plus").unwrap_err().to_string();
        assert!(
            e.contains("method.darl-plus.table") && e.contains("min_rate"),
            "{e}"
        );
        let bad = DarlPlusOptions {
            confirm: 0,
            ..Default::default()
        };
        let e = bad.check("darl-plus").unwrap_err().to_string();
        assert!(
            e.contains("method.darl-plus.confirm") && e.contains("1..=100"),
            "{e}"
        );
    }
}
