//! The runner's configuration: one serde struct per stage, TOML presets, `key.path=value`
//! overrides and per-family override tables.
//!
//! A preset file holds the top-level keys `backend` and `families`, one table per stage
//! (`[data]`, `[model]`, `[reptile]`, `[adapt]`, `[rmpc]`, `[fmpc]`, `[mac]`, `[reference]`,
//! `[test]`, `[checkpoints]`, `[posture]`, `[plot]`, `[slurm]`) shared by every family, and optional
//! `[overrides.<family>.<stage>]` tables with the values that differ for one family (the paper's
//! hyperparameters differ per environment). A family's configuration is the stage tables, then
//! its override tables merged over them, then the command line's `--set` assignments (which win
//! over both).
//!
//! The parts: [`method`] (the methods of Table I), [`stages`] (one struct per stage, and
//! [`FamilyConfig`] holding them), [`validate`] (what each value must be), [`loader`] (the TOML
//! merge and `--set`); this file holds [`RunConfig`], the whole run.

mod loader;
mod method;
mod stages;
mod validate;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{RunnerError, RunnerResult};
use loader::{insert, merge, remove};

pub use loader::ConfigLoader;
pub use method::Method;
pub use stages::{
    AggregateConfig, CheckpointConfig, FamilyConfig, MpcCem, MpcConfig, MpcIcem, MpcMppi,
    MpcPlanner, PlotConfig, PostureConfig, ReferenceConfig, ReferenceKind, Split, TestConfig,
    TransferConfig, VALIDATION_SEED_OFFSET,
};

/// The four families of the paper's Table I, in its row order.
pub const PAPER_FAMILIES: [&str; 4] = [
    "ant_gravity",
    "ant_disabled",
    "half_cheetah_disabled",
    "half_cheetah_pier",
];

/// Stage fields that name files a run reads: [`RunConfig::rebase_input_paths`] rewrites them.
const INPUT_PATHS: [[&str; 2]; 2] = [["reference", "load"], ["policy_data", "policy"]];

/// A whole run: backend, families, the stage settings they share and per-family overrides.
#[derive(Debug, Clone, PartialEq)]
pub struct RunConfig {
    /// Backend name ("mujoco", "rapier", "toy"). Default "mujoco".
    pub backend: String,
    /// Families to run, in table order. Default the paper's four.
    pub families: Vec<String>,
    /// Stage settings shared by every family.
    pub defaults: FamilyConfig,
    /// Per-family stage tables merged over [`RunConfig::defaults`].
    pub overrides: BTreeMap<String, toml::Table>,
    /// `--set` assignments to stage fields, re-applied over each family's overrides.
    sets: Vec<(Vec<String>, toml::Value)>,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            backend: "mujoco".into(),
            families: PAPER_FAMILIES.iter().map(|s| s.to_string()).collect(),
            defaults: FamilyConfig::default(),
            overrides: BTreeMap::new(),
            sets: Vec::new(),
        }
    }
}

impl RunConfig {
    /// Parses a preset; `source` names it in error messages.
    pub fn from_toml(text: &str, source: &str) -> RunnerResult<Self> {
        ConfigLoader::from_toml(text, source)?.build()
    }

    /// The resolved configuration of `family`: defaults, its overrides, then `--set` values.
    pub fn resolve(&self, family: &str) -> RunnerResult<FamilyConfig> {
        let mut table = to_table(&self.defaults)?;
        if let Some(over) = self.overrides.get(family) {
            merge(&mut table, over);
        }
        for (path, value) in &self.sets {
            insert(&mut table, path, value.clone())
                .map_err(|e| RunnerError::Config(format!("--set {}: {e}", path.join("."))))?;
        }
        let cfg: FamilyConfig = table
            .try_into()
            .map_err(|e| RunnerError::Config(format!("[overrides.{family}]: {e}")))?;
        cfg.validate()
            .map_err(|e| RunnerError::Config(format!("family {family}: {e}")))?;
        Ok(cfg)
    }

    /// The configuration as a preset file (overrides that `--set` superseded are dropped, so
    /// loading it back resolves every family the same way).
    pub fn to_toml(&self) -> RunnerResult<String> {
        let mut doc = toml::Table::new();
        doc.insert("backend".into(), toml::Value::String(self.backend.clone()));
        doc.insert(
            "families".into(),
            toml::Value::Array(
                self.families
                    .iter()
                    .map(|f| toml::Value::String(f.clone()))
                    .collect(),
            ),
        );
        for (k, mut v) in to_table(&self.defaults)? {
            if k == "model"
                && let Some(t) = v.as_table_mut()
            {
                // Always the default (validated): meta-test adaptation is `[adapt]`.
                t.remove("adapt");
            }
            doc.insert(k, v);
        }
        let mut overrides = toml::Table::new();
        for (family, table) in &self.overrides {
            let mut t = table.clone();
            for (path, _) in &self.sets {
                remove(&mut t, path);
            }
            if !t.is_empty() {
                overrides.insert(family.clone(), toml::Value::Table(t));
            }
        }
        if !overrides.is_empty() {
            doc.insert("overrides".into(), toml::Value::Table(overrides));
        }
        toml::to_string(&doc).map_err(|e| RunnerError::Config(e.to_string()))
    }

    /// Rewrites the paths of the files a run reads (`reference.load` and `policy_data.policy`,
    /// in the shared settings, every family's overrides and the `--set` values) for which
    /// `rebase` returns a new path; the others stay as they are. `mac-bench` uses it to find
    /// the shipped `references/` from any working directory.
    pub fn rebase_input_paths(&mut self, rebase: impl Fn(&Path) -> Option<PathBuf>) {
        let fix = |p: &mut Option<PathBuf>| {
            if let Some(new) = p.as_deref().and_then(&rebase) {
                *p = Some(new);
            }
        };
        fix(&mut self.defaults.reference.load);
        fix(&mut self.defaults.policy_data.policy);
        let rebase_value = |v: &mut toml::Value| {
            if let toml::Value::String(s) = v
                && let Some(new) = rebase(Path::new(s.as_str()))
                && let Some(text) = new.to_str()
            {
                *s = text.to_string();
            }
        };
        for table in self.overrides.values_mut() {
            for key in INPUT_PATHS {
                if let Some(v) = table
                    .get_mut(key[0])
                    .and_then(toml::Value::as_table_mut)
                    .and_then(|t| t.get_mut(key[1]))
                {
                    rebase_value(v);
                }
            }
        }
        for (path, value) in &mut self.sets {
            if INPUT_PATHS
                .iter()
                .any(|k| path.iter().map(String::as_str).eq(k.iter().copied()))
            {
                rebase_value(value);
            }
        }
    }
}

fn to_table<T: Serialize>(v: &T) -> RunnerResult<toml::Table> {
    toml::Table::try_from(v).map_err(|e| RunnerError::Config(format!("serialising: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    use mac_rl::planner::ShootingConfig;
    #[test]
    fn defaults_are_valid_and_round_trip() {
        let cfg = RunConfig::default();
        cfg.validate().expect("defaults are valid");
        let text = cfg.to_toml().expect("serialise");
        let back = RunConfig::from_toml(&text, "round trip").expect("parse");
        assert_eq!(back, cfg);
    }

    #[test]
    fn mpc_is_random_shooting_unless_cem_is_given() {
        // Without `cem` the planner and its stage key are exactly the old ShootingConfig.
        let plain = MpcConfig::default();
        assert_eq!(
            plain.planner(7),
            MpcPlanner::Shooting(ShootingConfig {
                seed: 7,
                ..ShootingConfig::default()
            })
        );
        assert!(!toml::to_string(&plain).unwrap().contains("cem"));
        let mut l = ConfigLoader::new();
        l.set("fmpc.population=300").unwrap();
        l.set("fmpc.cem.iterations=3").unwrap();
        let f = l.build().unwrap().resolve("toy").unwrap().fmpc;
        assert_eq!(f.rows_per_step(), 900);
        let MpcPlanner::Cem(c) = f.planner(1) else {
            panic!("expected CEM")
        };
        assert_eq!((c.population, c.iterations, c.elites), (300, 3, 30));
    }

    #[test]
    fn mppi_and_icem_are_configuration() {
        let mut l = ConfigLoader::new();
        l.set("rmpc.mppi.lambda=0.5").unwrap();
        l.set("fmpc.population=200").unwrap();
        l.set("fmpc.icem.iterations=4").unwrap();
        let f = l.build().unwrap().resolve("toy").unwrap();
        let MpcPlanner::Mppi(m) = f.rmpc.planner(2) else {
            panic!("expected MPPI")
        };
        assert_eq!((m.lambda, m.seed), (0.5, 2));
        let MpcPlanner::Icem(c) = f.fmpc.planner(1) else {
            panic!("expected iCEM")
        };
        assert_eq!((c.population, c.iterations, c.elites), (200, 4, 20));
        assert_eq!(f.fmpc.rows_per_step(), c.rows_per_step());
        // Bad values and two planners at once are refused, naming the field.
        for (set, field) in [
            ("fmpc.icem.keep_elites=1.5", "fmpc.icem"),
            ("fmpc.icem.noise_beta=-1", "fmpc.icem"),
            ("rmpc.mppi.lambda=0", "rmpc.mppi"),
            ("fmpc.mppi.lambda=1", "fmpc"),
        ] {
            let mut l = ConfigLoader::new();
            l.set("fmpc.icem.iterations=2").unwrap();
            l.set(set).unwrap();
            let err = l.build().err().unwrap_or_else(|| panic!("{set} accepted"));
            let err = err.to_string();
            assert!(err.contains(field), "{set}: {err}");
        }
    }

    #[test]
    fn overrides_apply_per_family_and_sets_win() {
        let text = r#"
            families = ["a", "b"]
            [reptile]
            iterations = 50
            [overrides.a.reptile]
            iterations = 70
            inner_steps = 3
        "#;
        let cfg = RunConfig::from_toml(text, "t").unwrap();
        assert_eq!(cfg.resolve("a").unwrap().reptile.iterations, 70);
        assert_eq!(cfg.resolve("a").unwrap().reptile.inner_steps, 3);
        assert_eq!(cfg.resolve("b").unwrap().reptile.iterations, 50);

        let mut l = ConfigLoader::from_toml(text, "t").unwrap();
        l.set("reptile.iterations=9").unwrap();
        l.set("backend=toy").unwrap();
        l.set("overrides.b.mac.horizon=3").unwrap();
        let cfg = l.build().unwrap();
        assert_eq!(cfg.backend, "toy");
        assert_eq!(cfg.resolve("a").unwrap().reptile.iterations, 9);
        assert_eq!(cfg.resolve("a").unwrap().reptile.inner_steps, 3);
        assert_eq!(cfg.resolve("b").unwrap().mac.horizon, 3);
        // Written out and read back, every family resolves the same way.
        let back = RunConfig::from_toml(&cfg.to_toml().unwrap(), "back").unwrap();
        for f in ["a", "b"] {
            assert_eq!(back.resolve(f).unwrap(), cfg.resolve(f).unwrap());
        }
    }

    #[test]
    fn input_paths_are_rebased_wherever_they_are_set() {
        let text = r#"
            families = ["a", "b", "c"]
            [reference]
            load = "refs/shared"
            [overrides.a.reference]
            load = "refs/a"
            [overrides.a.policy_data]
            policy = "refs/a"
            rollouts = 2
            [overrides.b.reference]
            load = "/elsewhere/b"
        "#;
        let mut loader = ConfigLoader::from_toml(text, "t").unwrap();
        loader.set("policy_data.policy=refs/set").unwrap();
        let mut cfg = loader.build().unwrap();
        // Only paths under `refs/` move; an absolute one is left alone.
        cfg.rebase_input_paths(|p| p.starts_with("refs").then(|| Path::new("/root").join(p)));
        let a = cfg.resolve("a").unwrap();
        assert_eq!(a.reference.load.as_deref(), Some(Path::new("/root/refs/a")));
        // `--set` wins over the override, and was rebased too.
        assert_eq!(
            a.policy_data.policy.as_deref(),
            Some(Path::new("/root/refs/set"))
        );
        let b = cfg.resolve("b").unwrap();
        assert_eq!(b.reference.load.as_deref(), Some(Path::new("/elsewhere/b")));
        let c = cfg.resolve("c").unwrap();
        assert_eq!(
            c.reference.load.as_deref(),
            Some(Path::new("/root/refs/shared"))
        );
    }

    #[test]
    fn set_values_are_toml_or_strings() {
        let mut l = ConfigLoader::new();
        l.set("model.hidden=[32, 16]").unwrap();
        l.set("model.activation=silu").unwrap();
        l.set("test.methods=[\"mac\"]").unwrap();
        let cfg = l.build().unwrap();
        assert_eq!(cfg.defaults.model.hidden, vec![32, 16]);
        assert_eq!(cfg.defaults.test.methods, vec![Method::Mac]);
        assert!(l.set("no_equals_sign").is_err());
        assert!(l.set("a..b=1").is_err());
    }
}
