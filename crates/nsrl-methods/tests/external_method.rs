//! A method defined outside nsrl-methods, registered in one line, runs
//! through the runner with its logs, resume and scoring — and it is not a
//! policy gradient: linear Q-learning (off-policy, one TD step per env
//! step from a replay buffer, ε-greedy) that re-explores when a
//! Page-Hinkley test on its episode returns fires. It implements
//! [`Method`] directly, as SAC and PlaNet + CEM will.

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;

use nsrl_detect::detectors::page_hinkley::{PageHinkley, PageHinkleyConfig};
use nsrl_envs::vector::VectorEnv;
use nsrl_envs::{Action, Space};
use nsrl_methods::config::{parse_options, ExperimentConfig};
use nsrl_methods::method::{Declared, Method, MethodDef, RunContext, StepReport};
use nsrl_methods::registry::Registry;
use nsrl_methods::run::NoProgress;
use nsrl_methods::{experiment, ExperimentError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The method's options (`[method.linear-q]`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct LinearQOptions {
    learning_rate: f64,
    gamma: f64,
    epsilon_decay: f64,
    ph_threshold: f64,
}

impl Default for LinearQOptions {
    fn default() -> Self {
        Self {
            learning_rate: 0.01,
            gamma: 0.95,
            epsilon_decay: 0.995,
            ph_threshold: 300.0,
        }
    }
}

struct LinearQ;

impl LinearQ {
    fn options(t: &toml::Table) -> Result<LinearQOptions, ExperimentError> {
        let o: LinearQOptions = parse_options("linear-q", t)?;
        if !(o.learning_rate > 0.0 && o.learning_rate <= 1.0) {
            return Err(ExperimentError::field(
                "method.linear-q.learning_rate",
                o.learning_rate,
                "(0, 1]",
            ));
        }
        Ok(o)
    }
}

impl MethodDef for LinearQ {
    fn name(&self) -> &'static str {
        "linear-q"
    }
    fn summary(&self) -> &'static str {
        "linear Q-learning that re-explores on a Page-Hinkley alarm (a test method)"
    }
    fn check(&self, _: &ExperimentConfig, t: &toml::Table) -> Result<(), ExperimentError> {
        Self::options(t).map(|_| ())
    }
    fn resolved(
        &self,
        _: &ExperimentConfig,
        t: &toml::Table,
    ) -> Result<toml::Value, ExperimentError> {
        toml::Value::try_from(Self::options(t)?)
            .map_err(|e| ExperimentError::Invalid(e.to_string()))
    }
    fn num_envs(&self, _: &ExperimentConfig, _: &toml::Table) -> Result<usize, ExperimentError> {
        Ok(1)
    }
    fn build(&self, ctx: &RunContext<'_>) -> Result<Box<dyn Method>, ExperimentError> {
        let o = Self::options(ctx.options)?;
        let (Space::Box { shape, .. }, Space::Discrete { n, .. }) = (ctx.obs_space, ctx.act_space)
        else {
            return Err(ExperimentError::Invalid(
                "linear-q needs a box observation and discrete actions".into(),
            ));
        };
        let ph = PageHinkleyConfig {
            delta: 10.0,
            threshold: o.ph_threshold,
            ..PageHinkleyConfig::default()
        }
        .build(ctx.seed)
        .map_err(|e| ExperimentError::Invalid(e.to_string()))?;
        let d = shape.iter().product::<usize>() + 1;
        Ok(Box::new(LinearQRun {
            o,
            w: vec![vec![0.0; d]; *n as usize],
            rng: ChaCha8Rng::seed_from_u64(ctx.seed),
            obs: None,
            replay: VecDeque::new(),
            epsilon: 1.0,
            ret: 0.0,
            ph,
            updates: 0,
            alarms: 0,
            td: 0.0,
        }))
    }
}

/// A stored transition: state features, action, reward, next features,
/// terminated.
type Stored = (Vec<f64>, usize, f64, Vec<f64>, bool);

struct LinearQRun {
    o: LinearQOptions,
    w: Vec<Vec<f64>>,
    rng: ChaCha8Rng,
    obs: Option<Vec<f64>>,
    replay: VecDeque<Stored>,
    epsilon: f64,
    ret: f64,
    ph: PageHinkley,
    updates: u64,
    alarms: u64,
    td: f64,
}

fn features(obs: &[f32]) -> Vec<f64> {
    let mut f: Vec<f64> = obs.iter().map(|&x| x as f64).collect();
    f.push(1.0);
    f
}

impl LinearQRun {
    fn q(&self, s: &[f64], a: usize) -> f64 {
        self.w[a].iter().zip(s).map(|(w, x)| w * x).sum()
    }
    fn greedy(&self, s: &[f64]) -> usize {
        (0..self.w.len())
            .max_by(|&a, &b| self.q(s, a).total_cmp(&self.q(s, b)))
            .unwrap_or(0)
    }
}

impl Method for LinearQRun {
    fn step(&mut self, envs: &mut dyn VectorEnv) -> Result<StepReport, ExperimentError> {
        let env = |e: nsrl_envs::EnvError| ExperimentError::Invalid(e.to_string());
        let s = match self.obs.take() {
            Some(s) => s,
            None => features(&envs.reset(Some(self.rng.random()))?.remove(0)),
        };
        let a = if self.rng.random::<f64>() < self.epsilon {
            self.rng.random_range(0..self.w.len())
        } else {
            self.greedy(&s)
        };
        let st = envs.step(&[Action::Discrete(a as i64)]).map_err(env)?;
        let done = st.terminated[0] || st.truncated[0];
        let next = features(st.final_obs[0].as_ref().unwrap_or(&st.obs[0]));
        self.replay
            .push_back((s, a, st.reward[0], next, st.terminated[0]));
        if self.replay.len() > 1000 {
            self.replay.pop_front();
        }
        // One TD(0) step on a transition drawn from the replay buffer.
        let (s0, a0, r, s1, term) =
            self.replay[self.rng.random_range(0..self.replay.len())].clone();
        let target = r + if term {
            0.0
        } else {
            self.o.gamma * self.q(&s1, self.greedy(&s1))
        };
        let err = target - self.q(&s0, a0);
        for (w, x) in self.w[a0].iter_mut().zip(&s0) {
            *w += self.o.learning_rate * err * x;
        }
        self.td = err.abs();
        self.updates += 1;
        self.ret += st.reward[0];
        let mut detection = None;
        if done {
            let d = self.ph.update(self.ret);
            if d.changed {
                self.epsilon = 1.0;
                self.alarms += 1;
                detection = Some(Declared {
                    p_value: None,
                    score: d.score,
                    extent: d.extent,
                });
            }
            self.ret = 0.0;
            self.epsilon = (self.epsilon * self.o.epsilon_decay).max(0.05);
        }
        self.obs = Some(features(&st.obs[0]));
        Ok(StepReport {
            updates: self.updates,
            metrics: done.then(|| vec![self.td, self.epsilon]),
            detection,
        })
    }
    fn metric_names(&self) -> Vec<String> {
        vec!["losses/td_error".into(), "charts/epsilon".into()]
    }
    fn counters(&self) -> BTreeMap<String, u64> {
        BTreeMap::from([("alarms".to_string(), self.alarms)])
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nsrl-external-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn experiment() -> ExperimentConfig {
    // Pole length 0.5 → 2.5 at episode 150 of 300.
    let text = r#"
name = "external"
env = "cartpole"
episodes = 300
seeds = 2
methods = ["linear-q", "ppo"]
[env_overrides.schedule]
unit = "episodes"
stages = [{ length = 0.5 }, { length = 2.5 }]
change_points = [150]
[method.linear-q]
learning_rate = 0.005
"#;
    ExperimentConfig::from_toml(text).unwrap()
}

#[test]
fn a_method_from_outside_runs_resumes_and_is_scored() {
    let reg = Registry::builtin().with(LinearQ);
    let cfg = experiment();
    let out = tmp("run");
    let s = experiment::run_experiment(&reg, &cfg, &out, 2, &NoProgress).unwrap();
    let m = &s.methods[0];
    assert_eq!(m.method, "linear-q");
    assert_eq!(m.returns.len(), 2);
    assert!(m.returns.iter().all(|r| r.len() == 300));
    // Scoring is nsrl-eval's on the logged detections.
    for (seed, det) in m.detections.iter().enumerate() {
        let d: Vec<i64> = det.iter().map(|&x| x as i64).collect();
        let want = nsrl_eval::matching::score(&d, &[150], 0, 25).f1;
        let got = m.f1.per_seed[seed];
        assert!(
            got == want || (got.is_nan() && want.is_nan()),
            "{got} {want}"
        );
    }
    let run = out.join("cartpole__linear-q__0");
    let header = std::fs::read_to_string(run.join("updates.csv")).unwrap();
    assert!(header.starts_with("update,env_step,episodes,losses/td_error,charts/epsilon\n"));
    let files = ["episodes.csv", "updates.csv", "detections.csv"];
    let before: Vec<String> = files
        .iter()
        .map(|f| std::fs::read_to_string(run.join(f)).unwrap())
        .collect();

    // Kill it: no run.json, a log cut mid-row. Resume regenerates the rest.
    std::fs::remove_file(run.join("run.json")).unwrap();
    let eps = &before[0];
    std::fs::write(run.join("episodes.csv"), &eps[..eps.len() / 2]).unwrap();
    let again = experiment::run_experiment(&reg, &cfg, &out, 2, &NoProgress).unwrap();
    for (f, b) in files.iter().zip(&before) {
        assert_eq!(&std::fs::read_to_string(run.join(f)).unwrap(), b, "{f}");
    }
    assert_eq!(again.methods[0].returns, m.returns);

    // Its options are checked by itself, and unknown fields named.
    let mut bad = cfg.clone();
    bad.set_option("linear-q", "learning_rate", 5.0);
    let e = reg.check(&bad).unwrap_err().to_string();
    assert!(
        e.contains("method.linear-q.learning_rate") && e.contains("(0, 1]"),
        "{e}"
    );
    bad.set_option("linear-q", "lr", 5.0);
    let e = reg.check(&bad).unwrap_err().to_string();
    assert!(e.contains("[method.linear-q]") && e.contains("lr"), "{e}");
    // Without the registry line it is unknown.
    let e = Registry::builtin().check(&cfg).unwrap_err().to_string();
    assert!(e.contains("linear-q"), "{e}");
    std::fs::remove_dir_all(&out).ok();
}
