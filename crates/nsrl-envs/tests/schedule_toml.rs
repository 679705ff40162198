//! Schedules and overrides as an experiment TOML file writes them.

use nsrl_envs::{registry, Env, EnvOverrides, Schedule, Unit};

#[test]
fn a_schedule_and_overrides_read_from_toml() {
    // The example in the `schedule` module docs.
    let s: Schedule = toml::from_str(
        r#"
        unit = "episodes"
        change_points = [500, 1000]
        total = 1500
        stages = [
          { gravity = 9.8, masspole = 0.1, force_mag = 10.0 },
          { gravity = 20.0, masspole = 10.0, force_mag = 10.0 },
          { gravity = 9.8, masspole = 0.1, force_mag = 30.0 },
        ]
        "#,
    )
    .unwrap();
    s.check().unwrap();
    // It is exactly the cartpole-ns preset.
    assert_eq!(Some(s), registry::preset_schedule("cartpole-ns"));

    let ov: EnvOverrides = toml::from_str(
        r#"
        max_episode_steps = 200
        params = { velocity_noise_std = 0.01 }
        [schedule]
        unit = "steps"
        change_points = [1000]
        stages = [{ length = 0.5 }, { length = 1.0 }]
        "#,
    )
    .unwrap();
    assert_eq!(ov.schedule.as_ref().unwrap().unit, Unit::Steps);
    let env = registry::make_with("cartpole", 0, &ov).unwrap();
    assert_eq!(env.max_episode_steps(), Some(200));
    assert_eq!(env.change_points(), vec![1000]);
    let noise = env
        .hidden_params()
        .into_iter()
        .find(|p| p.name == "velocity_noise_std");
    assert_eq!(noise.unwrap().value, 0.01);
}

#[test]
fn unknown_fields_and_bad_values_are_named() {
    let e = toml::from_str::<EnvOverrides>("max_steps = 3")
        .unwrap_err()
        .to_string();
    assert!(e.contains("max_steps"), "{e}");
    let e = toml::from_str::<Schedule>("stages = [{}]\nchange_pts = []")
        .unwrap_err()
        .to_string();
    assert!(e.contains("change_pts"), "{e}");
    let e = toml::from_str::<Schedule>("stages = [{}]\nunit = \"hours\"")
        .unwrap_err()
        .to_string();
    assert!(e.contains("episodes") && e.contains("steps"), "{e}");
    let ov: EnvOverrides =
        toml::from_str("[schedule]\nchange_points = [5, 3]\nstages = [{}, {}, {}]").unwrap();
    let e = registry::make_with("cartpole", 0, &ov)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("strictly increasing"), "{e}");
    let ov: EnvOverrides = toml::from_str("params = { masspole = 0.0 }").unwrap();
    let e = registry::make_with("cartpole", 0, &ov)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("masspole") && e.contains("[0.001, 100]"), "{e}");
}
