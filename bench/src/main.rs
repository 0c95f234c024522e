//! The paper benchmark: reproduces Table I of "Robotic Control Using Model Based Meta Adaption"
//! (RMPC, FMPC and MAC on Ant-gravity, Ant-disabled, HalfCheetah-disabled and HalfCheetah-pier)
//! and prints our numbers beside the paper's.
//!
//! ```text
//! cargo run --release -p mac-bench -- --preset quick              # the CPU-sized preset
//! cargo run --release -p mac-bench -- --preset paper              # the authors' settings
//! cargo run --release -p mac-bench -- --preset toy                # the toy family, seconds
//! cargo run --release -p mac-bench -- --preset quick --env half_cheetah_disabled \
//!     --set reptile.iterations=300 --set mac.horizon=8
//! ```
//! Every stage is cached under `<out>/cache`: rerunning the same command reuses finished stages
//! and resumes an interrupted one (Ctrl-C is safe: all files are written atomically).
//!
//! The program sets `CANDLE_NUM_THREADS=1` unless it is already set (see
//! `single_threaded_elementwise`).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use mac_bench::{ConfigLoader, Observer, Provenance, Run, StageProgress, backends, run};

/// Reproduce the paper's Table I.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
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
    /// Run folder. Default `runs/<preset>-<backend>`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Stage cache folder. Default `<out>/cache`.
    #[arg(long)]
    cache: Option<PathBuf>,
    /// Print the resolved configuration and exit.
    #[arg(long)]
    print_config: bool,
    /// List the families of the backend and exit.
    #[arg(long)]
    list: bool,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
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

/// Progress bars with indicatif; notes go above the bars (or to stderr without a terminal).
struct Bars {
    multi: MultiProgress,
    quiet: bool,
}

struct Bar(ProgressBar);

impl StageProgress for Bar {
    fn set(&self, done: u64) {
        self.0.set_position(done);
    }
    fn message(&self, msg: &str) {
        self.0.set_message(msg.to_string());
    }
    fn finish(&self, summary: &str) {
        self.0.finish_with_message(summary.to_string());
    }
}

impl Observer for Bars {
    fn stage(&self, label: &str, total: u64) -> Box<dyn StageProgress + '_> {
        let bar = if self.quiet {
            ProgressBar::hidden()
        } else {
            self.multi.add(ProgressBar::new(total))
        };
        let style = ProgressStyle::with_template(
            "{prefix:32} [{bar:30}] {human_pos}/{human_len} {elapsed_precise} (eta {eta}) {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
        bar.set_style(style);
        bar.set_prefix(label.to_string());
        bar.enable_steady_tick(Duration::from_millis(500));
        Box::new(Bar(bar))
    }

    fn note(&self, line: &str) {
        if self.multi.is_hidden() || self.quiet {
            eprintln!("{line}");
        } else {
            let _ = self.multi.println(line);
        }
    }
}

/// The compiler that built this program, from the `.comment` section rustc writes into ELF
/// binaries (`rustc version 1.95.0 (…)`).
fn rustc_version() -> Option<String> {
    let exe = std::fs::read(std::env::current_exe().ok()?).ok()?;
    let needle = b"rustc version ";
    let at = exe.windows(needle.len()).position(|w| w == needle)?;
    let rest = &exe[at..];
    let end = rest.iter().position(|&b| b == 0 || b == b'\n')?;
    String::from_utf8(rest[..end].to_vec()).ok()
}

fn git(args: &[&str]) -> Option<String> {
    let out = std::process::Command::new("git")
        .arg("-C")
        .arg(root())
        .args(args)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Versions of the crates that matter, as resolved in `Cargo.lock`.
fn crate_versions() -> Vec<(String, String)> {
    const WANTED: [&str; 10] = [
        "mac-rl",
        "mac-bench",
        "mac-mujoco",
        "mac-rapier",
        "mujoco-rs",
        "rapier3d",
        "rapier3d-urdf",
        "candle-core",
        "candle-nn",
        "plotters",
    ];
    let Ok(text) = std::fs::read_to_string(root().join("Cargo.lock")) else {
        return Vec::new();
    };
    let Ok(lock) = text.parse::<toml::Table>() else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for p in lock
        .get("package")
        .and_then(|p| p.as_array())
        .into_iter()
        .flatten()
    {
        let (Some(name), Some(version)) = (
            p.get("name").and_then(|v| v.as_str()),
            p.get("version").and_then(|v| v.as_str()),
        ) else {
            continue;
        };
        if WANTED.contains(&name) {
            out.push((name.to_string(), version.to_string()));
        }
    }
    out.sort();
    out
}

/// Turns off candle's CPU "barrier pool" for element-wise operations unless the user chose a
/// size: its worker threads spin while they wait, and when the cores are shared (the planner's
/// rayon threads, other processes) an SAC update took 10× longer with it than without (measured
/// on the 2-core target machine). Matrix products keep using every core through rayon.
fn single_threaded_elementwise() {
    if std::env::var_os("CANDLE_NUM_THREADS").is_none() {
        // SAFETY: called first thing in `main`, before any other thread exists, so nothing can
        // read the environment concurrently.
        unsafe { std::env::set_var("CANDLE_NUM_THREADS", "1") };
    }
}

fn main() -> Result<()> {
    single_threaded_elementwise();
    let args = Args::parse();
    let path = preset_path(&args.preset);
    let mut loader = ConfigLoader::from_file(&path)
        .with_context(|| format!("reading preset `{}`", args.preset))?;
    if let Some(b) = &args.backend {
        loader.set(&format!("backend={b:?}"))?;
    }
    let cfg0 = loader.build()?;
    let factory = backends::factory(&cfg0.backend)?;
    if args.list {
        for f in factory.families() {
            println!("{f}");
        }
        return Ok(());
    }
    if !args.env.is_empty() {
        let families = if args.env.iter().any(|e| e == "all") {
            factory.families()
        } else {
            args.env.clone()
        };
        let list: Vec<String> = families.iter().map(|f| format!("{f:?}")).collect();
        loader.set(&format!("families=[{}]", list.join(", ")))?;
    }
    for s in &args.set {
        loader.set(s)?;
    }
    let cfg = loader.build()?;
    if args.print_config {
        print!("{}", cfg.to_toml()?);
        for f in &cfg.families {
            println!("\n# resolved: {f}");
            print!("{}", cfg.resolve(f)?.to_toml()?);
        }
        return Ok(());
    }
    let stem = path
        .file_stem()
        .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{stem}-{}", cfg.backend)));
    let multi = MultiProgress::new();
    if !std::io::stderr().is_terminal() {
        multi.set_draw_target(ProgressDrawTarget::hidden());
    }
    let observer = Bars {
        multi,
        quiet: args.quiet,
    };
    let provenance = Provenance {
        git_commit: git(&["rev-parse", "HEAD"]),
        git_dirty: git(&["status", "--porcelain"]).map(|s| !s.is_empty()),
        rustc: rustc_version(),
        crates: crate_versions(),
        command: std::env::args().collect(),
    };
    observer.note(&format!(
        "preset {} · backend {} · families {} · output {}",
        path.display(),
        cfg.backend,
        cfg.families.join(", "),
        out.display()
    ));
    let summary = run(&Run {
        config: &cfg,
        factory: factory.as_ref(),
        out_dir: out.clone(),
        cache_dir: args.cache.clone(),
        observer: &observer,
        provenance,
    })?;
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
