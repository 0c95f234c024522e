//! The paper benchmark: reproduces Table I of "Robotic Control Using Model Based Meta Adaption"
//! (RMPC, FMPC and MAC on Ant-gravity, Ant-disabled, HalfCheetah-disabled and HalfCheetah-pier)
//! and prints our numbers beside the paper's.
//!
//! ```text
//! mac-bench --preset quick                     # the CPU-sized preset (same as `mac-bench run`)
//! mac-bench --preset paper                     # the authors' settings
//! mac-bench --preset toy                       # the toy family, seconds
//! mac-bench --preset quick --env half_cheetah_disabled \
//!     --set reptile.iterations=300 --set mac.horizon=8
//! mac-bench run --preset toy --out runs/toy --stage metatest --family toy \
//!     --method mac --task 0 --seed 1          # one shard: one meta-test episode
//! mac-bench report runs/toy                    # tables from what the folder holds
//! mac-bench slurm --preset paper --env all --out /shared/runs/paper --submit
//! ```
//! (`cargo run --release -p mac-bench -- …` from the repository.) Every stage is cached under
//! `<out>/cache`: rerunning the same command reuses finished stages and resumes an interrupted
//! one (Ctrl-C is safe: all files are written atomically).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use mac_bench::slurm::{SbatchOptions, SlurmConfig, SlurmPlan};
use mac_bench::{
    ConfigLoader, EnvFactory, Method, Observer, Provenance, Run, RunConfig, Shard, Silent, Split,
    StageKind, backends, missing_work, report_folder, run, run_shard, slurm,
};

/// Reproduce the paper's Table I, in one process, shard by shard, or on a Slurm cluster.
#[derive(Debug, Parser)]
#[command(version, about, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
    /// Without a subcommand: `run`.
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Run every stage (or, with --stage, one shard) into the run folder.
    Run(RunArgs),
    /// Write tables, plots and manifest from what a run folder holds; list what is missing
    /// (exit status 2 when something is).
    Report(ReportArgs),
    /// Write Slurm job arrays for what a run folder still lacks (and submit them with --submit).
    Slurm(SlurmArgs),
    /// Print every field in which a preset differs from the authors' settings
    /// (`presets/paper.toml`), per family, with its reason from `presets/reasons.toml`.
    Deviations(ConfigArgs),
    /// Copy a finished run folder's summary (tables, per-seed figures, manifest; no models) into
    /// `results/<name>/<split>/<family>/`, the source of every published figure.
    Publish(PublishArgs),
    /// Regenerate the README's headline table, docs/results.md and docs/deviations.md from
    /// `results/` and the presets (`--check`: only report whether they are up to date).
    Docs(DocsArgs),
    /// Compare planners (random shooting, CEM, MPPI, iCEM) on the engine's own dynamics, each
    /// scoring at most the model rows of the preset's `[fmpc]` per control step, on the test
    /// tasks and seeds of the split: what each planner earns with a perfect model.
    Oracle(OracleArgs),
    /// One paper robot on MuJoCo and on Rapier: the model quantities both engines compiled
    /// (masses, inertias, joint ranges, damping, armature, springs, gears, friction, time step)
    /// side by side, on the nominal model or a family's test task, then the torso's open-loop
    /// response to the same random actions on both.
    Parity(ParityArgs),
    /// Replay finished meta-test episodes from their recorded actions and draw them with
    /// MuJoCo's renderer, headless: an MP4 and a contact sheet PNG per episode in
    /// `<dir>/videos/` (a Rapier run is drawn as the collision shapes Rapier simulates).
    #[cfg(feature = "video")]
    Video(cli::video::VideoArgs),
}

#[derive(Debug, Args)]
struct ParityArgs {
    /// The family whose robot to compare (`half_cheetah_disabled`, `half_cheetah_pier`,
    /// `ant_disabled`, `ant_gravity`).
    #[arg(long, default_value = "half_cheetah_disabled")]
    family: String,
    /// A test task of the family (index) whose perturbations both engines apply; none: the
    /// nominal model.
    #[arg(long)]
    task: Option<usize>,
    /// Also write the quantities to `results/parity/<robot>-<task>.json`, which `mac-bench docs`
    /// renders into docs/backends.md.
    #[arg(long)]
    save: bool,
    /// Load both robots and check the family and task, then exit without printing the tables.
    #[arg(long)]
    check: bool,
    /// Rapier's solver iterations (its substeps per physics step) instead of the robot's
    /// shipped value: what the option does to the behaviour (not with --save).
    #[arg(long)]
    rapier_solver_iterations: Option<usize>,
}

#[derive(Debug, Args)]
struct OracleArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Planners, comma-separated, in table order (paired differences are against the first).
    #[arg(long, value_delimiter = ',', default_value = "cem,icem,mppi,shooting")]
    planners: Vec<mac_bench::oracle::OraclePlanner>,
    /// Control steps per episode. Default the preset's `test.steps_per_task`.
    #[arg(long)]
    steps: Option<usize>,
    /// Environment seeds per task. Default the preset's `test.seeds`.
    #[arg(long)]
    seeds: Option<usize>,
    /// Engine copies the oracle spreads its rows over. Default one per rayon thread.
    #[arg(long)]
    threads: Option<usize>,
    /// iCEM's noise exponent β (default 2.0).
    #[arg(long)]
    icem_beta: Option<f32>,
    /// MPPI's temperature λ (default 1.0).
    #[arg(long)]
    mppi_lambda: Option<f32>,
    /// Also write the output to `results/oracle/NAME.md`.
    #[arg(long, value_name = "NAME")]
    save: Option<String>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Load and validate the configuration and build every planner, then exit without running.
    #[arg(long)]
    check: bool,
}

#[derive(Debug, Args)]
struct PublishArgs {
    /// The finished run folder (`runs/quick`, or a validation folder `runs/quick/validation`).
    dir: PathBuf,
    /// The name to publish it under, usually the preset's (`quick`, `cpu`).
    #[arg(long = "as", value_name = "NAME")]
    name: String,
    /// The results folder. Default `results/` of the repository.
    #[arg(long)]
    results: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct DocsArgs {
    /// Write nothing; exit with status 1 when a page differs from what would be generated.
    #[arg(long)]
    check: bool,
}

/// Which configuration.
#[derive(Debug, Args)]
struct ConfigArgs {
    /// Preset: a name from `presets/` (`quick`, `paper`, `toy`) or a path to a TOML file
    /// (for example a previous run's `config.toml`).
    #[arg(long, default_value = "quick")]
    preset: String,
    /// Physics backend: `mujoco`, `rapier` or `toy` (overrides the preset's `backend`).
    #[arg(long)]
    backend: Option<String>,
    /// Families to run, comma-separated (overrides the preset's `families`); `all` runs every
    /// family the backend offers.
    #[arg(long = "env", value_delimiter = ',')]
    env: Vec<String>,
    /// Override any configuration field: `--set reptile.iterations=300`,
    /// `--set overrides.ant_gravity.mac.horizon=17` (values are TOML). Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// `test` (the published episodes, default) or `validation`: the test tasks under other
    /// seeds plus the family's validation tasks, for choosing settings. A validation run's
    /// reports go to `<out>/validation/`; it shares `<out>/cache` with the test run.
    #[arg(long)]
    split: Option<Split>,
}

#[derive(Debug, Args)]
struct RunArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Run folder. Default `runs/<preset>-<backend>`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Stage cache folder. Default `<out>/cache`.
    #[arg(long)]
    cache: Option<PathBuf>,
    /// Print the resolved configuration and exit.
    #[arg(long)]
    print_config: bool,
    /// Load and validate the whole configuration (every family resolved on the backend, the
    /// files it names present), then exit without computing or writing anything.
    #[arg(long)]
    check: bool,
    /// List the families of the backend and exit.
    #[arg(long)]
    list: bool,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    /// Compute only this stage (`data`, `mlp`, `enn`, `reference`, `metatest`) of --family, and
    /// what it needs that the folder lacks; no report.
    #[arg(long, requires = "family")]
    stage: Option<StageKind>,
    /// The family of --stage.
    #[arg(long, requires = "stage")]
    family: Option<String>,
    /// Meta-test shards: only this method (`rmpc`, `fmpc`, `mac_paper`, `mac`, `reference`).
    #[arg(long, requires = "stage")]
    method: Option<Method>,
    /// Meta-test shards: only this test task index.
    #[arg(long, requires = "stage")]
    task: Option<usize>,
    /// Meta-test shards: only this environment seed.
    #[arg(long, requires = "stage")]
    seed: Option<u64>,
}

#[derive(Debug, Args)]
struct ReportArgs {
    /// The run folder (its `config.toml` is the configuration).
    dir: PathBuf,
    /// Stage cache folder. Default `<dir>/cache`.
    #[arg(long)]
    cache: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct SlurmArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Run folder, on a filesystem every node sees; scripts and logs go to `<out>/slurm/`.
    #[arg(long)]
    out: PathBuf,
    /// Stage cache folder. Default `<out>/cache`.
    #[arg(long)]
    cache: Option<PathBuf>,
    /// `--cpus-per-task` of a stage: `metatest=4` (stages: data, model, reference, metatest,
    /// report; `model` is both REPTILE models). Repeatable; overrides `[slurm]` of the preset.
    #[arg(long = "cpus-per-task", value_name = "STAGE=N")]
    cpus: Vec<String>,
    /// `--time` of a stage: `model=2-00:00:00`. Repeatable.
    #[arg(long, value_name = "STAGE=TIME")]
    time: Vec<String>,
    /// `--mem` of a stage: `reference=8G`. Repeatable.
    #[arg(long, value_name = "STAGE=SIZE")]
    mem: Vec<String>,
    /// `--partition` of every job.
    #[arg(long)]
    partition: Option<String>,
    /// `--account` of every job.
    #[arg(long)]
    account: Option<String>,
    /// `--gres` of every job.
    #[arg(long)]
    gres: Option<String>,
    /// The `mac-bench` program the jobs run. Default this program.
    #[arg(long)]
    exe: Option<PathBuf>,
    /// Submit the jobs with `sbatch` and print their ids (otherwise run `<out>/slurm/submit.sh`).
    #[arg(long)]
    submit: bool,
    /// Validate the configuration as `run --check` does; write and submit nothing.
    #[arg(long)]
    check: bool,
}

/// The repository root (this crate lives in `<root>/bench`): presets, `Cargo.lock` and git.
fn root() -> &'static Path {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    dir.parent().unwrap_or(dir)
}

fn preset_path(preset: &str) -> PathBuf {
    let p = PathBuf::from(preset);
    if p.extension().is_some() || p.components().count() > 1 {
        p
    } else {
        root().join("presets").join(format!("{preset}.toml"))
    }
}

mod cli;

use cli::docs::{cmd_deviations, cmd_docs, cmd_publish};
use cli::progress::observer;
use cli::provenance::provenance;

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        None => cmd_run(&cli.run),
        Some(Cmd::Run(a)) => cmd_run(&a),
        Some(Cmd::Report(a)) => cmd_report(&a),
        Some(Cmd::Slurm(a)) => cmd_slurm(&a),
        Some(Cmd::Deviations(a)) => cmd_deviations(&a),
        Some(Cmd::Publish(a)) => cmd_publish(&a),
        Some(Cmd::Docs(a)) => cmd_docs(&a),
        Some(Cmd::Oracle(a)) => cli::oracle::cmd_oracle(&a),
        Some(Cmd::Parity(a)) => cmd_parity(&a),
        #[cfg(feature = "video")]
        Some(Cmd::Video(a)) => cli::video::cmd_video(&a),
    }
}

/// The preset with `--backend` applied, its path, and the backend's factory.
fn preset(args: &ConfigArgs) -> Result<(ConfigLoader, PathBuf, Box<dyn EnvFactory>)> {
    let path = preset_path(&args.preset);
    let mut loader = ConfigLoader::from_file(&path)
        .with_context(|| format!("reading preset `{}`", args.preset))?;
    if let Some(b) = &args.backend {
        loader.set(&format!("backend={b:?}"))?;
    }
    let factory = backends::factory(&loader.build()?.backend)?;
    Ok((loader, path, factory))
}

/// The configuration: the preset, `--env`, then `--set` and `extra` assignments.
fn configure(
    mut loader: ConfigLoader,
    factory: &dyn EnvFactory,
    args: &ConfigArgs,
    extra: &[String],
) -> Result<RunConfig> {
    if !args.env.is_empty() {
        let families = if args.env.iter().any(|e| e == "all") {
            factory.families()
        } else {
            args.env.clone()
        };
        let list: Vec<String> = families.iter().map(|f| format!("{f:?}")).collect();
        loader.set(&format!("families=[{}]", list.join(", ")))?;
    }
    if let Some(split) = args.split {
        loader.set(&format!("test.split={:?}", split.as_str()))?;
    }
    for s in args.set.iter().chain(extra) {
        loader.set(s)?;
    }
    let mut cfg = loader.build()?;
    cfg.rebase_input_paths(from_root);
    if args.env.is_empty() {
        // The preset's list names the paper's four; a backend without some runs the rest.
        let offered = factory.families();
        let (keep, skip): (Vec<String>, Vec<String>) = cfg
            .families
            .iter()
            .cloned()
            .partition(|f| offered.contains(f));
        if !skip.is_empty() {
            if keep.is_empty() {
                bail!(
                    "the {} backend has none of the preset's families ({}); it offers {}",
                    cfg.backend,
                    skip.join(", "),
                    offered.join(", ")
                );
            }
            eprintln!(
                "note: the {} backend has no {}: skipped (choose families with --env)",
                cfg.backend,
                skip.join(", ")
            );
            cfg.families = keep;
        }
    }
    Ok(cfg)
}

/// A relative input path (`references/ant`) that names nothing from the working directory but
/// exists under the repository root: the root's, so the presets' shipped references are found
/// wherever `mac-bench` is started.
fn from_root(path: &Path) -> Option<PathBuf> {
    if path.is_absolute() || path.exists() {
        return None;
    }
    let shipped = root().join(path);
    shipped.exists().then_some(shipped)
}

fn cmd_run(args: &RunArgs) -> Result<()> {
    let (loader, path, factory) = preset(&args.config)?;
    if args.list {
        for f in factory.families() {
            println!("{f}");
        }
        return Ok(());
    }
    let cfg = configure(loader, factory.as_ref(), &args.config, &[])?;
    if args.print_config {
        print!("{}", cfg.to_toml()?);
        for f in &cfg.families {
            println!("\n# resolved: {f}");
            print!("{}", cfg.resolve(f)?.to_toml()?);
        }
        return Ok(());
    }
    if args.check {
        return check_config(&cfg, factory.as_ref());
    }
    let stem = path
        .file_stem()
        .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{stem}-{}", cfg.backend)));
    let (out, cache) = split_folders(&cfg, out, args.cache.clone())?;
    let observer = observer(args.quiet);
    let run_spec = Run {
        config: &cfg,
        factory: factory.as_ref(),
        out_dir: out.clone(),
        cache_dir: cache,
        observer: &observer,
        provenance: provenance(Some(&path)),
    };
    if let Some(stage) = args.stage {
        let shard = Shard {
            stage,
            family: args.family.clone().unwrap_or_default(),
            method: args.method,
            task: args.task,
            seed: args.seed,
        };
        observer.note(&format!("shard {shard} · output {}", out.display()));
        let summary = run_shard(&run_spec, &shard)?;
        println!(
            "shard {shard}: done ({} episodes computed, {} reused) in {}",
            summary.episodes_computed,
            summary.episodes_reused,
            summary.out_dir.display()
        );
        return Ok(());
    }
    observer.note(&format!(
        "preset {} · backend {} · families {} · output {}",
        path.display(),
        cfg.backend,
        cfg.families.join(", "),
        out.display()
    ));
    let summary = run(&run_spec)?;
    // A finished run is complete: a list of what an earlier `report` found missing is stale.
    std::fs::remove_file(summary.out_dir.join("missing.txt")).ok();
    println!("{}", summary.table_markdown);
    println!(
        "episodes: {} computed, {} reused · results in {} (table.md, table.csv, table.json, \
         rewards/, plots/, manifest.json)",
        summary.episodes_computed,
        summary.episodes_reused,
        summary.out_dir.display()
    );
    Ok(())
}

/// `--check`: every family resolves on the backend and the files it loads exist.
fn check_config(cfg: &RunConfig, factory: &dyn EnvFactory) -> Result<()> {
    split_of(cfg)?;
    for f in &cfg.families {
        let fc = cfg.resolve(f)?;
        factory.family(f)?;
        for (field, path) in [
            ("reference.load", fc.reference.load.as_ref()),
            ("policy_data.policy", fc.policy_data.policy.as_ref()),
        ] {
            if let Some(p) = path.filter(|p| !p.exists()) {
                bail!("family {f}: {field} = {} does not exist", p.display());
            }
        }
    }
    println!(
        "configuration ok: backend {}, families {}",
        cfg.backend,
        cfg.families.join(", ")
    );
    Ok(())
}

/// The configuration a run folder was made with (its `config.toml`).
fn folder_config(dir: &Path) -> Result<RunConfig> {
    let path = dir.join("config.toml");
    if !path.is_file() {
        bail!(
            "{}: not a run folder (it has no config.toml; `mac-bench run` or `mac-bench slurm` \
             writes one)",
            dir.display()
        );
    }
    Ok(ConfigLoader::from_file(&path)?.build()?)
}

/// The split every family of `cfg` runs; mixing splits in one run is refused, since each
/// split's reports have their own folder.
fn split_of(cfg: &RunConfig) -> Result<Split> {
    let mut splits = Vec::new();
    for f in &cfg.families {
        let s = cfg.resolve(f)?.test.split;
        if !splits.contains(&s) {
            splits.push(s);
        }
    }
    match splits.as_slice() {
        [] => Ok(Split::Test),
        [one] => Ok(*one),
        _ => bail!("the families mix the test and validation splits; run each split on its own"),
    }
}

/// The report folder and stage cache of a run into `out`: the validation split writes its
/// reports to `<out>/validation/` and shares the test split's cache `<out>/cache`, so it reuses
/// the data, models and reference and computes only its own episodes.
fn split_folders(
    cfg: &RunConfig,
    out: PathBuf,
    cache: Option<PathBuf>,
) -> Result<(PathBuf, Option<PathBuf>)> {
    Ok(match split_of(cfg)? {
        Split::Test => (out, cache),
        Split::Validation => {
            let cache = cache.unwrap_or_else(|| out.join("cache"));
            (out.join(Split::Validation.as_str()), Some(cache))
        }
    })
}

fn cmd_parity(args: &ParityArgs) -> Result<()> {
    let Some(b) = mac_rl::task::paper::benchmark(&args.family) else {
        bail!(
            "unknown family `{}`: one of {}",
            args.family,
            mac_rl::task::paper::BENCHMARKS.join(", ")
        );
    };
    let (task, params) = match args.task {
        None => (
            "nominal".to_string(),
            mac_rl::physics::TaskParams::nominal(),
        ),
        Some(i) => {
            let t = b.family.test.get(i).with_context(|| {
                format!("{} has {} test tasks", args.family, b.family.test.len())
            })?;
            (t.name.clone(), t.params.clone())
        }
    };
    let mut p = mac_bench::parity::parity(
        b.robot,
        &task,
        &params,
        Some(b.task.control_dt()),
        args.rapier_solver_iterations,
    )?;
    if args.save && args.rapier_solver_iterations.is_some() {
        bail!("--save keeps the shipped options' comparison; drop --rapier-solver-iterations");
    }
    if args.check {
        println!("parity ok: {} on both engines, task {task}", b.robot);
        return Ok(());
    }
    let prov = provenance(None);
    let dirty = if prov.git_dirty == Some(true) {
        "-dirty"
    } else {
        ""
    };
    p.commit = prov.git_commit.map(|c| format!("{c}{dirty}"));
    print!("{}", mac_bench::parity::parity_markdown(&p));
    if args.save {
        let dir = root().join("results/parity");
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join(mac_bench::parity::file_name(&p));
        let json = serde_json::to_string_pretty(&p)? + "\n";
        mac_rl::data::write_atomic(&path, json.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
        println!("saved {}", path.display());
    }
    Ok(())
}

fn cmd_report(args: &ReportArgs) -> Result<()> {
    let cfg = folder_config(&args.dir)?;
    let factory = backends::factory(&cfg.backend)?;
    let observer = observer(true);
    // A validation folder (`<run>/validation`) reads the stages of its run's cache.
    let cache = match (&args.cache, split_of(&cfg)?) {
        (None, Split::Validation) => args.dir.parent().map(|p| p.join("cache")),
        (c, _) => c.clone(),
    };
    let report = report_folder(&Run {
        config: &cfg,
        factory: factory.as_ref(),
        out_dir: args.dir.clone(),
        cache_dir: cache,
        observer: &observer,
        provenance: provenance(None),
    })?;
    println!("{}", report.summary.table_markdown);
    let missing_file = args.dir.join("missing.txt");
    if report.missing.is_empty() {
        std::fs::remove_file(&missing_file).ok();
        println!(
            "complete: {} episodes · results in {}",
            report.summary.episodes_reused,
            args.dir.display()
        );
        return Ok(());
    }
    let lines: Vec<String> = report.missing.iter().map(|m| m.to_string()).collect();
    std::fs::write(&missing_file, lines.join("\n") + "\n")
        .with_context(|| format!("writing {}", missing_file.display()))?;
    eprintln!(
        "incomplete: the tables count {} finished episodes; {} stages or episodes are missing \
         (listed in {}):",
        report.summary.episodes_reused,
        lines.len(),
        missing_file.display()
    );
    for l in &lines {
        eprintln!("  {l}");
    }
    std::process::exit(2);
}

/// `--cpus-per-task`, `--time` and `--mem` as `--set slurm.<stage>.<field>=…` assignments.
fn slurm_sets(args: &SlurmArgs) -> Result<Vec<String>> {
    const TABLES: [&str; 5] = ["data", "model", "reference", "metatest", "report"];
    let mut sets = Vec::new();
    for (flag, field, items) in [
        ("--cpus-per-task", "cpus", &args.cpus),
        ("--time", "time", &args.time),
        ("--mem", "mem", &args.mem),
    ] {
        for item in items {
            let Some((stage, value)) = item.split_once('=') else {
                bail!("{flag} {item}: expected STAGE=VALUE, e.g. metatest=4");
            };
            let stage = match stage.trim() {
                "mlp" | "enn" => "model",
                s => s,
            };
            if !TABLES.contains(&stage) {
                bail!(
                    "{flag} {item}: unknown stage `{stage}` (known: {})",
                    TABLES.join(", ")
                );
            }
            let value = value.trim();
            let value = if field == "cpus" {
                value.to_string()
            } else {
                format!("{value:?}")
            };
            sets.push(format!("slurm.{stage}.{field}={value}"));
        }
    }
    Ok(sets)
}

/// Whether two configurations give the same results (they may differ in Slurm resources).
fn same_results(a: &RunConfig, b: &RunConfig) -> Result<bool> {
    if a.backend != b.backend || a.families != b.families {
        return Ok(false);
    }
    for f in &a.families {
        let (mut x, mut y) = (a.resolve(f)?, b.resolve(f)?);
        x.slurm = SlurmConfig::default();
        y.slurm = SlurmConfig::default();
        if x != y {
            return Ok(false);
        }
    }
    Ok(true)
}

fn cmd_slurm(args: &SlurmArgs) -> Result<()> {
    let (loader, _, factory) = preset(&args.config)?;
    let cfg = configure(loader, factory.as_ref(), &args.config, &slurm_sets(args)?)?;
    if args.check {
        return check_config(&cfg, factory.as_ref());
    }
    let out = std::path::absolute(&args.out)
        .with_context(|| format!("resolving {}", args.out.display()))?;
    let cache = match &args.cache {
        Some(c) => Some(std::path::absolute(c).with_context(|| c.display().to_string())?),
        None => None,
    };
    let (out, cache) = split_folders(&cfg, out, cache)?;
    if out.join("config.toml").is_file() {
        let old = folder_config(&out)?;
        if !same_results(&old, &cfg)? {
            bail!(
                "{} holds a run of another configuration; choose a new --out, or resubmit it \
                 with `--preset {}`",
                out.display(),
                out.join("config.toml").display()
            );
        }
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let config_path = out.join("config.toml");
    std::fs::write(&config_path, cfg.to_toml()?)
        .with_context(|| format!("writing {}", config_path.display()))?;
    let exe = match &args.exe {
        Some(e) => std::path::absolute(e).with_context(|| e.display().to_string())?,
        None => std::env::current_exe().context("locating this program")?,
    };
    let observer = observer(true);
    let missing = missing_work(&Run {
        config: &cfg,
        factory: factory.as_ref(),
        out_dir: out.clone(),
        cache_dir: cache.clone(),
        observer: &Silent,
        provenance: Provenance::default(),
    })?;
    let plan = SlurmPlan {
        config: &cfg,
        out_dir: out.clone(),
        cache_dir: cache,
        exe,
        sbatch: SbatchOptions {
            partition: args.partition.clone(),
            account: args.account.clone(),
            gres: args.gres.clone(),
        },
    };
    let jobs = slurm::write_jobs(&plan, &missing)?;
    for j in &jobs {
        let what = if j.tasks == 0 {
            "1 job".to_string()
        } else {
            format!("{} array tasks", j.tasks)
        };
        let after = if j.after.is_empty() {
            String::new()
        } else {
            format!(", after {}", j.after.join(", "))
        };
        observer.note(&format!(
            "{}: {what}{after} ({})",
            j.name,
            j.script.display()
        ));
    }
    if !args.submit {
        println!(
            "scripts in {}; submit them with `bash {}`",
            out.join("slurm").display(),
            out.join("slurm/submit.sh").display()
        );
        return Ok(());
    }
    for (name, id) in slurm::submit(&jobs)? {
        println!("{name} {id}");
    }
    Ok(())
}
