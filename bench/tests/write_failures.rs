//! A write that fails (a full disk) stops the run with an error naming the file, never a panic,
//! and leaves the last good files intact: rerun once there is room, the run ends with the same
//! tables, reward CSV and plots as a run that never failed. Writes are failed in turn across the
//! whole toy pipeline (config, datasets, REPTILE and SAC checkpoints, stage markers, episodes,
//! reports) through `write_atomic`'s fault injection (`MAC_RL_FAIL_WRITE=N`).

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

mod common;
use common::assert_same_results;

use std::path::Path;
use std::process::{Command, Stdio};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const SETS: [&str; 15] = [
    "data.rollouts=4",
    "data.rollout_len=50",
    "model.hidden=[16, 16]",
    "reptile.iterations=200",
    "reptile.inner_steps=4",
    "checkpoints.reptile_every=20",
    "reference.kind=\"sac\"",
    "reference.steps=2000",
    "reference.sac.hidden=[16, 16]",
    "reference.sac.warmup_steps=300",
    "checkpoints.sac_every=300",
    "test.steps_per_task=40",
    "test.seeds=2",
    "mac.population=64",
    "mac.elites=8",
];

/// Runs the pipeline into `out`, failing the `fail`-th write; returns success and stderr.
fn run(out: &Path, fail: Option<usize>) -> (bool, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mac-bench"));
    cmd.args(["--preset", "toy", "--quiet", "--out"]).arg(out);
    for s in SETS {
        cmd.args(["--set", s]);
    }
    cmd.env_remove("MAC_RL_FAIL_WRITE")
        .env("RUST_BACKTRACE", "0");
    if let Some(n) = fail {
        cmd.env("MAC_RL_FAIL_WRITE", n.to_string());
    }
    let o = cmd.stdout(Stdio::null()).output().unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

#[test]
fn a_failed_write_stops_cleanly_and_the_rerun_ends_as_an_unbroken_run() {
    let base = std::env::temp_dir().join(format!("mac-bench-wfail-{}", std::process::id()));
    std::fs::remove_dir_all(&base).ok();
    let single = base.join("single");
    let (ok, err) = run(&single, None);
    assert!(ok, "the unbroken run failed:\n{err}");

    let mut rng = StdRng::seed_from_u64(7);
    let mut failed = 0;
    let mut n = 1;
    loop {
        let dir = base.join(format!("fail-{n}"));
        let (ok, err) = run(&dir, Some(n));
        if ok {
            // Past the last write: nothing was injected.
            assert!(failed > 10, "only {failed} writes were failed");
            std::fs::remove_dir_all(&dir).ok();
            break;
        }
        failed += 1;
        assert!(
            !err.contains("panicked"),
            "write {n}: a panic instead of an error:\n{err}"
        );
        assert!(
            err.contains("injected write failure") && err.contains(base.to_str().unwrap()),
            "write {n}: the error does not name the file and the cause:\n{err}"
        );
        let (ok, err) = run(&dir, None);
        assert!(ok, "write {n}: the rerun failed:\n{err}");
        assert_same_results(&single, &dir, &format!("after failing write {n}"));
        std::fs::remove_dir_all(&dir).ok();
        n += rng.random_range(4..10);
    }
    eprintln!("{failed} writes failed in turn, each rerun equal to the unbroken run");
    std::fs::remove_dir_all(&base).ok();
}
