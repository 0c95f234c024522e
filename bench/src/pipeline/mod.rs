//! The stage pipeline: data → models → reference policy → meta-test, each stage cached under a
//! key of what it depends on, then the reports.
//!
//! This file holds the public entry points, the pass context ([`Pipeline`]) and the stage
//! records; each stage lives in its own child module as methods of [`Pipeline`]: [`family`]
//! (the order of a family's stages), [`data`], [`model`] (REPTILE, with [`aggregate`] rounds),
//! [`reference`](mod@reference) (the reference policy), [`metatest`] (the episodes) and
//! [`checkpoints`] (the REPTILE checkpoint files).

mod aggregate;
mod checkpoints;
mod data;
mod family;
mod metatest;
mod model;
mod reference;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::AtomicUsize;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::report::{self, FamilyOutcome, TaskRecord};
use super::shard::{Scope, Shard};
use super::store::{Layout, ensure_dir, fnv1a, write_text};
use super::{
    EnvFactory, FamilyConfig, Method, MpcConfig, Observer, Provenance, RunConfig, RunnerError,
    RunnerResult,
};
use mac_rl::task::MetaTask;

/// What to run and where.
pub struct Run<'a> {
    /// The configuration.
    pub config: &'a RunConfig,
    /// The backend.
    pub factory: &'a dyn EnvFactory,
    /// The run folder (tables, plots, manifest).
    pub out_dir: PathBuf,
    /// The stage cache; `None` uses `<out_dir>/cache`.
    pub cache_dir: Option<PathBuf>,
    /// Progress display.
    pub observer: &'a dyn Observer,
    /// Build and checkout facts for the manifest.
    pub provenance: Provenance,
}

/// The engine a family's training stages run on: the run's own, or the one
/// [`crate::TransferConfig::train_backend`] names.
pub(crate) enum TrainEngine<'a> {
    /// The run's backend.
    Run(&'a dyn EnvFactory),
    /// Another backend.
    Other(Box<dyn EnvFactory>),
}

impl<'a> std::ops::Deref for TrainEngine<'a> {
    type Target = dyn EnvFactory + 'a;
    fn deref(&self) -> &Self::Target {
        match self {
            TrainEngine::Run(f) => *f,
            TrainEngine::Other(f) => f.as_ref(),
        }
    }
}

/// How a stage was obtained in this run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StageStatus {
    /// Computed from scratch.
    Computed,
    /// Continued from a checkpoint of an earlier, interrupted run.
    Resumed,
    /// Loaded: an earlier run with the same key finished it.
    Reused,
    /// Nothing to compute: taken from the backend or a given file.
    Loaded,
    /// Not finished yet (only in reports made from a folder, see [`report_folder`]).
    Missing,
}

/// One stage of one family.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageRecord {
    /// Family name.
    pub family: String,
    /// Stage name ("data", "model mlp", "model enn", "reference", "meta-test mac").
    pub stage: String,
    /// Stage key (folder suffix).
    pub key: String,
    /// How it was obtained.
    pub status: StageStatus,
    /// Wall time spent on it in this run, seconds.
    pub seconds: f64,
    /// Wall time of the work over all runs that contributed to it, seconds.
    pub work_seconds: f64,
    /// What came out (transitions, final loss, the reference policy's return…).
    pub detail: String,
}

/// The result of [`run`].
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// The run folder.
    pub out_dir: PathBuf,
    /// Every stage of every family, in order.
    pub stages: Vec<StageRecord>,
    /// Meta-test episodes computed in this run.
    pub episodes_computed: usize,
    /// Meta-test episodes loaded from earlier runs.
    pub episodes_reused: usize,
    /// The results table as Markdown (also in `table.md`).
    pub table_markdown: String,
}

/// Marker of a finished stage, with the wall time the work took and the checksums of the files
/// it vouches for.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Done {
    seconds: f64,
    #[serde(default)]
    detail: String,
    /// FNV-1a (hex) of each output file, by name in the stage folder, checked before reuse;
    /// empty in markers written before checksums were (then the files are trusted as before).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    checksums: BTreeMap<String, String>,
}

impl Done {
    fn new(seconds: f64, detail: impl Into<String>) -> Self {
        Self {
            seconds,
            detail: detail.into(),
            checksums: BTreeMap::new(),
        }
    }

    /// The marker with the checksums of `files` (names in `dir`) as they are now.
    fn sealing(mut self, dir: &Path, files: &[String]) -> RunnerResult<Self> {
        for f in files {
            let path = dir.join(f);
            let bytes = std::fs::read(&path).map_err(|e| RunnerError::File {
                path: path.clone(),
                message: format!("reading it for its checksum: {e}"),
            })?;
            self.checksums
                .insert(f.clone(), format!("{:016x}", fnv1a(&bytes)));
        }
        Ok(self)
    }

    /// The sealed files that are missing, unreadable or changed since.
    fn damaged(&self, dir: &Path) -> Vec<PathBuf> {
        self.checksums
            .iter()
            .filter(|(f, sum)| {
                std::fs::read(dir.join(f)).map_or(true, |b| format!("{:016x}", fnv1a(&b)) != **sum)
            })
            .map(|(f, _)| dir.join(f))
            .collect()
    }
}

/// Runs every stage of every family of the configuration and writes the reports.
pub fn run(run: &Run<'_>) -> RunnerResult<RunSummary> {
    let (ctx, outcomes) = execute(run, Scope::All)?;
    ctx.finish(&outcomes)
}

/// Computes one shard (a stage of a family, or some of its meta-test episodes) into the run
/// folder, with whatever it needs that the folder does not hold yet, and writes no report. The
/// summary's `table_markdown` is empty.
pub fn run_shard(run: &Run<'_>, shard: &Shard) -> RunnerResult<RunSummary> {
    shard.validate()?;
    if !run.config.families.contains(&shard.family) {
        return Err(RunnerError::Config(format!(
            "--family {}: not among the run's families ({})",
            shard.family,
            run.config.families.join(", ")
        )));
    }
    let (ctx, _) = execute(run, Scope::Shard(shard))?;
    let stages = ctx.stages.into_inner().map_err(|_| poisoned())?;
    Ok(RunSummary {
        out_dir: ctx.layout.out.clone(),
        stages,
        episodes_computed: ctx.episodes_computed.into_inner(),
        episodes_reused: ctx.episodes_reused.into_inner(),
        table_markdown: String::new(),
    })
}

/// What a report made from a run folder found.
#[derive(Debug, Clone)]
pub struct FolderReport {
    /// The reports written (tables over the finished episodes only).
    pub summary: RunSummary,
    /// What the folder does not hold yet: stages, and meta-test episodes one by one.
    pub missing: Vec<Shard>,
}

/// Lists what the run folder still lacks (nothing is computed, loaded or written).
pub fn missing_work(run: &Run<'_>) -> RunnerResult<Vec<Shard>> {
    let (ctx, _) = execute(run, Scope::Survey)?;
    ctx.missing.into_inner().map_err(|_| poisoned())
}

/// Writes the tables, plots and manifest from what the run folder holds, computing nothing,
/// and lists what is missing. Over a complete folder the tables are those of [`run`].
pub fn report_folder(run: &Run<'_>) -> RunnerResult<FolderReport> {
    let (ctx, outcomes) = execute(run, Scope::Survey)?;
    let missing = ctx.missing.lock().map_err(|_| poisoned())?.clone();
    let mut summary = ctx.finish(&outcomes)?;
    if !missing.is_empty() {
        // Say so where the numbers are read: they count the finished episodes only.
        let _ = write!(
            summary.table_markdown,
            "\n**Incomplete:** {} stages or episodes are not finished (`mac-bench report` lists \
             them); the figures count the finished episodes only.\n",
            missing.len()
        );
        write_text(&summary.out_dir.join("table.md"), &summary.table_markdown)?;
    }
    Ok(FolderReport { summary, missing })
}

/// Checks the configuration, then visits every family within `scope`.
fn execute<'r, 'a>(
    run: &'r Run<'a>,
    scope: Scope<'r>,
) -> RunnerResult<(Pipeline<'r, 'a>, Vec<FamilyOutcome>)> {
    let cfg = run.config;
    cfg.validate()?;
    if cfg.backend != run.factory.backend() {
        return Err(RunnerError::Config(format!(
            "backend: the configuration asks for `{}` but the program was given the `{}` backend",
            cfg.backend,
            run.factory.backend()
        )));
    }
    let available = run.factory.families();
    for f in &cfg.families {
        if !available.contains(f) {
            return Err(RunnerError::UnknownFamily {
                name: f.clone(),
                backend: cfg.backend.clone(),
                available: available.join(", "),
            });
        }
    }
    let layout = Layout {
        out: run.out_dir.clone(),
        cache: run
            .cache_dir
            .clone()
            .unwrap_or_else(|| run.out_dir.join("cache")),
    };
    if !scope.survey() {
        ensure_dir(&layout.out)?;
        write_text(&layout.out.join("config.toml"), &cfg.to_toml()?)?;
    }
    let ctx = Pipeline {
        run,
        layout,
        scope,
        stages: Mutex::new(Vec::new()),
        missing: Mutex::new(Vec::new()),
        episodes_computed: AtomicUsize::new(0),
        episodes_reused: AtomicUsize::new(0),
    };
    let mut outcomes = Vec::new();
    for family in &cfg.families {
        if let Scope::Shard(s) = scope
            && s.family != *family
        {
            continue;
        }
        outcomes.push(ctx.family(family)?);
    }
    Ok((ctx, outcomes))
}

struct Pipeline<'r, 'a> {
    run: &'r Run<'a>,
    layout: Layout,
    /// What this pass computes.
    scope: Scope<'r>,
    /// Stage records; behind a lock because the reference stage runs beside the model stages.
    stages: Mutex<Vec<StageRecord>>,
    /// What a survey found unfinished.
    missing: Mutex<Vec<Shard>>,
    episodes_computed: AtomicUsize,
    episodes_reused: AtomicUsize,
}

fn poisoned() -> RunnerError {
    RunnerError::Config("internal: a stage panicked while recording".into())
}

fn hex(h: u64) -> String {
    format!("{h:016x}")
}

/// The planner settings of an MPC method.
fn mpc_of(cfg: &FamilyConfig, method: Method) -> RunnerResult<&MpcConfig> {
    cfg.mpc_config(method)
        .ok_or_else(|| RunnerError::Config(format!("internal: {method} is not an MPC method")))
}

impl<'a> Pipeline<'_, 'a> {
    /// Writes the reports of a pass over every family.
    fn finish(self, outcomes: &[FamilyOutcome]) -> RunnerResult<RunSummary> {
        let stages = self.stages.into_inner().map_err(|_| poisoned())?;
        ensure_dir(&self.layout.out)?;
        let table_markdown = report::write_reports(
            &self.layout.out,
            outcomes,
            &stages,
            self.run.factory,
            &self.run.provenance,
            self.run.config,
        )?;
        Ok(RunSummary {
            out_dir: self.layout.out.clone(),
            stages,
            episodes_computed: self.episodes_computed.into_inner(),
            episodes_reused: self.episodes_reused.into_inner(),
            table_markdown,
        })
    }

    fn observer(&self) -> &'a dyn Observer {
        self.run.observer
    }

    /// Records an unfinished stage found by a survey.
    fn record_missing(&self, shard: Shard, stage: &str, key: &str) -> RunnerResult<()> {
        let family = shard.family.clone();
        let mut missing = self.missing.lock().map_err(|_| poisoned())?;
        // The ensemble's members are one shard: list it once.
        if !missing.contains(&shard) {
            missing.push(shard);
        }
        drop(missing);
        self.record(
            &family,
            stage,
            key,
            StageStatus::Missing,
            0.0,
            0.0,
            "not finished",
        )
    }

    fn check_interrupt(&self) -> RunnerResult<()> {
        if self.observer().interrupted() {
            Err(RunnerError::Interrupted)
        } else {
            Ok(())
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn record(
        &self,
        family: &str,
        stage: &str,
        key: &str,
        status: StageStatus,
        seconds: f64,
        work_seconds: f64,
        detail: &str,
    ) -> RunnerResult<()> {
        self.observer().note(&format!(
            "{family} · {stage}: {} ({seconds:.1} s here, {work_seconds:.1} s of work) [{key}]",
            match status {
                StageStatus::Computed => "computed",
                StageStatus::Resumed => "resumed",
                StageStatus::Reused => "reused",
                StageStatus::Loaded => "loaded",
                StageStatus::Missing => "missing",
            }
        ));
        let mut stages = self.stages.lock().map_err(|_| poisoned())?;
        stages.push(StageRecord {
            family: family.to_string(),
            stage: stage.to_string(),
            key: key.to_string(),
            status,
            seconds,
            work_seconds,
            detail: detail.to_string(),
        });
        // Keep the table's order whatever finished first: per family, data, models,
        // reference, meta-tests (a stable sort keeps MLP before ENN and the method order).
        let rank = |r: &StageRecord| match r.stage.split(' ').next() {
            Some("data") => 0,
            Some("model") => 1,
            Some("reference") => 2,
            _ => 3,
        };
        let fam_start = stages.iter().position(|r| r.family == family).unwrap_or(0);
        stages[fam_start..].sort_by_key(rank);
        Ok(())
    }

    /// Records a stage an earlier run finished (its `done.json` says how long it took).
    /// `done` (read from `marker`) when every file it seals is intact. Otherwise the damaged
    /// files and the marker are removed and the damage is noted: the caller computes the stage
    /// again, never using a truncated, changed or foreign file.
    fn trusted(&self, what: &str, marker: &Path, done: Done) -> RunnerResult<Option<Done>> {
        let dir = marker.parent().unwrap_or(Path::new("."));
        let bad = done.damaged(dir);
        if bad.is_empty() {
            return Ok(Some(done));
        }
        for p in bad.iter().chain([&marker.to_path_buf()]) {
            match std::fs::remove_file(p) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => {
                    return Err(RunnerError::File {
                        path: p.clone(),
                        message: format!("removing a damaged file: {e}"),
                    });
                }
            }
        }
        let names: Vec<String> = bad.iter().map(|p| p.display().to_string()).collect();
        self.observer().note(&format!(
            "{what}: {} does not match the checksum its stage recorded (truncated, changed or \
             copied from another run): computed again",
            names.join(", ")
        ));
        Ok(None)
    }

    fn record_reused(
        &self,
        family: &str,
        stage: &str,
        key: &str,
        started: Instant,
        done: &Done,
    ) -> RunnerResult<()> {
        let secs = started.elapsed().as_secs_f64();
        self.record(
            family,
            stage,
            key,
            StageStatus::Reused,
            secs,
            done.seconds,
            &done.detail,
        )
    }

    /// The engine of family `name`'s training stages under `cfg` (see [`TrainEngine`]): it must
    /// know the family.
    fn train_engine(&self, name: &str, cfg: &FamilyConfig) -> RunnerResult<TrainEngine<'_>> {
        match &cfg.transfer.train_backend {
            None => Ok(TrainEngine::Run(self.run.factory)),
            Some(b) if b == self.run.factory.backend() => Ok(TrainEngine::Run(self.run.factory)),
            Some(b) => {
                let f = crate::backends::factory(b)?;
                if !f.families().iter().any(|x| x == name) {
                    return Err(RunnerError::Config(format!(
                        "transfer.train_backend = {b}: the {b} backend has no family {name}"
                    )));
                }
                Ok(TrainEngine::Other(f))
            }
        }
    }

    fn task_records(&self, name: &str, tasks: &[MetaTask]) -> RunnerResult<Vec<TaskRecord>> {
        tasks
            .iter()
            .map(|t| {
                let built = self.run.factory.make(name, &t.params)?;
                Ok(TaskRecord {
                    name: t.name.clone(),
                    params: t.params.clone(),
                    model_hash: hex(built.model_hash),
                })
            })
            .collect()
    }
}
