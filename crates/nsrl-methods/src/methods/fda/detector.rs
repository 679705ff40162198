//! FDA's surprise detector (thesis Alg. 5, Eq. 5.4–5.11; SPEC.md §3), and
//! FRCL's and FROMP's on the same pipeline (only the surprise differs).
//!
//! After each update: `batch` states drawn (seeded) from the update's
//! finished episodes; the policy after the update as a GP by DNN2GP
//! (diagonal Laplace posterior from those states, prior precision
//! `prior_precision`) and GP₀ on the same states; surprise per state and
//! class between GP₀'s and GP_t's marginals; Welch's t-test between this
//! update's surprises and the previous update's; alarm at p < α with
//! extent δ = |1/(S̄_t − S̄_{t−1})| ([`nsrl_detect::detectors::surprise_welch`]).
//!
//! Choices where the thesis is silent or loose:
//! * GP₀ is the policy after the first update, with the posterior
//!   precision of that update's states (SPEC.md: "at initialisation or
//!   after a warm-up"; the thesis's "pre-trained on random environments"
//!   has no counterpart here). It stays fixed for the whole run.
//! * The detection runs after the update (the thesis's Alg. 4 before it):
//!   the driver shows a detector each update's episodes after the update.
//! * With two actions both classes' surprises are equal (Λ's rows are
//!   negatives of each other): one class is used, so the test does not see
//!   every value twice; with D > 2 the B × D values are pooled (Eq. 5.10).
//! * The variance is the kernel's (`noise = false`); `noise = true` adds
//!   Eq. 5.6's Λ^(d,d) term.

use nsrl_agents::dnn2gp::{Dnn2Gp, Surprise};
use nsrl_agents::policy::ActorCritic;
use nsrl_detect::detectors::surprise_welch::{SurpriseWelch, SurpriseWelchConfig};
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::{ExperimentError, Result};
use crate::gradient::{det_err, learner_err, ChangeDetector, Evidence};
use crate::method::Declared;

/// The surprise test's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SurpriseSettings {
    /// How surprise is measured.
    pub kind: Surprise,
    /// Significance level α.
    pub alpha: f64,
    /// States per update B.
    pub batch: usize,
    /// Prior precision δ₀ of the Laplace posterior.
    pub prior_precision: f64,
    /// Add the predictive noise Λ^(d,d) to the variances.
    pub noise: bool,
    /// Updates after an alarm with no new alarm (0: the thesis's none).
    pub refractory_updates: u64,
}

/// The prior GP₀: parameters and posterior precision.
struct Prior {
    theta: Vec<f32>,
    precision: Vec<f64>,
}

/// The detector (module docs).
pub struct SurpriseDetector {
    gp: Dnn2Gp,
    layout_len: usize,
    s: SurpriseSettings,
    welch: SurpriseWelch,
    prior: Option<Prior>,
    rng: ChaCha8Rng,
    quiet: u64,
}

impl SurpriseDetector {
    /// For the policy network `net` (the learner's architecture).
    pub fn new(net: &ActorCritic, s: &SurpriseSettings, seed: u64) -> Result<Self> {
        let gp = Dnn2Gp::new(net).map_err(learner_err)?;
        let welch = SurpriseWelchConfig { alpha: s.alpha }
            .build(seed)
            .map_err(det_err)?;
        Ok(Self {
            gp,
            layout_len: net.layout().len(),
            s: s.clone(),
            welch,
            prior: None,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0xfda_5eed),
            quiet: 0,
        })
    }

    /// The surprise samples of `obs` (`b` states) under `theta`.
    fn surprise(&self, prior: &Prior, theta: &[f32], obs: &[f32], b: usize) -> Result<Vec<f64>> {
        let jt = self.gp.jacobians(theta, obs, b).map_err(learner_err)?;
        let mt = jt.marginals(&jt.posterior_precision(self.s.prior_precision));
        let j0 = self
            .gp
            .jacobians(&prior.theta, obs, b)
            .map_err(learner_err)?;
        let m0 = j0.marginals(&prior.precision);
        let d = self.gp.classes();
        let used = if d == 2 { 1 } else { d };
        let var = |m: &nsrl_agents::dnn2gp::Marginals, q: usize| {
            m.var[q] + if self.s.noise { m.noise[q] } else { 0.0 }
        };
        let mut out = Vec::with_capacity(b * used);
        for i in 0..b {
            for k in 0..used {
                let q = i * d + k;
                out.push(
                    self.s
                        .kind
                        .between(m0.mean[q], var(&m0, q), mt.mean[q], var(&mt, q)),
                );
            }
        }
        Ok(out)
    }
}

impl ChangeDetector for SurpriseDetector {
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>> {
        if ev.params.len() != self.layout_len {
            return Err(ExperimentError::Invalid(format!(
                "the surprise detector reads a policy of {} parameters; the learner has {}",
                self.layout_len,
                ev.params.len()
            )));
        }
        let states: Vec<&Vec<f64>> = ev.new_episodes.iter().flat_map(|e| &e.states).collect();
        if states.len() < 2 {
            return Ok(None);
        }
        let b = self.s.batch.min(states.len());
        let mut idx = sample(&mut self.rng, states.len(), b).into_vec();
        idx.sort_unstable();
        let obs: Vec<f32> = idx
            .iter()
            .flat_map(|&i| states[i].iter().map(|&v| v as f32))
            .collect();
        let Some(prior) = &self.prior else {
            let j = self.gp.jacobians(ev.params, &obs, b).map_err(learner_err)?;
            self.prior = Some(Prior {
                theta: ev.params.to_vec(),
                precision: j.posterior_precision(self.s.prior_precision),
            });
            return Ok(None);
        };
        let s = self.surprise(prior, ev.params, &obs, b)?;
        let dec = self.welch.update(&s).map_err(det_err)?;
        if self.quiet > 0 {
            self.quiet -= 1;
            return Ok(None);
        }
        if !dec.changed {
            return Ok(None);
        }
        self.quiet = self.s.refractory_updates;
        Ok(Some(Declared {
            p_value: dec.p_value,
            score: dec.score,
            extent: dec.extent,
        }))
    }
}
