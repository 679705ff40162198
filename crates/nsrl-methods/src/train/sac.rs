//! SAC's side of [`Trainer`]: one logged "update" of a SAC run.

use super::{push_recent, Agent, Trainer, SAC_UPDATE_STEPS};
use crate::error::Result;
use crate::run::folder::EpisodeRow;

impl Trainer {
    /// One SAC "update": [`SAC_UPDATE_STEPS`] vector-env steps (fewer when
    /// the budget ends first), their episodes and one `updates.csv` row.
    pub(super) fn sac_step(&mut self) -> Result<()> {
        let (Agent::Sac(sac), Some(envs)) = (&mut self.agent, self.envs.as_mut()) else {
            unreachable!("a SAC run has a vector env")
        };
        let update = self.updates + 1;
        for _ in 0..SAC_UPDATE_STEPS {
            let budget_spent = if self.spec.steps > 0 {
                sac.env_steps() >= self.spec.steps
            } else {
                sac.episodes() >= self.spec.episodes
            };
            if budget_spent {
                break;
            }
            let st = sac.step(envs.as_mut())?;
            self.actions.extend(st.actions.iter().flatten());
            if st.train.is_some() {
                self.last_sac = st.train;
            }
            let first = sac.episodes() - st.episodes.len() as u64;
            for (k, ep) in st.episodes.iter().enumerate() {
                let row = EpisodeRow {
                    episode: first + k as u64,
                    env_step: sac.env_steps(),
                    update,
                    stage: ep.stage,
                    ret: ep.ret,
                    length: ep.length,
                };
                self.logs.episode(&row)?;
                push_recent(&mut self.recent, ep.ret);
            }
        }
        let l = self.last_sac;
        let metrics = [
            l.map_or(f64::NAN, |l| l.critic_loss),
            l.map_or(f64::NAN, |l| l.actor_loss),
            l.and_then(|l| l.ent_coef_loss).unwrap_or(f64::NAN),
            l.map_or(f64::NAN, |l| l.entropy),
            l.map_or(f64::NAN, |l| l.ent_coef),
        ];
        let (steps, episodes) = (sac.env_steps(), sac.episodes());
        self.end_update(update, steps, episodes, &metrics)
    }
}
