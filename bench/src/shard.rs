//! Shards: one stage of one family (or one meta-test episode) computed on its own, so the stages
//! of a run can be spread over processes or cluster jobs sharing the run folder.
//!
//! A shard computes what it selects and whatever that needs and the folder does not hold yet (a
//! model shard makes the family's data first if it is missing), reusing every finished stage.
//! Stages and episodes are seeded by what they are, not by when they run, and every file is
//! written atomically, so shards run in any order, even at the same time, give the files a
//! single-process run writes; [`crate::report_folder`] then makes the tables from the folder.
//! Two processes never compute the same stage or episode at once: each takes the piece's
//! advisory file lock first, and the second reuses what the first wrote.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::{Method, RunnerError, RunnerResult};

/// A kind of pipeline stage, the unit of a shard (and of a Slurm job array).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StageKind {
    /// Random-action data of every training task.
    Data,
    /// REPTILE training of the plain MLP (RMPC).
    Mlp,
    /// REPTILE training of the ENN (FMPC, MAC).
    Enn,
    /// REPTILE training of every member of the ENN ensemble (the methods beyond the paper).
    Ensemble,
    /// MAC's reference policy.
    Reference,
    /// Meta-test episodes.
    Metatest,
}

impl StageKind {
    /// Every kind, in pipeline order.
    pub const ALL: [StageKind; 6] = [
        StageKind::Data,
        StageKind::Mlp,
        StageKind::Enn,
        StageKind::Ensemble,
        StageKind::Reference,
        StageKind::Metatest,
    ];

    /// The name used on the command line and in file names ("metatest").
    pub fn as_str(self) -> &'static str {
        match self {
            StageKind::Data => "data",
            StageKind::Mlp => "mlp",
            StageKind::Enn => "enn",
            StageKind::Ensemble => "ensemble",
            StageKind::Reference => "reference",
            StageKind::Metatest => "metatest",
        }
    }

    /// The kinds whose output this kind reads (it computes them itself when they are missing).
    pub fn needs(self) -> &'static [StageKind] {
        match self {
            StageKind::Data | StageKind::Reference => &[],
            StageKind::Mlp | StageKind::Enn | StageKind::Ensemble => &[StageKind::Data],
            StageKind::Metatest => &[
                StageKind::Mlp,
                StageKind::Enn,
                StageKind::Ensemble,
                StageKind::Reference,
            ],
        }
    }
}

impl fmt::Display for StageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for StageKind {
    type Err = RunnerError;

    fn from_str(s: &str) -> RunnerResult<Self> {
        StageKind::ALL
            .into_iter()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| {
                RunnerError::Config(format!(
                    "unknown stage `{s}` (known: {})",
                    StageKind::ALL.map(StageKind::as_str).join(", ")
                ))
            })
    }
}

/// One unit of work: a stage of a family, or for the meta-test any subset of its episodes
/// (`None` selects every method, test task or seed).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Shard {
    /// The stage.
    pub stage: StageKind,
    /// The family.
    pub family: String,
    /// Meta-test only: the method.
    pub method: Option<Method>,
    /// Meta-test only: the test task index.
    pub task: Option<usize>,
    /// Meta-test only: the environment seed.
    pub seed: Option<u64>,
}

impl Shard {
    /// Stage `stage` of `family` (every episode, for the meta-test).
    pub fn stage(stage: StageKind, family: &str) -> Self {
        Self {
            stage,
            family: family.to_string(),
            method: None,
            task: None,
            seed: None,
        }
    }

    /// One meta-test episode.
    pub fn episode(family: &str, method: Method, task: usize, seed: u64) -> Self {
        Self {
            stage: StageKind::Metatest,
            family: family.to_string(),
            method: Some(method),
            task: Some(task),
            seed: Some(seed),
        }
    }

    /// Checks that only a meta-test shard selects a method, task or seed.
    pub fn validate(&self) -> RunnerResult<()> {
        let selects = self.method.is_some() || self.task.is_some() || self.seed.is_some();
        if selects && self.stage != StageKind::Metatest {
            return Err(RunnerError::Config(format!(
                "--method, --task and --seed select meta-test episodes; the {} stage has none",
                self.stage
            )));
        }
        Ok(())
    }

    /// Whether this shard covers the episode (method, task, seed).
    pub fn covers_episode(&self, method: Method, task: usize, seed: u64) -> bool {
        self.stage == StageKind::Metatest
            && self.method.is_none_or(|m| m == method)
            && self.task.is_none_or(|t| t == task)
            && self.seed.is_none_or(|s| s == seed)
    }

    /// The command-line arguments that select this shard (`--stage metatest --family toy …`).
    pub fn args(&self) -> Vec<String> {
        let mut a = vec![
            "--stage".to_string(),
            self.stage.as_str().to_string(),
            "--family".to_string(),
            self.family.clone(),
        ];
        if let Some(m) = self.method {
            a.extend(["--method".to_string(), m.as_str().to_string()]);
        }
        if let Some(t) = self.task {
            a.extend(["--task".to_string(), t.to_string()]);
        }
        if let Some(s) = self.seed {
            a.extend(["--seed".to_string(), s.to_string()]);
        }
        a
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {}", self.family, self.stage)?;
        if let Some(m) = self.method {
            write!(f, " {}", m.as_str())?;
        }
        if let Some(t) = self.task {
            write!(f, " task {t}")?;
        }
        if let Some(s) = self.seed {
            write!(f, " seed {s}")?;
        }
        Ok(())
    }
}

/// What a pipeline pass does with each stage.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Scope<'s> {
    /// Everything: the single-process run.
    All,
    /// One shard and what it needs.
    Shard(&'s Shard),
    /// Nothing is computed or loaded: finished stages and episodes are counted, the others
    /// listed as missing (for reports and for planning cluster jobs).
    Survey,
}

impl Scope<'_> {
    /// Whether the pass reads only what is finished.
    pub(crate) fn survey(&self) -> bool {
        matches!(self, Scope::Survey)
    }

    /// Whether stage `kind` is visited (computed if missing, reused if finished) for a family
    /// that runs `methods`.
    pub(crate) fn visits(&self, kind: StageKind, methods: &[Method]) -> bool {
        let Scope::Shard(s) = self else {
            return true;
        };
        if s.stage == kind {
            return true;
        }
        match (s.stage, kind) {
            // For the meta-test the data is read only when a model has to be trained.
            (
                StageKind::Mlp | StageKind::Enn | StageKind::Ensemble | StageKind::Metatest,
                StageKind::Data,
            ) => true,
            (
                StageKind::Metatest,
                StageKind::Mlp | StageKind::Enn | StageKind::Ensemble | StageKind::Reference,
            ) => methods
                .iter()
                .filter(|m| s.method.is_none_or(|x| x == **m))
                .any(|m| match kind {
                    StageKind::Mlp => m.uses_mlp(),
                    StageKind::Enn => m.uses_enn(),
                    StageKind::Ensemble => m.uses_ensemble(),
                    _ => m.uses_reference(),
                }),
            _ => false,
        }
    }

    /// Whether some meta-test episode of `method` is computed or read.
    pub(crate) fn covers_episode_of(&self, method: Method) -> bool {
        match self {
            Scope::Shard(s) => s.method.is_none_or(|m| m == method),
            _ => true,
        }
    }

    /// Whether the meta-test episode (method, task, seed) is computed or read.
    pub(crate) fn covers_episode(&self, method: Method, task: usize, seed: u64) -> bool {
        match self {
            Scope::Shard(s) => s.covers_episode(method, task, seed),
            _ => true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_parse_and_print() {
        for k in StageKind::ALL {
            assert_eq!(k.as_str().parse::<StageKind>().ok(), Some(k));
        }
        assert!("model".parse::<StageKind>().is_err());
    }

    #[test]
    fn shards_select_what_they_need() {
        let all = Method::ALL;
        let mac = Shard {
            method: Some(Method::Mac),
            ..Shard::stage(StageKind::Metatest, "toy")
        };
        let scope = Scope::Shard(&mac);
        assert!(scope.visits(StageKind::Enn, &all));
        assert!(scope.visits(StageKind::Reference, &all));
        assert!(!scope.visits(StageKind::Mlp, &all));
        assert!(scope.covers_episode(Method::Mac, 1, 4));
        assert!(!scope.covers_episode(Method::Rmpc, 1, 4));
        // The reference alone needs its policy and no model.
        let alone = Shard {
            method: Some(Method::Reference),
            ..Shard::stage(StageKind::Metatest, "toy")
        };
        let alone = Scope::Shard(&alone);
        assert!(alone.visits(StageKind::Reference, &all));
        assert!(!alone.visits(StageKind::Mlp, &all));
        assert!(!alone.visits(StageKind::Enn, &all));
        let reference = Shard::stage(StageKind::Reference, "toy");
        assert!(!Scope::Shard(&reference).visits(StageKind::Data, &all));
        assert!(!Scope::Shard(&reference).visits(StageKind::Metatest, &all));
        assert!(Scope::All.visits(StageKind::Metatest, &all));
        let ep = Shard::episode("toy", Method::Fmpc, 0, 2);
        assert_eq!(
            ep.args().join(" "),
            "--stage metatest --family toy --method fmpc --task 0 --seed 2"
        );
        assert!(ep.validate().is_ok());
        let bad = Shard {
            seed: Some(1),
            ..Shard::stage(StageKind::Data, "toy")
        };
        assert!(bad.validate().is_err());
    }
}
