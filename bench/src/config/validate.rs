//! What each configuration value must be: the checks of a family's resolved configuration and
//! of a whole run, each error naming the field.

use super::{FamilyConfig, MpcPlanner, ReferenceKind, RunConfig};
use crate::{RunnerError, RunnerResult};
use mac_rl::model::AdaptConfig;

fn check(ok: bool, field: &str, why: impl std::fmt::Display) -> Result<(), String> {
    if ok {
        Ok(())
    } else {
        Err(format!("{field}: {why}"))
    }
}

fn positive_finite(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

impl FamilyConfig {
    /// Checks every value the stages cannot work with; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        let d = &self.data;
        check(d.rollouts > 0, "data.rollouts", "must be at least 1")?;
        check(d.rollout_len > 0, "data.rollout_len", "must be at least 1")?;
        check(d.hold > 0, "data.hold", "must be at least 1")?;
        let m = &self.model;
        check(
            !m.hidden.is_empty(),
            "model.hidden",
            "needs at least one layer",
        )?;
        check(
            !m.hidden.contains(&0),
            "model.hidden",
            "layer widths must be positive",
        )?;
        check(
            m.embedding_dim > 0,
            "model.embedding_dim",
            "must be at least 1 (it is the ENN of FMPC and MAC; RMPC uses no embedding)",
        )?;
        check(
            m.adapt == AdaptConfig::default(),
            "model.adapt",
            "is not used by the runner; put meta-test adaptation settings in [adapt]",
        )?;
        let r = &self.reptile;
        check(r.iterations > 0, "reptile.iterations", "must be at least 1")?;
        check(
            r.inner_steps > 0,
            "reptile.inner_steps",
            "must be at least 1",
        )?;
        check(r.batch_size > 0, "reptile.batch_size", "must be at least 1")?;
        check(
            positive_finite(r.inner_lr),
            "reptile.inner_lr",
            "must be positive",
        )?;
        check(
            (0.0..1.0).contains(&r.momentum),
            "reptile.momentum",
            "must be in [0, 1)",
        )?;
        check(
            r.outer_lr > 0.0 && r.outer_lr <= 1.0,
            "reptile.outer_lr",
            "must be in (0, 1]",
        )?;
        check(
            (0.0..=1.0).contains(&r.final_outer_lr),
            "reptile.final_outer_lr",
            "must be in [0, 1]",
        )?;
        let a = &self.adapt;
        check(a.window > 0, "adapt.window", "must be at least 1")?;
        check(
            a.steps == 0 || positive_finite(a.lr),
            "adapt.lr",
            "must be positive",
        )?;
        let planners = [("rmpc", &self.rmpc), ("fmpc", &self.fmpc)]
            .into_iter()
            .chain(self.fmpc_ensemble.as_ref().map(|s| ("fmpc_ensemble", s)));
        for (name, s) in planners {
            check(
                s.population > 0,
                &format!("{name}.population"),
                "must be at least 1",
            )?;
            check(
                s.horizon > 0,
                &format!("{name}.horizon"),
                "must be at least 1",
            )?;
            check(
                s.discount > 0.0 && s.discount <= 1.0,
                &format!("{name}.discount"),
                "must be in (0, 1]",
            )?;
            let given = [s.cem.is_some(), s.mppi.is_some(), s.icem.is_some()];
            check(
                given.iter().filter(|g| **g).count() <= 1,
                name,
                "give at most one of the `cem`, `mppi` and `icem` tables",
            )?;
            if let MpcPlanner::Mppi(c) = s.planner(0) {
                c.validate().map_err(|e| format!("{name}.mppi: {e}"))?;
            }
            if let MpcPlanner::Icem(c) = s.planner(0) {
                c.validate().map_err(|e| format!("{name}.icem: {e}"))?;
            }
            if let Some(c) = &s.cem {
                check(
                    c.iterations > 0,
                    &format!("{name}.cem.iterations"),
                    "must be at least 1",
                )?;
                let elites = c.elites.unwrap_or(1);
                check(
                    elites >= 1 && elites <= s.population,
                    &format!("{name}.cem.elites"),
                    format!(
                        "must be between 1 and {name}.population ({}), got {elites}",
                        s.population
                    ),
                )?;
                check(
                    (0.0..1.0).contains(&c.alpha),
                    &format!("{name}.cem.alpha"),
                    "must be in [0, 1)",
                )?;
                check(
                    positive_finite(f64::from(c.init_std)),
                    &format!("{name}.cem.init_std"),
                    "must be positive",
                )?;
            }
        }
        for (name, mac) in [("mac", &self.mac), ("mac_paper", &self.mac_paper.0)] {
            check(
                mac.population > 0,
                &format!("{name}.population"),
                "must be at least 1",
            )?;
            check(
                mac.horizon > 0,
                &format!("{name}.horizon"),
                "must be at least 1",
            )?;
            check(
                mac.elites >= 1 && mac.elites <= mac.population,
                &format!("{name}.elites"),
                format!(
                    "must be between 1 and {name}.population ({}), got {}",
                    mac.population, mac.elites
                ),
            )?;
            check(
                (0.0..=1.0).contains(&mac.ema),
                &format!("{name}.ema"),
                "must be in [0, 1]",
            )?;
            check(
                (0.0..=1.0).contains(&mac.reference_fraction),
                &format!("{name}.reference_fraction"),
                "must be in [0, 1]",
            )?;
            check(
                mac.discount > 0.0 && mac.discount <= 1.0,
                &format!("{name}.discount"),
                "must be in (0, 1]",
            )?;
        }
        let pd = &self.policy_data;
        check(
            pd.rollouts == 0 || pd.policy.is_some(),
            "policy_data.policy",
            "must name a SAC folder when policy_data.rollouts > 0",
        )?;
        check(
            pd.noise.is_finite() && pd.noise >= 0.0,
            "policy_data.noise",
            "must be finite and at least 0",
        )?;
        let ag = &self.aggregate;
        if ag.rounds > 0 {
            for (v, field) in [
                (ag.rollouts, "aggregate.rollouts"),
                (ag.rollout_len, "aggregate.rollout_len"),
                (ag.repeat, "aggregate.repeat"),
                (ag.iterations, "aggregate.iterations"),
            ] {
                check(v > 0, field, "must be at least 1 when aggregate.rounds > 0")?;
            }
        }
        if let Some(e) = &self.ensemble {
            e.validate().map_err(|e| format!("ensemble: {e}"))?;
            check(
                !e.sample || self.model.gaussian,
                "ensemble.sample",
                "draws from the members' Gaussian heads: set model.gaussian = true too",
            )?;
        }
        check(
            ag.rounds == 0 || !self.test.methods.iter().any(|m| m.uses_ensemble()),
            "aggregate.rounds",
            "must be 0 for the ensemble methods: their members train on the data stage alone \
             (no aggregation rounds)",
        )?;
        let rf = &self.reference;
        check(
            rf.kind != ReferenceKind::Sac || rf.load.is_some() || rf.steps > 0,
            "reference.steps",
            "must be at least 1 to train SAC (or set reference.load)",
        )?;
        rf.sac
            .validate()
            .map_err(|e| format!("reference.sac: {e}"))?;
        let t = &self.test;
        check(
            t.steps_per_task > 0,
            "test.steps_per_task",
            "must be at least 1",
        )?;
        check(t.seeds > 0, "test.seeds", "must be at least 1")?;
        check(
            t.seed.saturating_add(t.seeds as u64) <= super::stages::VALIDATION_SEED_OFFSET,
            "test.seed",
            "with test.seeds must stay below 2^32, where the validation split's seeds begin",
        )?;
        check(
            !t.methods.is_empty(),
            "test.methods",
            "needs at least one method",
        )?;
        let mut seen = t.methods.clone();
        seen.sort();
        seen.dedup();
        check(
            seen.len() == t.methods.len(),
            "test.methods",
            "lists a method twice",
        )?;
        check(
            positive_finite(self.posture.rolling_rate),
            "posture.rolling_rate",
            "must be positive",
        )?;
        check(self.plot.smooth > 0, "plot.smooth", "must be at least 1")?;
        self.slurm.validate()?;
        Ok(())
    }
}

impl RunConfig {
    /// Checks the top level and every family's resolved configuration.
    pub fn validate(&self) -> RunnerResult<()> {
        if self.backend.is_empty() {
            return Err(RunnerError::Config("backend: must not be empty".into()));
        }
        if self.families.is_empty() {
            return Err(RunnerError::Config(
                "families: needs at least one family".into(),
            ));
        }
        let mut seen = std::collections::BTreeSet::new();
        for f in &self.families {
            if !seen.insert(f) {
                return Err(RunnerError::Config(format!(
                    "families: `{f}` is listed twice"
                )));
            }
        }
        for f in self.families.iter().chain(self.overrides.keys()) {
            self.resolve(f)?;
        }
        Ok(())
    }
}
