//! The stage pipeline: data → models → reference policy → meta-test, each stage cached under a
//! key of what it depends on, then the reports.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::metatest::{EpisodeSpec, run_episode, run_reference_episode};
use super::report::{self, FamilyOutcome, TaskRecord};
use super::shard::{Scope, Shard, StageKind};
use super::store::{
    Layout, derive_seed, ensure_dir, load_dataset, policy_fingerprint, read_json, save_dataset,
    stage_key, write_json, write_text,
};
use super::{
    EnvFactory, EpisodeResult, FamilyConfig, FamilySpec, Method, MpcConfig, MpcPlanner, Observer,
    Provenance, ReferenceKind, RunConfig, RunnerError, RunnerResult,
};
use mac_rl::agent::Agent;
use mac_rl::data::{CollectConfig, Dataset, collect_policy, collect_random};
use mac_rl::meta::{ReptileConfig, reptile_train};
use mac_rl::model::{AdaptConfig, ModelConfig, NeuralModel};
use mac_rl::planner::{CemConfig, Mac, MacConfig, Planner, ShootingConfig};
use mac_rl::policy::{Policy, Sac, SacPolicy, TrainConfig, TrainEvent, evaluate};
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

/// Marker of a finished stage, with the wall time the work took.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Done {
    seconds: f64,
    #[serde(default)]
    detail: String,
}

/// Sidecar of a REPTILE checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct TrainProgress {
    iteration: usize,
    seconds: f64,
    losses: Vec<f32>,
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

/// A family's datasets, read from the cache only when a stage needs them (a meta-test shard
/// whose models are finished never does).
struct LazyData {
    dir: PathBuf,
    tasks: usize,
    dims: (usize, usize),
    data: OnceLock<Vec<Dataset>>,
}

impl LazyData {
    fn task_file(dir: &Path, i: usize) -> PathBuf {
        dir.join(format!("task{i}.safetensors"))
    }

    fn get(&self) -> RunnerResult<&[Dataset]> {
        if let Some(d) = self.data.get() {
            return Ok(d);
        }
        let (sd, ad) = self.dims;
        let loaded = (0..self.tasks)
            .map(|i| load_dataset(&Self::task_file(&self.dir, i), sd, ad))
            .collect::<RunnerResult<Vec<_>>>()?;
        Ok(self.data.get_or_init(move || loaded))
    }
}

fn poisoned() -> RunnerError {
    RunnerError::Config("internal: a stage panicked while recording".into())
}

fn hex(h: u64) -> String {
    format!("{h:016x}")
}

/// Which trained model a method runs on.
#[derive(Clone, Copy, PartialEq, Eq)]
enum ModelKind {
    Mlp,
    Enn,
}

impl ModelKind {
    fn name(self) -> &'static str {
        match self {
            ModelKind::Mlp => "mlp",
            ModelKind::Enn => "enn",
        }
    }

    fn stage(self) -> StageKind {
        match self {
            ModelKind::Mlp => StageKind::Mlp,
            ModelKind::Enn => StageKind::Enn,
        }
    }

    /// The MPC method that plans with this model (its planner drives aggregation rounds).
    fn method(self) -> Method {
        match self {
            ModelKind::Mlp => Method::Rmpc,
            ModelKind::Enn => Method::Fmpc,
        }
    }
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
        self.missing.lock().map_err(|_| poisoned())?.push(shard);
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

    fn family(&self, name: &str) -> RunnerResult<FamilyOutcome> {
        let cfg = self.run.config.resolve(name)?;
        let spec = self.run.factory.family(name)?;
        let fam = &spec.family;
        let n_train = fam.train.len();
        if n_train == 0 || fam.test.is_empty() {
            return Err(RunnerError::Config(format!(
                "family {name} has {n_train} training and {} test tasks; it needs at least one of each",
                fam.test.len()
            )));
        }
        if let Some(&bad) = cfg.test.tasks.iter().find(|&&t| t >= fam.test.len()) {
            return Err(RunnerError::Config(format!(
                "family {name}: test.tasks lists task {bad} but the family has {} test tasks (0..{})",
                fam.test.len(),
                fam.test.len()
            )));
        }
        if cfg.adapt.default_task >= n_train {
            return Err(RunnerError::Config(format!(
                "family {name}: adapt.default_task = {} but there are {n_train} training tasks",
                cfg.adapt.default_task
            )));
        }
        let reference_index = fam.reference_index();
        let methods = cfg.test.methods.clone();
        if methods.iter().any(|m| m.uses_reference_embedding()) && reference_index.is_none() {
            return Err(RunnerError::Config(format!(
                "family {name}: MAC needs the reference task `{}` among the training tasks (its \
                 embedding predicts the reference behaviour)",
                fam.reference.name
            )));
        }
        let train = self.task_records(name, &fam.train)?;
        let test = self.task_records(name, &fam.test)?;
        let reference = self
            .task_records(name, std::slice::from_ref(&fam.reference))?
            .remove(0);

        if let Scope::Shard(s) = self.scope {
            if let Some(m) = s.method.filter(|m| !methods.contains(m)) {
                return Err(RunnerError::Config(format!(
                    "--method {}: family {name} runs {}",
                    m.as_str(),
                    methods
                        .iter()
                        .map(|m| m.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
            if let Some(t) = s.task.filter(|t| *t >= fam.test.len()) {
                return Err(RunnerError::Config(format!(
                    "--task {t}: family {name} has {} test tasks",
                    fam.test.len()
                )));
            }
            if let Some(seed) = s.seed.filter(|x| !cfg.test.env_seeds().contains(x)) {
                return Err(RunnerError::Config(format!(
                    "--seed {seed}: family {name} runs seeds {:?}",
                    cfg.test.env_seeds()
                )));
            }
        }
        let scope = self.scope;
        // Only the models read the data (the reference alone needs none).
        let needs_data = methods.iter().any(|m| m.uses_enn() || m.uses_mlp());
        let data = if needs_data && scope.visits(StageKind::Data, &methods) {
            Some(self.data_stage(name, &spec, &cfg, &train)?)
        } else {
            None
        };
        // The two REPTILE models and the SAC reference do not depend on each other: all three
        // train side by side on rayon's pool (results do not depend on the thread count).
        type Models = BTreeMap<&'static str, (Option<NeuralModel>, String)>;
        type Trained = Option<(&'static str, (Option<NeuralModel>, String))>;
        let train_models = || -> RunnerResult<Models> {
            let mut models = BTreeMap::new();
            let Some((data, data_key)) = &data else {
                return Ok(models);
            };
            let train = |kind: ModelKind| -> RunnerResult<Trained> {
                let needed = methods.iter().any(|m| match kind {
                    ModelKind::Mlp => m.uses_mlp(),
                    ModelKind::Enn => m.uses_enn(),
                });
                if !(needed && scope.visits(kind.stage(), &methods)) {
                    return Ok(None);
                }
                let (mut model, key) = self.model_stage(name, &spec, &cfg, kind, data, data_key)?;
                if let Some(model) = &mut model {
                    *model.adapt_config_mut() = cfg.adapt.clone();
                }
                Ok(Some((kind.name(), (model, key))))
            };
            let (mlp, enn) = rayon::join(|| train(ModelKind::Mlp), || train(ModelKind::Enn));
            for (kind, trained) in [mlp?, enn?].into_iter().flatten() {
                models.insert(kind, trained);
            }
            Ok(models)
        };
        let train_reference = || {
            if methods.iter().any(|m| m.uses_reference())
                && scope.visits(StageKind::Reference, &methods)
            {
                self.reference_stage(name, &spec, &cfg, &reference)
                    .map(Some)
            } else {
                Ok(None)
            }
        };
        let (models, reference_policy) = rayon::join(train_models, train_reference);
        let (models, reference_policy) = (models?, reference_policy?);
        drop(data);
        let tasks: Vec<usize> = if cfg.test.tasks.is_empty() {
            (0..fam.test.len()).collect()
        } else {
            cfg.test.tasks.clone()
        };
        let mut episodes: BTreeMap<Method, Vec<EpisodeResult>> = BTreeMap::new();
        for &method in &methods {
            if !scope.visits(StageKind::Metatest, &methods) || !scope.covers_episode_of(method) {
                continue;
            }
            // The reference alone runs without a model; its episodes are keyed by the
            // reference's own key (in the planner part).
            let (model, model_key) = if method.uses_enn() || method.uses_mlp() {
                let kind = if method.uses_enn() {
                    ModelKind::Enn
                } else {
                    ModelKind::Mlp
                };
                let Some((model, model_key)) = models.get(kind.name()) else {
                    return Err(RunnerError::Config(format!(
                        "internal: no {} model for {method}",
                        kind.name()
                    )));
                };
                (model.as_ref(), model_key.as_str())
            } else {
                (None, "")
            };
            let eps = self.metatest_stage(
                name,
                &spec,
                &cfg,
                method,
                model,
                model_key,
                reference_policy.as_ref(),
                reference_index.unwrap_or(0),
                &tasks,
                &test,
            )?;
            if !eps.is_empty() {
                episodes.insert(method, eps);
            }
        }
        let stage_keys = self
            .stages
            .lock()
            .map_err(|_| poisoned())?
            .iter()
            .filter(|s| s.family == name)
            .map(|s| (s.stage.clone(), s.key.clone()))
            .collect();
        Ok(FamilyOutcome {
            name: name.to_string(),
            config: cfg,
            task_name: spec.task.name().to_string(),
            train,
            test,
            reference,
            reference_index,
            tasks,
            episodes,
            has_posture: false,
            stage_keys,
        }
        .with_posture_flag())
    }

    fn data_stage(
        &self,
        name: &str,
        spec: &FamilySpec,
        cfg: &FamilyConfig,
        train: &[TaskRecord],
    ) -> RunnerResult<(LazyData, String)> {
        let started = Instant::now();
        let (sd, ad) = (spec.task.observation_dim(), spec.task.action_dim());
        let pd = &cfg.policy_data;
        // The policy's files count only when rollouts use it; the key is unchanged when off.
        let policy_data = match (&pd.policy, pd.rollouts) {
            (Some(path), n) if n > 0 => Some((path.as_path(), pd, policy_fingerprint(path)?)),
            _ => None,
        };
        let key = stage_key(&(
            "data",
            self.run.factory.backend(),
            name,
            spec.task.name(),
            sd,
            ad,
            &cfg.data,
            train,
            (
                &self.run.provenance.code.version,
                &self.run.provenance.code.data,
            ),
            policy_data.as_ref().map(|(_, pd, fp)| (pd, fp)),
        ))?;
        let dir = self.layout.stage(name, "data", &key);
        let done_path = dir.join("done.json");
        let task_file = |i: usize| LazyData::task_file(&dir, i);
        let lazy = LazyData {
            dir: dir.clone(),
            tasks: train.len(),
            dims: (sd, ad),
            data: OnceLock::new(),
        };
        if let Some(done) = read_json::<Done>(&done_path)? {
            self.record_reused(name, "data", &key, started, &done)?;
            return Ok((lazy, key));
        }
        if self.scope.survey() {
            self.record_missing(Shard::stage(StageKind::Data, name), "data", &key)?;
            return Ok((lazy, key));
        }
        ensure_dir(&dir)?;
        let policy = match &policy_data {
            Some((path, pd, _)) => {
                let p = SacPolicy::load(path).map_err(|e| RunnerError::File {
                    path: path.to_path_buf(),
                    message: format!("policy_data.policy: {e}"),
                })?;
                Some((p, pd.rollouts, pd.noise))
            }
            None => None,
        };
        let extra = policy.as_ref().map_or(0, |(_, n, _)| *n);
        let per_task = (cfg.data.rollouts + extra) as u64;
        let bar = self
            .observer()
            .stage(&format!("{name} · data"), per_task * train.len() as u64);
        let mut data = Vec::with_capacity(train.len());
        let mut resumed = false;
        let mut work = 0.0;
        for (i, t) in train.iter().enumerate() {
            let path = task_file(i);
            let side = dir.join(format!("task{i}.json"));
            if let (true, Some(done)) = (path.exists(), read_json::<Done>(&side)?) {
                data.push(load_dataset(&path, sd, ad)?);
                work += done.seconds;
                resumed = true;
                bar.set((i as u64 + 1) * per_task);
                continue;
            }
            self.check_interrupt()?;
            let t0 = Instant::now();
            bar.message(&t.name);
            let mut built = self.run.factory.make(name, &t.params)?;
            let collect = CollectConfig {
                seed: derive_seed(cfg.data.seed, &[i as u64]),
                ..cfg.data.clone()
            };
            let env_err = |source| RunnerError::Env {
                family: name.to_string(),
                task: t.name.clone(),
                source: Box::new(source),
            };
            let mut d = collect_random(built.env.as_mut(), &collect, |r, _| {
                bar.set(i as u64 * per_task + r as u64);
            })
            .map_err(env_err)?;
            if let Some((policy, rollouts, noise)) = &policy {
                let collect = CollectConfig {
                    rollouts: *rollouts,
                    seed: derive_seed(cfg.data.seed, &[i as u64, 1]),
                    ..cfg.data.clone()
                };
                let done = cfg.data.rollouts as u64;
                let p = collect_policy(built.env.as_mut(), policy, *noise, &collect, |r, _| {
                    bar.set(i as u64 * per_task + done + r as u64);
                })
                .map_err(env_err)?;
                d.extend(&p);
            }
            save_dataset(&path, &d)?;
            let secs = t0.elapsed().as_secs_f64();
            work += secs;
            write_json(
                &side,
                &Done {
                    seconds: secs,
                    detail: format!("{} transitions", d.len()),
                },
            )?;
            data.push(d);
        }
        let total: usize = data.iter().map(Dataset::len).sum();
        bar.finish(&format!("{total} transitions"));
        write_json(
            &done_path,
            &Done {
                seconds: work,
                detail: format!("{total} transitions"),
            },
        )?;
        let status = if resumed {
            StageStatus::Resumed
        } else {
            StageStatus::Computed
        };
        let secs = started.elapsed().as_secs_f64();
        self.record(
            name,
            "data",
            &key,
            status,
            secs,
            work,
            &format!("{total} transitions"),
        )?;
        let _ = lazy.data.set(data);
        Ok((lazy, key))
    }

    #[allow(clippy::too_many_arguments)]
    fn model_stage(
        &self,
        name: &str,
        spec: &FamilySpec,
        cfg: &FamilyConfig,
        kind: ModelKind,
        data: &LazyData,
        data_key: &str,
    ) -> RunnerResult<(Option<NeuralModel>, String)> {
        let started = Instant::now();
        let stage = format!("model {}", kind.name());
        let mcfg = ModelConfig {
            embedding_dim: match kind {
                ModelKind::Mlp => 0,
                ModelKind::Enn => cfg.model.embedding_dim,
            },
            adapt: AdaptConfig::default(),
            ..cfg.model.clone()
        };
        let code = &self.run.provenance.code;
        let ag = &cfg.aggregate;
        let mpc = mpc_of(cfg, kind.method())?;
        let base = (
            "model",
            data_key,
            kind.name(),
            &mcfg,
            &cfg.reptile,
            (&code.version, &code.model),
        );
        // Without aggregation the key is what it was before aggregation existed. With it, the
        // planner, the adaptation and all their code shape the data.
        let key = if ag.rounds == 0 {
            stage_key(&base)?
        } else {
            stage_key(&(base, ag, mpc.planner(mpc.seed), &cfg.adapt, &code.metatest))?
        };
        let dir = self
            .layout
            .stage(name, &format!("model-{}", kind.name()), &key);
        let final_path = dir.join("model.safetensors");
        let done_path = dir.join("done.json");
        if let Some(done) = read_json::<Done>(&done_path)? {
            let model = if self.scope.survey() {
                None
            } else {
                Some(NeuralModel::load(&final_path)?)
            };
            self.record_reused(name, &stage, &key, started, &done)?;
            return Ok((model, key));
        }
        if self.scope.survey() {
            self.record_missing(Shard::stage(kind.stage(), name), &stage, &key)?;
            return Ok((None, key));
        }
        let data = data.get()?;
        ensure_dir(&dir)?;
        let (sd, ad) = (spec.task.observation_dim(), spec.task.action_dim());
        let latest = latest_checkpoint(&dir)?;
        let round = if ag.rounds > 0 {
            latest_round(&dir)?
        } else {
            None
        };
        let (mut model, start, mut losses, prior) = match (&round, &latest) {
            (Some((_, path)), _) => {
                let p: TrainProgress =
                    read_json(&path.with_extension("json"))?.ok_or_else(|| RunnerError::File {
                        path: path.clone(),
                        message: "aggregation round without its progress file".into(),
                    })?;
                (
                    NeuralModel::load(path)?,
                    cfg.reptile.iterations,
                    p.losses,
                    p.seconds,
                )
            }
            (None, Some((iter, path))) => {
                let p: TrainProgress =
                    read_json(&path.with_extension("json"))?.unwrap_or(TrainProgress {
                        iteration: *iter,
                        seconds: 0.0,
                        losses: Vec::new(),
                    });
                (NeuralModel::load(path)?, *iter, p.losses, p.seconds)
            }
            (None, None) => (
                NeuralModel::new(sd, ad, data.len(), mcfg)?,
                0,
                Vec::new(),
                0.0,
            ),
        };
        let total = cfg.reptile.iterations;
        let bar = self.observer().stage(
            &format!("{name} · REPTILE {}", kind.name().to_uppercase()),
            total as u64,
        );
        bar.set(start as u64);
        let every = cfg.checkpoints.reptile_every;
        let keep_all = cfg.checkpoints.keep_reptile;
        let t0 = Instant::now();
        let mut failure: Option<RunnerError> = None;
        let mut interrupted = false;
        let observer = self.observer();
        // Resuming an aggregation round: meta-training itself is done.
        let meta_done = round.is_some();
        if !meta_done {
            reptile_train(&mut model, data, &cfg.reptile, start, |m, p| {
                losses.push(p.loss);
                bar.set(p.iteration as u64);
                if p.iteration % 10 == 0 || p.iteration == p.iterations {
                    bar.message(&format!("loss {:.4}", p.loss));
                }
                let stop = observer.interrupted();
                let due = every > 0 && p.iteration % every == 0 && p.iteration < p.iterations;
                if due || (stop && p.iteration < p.iterations) {
                    let path = dir.join(format!("partial-{:09}.safetensors", p.iteration));
                    let progress = TrainProgress {
                        iteration: p.iteration,
                        seconds: prior + t0.elapsed().as_secs_f64(),
                        losses: losses.clone(),
                    };
                    let saved = m
                        .save(&path)
                        .map_err(RunnerError::from)
                        .and_then(|()| write_json(&path.with_extension("json"), &progress))
                        .and_then(|()| {
                            if keep_all {
                                Ok(())
                            } else {
                                prune_checkpoints(&dir, p.iteration)
                            }
                        });
                    if let Err(e) = saved {
                        failure = Some(e);
                        return false;
                    }
                }
                if stop {
                    interrupted = true;
                    return false;
                }
                true
            })?;
        }
        if let Some(e) = failure {
            return Err(e);
        }
        if interrupted {
            return Err(RunnerError::Interrupted);
        }
        let last = losses.last().copied().unwrap_or(f32::NAN);
        bar.finish(&format!("final loss {last:.4}"));
        if ag.rounds > 0 {
            let first = match round {
                Some((r, _)) => r + 1,
                None => {
                    // Meta-training is round 0: an interruption later does not repeat it.
                    let path = dir.join(round_file(0));
                    model.save(&path)?;
                    write_json(
                        &path.with_extension("json"),
                        &TrainProgress {
                            iteration: total,
                            seconds: prior + t0.elapsed().as_secs_f64(),
                            losses: losses.clone(),
                        },
                    )?;
                    1
                }
            };
            let spent = || prior + t0.elapsed().as_secs_f64();
            self.aggregate(
                (name, spec, cfg, kind),
                &mut model,
                data,
                &dir,
                first,
                &spent,
                &mut losses,
            )?;
        }
        let work = prior + t0.elapsed().as_secs_f64();
        let last = losses.last().copied().unwrap_or(f32::NAN);
        model.save(&final_path)?;
        write_json(
            &dir.join("losses.json"),
            &TrainProgress {
                iteration: total + ag.rounds * ag.iterations,
                seconds: work,
                losses,
            },
        )?;
        write_json(
            &done_path,
            &Done {
                seconds: work,
                detail: format!("final inner loss {last}"),
            },
        )?;
        if !keep_all {
            prune_checkpoints(&dir, usize::MAX)?;
        }
        let status = if start > 0 {
            StageStatus::Resumed
        } else {
            StageStatus::Computed
        };
        let secs = started.elapsed().as_secs_f64();
        self.record(
            name,
            &stage,
            &key,
            status,
            secs,
            work,
            &format!("final inner loss {last}"),
        )?;
        Ok((Some(model), key))
    }

    /// Data aggregation rounds `first..=rounds` of the model stage ([`crate::AggregateConfig`]): the
    /// model's planner on every training task, its transitions added to the data, REPTILE
    /// continued. Each task's rollouts and each round's model are saved as they finish, so an
    /// interruption loses at most one task's rollouts or one round's training.
    #[allow(clippy::too_many_arguments)]
    fn aggregate(
        &self,
        (name, spec, cfg, kind): (&str, &FamilySpec, &FamilyConfig, ModelKind),
        model: &mut NeuralModel,
        data: &[Dataset],
        dir: &Path,
        first: usize,
        spent: &dyn Fn() -> f64,
        losses: &mut Vec<f32>,
    ) -> RunnerResult<()> {
        let ag = &cfg.aggregate;
        let mpc = mpc_of(cfg, kind.method())?;
        let (sd, ad) = (spec.task.observation_dim(), spec.task.action_dim());
        let tasks = spec.family.train.len();
        let mut data = data.to_vec();
        let per_round = (tasks * ag.rollouts + ag.iterations) as u64;
        let bar = self.observer().stage(
            &format!("{name} · aggregate {}", kind.name().to_uppercase()),
            ag.rounds as u64 * per_round,
        );
        bar.set((first as u64 - 1) * per_round);
        // The planner adapts as in a meta-test; the saved model keeps its own settings.
        let saved_adapt = model.adapt_config_mut().clone();
        *model.adapt_config_mut() = cfg.adapt.clone();
        let add = |data: &mut [Dataset], i: usize, d: &Dataset| {
            for _ in 0..ag.repeat {
                data[i].extend(d);
            }
        };
        for r in 1..first {
            for i in 0..tasks {
                let d = load_dataset(&dir.join(format!("round{r}-task{i}.safetensors")), sd, ad)?;
                add(&mut data, i, &d);
            }
        }
        for r in first..=ag.rounds {
            let base = (r as u64 - 1) * per_round;
            for (i, t) in spec.family.train.iter().enumerate() {
                let path = dir.join(format!("round{r}-task{i}.safetensors"));
                let d = if path.exists() {
                    load_dataset(&path, sd, ad)?
                } else {
                    self.check_interrupt()?;
                    bar.message(&format!("round {r}, {}", t.name));
                    let seed = derive_seed(ag.seed, &[r as u64, i as u64]);
                    let mut planner = mpc.build(seed, spec.task.clone())?;
                    let mut built = self.run.factory.make(name, &t.params)?;
                    let mut agent = Agent::new(&*model, planner.as_mut(), cfg.adapt.window);
                    let collect = CollectConfig {
                        rollouts: ag.rollouts,
                        rollout_len: ag.rollout_len,
                        seed,
                        hold: 1,
                    };
                    let done = base + (i * ag.rollouts) as u64;
                    let d = agent
                        .collect(built.env.as_mut(), &collect, |k, _| {
                            bar.set(done + k as u64)
                        })
                        .map_err(|source| RunnerError::Agent {
                            family: name.to_string(),
                            method: kind.method(),
                            task: i,
                            seed,
                            source: Box::new(source),
                        })?;
                    save_dataset(&path, &d)?;
                    d
                };
                add(&mut data, i, &d);
            }
            let reptile = ReptileConfig {
                iterations: ag.iterations,
                ..cfg.reptile.clone()
            };
            let observer = self.observer();
            let start = base + (tasks * ag.rollouts) as u64;
            let mut interrupted = false;
            let more = reptile_train(model, &data, &reptile, 0, |_, p| {
                bar.set(start + p.iteration as u64);
                if p.iteration % 10 == 0 {
                    bar.message(&format!("round {r}, loss {:.4}", p.loss));
                }
                interrupted = observer.interrupted();
                !interrupted
            })?;
            if interrupted {
                return Err(RunnerError::Interrupted);
            }
            losses.extend(more);
            let path = dir.join(round_file(r));
            // The round's model is saved with the stage's own adaptation settings.
            let mut saved = model.clone();
            *saved.adapt_config_mut() = saved_adapt.clone();
            saved.save(&path)?;
            write_json(
                &path.with_extension("json"),
                &TrainProgress {
                    iteration: cfg.reptile.iterations + r * ag.iterations,
                    seconds: spent(),
                    losses: losses.clone(),
                },
            )?;
        }
        *model.adapt_config_mut() = saved_adapt;
        let last = losses.last().copied().unwrap_or(f32::NAN);
        bar.finish(&format!("{} rounds, final loss {last:.4}", ag.rounds));
        Ok(())
    }

    fn reference_stage(
        &self,
        name: &str,
        spec: &FamilySpec,
        cfg: &FamilyConfig,
        reference: &TaskRecord,
    ) -> RunnerResult<(Option<Arc<dyn Policy>>, String)> {
        let started = Instant::now();
        let rc = &cfg.reference;
        // Evaluation settings do not change the policy, so they are not part of the key.
        let parts = (
            "reference",
            self.run.factory.backend(),
            name,
            spec.task.name(),
            reference,
            (rc.kind, &rc.load, rc.steps, &rc.sac),
            (
                &self.run.provenance.code.version,
                &self.run.provenance.code.reference,
            ),
        );
        // A loaded policy's files are part of the key (a replaced file recomputes the
        // meta-tests); a trained one keeps the key it always had, so its cache stays valid.
        let key = match (rc.kind, &rc.load) {
            (ReferenceKind::Sac, Some(path)) => stage_key(&(parts, policy_fingerprint(path)?))?,
            _ => stage_key(&parts)?,
        };
        let fail = |message: String| RunnerError::Reference {
            family: name.to_string(),
            message,
        };
        if self.scope.survey() {
            match (rc.kind, &rc.load) {
                (ReferenceKind::Sac, None) => {
                    let dir = self.layout.stage(name, "reference", &key);
                    match read_json::<Done>(&dir.join("done.json"))? {
                        Some(done) => {
                            self.record_reused(name, "reference", &key, started, &done)?
                        }
                        None => self.record_missing(
                            Shard::stage(StageKind::Reference, name),
                            "reference",
                            &key,
                        )?,
                    }
                }
                (kind, load) => {
                    let detail = match (kind, load) {
                        (ReferenceKind::Sac, Some(path)) => {
                            format!("SAC policy loaded from {}", path.display())
                        }
                        _ => "built-in controller".to_string(),
                    };
                    let status = StageStatus::Loaded;
                    self.record(name, "reference", &key, status, 0.0, 0.0, &detail)?;
                }
            }
            return Ok((None, key));
        }
        let (policy, status, work, detail): (Arc<dyn Policy>, _, _, _) = match (rc.kind, &rc.load) {
            (ReferenceKind::Builtin, _) => {
                let p = self.run.factory.builtin_reference(name).ok_or_else(|| {
                    fail(format!(
                        "the {} backend has no built-in reference controller for {name}; \
                         use reference.kind = \"sac\"",
                        self.run.factory.backend()
                    ))
                })?;
                (
                    p,
                    StageStatus::Loaded,
                    0.0,
                    "built-in controller".to_string(),
                )
            }
            (ReferenceKind::Sac, Some(path)) => {
                let p = SacPolicy::load(path).map_err(|e| fail(e.to_string()))?;
                let detail = format!("SAC policy loaded from {}", path.display());
                (
                    Arc::new(p) as Arc<dyn Policy>,
                    StageStatus::Loaded,
                    0.0,
                    detail,
                )
            }
            (ReferenceKind::Sac, None) => {
                let (p, status, work, detail) = self
                    .train_sac(name, cfg, reference, &key)
                    .map_err(|e| match e {
                        RunnerError::Interrupted => e,
                        RunnerError::Reference { .. } => e,
                        other => fail(other.to_string()),
                    })?;
                (Arc::new(p) as Arc<dyn Policy>, status, work, detail)
            }
        };
        if policy.observation_dim() != spec.task.observation_dim()
            || policy.action_dim() != spec.task.action_dim()
        {
            return Err(fail(format!(
                "the policy maps {} → {} values but the task has {} observations and {} actions",
                policy.observation_dim(),
                policy.action_dim(),
                spec.task.observation_dim(),
                spec.task.action_dim()
            )));
        }
        let secs = started.elapsed().as_secs_f64();
        self.record(name, "reference", &key, status, secs, work, &detail)?;
        Ok((Some(policy), key))
    }

    /// Trains SAC on the reference task (resuming its checkpoint), then evaluates it.
    fn train_sac(
        &self,
        name: &str,
        cfg: &FamilyConfig,
        reference: &TaskRecord,
        key: &str,
    ) -> RunnerResult<(SacPolicy, StageStatus, f64, String)> {
        let rc = &cfg.reference;
        let fail = |message: String| RunnerError::Reference {
            family: name.to_string(),
            message,
        };
        let dir = self.layout.stage(name, "reference", key);
        let sac_dir = dir.join("sac");
        let done_path = dir.join("done.json");
        let progress_path = dir.join("progress.json");
        if let Some(done) = read_json::<Done>(&done_path)? {
            let p = SacPolicy::load(&sac_dir).map_err(|e| fail(e.to_string()))?;
            return Ok((p, StageStatus::Reused, done.seconds, done.detail));
        }
        ensure_dir(&sac_dir)?;
        let mut built = self.run.factory.make(name, &reference.params)?;
        let env = built.env.as_mut();
        let mut sac = Sac::resume_or_new(
            &sac_dir,
            env.observation_dim(),
            env.action_space(),
            rc.sac.clone(),
        )
        .map_err(|e| fail(e.to_string()))?;
        let start = sac.step();
        let prior = read_json::<Done>(&progress_path)?.map_or(0.0, |d| d.seconds);
        let tc = TrainConfig {
            total_steps: rc.steps,
            checkpoint_every: cfg.checkpoints.sac_every,
            checkpoint_dir: Some(sac_dir.clone()),
            save_replay: rc.save_replay,
            eval_every: 0,
            ..TrainConfig::default()
        };
        let observer = self.observer();
        let bar = observer.stage(&format!("{name} · SAC reference"), rc.steps as u64);
        bar.set(start as u64);
        let t0 = Instant::now();
        let mut interrupted = false;
        let mut last = String::new();
        let mut write_err = None;
        sac.train(env, &tc, |ev| {
            match ev {
                TrainEvent::Step { step, .. } => {
                    bar.set(*step as u64);
                    if observer.interrupted() {
                        interrupted = true;
                        return ControlFlow::Break(());
                    }
                }
                TrainEvent::Episode(rec) => {
                    last = format!("episode {} return {:.1}", rec.episode, rec.total_reward);
                    bar.message(&last);
                }
                TrainEvent::Checkpoint { step, .. } => {
                    let done = Done {
                        seconds: prior + t0.elapsed().as_secs_f64(),
                        detail: format!("checkpoint at step {step}"),
                    };
                    if let Err(e) = write_json(&progress_path, &done) {
                        write_err = Some(e);
                        return ControlFlow::Break(());
                    }
                }
                _ => {}
            }
            ControlFlow::Continue(())
        })
        .map_err(|e| fail(e.to_string()))?;
        if let Some(e) = write_err {
            return Err(e);
        }
        let work = prior + t0.elapsed().as_secs_f64();
        if interrupted {
            // Keep what was learnt since the last periodic checkpoint.
            sac.save_with(&sac_dir, rc.save_replay)
                .map_err(|e| fail(e.to_string()))?;
            write_json(
                &progress_path,
                &Done {
                    seconds: work,
                    detail: format!("interrupted at step {}", sac.step()),
                },
            )?;
            return Err(RunnerError::Interrupted);
        }
        let policy = sac.policy().map_err(|e| fail(e.to_string()))?;
        let detail = if rc.eval_episodes > 0 {
            let returns = evaluate(
                &policy,
                env,
                rc.eval_episodes,
                derive_seed(rc.sac.seed, &[0xE7A1]),
                rc.eval_max_steps,
            )
            .map_err(|e| fail(e.to_string()))?;
            let mean = returns.iter().sum::<f64>() / returns.len().max(1) as f64;
            format!(
                "SAC {} steps; deterministic return in the reference task {mean:.1} (episodes {:?})",
                rc.steps,
                returns
                    .iter()
                    .map(|r| format!("{r:.1}"))
                    .collect::<Vec<_>>()
            )
        } else {
            format!("SAC {} steps", rc.steps)
        };
        bar.finish(&detail);
        write_json(
            &done_path,
            &Done {
                seconds: work,
                detail: detail.clone(),
            },
        )?;
        let status = if start > 0 {
            StageStatus::Resumed
        } else {
            StageStatus::Computed
        };
        Ok((policy, status, work, detail))
    }

    #[allow(clippy::too_many_arguments)]
    fn metatest_stage(
        &self,
        name: &str,
        spec: &FamilySpec,
        cfg: &FamilyConfig,
        method: Method,
        model: Option<&NeuralModel>,
        model_key: &str,
        reference: Option<&(Option<Arc<dyn Policy>>, String)>,
        reference_index: usize,
        tasks: &[usize],
        test: &[TaskRecord],
    ) -> RunnerResult<Vec<EpisodeResult>> {
        // Random shooting serialises as it did before CEM was offered: its key changes only
        // with the code fingerprint, like every other stage.
        #[derive(Serialize)]
        enum PlannerKey<'a> {
            Shooting(&'a ShootingConfig),
            Mac(&'a MacConfig, &'a str),
            Cem(&'a CemConfig),
            Reference(&'a str),
        }
        let started = Instant::now();
        // RMPC and FMPC do not read it.
        let mac_cfg = cfg.mac_config(method).unwrap_or(&cfg.mac);
        let mpc = cfg.mpc_config(method);
        let mpc_key = mpc.map(|m| m.planner(m.seed));
        let reference_key = reference.map(|r| r.1.as_str()).unwrap_or_default();
        let planner_key = match &mpc_key {
            Some(MpcPlanner::Shooting(s)) => PlannerKey::Shooting(s),
            Some(MpcPlanner::Cem(c)) => PlannerKey::Cem(c),
            None if method == Method::Reference => PlannerKey::Reference(reference_key),
            None => PlannerKey::Mac(mac_cfg, reference_key),
        };
        // The reference alone does not adapt: the adaptation settings do not shape it.
        let adapt = (method != Method::Reference).then_some(&cfg.adapt);
        let key = stage_key(&(
            "metatest",
            method,
            model_key,
            planner_key,
            adapt,
            cfg.test.steps_per_task,
            test,
            (
                &self.run.provenance.code.version,
                &self.run.provenance.code.metatest,
            ),
        ))?;
        let stage = format!("meta-test {}", method.as_str());
        let dir = self
            .layout
            .stage(name, &format!("metatest-{}", method.as_str()), &key);
        let survey = self.scope.survey();
        if !survey {
            ensure_dir(&dir)?;
        }
        let seeds = cfg.test.env_seeds();
        let steps = cfg.test.steps_per_task;
        let total = (tasks.len() * seeds.len() * steps) as u64;
        let bar = self
            .observer()
            .stage(&format!("{name} · meta-test {}", method.label()), total);
        // First the episodes an earlier run finished, then the others in parallel: episodes are
        // independent and seeded by (task, seed), so the results do not depend on the schedule.
        let mut slots: Vec<Option<EpisodeResult>> = Vec::new();
        let mut pending = Vec::new();
        let mut work = 0.0;
        let mut reused = 0usize;
        let mut missing = Vec::new();
        for &t in tasks {
            for &seed in &seeds {
                if !self.scope.covers_episode(method, t, seed) {
                    continue;
                }
                let path = dir.join(format!("task{t}-seed{seed}.json"));
                match read_json::<EpisodeResult>(&path)? {
                    Some(ep) if ep.rewards.len() == steps => {
                        work += ep.seconds;
                        reused += 1;
                        slots.push(Some(ep));
                    }
                    _ if survey => missing.push(Shard::episode(name, method, t, seed)),
                    _ => {
                        pending.push((slots.len(), t, seed, path));
                        slots.push(None);
                    }
                }
            }
        }
        if !missing.is_empty() {
            let detail = format!("{reused} of {} episodes finished", reused + missing.len());
            self.missing.lock().map_err(|_| poisoned())?.extend(missing);
            let secs = started.elapsed().as_secs_f64();
            self.record(
                name,
                &stage,
                &key,
                StageStatus::Missing,
                secs,
                work,
                &detail,
            )?;
            self.episodes_reused.fetch_add(reused, Ordering::Relaxed);
            return Ok(slots.into_iter().flatten().collect());
        }
        let done_steps = std::sync::atomic::AtomicU64::new((reused * steps) as u64);
        bar.set(done_steps.load(std::sync::atomic::Ordering::Relaxed));
        let this = self;
        let episode = |&(_, t, seed, ref path): &(usize, usize, u64, PathBuf)| {
            this.check_interrupt()?;
            let mt = &spec.family.test[t];
            let planner_seed = derive_seed(mpc.map_or(mac_cfg.seed, |m| m.seed), &[t as u64, seed]);
            let policy = || match reference {
                Some((Some(policy), _)) => Ok(policy),
                _ => Err(RunnerError::Config(format!(
                    "internal: {method} without a reference policy"
                ))),
            };
            let built = this.run.factory.make(name, &mt.params)?;
            bar.message(&format!("task {t} ({}) seed {seed}", mt.name));
            let ep_spec = EpisodeSpec {
                family: name,
                method,
                task: (t, &mt.name),
                seed,
                planner_seed,
                steps,
                window: cfg.adapt.window,
            };
            let mut running = 0.0;
            let on_step = |i: usize, r: f64| {
                running += r;
                let pos = done_steps.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                bar.set(pos);
                if i % 25 == 24 {
                    bar.message(&format!(
                        "task {t} seed {seed}: step {} reward so far {running:.1}",
                        i + 1
                    ));
                }
            };
            if method == Method::Reference {
                let ep = run_reference_episode(
                    &ep_spec,
                    built,
                    this.run.factory,
                    policy()?.as_ref(),
                    on_step,
                )?;
                write_json(path, &ep)?;
                return Ok(ep);
            }
            let Some(model) = model else {
                return Err(RunnerError::Config(format!(
                    "internal: no model for {method}"
                )));
            };
            let mut planner: Box<dyn Planner> = match method {
                Method::Mac | Method::MacPaper => Box::new(Mac::for_model(
                    MacConfig {
                        seed: planner_seed,
                        ..mac_cfg.clone()
                    },
                    spec.task.clone(),
                    policy()?.clone(),
                    model,
                    reference_index,
                )?),
                _ => mpc_of(cfg, method)?.build(planner_seed, spec.task.clone())?,
            };
            let ep = run_episode(
                &ep_spec,
                built,
                this.run.factory,
                model,
                spec.task.as_ref(),
                planner.as_mut(),
                on_step,
            )?;
            write_json(path, &ep)?;
            Ok(ep)
        };
        let results: Vec<RunnerResult<EpisodeResult>> = pending.par_iter().map(episode).collect();
        let computed = pending.len();
        for ((slot, ..), result) in pending.iter().zip(results) {
            let ep = result?;
            work += ep.seconds;
            slots[*slot] = Some(ep);
        }
        let out: Vec<EpisodeResult> = slots.into_iter().flatten().collect();
        let totals: f64 = out.iter().map(EpisodeResult::total).sum();
        bar.finish(&format!("{} episodes, total reward {totals:.1}", out.len()));
        self.episodes_computed
            .fetch_add(computed, Ordering::Relaxed);
        self.episodes_reused.fetch_add(reused, Ordering::Relaxed);
        let status = match (computed, reused) {
            (0, _) => StageStatus::Reused,
            (_, 0) => StageStatus::Computed,
            _ => StageStatus::Resumed,
        };
        let secs = started.elapsed().as_secs_f64();
        let steps_run: usize = out.iter().map(|e| e.rewards.len()).sum();
        let detail = format!(
            "{} episodes, total reward {totals:.1}, {:.1} ms per control step",
            out.len(),
            1e3 * work / steps_run.max(1) as f64
        );
        self.record(name, &stage, &key, status, secs, work, &detail)?;
        Ok(out)
    }
}

/// The REPTILE checkpoint with the most iterations in `dir`, if any.
/// The model file of aggregation round `r` (round 0: meta-training alone).
fn round_file(r: usize) -> String {
    format!("round-{r:04}.safetensors")
}

/// The last aggregation round whose model and progress were saved.
fn latest_round(dir: &Path) -> RunnerResult<Option<(usize, PathBuf)>> {
    let mut best = None;
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(None);
    };
    for e in entries.flatten() {
        let p = e.path();
        let Some(r) = p
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_prefix("round-")?.strip_suffix(".safetensors"))
            .and_then(|n| n.parse::<usize>().ok())
        else {
            continue;
        };
        if p.with_extension("json").exists() && best.as_ref().is_none_or(|(b, _)| r > *b) {
            best = Some((r, p));
        }
    }
    Ok(best)
}

fn latest_checkpoint(dir: &Path) -> RunnerResult<Option<(usize, PathBuf)>> {
    let mut best: Option<(usize, PathBuf)> = None;
    for (iter, path) in checkpoints(dir)? {
        if best.as_ref().is_none_or(|(b, _)| iter > *b) {
            best = Some((iter, path));
        }
    }
    Ok(best)
}

fn checkpoints(dir: &Path) -> RunnerResult<Vec<(usize, PathBuf)>> {
    let rd = match std::fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => {
            return Err(RunnerError::File {
                path: dir.to_path_buf(),
                message: e.to_string(),
            });
        }
    };
    let mut out = Vec::new();
    for entry in rd.flatten() {
        let path = entry.path();
        let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
            continue;
        };
        if let Some(iter) = name
            .strip_prefix("partial-")
            .and_then(|r| r.strip_suffix(".safetensors"))
            .and_then(|n| n.parse::<usize>().ok())
        {
            out.push((iter, path));
        }
    }
    Ok(out)
}

/// Deletes REPTILE checkpoints older than iteration `keep` (all of them for `usize::MAX`).
fn prune_checkpoints(dir: &Path, keep: usize) -> RunnerResult<()> {
    for (iter, path) in checkpoints(dir)? {
        if iter < keep || keep == usize::MAX {
            std::fs::remove_file(&path).ok();
            std::fs::remove_file(path.with_extension("json")).ok();
        }
    }
    Ok(())
}
