//! A study, not a test (`#[ignore]`, compiled for tests only): darl-plus's detector variants on the
//! streams of plain PPO runs (the detector does not steer PPO, so one run
//! feeds every variant). Run with
//! `STUDY_STREAMS=ns,noise01 STUDY_SEEDS=0,1 cargo test -p nsrl-methods --lib study -- --ignored --nocapture`.
//! Prints, per stream and variant, the alarms and the F1 (tolerance 25).

use super::{DarlPlusDetector, DarlPlusOptions};
use crate::config::ExperimentConfig;
use crate::episodes::EpisodeSplitter;
use crate::gradient::{ChangeDetector, Evidence};
use crate::presets;
use crate::run::make_envs;
use nsrl_agents::hook::NoHook;
use nsrl_agents::ppo::Ppo;
use nsrl_detect::detectors::dynamics_residual::Features;
use nsrl_envs::schedule::{Schedule, Stage};
use nsrl_envs::vector::VectorEnv;
use nsrl_envs::Env;
use nsrl_eval::matching::score;

fn stream(name: &str) -> ExperimentConfig {
    let three = |p: &str, v: [f64; 3]| {
        Schedule::episodes(
            v.iter().map(|x| Stage::new(&[(p, *x)])).collect(),
            vec![500, 1000],
            Some(1500),
        )
    };
    let mut c = presets::base(name, "cartpole-ns", &["ppo"]);
    match name {
        "ns" => {}
        "noise01" => c.velocity_noise = 0.01,
        "noise05" => c.velocity_noise = 0.05,
        "stat" => c.env = "cartpole".into(),
        "stat05" => {
            c.env = "cartpole".into();
            c.velocity_noise = 0.05
        }
        "ns5" => c.env = "cartpole-ns-5".into(),
        "ns10" => c.env = "cartpole-ns-10".into(),
        "length" => {
            c.env = "cartpole".into();
            c.env_overrides.schedule = Some(three("length", [0.5, 0.7, 0.4]));
        }
        "gravity" => {
            c.env = "cartpole".into();
            c.env_overrides.schedule = Some(three("gravity", [9.8, 12.25, 7.35]));
        }
        _ => panic!("unknown stream {name}"),
    }
    c
}

fn variants() -> Vec<(&'static str, DarlPlusOptions)> {
    let v = |confirm: usize, null_margin: f64, features: Features| {
        let mut o = DarlPlusOptions {
            confirm,
            null_margin,
            ..DarlPlusOptions::default()
        };
        o.detector.features = features;
        o
    };
    vec![
        ("linear-c1", v(1, 0.0, Features::Linear)),
        ("quadratic-c3", v(3, 0.0, Features::Quadratic)),
        ("linear-c3", v(3, 0.0, Features::Linear)),
        ("linear-c3-m1", v(3, 1.0, Features::Linear)),
    ]
}

#[test]
#[ignore]
fn darl_plus_variants() {
    nsrl_agents::single_threaded();
    let streams: Vec<String> = std::env::var("STUDY_STREAMS")
        .unwrap_or("ns".into())
        .split(',')
        .map(String::from)
        .collect();
    let seeds: Vec<u64> = std::env::var("STUDY_SEEDS")
        .unwrap_or("0".into())
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    let jobs: Vec<(String, u64)> = streams
        .iter()
        .flat_map(|s| seeds.iter().map(move |&x| (s.clone(), x)))
        .collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|sc| {
        for _ in 0..2 {
            sc.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                if i >= jobs.len() {
                    return;
                }
                let (name, seed) = &jobs[i];
                let cfg = stream(name);
                let mut envs = make_envs(&cfg, 1, *seed).unwrap();
                let cps = envs.envs()[0].change_points();
                let mut ppo = Ppo::new(cfg.ppo.resolve().unwrap(), envs.single_observation_space(), envs.single_action_space(), *seed).unwrap();
                let vs = variants();
                let mut dets: Vec<DarlPlusDetector> = vs
                    .iter()
                    .map(|(_, o)| DarlPlusDetector::new(o, envs.single_observation_space(), envs.single_action_space(), *seed, None).unwrap())
                    .collect();
                dets[2].set_trace(true);
                let mut alarms = vec![Vec::new(); vs.len()];
                let mut sp = EpisodeSplitter::default();
                let mut rets = Vec::new();
                while sp.episodes() < cfg.episodes {
                    let r = ppo.collect(&mut envs).unwrap();
                    let st = ppo.update(&r, &mut NoHook).unwrap();
                    let eps = sp.split(&r);
                    rets.extend(eps.iter().map(|e| e.ret));
                    let ev = Evidence { update: ppo.updates(), episodes_done: sp.episodes(), env_step: ppo.env_steps(), d_c: st.policy_change(), new_episodes: &eps, params: ppo.params() };
                    for (k, d) in dets.iter_mut().enumerate() {
                        if d.observe(&ev).unwrap().is_some() {
                            alarms[k].push(sp.episodes());
                        }
                    }
                }
                let mean = |a: usize, b: usize| rets[a.min(rets.len())..b.min(rets.len())].iter().sum::<f64>() / (b - a) as f64;
                let mut out = format!("{name} seed {seed} cps {cps:?} mean return 0-500 {:.0} 500-1000 {:.0} 1000-1500 {:.0}\n", mean(0, 500), mean(500, 1000), mean(1000, 1500));
                for (k, (vn, _)) in vs.iter().enumerate() {
                    let a: Vec<i64> = alarms[k].iter().map(|&x| x as i64).collect();
                    let c: Vec<i64> = cps.iter().map(|&x| x as i64).collect();
                    let s = score(&a, &c, 0, 25);
                    out.push_str(&format!("  {vn:<20} F1 {:.2} fp {} delay {:.1} alarms {:?}\n", s.f1, s.false_alarms, s.mean_delay, alarms[k]));
                }
                // Where the false alarms' log q sit against the null.
                if let Some(tr) = dets[2].trace() {
                    let near: Vec<String> = tr
                        .iter()
                        .filter(|t| t.anomalous)
                        .map(|t| format!("{}:{:.2}/{:.2}", t.index, t.log_q, t.null_max))
                        .collect();
                    out.push_str(&format!("  anomalous episodes (log q / null max): {}\n", near.join(" ")));
                    let mut gaps: Vec<f64> = tr.iter().filter(|t| !t.anomalous).map(|t| t.log_q - t.null_max).collect();
                    gaps.sort_by(|a, b| a.partial_cmp(b).unwrap());
                    if let Some(g) = gaps.last() {
                        out.push_str(&format!("  ordinary episodes: max log q - null {:.2}, 99th pct {:.2}\n", g, gaps[(gaps.len() * 99) / 100]));
                    }
                }
                print!("{out}");
            });
        }
    });
}
