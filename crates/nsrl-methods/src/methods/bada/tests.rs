//! `bgpg` and `bada` through the runner: short CartPole runs, repeatable
//! bit for bit, `bada-oracle` repelling at each true change, options
//! checked with the field named.

use crate::methods::testing::{bits, short_cartpole_run};
use crate::presets::base;
use crate::registry::Registry;
use crate::run::folder::RunResult;

fn short_run(method: &str, options: &str, tag: &str) -> RunResult {
    short_cartpole_run(method, options, &format!("bada-{tag}"))
}

#[test]
fn bgpg_and_bada_run_and_repeat_bit_for_bit() {
    for m in ["bgpg", "bada", "bada-plus", "perm-kl", "wmmd"] {
        let a = short_run(m, "", &format!("{m}-a"));
        assert_eq!(a.returns.len(), 60);
        let b = short_run(m, "", &format!("{m}-b"));
        assert_eq!(bits(&a), bits(&b), "{m}");
    }
}

#[test]
fn bada_oracle_repels_at_the_true_change() {
    let r = short_run("bada-oracle", "", "oracle");
    assert_eq!(
        r.record.counters.get("changes"),
        Some(&1),
        "{:?}",
        r.record.counters
    );
    assert!(
        r.record.counters["last_delta_micro"] > 0,
        "{:?}",
        r.record.counters
    );
    // A fixed δ is used as given.
    let f = short_run("bada-oracle", "delta = 0.25", "fixed");
    assert_eq!(f.record.counters["last_delta_micro"], 250_000);
}

#[test]
fn options_are_checked_with_the_field_named() {
    let reg = Registry::builtin();
    assert!(reg.parse("bgpg-oracle").is_err());
    for (method, opts, field) in [
        ("bada", "delta = -1.0", "method.bada.delta"),
        ("bada", "alpha = 1.5", "method.bada.alpha"),
        ("bada", "[bgpg]\nbeta = -2.0", "method.bada.bgpg.beta"),
        ("bgpg", "order = 3", "method.bgpg.order"),
        (
            "bada-plus",
            "[image]\npool_episodes = 0",
            "method.bada-plus.image.pool_episodes",
        ),
        (
            "bada-plus",
            "[image]\nmin_q = 0.5",
            "method.bada-plus.image.min_q",
        ),
        ("bada-plus", "delta = 1000.0", "method.bada-plus.delta"),
        ("perm-kl", "min_episodes = 1", "method.perm-kl.min_episodes"),
        ("wmmd", "alpha = 0.0", "method.wmmd.alpha"),
        (
            "bgpg",
            "[embedding]\nfeatures = []",
            "method.bgpg.embedding.features",
        ),
    ] {
        let mut cfg = base("bada-opts", "cartpole-ns", &[method]);
        let t: toml::Table = toml::from_str(opts).unwrap();
        cfg.method.insert(method.into(), t);
        let e = reg.check(&cfg).unwrap_err().to_string();
        assert!(e.contains(field), "{opts}: {e}");
    }
    let mut cfg = base("bada-opts", "cartpole-ns", &["bgpg"]);
    let t: toml::Table = toml::from_str("[embedding]\nfeatures = [\"colour\"]").unwrap();
    cfg.method.insert("bgpg".into(), t);
    let e = reg.check(&cfg).unwrap_err().to_string();
    assert!(e.contains("final_state"), "{e}");
}
