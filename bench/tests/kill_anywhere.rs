//! A run killed with SIGKILL at arbitrary instants, in any stage, resumes to the same bytes:
//! the toy preset with every stage kind (random-action data, REPTILE with checkpoints, a round
//! of aggregation, SAC with checkpoints, meta-test episodes, the report) is killed at seeded
//! random instants at least 20 times, resumed after each kill, and its tables, reward CSV and
//! plots are then byte-identical to those of an uninterrupted run; then the same, 10 kills, for
//! a tiny configuration of HalfCheetah-disabled on MuJoCo.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

mod common;
use common::assert_same_results_of;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Every stage kind at a size that runs in about a second in this build.
const SETS: [&str; 24] = [
    "data.rollouts=4",
    "data.rollout_len=50",
    "model.hidden=[16, 16]",
    "reptile.iterations=1500",
    "reptile.inner_steps=4",
    "checkpoints.reptile_every=50",
    "aggregate.rounds=1",
    "aggregate.rollouts=1",
    "aggregate.rollout_len=30",
    "aggregate.iterations=300",
    "reference.kind=\"sac\"",
    "reference.steps=8000",
    "reference.sac.warmup_steps=500",
    "reference.sac.hidden=[16, 16]",
    "reference.sac.batch_size=32",
    "checkpoints.sac_every=1000",
    "test.steps_per_task=150",
    "test.seeds=2",
    r#"test.methods=["rmpc", "fmpc", "mac"]"#,
    "rmpc.population=64",
    "fmpc.population=64",
    "mac.population=64",
    "mac.elites=8",
    "mac_paper.elites=8",
];

/// The same stage kinds on MuJoCo's HalfCheetah-disabled (1000-step SAC episodes), smaller.
const MUJOCO: [&str; 12] = [
    "--backend",
    "mujoco",
    "--env",
    "half_cheetah_disabled",
    "--set",
    "data.rollouts=2",
    "--set",
    "reference.steps=3000",
    "--set",
    "test.steps_per_task=30",
    "--set",
    "test.seeds=1",
];

/// One configuration of the pipeline to kill: its extra arguments, family and test tasks.
struct Pipeline {
    args: &'static [&'static str],
    family: &'static str,
    tasks: usize,
}

fn command(p: &Pipeline, out: &Path) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mac-bench"));
    cmd.args(["--preset", "toy", "--quiet", "--out"]).arg(out);
    for s in SETS {
        cmd.args(["--set", s]);
    }
    // Later `--set`s win, so the backend's own settings come last.
    cmd.args(p.args);
    cmd.stdout(Stdio::null()).stderr(Stdio::piped());
    cmd
}

/// Runs to the end; returns the wall time.
fn run_through(p: &Pipeline, out: &Path) -> Duration {
    let start = Instant::now();
    let o = command(p, out).output().unwrap();
    assert!(
        o.status.success(),
        "run failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    start.elapsed()
}

/// Stage folders with a completion marker, and REPTILE (`partial-*`) and SAC (`sac-weights-*`)
/// checkpoints, in `out`'s cache of `family`.
fn progress(out: &Path, family: &str) -> (usize, usize) {
    let cache = out.join("cache").join(family);
    let Ok(entries) = std::fs::read_dir(&cache) else {
        return (0, 0);
    };
    let (mut done, mut checkpoints) = (0, 0);
    for e in entries.flatten() {
        let dir = e.path();
        done += usize::from(dir.join("done.json").exists());
        let walk = walk(&dir);
        checkpoints += walk
            .iter()
            .filter(|p| {
                let name = p.file_name().unwrap_or_default().to_string_lossy();
                name.starts_with("partial-") || name.starts_with("sac-weights-")
            })
            .count();
    }
    (done, checkpoints)
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(walk(&p));
            } else {
                out.push(p);
            }
        }
    }
    out
}

/// Kills `p` at least `kills` times at seeded instants, resuming after each, then checks the
/// results against an uninterrupted run's.
fn kill_and_resume(p: &Pipeline, name: &str, kills_wanted: usize, seed: u64) {
    let base = std::env::temp_dir().join(format!("mac-bench-kill-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&base).ok();
    let (single, killed) = (base.join("single"), base.join("killed"));
    let full = run_through(p, &single);

    let mut rng = StdRng::seed_from_u64(seed);
    let mut kills = 0;
    let mut seen = std::collections::BTreeSet::new();
    let mut attempts = 0;
    while kills < kills_wanted {
        attempts += 1;
        assert!(
            attempts < 200,
            "{name}: {kills} kills in {attempts} attempts"
        );
        // An instant within an uninterrupted run's length: later kills of the same run land
        // in later stages, because each start resumes where the last one stopped.
        let at = full.mul_f64(rng.random_range(0.0..1.0));
        let mut child = command(p, &killed).spawn().unwrap();
        std::thread::sleep(at);
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL: no handler runs, no file is closed cleanly
            kills += 1;
        }
        child.wait().unwrap();
        seen.insert(progress(&killed, p.family));
        if killed.join("table.md").exists() {
            // Finished before enough kills: start over, so later kills hit early stages again.
            std::fs::remove_dir_all(&killed).unwrap();
        }
    }
    run_through(p, &killed);
    eprintln!(
        "{name}: {kills} kills in {attempts} starts; uninterrupted run {:.2} s; (stages done, \
         checkpoints) seen after kills: {seen:?}",
        full.as_secs_f64()
    );
    // The kills landed at many points of the pipeline: inside training (after a checkpoint)
    // and after data, both models and the reference were done (among the meta-tests or in
    // the report).
    assert!(seen.len() >= 4, "{name}: kills landed at only {seen:?}");
    assert!(
        seen.iter().any(|&(_, c)| c > 0),
        "{name}: no kill landed after a checkpoint: {seen:?}"
    );
    assert!(
        seen.iter().any(|&(done, _)| done >= 4),
        "{name}: no kill landed after the reference: {seen:?}"
    );
    assert_same_results_of(&single, &killed, p.family, p.tasks, "after the kills");
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn killed_anywhere_the_toy_run_resumes_to_the_same_bytes() {
    let toy = Pipeline {
        args: &[],
        family: "toy",
        tasks: 2,
    };
    kill_and_resume(&toy, "toy", 20, 2026);
}

#[test]
fn killed_anywhere_a_mujoco_run_resumes_to_the_same_bytes() {
    let mujoco = Pipeline {
        args: &MUJOCO,
        family: "half_cheetah_disabled",
        tasks: 2,
    };
    kill_and_resume(&mujoco, "mujoco", 10, 7);
}
