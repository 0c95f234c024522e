//! Helpers shared by the tests that compare run folders.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message
#![allow(dead_code)] // each test binary uses its own subset

use std::path::{Path, PathBuf};

/// Settings that shrink the toy preset to a second or two, FMPC only (it reads the data and the
/// ENN, so every stage but the reference runs).
pub const FMPC_SECONDS: [&str; 10] = [
    "data.rollouts=2",
    "data.rollout_len=30",
    "model.hidden=[8, 8]",
    "reptile.iterations=5",
    "reptile.inner_steps=2",
    "fmpc.population=16",
    "fmpc.horizon=2",
    "test.steps_per_task=5",
    "test.seeds=1",
    r#"test.methods=["fmpc"]"#,
];

/// The toy preset with `sets` applied (`field=value`, as `--set` takes them).
pub fn toy_config(sets: &[&str]) -> mac_bench::RunConfig {
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("../presets/toy.toml");
    let mut l = mac_bench::ConfigLoader::from_file(&preset).unwrap();
    for s in sets {
        l.set(s).unwrap();
    }
    l.build().unwrap()
}

/// The cache folder of stage `prefix` (`metatest-mac`) of `family` in run folder `run`.
pub fn stage_dir(run: &Path, family: &str, prefix: &str) -> PathBuf {
    std::fs::read_dir(run.join("cache").join(family))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with(&format!("{prefix}-"))
        })
        .unwrap_or_else(|| panic!("no {prefix} stage in {}", run.display()))
}

/// The toy run's files whose bytes must not depend on how or where the run was split (the
/// stage table of `table.md` holds wall times, so only the part above it).
pub fn results(dir: &Path) -> Vec<(String, Vec<u8>)> {
    results_of(dir, "toy", 2)
}

/// [`results`] of a run of `family` with `tasks` test tasks.
pub fn results_of(dir: &Path, family: &str, tasks: usize) -> Vec<(String, Vec<u8>)> {
    let mut files = vec![
        "table.md".to_string(),
        "table.csv".to_string(),
        format!("rewards/{family}.csv"),
    ];
    files.extend((0..tasks).map(|t| format!("plots/{family}-task{t}.svg")));
    let mut out = Vec::new();
    for f in files {
        let mut bytes = std::fs::read(dir.join(&f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        if f == "table.md" {
            let text = String::from_utf8(bytes).unwrap();
            bytes = text.split("## Wall time per stage").next().unwrap().into();
        }
        out.push((f, bytes));
    }
    out
}

/// Asserts that two run folders hold the same results.
pub fn assert_same_results(a: &Path, b: &Path, when: &str) {
    assert_same_results_of(a, b, "toy", 2, when);
}

/// [`assert_same_results`] for a run of `family` with `tasks` test tasks.
pub fn assert_same_results_of(a: &Path, b: &Path, family: &str, tasks: usize, when: &str) {
    for ((name, x), (_, y)) in results_of(a, family, tasks)
        .iter()
        .zip(results_of(b, family, tasks))
    {
        assert!(*x == y, "{name} differs {when}");
    }
}

/// Runs `cfg` on `factory` into `out` (its own cache), silently, with this build's provenance.
pub fn run_silent(
    cfg: &mac_bench::RunConfig,
    factory: &dyn mac_bench::EnvFactory,
    out: &Path,
) -> mac_bench::RunSummary {
    mac_bench::run(&mac_bench::Run {
        config: cfg,
        factory,
        out_dir: out.to_path_buf(),
        cache_dir: None,
        observer: &mac_bench::Silent,
        provenance: mac_bench::Provenance::default(),
    })
    .unwrap()
}
