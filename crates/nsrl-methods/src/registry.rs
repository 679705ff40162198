//! The registry: every method the runner can run, one line each.
//!
//! [`Registry::builtin`] lists nsrl's methods; a user's own method is added
//! with one more line, `Registry::builtin().with(MyMethod)`, and then runs
//! through the runner like any other (`tests/external_method.rs`). Method
//! names are parsed here, with the `-oracle` suffix
//! ([`crate::method::OracleMode`]).

use crate::config::ExperimentConfig;
use crate::error::{ExperimentError, Result};
use crate::gradient::Gradient;
use crate::method::{MethodDef, OracleMode};
use crate::methods::darl::Mode;
use crate::methods::{
    bada, bada_plus, bgpg, cagrad, crl_unsup, darl, darl_plus, fda, fda_plus, gem, llcd, odcp, pc,
    pcgrad, planet, ppo, restart, trpo, two_sample,
};
use crate::presets::{self, Preset};

/// A list of methods.
#[derive(Default)]
pub struct Registry {
    defs: Vec<Box<dyn MethodDef>>,
}

/// A method name as parsed: which method, and in which mode.
#[derive(Clone, Copy)]
pub struct MethodSpec<'r> {
    /// The method.
    pub def: &'r dyn MethodDef,
    /// Oracle mode (true change points, detector bypassed).
    pub oracle: bool,
}

impl MethodSpec<'_> {
    /// The name as written (`darl`, `darl-oracle`, `gem`).
    pub fn label(&self) -> String {
        if self.oracle && self.def.oracle_mode() != OracleMode::Always {
            format!("{}-oracle", self.def.name())
        } else {
            self.def.name().to_string()
        }
    }
}

impl std::fmt::Debug for MethodSpec<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.label())
    }
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// nsrl's methods.
    pub fn builtin() -> Self {
        Registry::new()
            .with(Gradient(ppo::Ppo))
            .with(Gradient(darl::Darl(Mode::Joint)))
            .with(Gradient(darl::Darl(Mode::PolicyOnly)))
            .with(Gradient(darl::Darl(Mode::EpisodicOnly)))
            .with(Gradient(darl_plus::DarlPlus))
            .with(Gradient(gem::Gem))
            .with(Gradient(pcgrad::Pcgrad))
            .with(Gradient(cagrad::Cagrad))
            .with(Gradient(crl_unsup::CrlUnsup))
            .with(Gradient(odcp::Odcp))
            .with(Gradient(restart::Restart))
            .with(Gradient(pc::Pc))
            .with(Gradient(trpo::Trpo))
            .with(Gradient(bgpg::Bgpg))
            .with(Gradient(bada::Bada))
            .with(Gradient(bada_plus::BadaPlus))
            .with(Gradient(two_sample::TwoSample(bada::WindowTest::Kl)))
            .with(Gradient(two_sample::TwoSample(bada::WindowTest::Wmmd)))
            .with(Gradient(fda::Fda(fda::Variant::Fda)))
            .with(Gradient(fda::Fda(fda::Variant::FdaR)))
            .with(Gradient(fda::Fda(fda::Variant::Wda)))
            .with(Gradient(fda::Fda(fda::Variant::Frcl)))
            .with(Gradient(fda::Fda(fda::Variant::Fromp)))
            .with(Gradient(fda_plus::FdaPlus))
            .with(planet::PlanetMethod)
            .with(llcd::Llcd)
    }

    /// This registry with one more method (replacing one of the same name).
    pub fn with(mut self, def: impl MethodDef + 'static) -> Self {
        self.defs.retain(|d| d.name() != def.name());
        self.defs.push(Box::new(def));
        self
    }

    /// The methods, in registration order.
    pub fn defs(&self) -> impl Iterator<Item = &dyn MethodDef> {
        self.defs.iter().map(|d| d.as_ref())
    }

    /// `ppo, darl, ...` and the oracle rule, for error messages.
    pub fn known_list(&self) -> String {
        let names: Vec<&str> = self.defs().map(|d| d.name()).collect();
        format!(
            "{} (any with a detector also with the suffix -oracle: true change points, detector bypassed; restart only as restart-oracle)",
            names.join(", ")
        )
    }

    /// Parses a method name.
    pub fn parse(&self, name: &str) -> Result<MethodSpec<'_>> {
        let unknown = || ExperimentError::UnknownMethod {
            name: name.to_string(),
            known: self.known_list(),
        };
        let find = |n: &str| self.defs().find(|d| d.name() == n);
        let (def, suffixed) = match (find(name), name.strip_suffix("-oracle")) {
            (Some(d), _) => (d, false),
            (None, Some(base)) => (find(base).ok_or_else(unknown)?, true),
            (None, None) => return Err(unknown()),
        };
        let oracle = match (def.oracle_mode(), suffixed) {
            (OracleMode::Never, true) => {
                return Err(ExperimentError::Invalid(format!(
                    "method '{name}': {} has no detector, so it has no oracle mode",
                    def.name()
                )))
            }
            (OracleMode::Always, true) => {
                return Err(ExperimentError::Invalid(format!(
                    "method '{name}': {} always runs with the true change points; write '{}'",
                    def.name(),
                    def.name()
                )))
            }
            (OracleMode::Only, false) => {
                return Err(ExperimentError::Invalid(format!(
                    "method '{name}' runs only with the true change points; write '{name}-oracle'"
                )))
            }
            (OracleMode::Always, false) => true,
            (_, s) => s,
        };
        Ok(MethodSpec { def, oracle })
    }

    /// The experiment's methods, parsed, in order.
    pub fn specs(&self, cfg: &ExperimentConfig) -> Result<Vec<MethodSpec<'_>>> {
        cfg.methods.iter().map(|m| self.parse(m)).collect()
    }

    /// Checks an experiment: its own fields, its method names and every
    /// `[method.<key>]` table (by the method that reads it).
    pub fn check(&self, cfg: &ExperimentConfig) -> Result<()> {
        cfg.check()?;
        let specs = self.specs(cfg)?;
        for key in cfg.method.keys() {
            if !self.defs().any(|d| d.options_key() == key) {
                let keys: Vec<&str> = self.defs().map(|d| d.options_key()).collect();
                return Err(ExperimentError::Invalid(format!(
                    "unknown options table [method.{key}]; methods read: {}",
                    dedup(keys).join(", ")
                )));
            }
        }
        let mut checked = Vec::new();
        for d in specs.iter().map(|s| s.def).chain(
            self.defs()
                .filter(|d| cfg.method.contains_key(d.options_key())),
        ) {
            if !checked.contains(&d.name()) {
                d.check(cfg, &cfg.options(d.options_key()))?;
                checked.push(d.name());
            }
        }
        Ok(())
    }

    /// The report's notes of the experiment's methods (each options table once).
    pub fn notes(&self, cfg: &ExperimentConfig) -> Vec<String> {
        let mut keys = Vec::new();
        let mut out = Vec::new();
        for s in self.specs(cfg).unwrap_or_default() {
            if !keys.contains(&s.def.options_key()) {
                keys.push(s.def.options_key());
                out.extend(s.def.notes(cfg));
            }
        }
        out
    }

    /// Every preset: the shared ones, then those of single methods.
    pub fn presets(&self) -> Vec<Preset> {
        let mut v = presets::shared();
        v.extend(crate::suite::presets());
        v.extend(self.defs().flat_map(|d| d.presets()));
        v
    }

    /// Looks a preset up by name; unknown names list the known ones.
    pub fn preset(&self, name: &str) -> Result<Preset> {
        let all = self.presets();
        let known = all.iter().map(|p| p.name).collect::<Vec<_>>().join(", ");
        all.into_iter()
            .find(|p| p.name == name)
            .ok_or_else(|| ExperimentError::UnknownPreset {
                name: name.to_string(),
                known,
            })
    }
}

fn dedup(mut v: Vec<&str>) -> Vec<&str> {
    let mut seen = Vec::new();
    v.retain(|k| {
        let new = !seen.contains(k);
        seen.push(*k);
        new
    });
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_oracle_bypasses_the_detector() {
        let r = Registry::builtin();
        let d = r.parse("darl").unwrap();
        assert_eq!(
            (d.def.name(), d.oracle, d.label()),
            ("darl", false, "darl".into())
        );
        let o = r.parse("darl-oracle").unwrap();
        assert_eq!((o.def.name(), o.oracle), ("darl", true));
        assert_eq!(o.label(), "darl-oracle");
        let g = r.parse("gem").unwrap();
        assert_eq!((g.label(), g.oracle), ("gem".into(), true));
        assert_eq!(r.parse("restart-oracle").unwrap().def.name(), "restart");
        let e = r.parse("darll").unwrap_err().to_string();
        assert!(e.contains("darll") && e.contains("darl-plus"), "{e}");
        for bad in ["restart", "ppo-oracle", "gem-oracle"] {
            let e = r.parse(bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn method_tables_are_checked_by_their_method() {
        let r = Registry::builtin();
        let mut c = ExperimentConfig::new("x", "cartpole-ns", 100, 1, &["darl"]);
        r.check(&c).unwrap();
        c.set_option("darl", "mmd_alpha", 2.0);
        let e = r.check(&c).unwrap_err().to_string();
        assert!(
            e.contains("method.darl.mmd_alpha") && e.contains("(0, 1)"),
            "{e}"
        );
        let mut c = ExperimentConfig::new("x", "cartpole-ns", 100, 1, &["ppo"]);
        c.set_option("darl", "polcy_window", 3);
        let e = r.check(&c).unwrap_err().to_string();
        assert!(
            e.contains("[method.darl]") && e.contains("polcy_window"),
            "{e}"
        );
        let mut c = ExperimentConfig::new("x", "cartpole-ns", 100, 1, &["ppo"]);
        c.set_option("dral", "x", 3);
        let e = r.check(&c).unwrap_err().to_string();
        assert!(
            e.contains("[method.dral]") && e.contains("darl-plus"),
            "{e}"
        );
    }
}
