//! Two `mac-bench` processes on one run folder (two shells, or a Slurm resubmission beside
//! queued jobs): each stage and each episode is computed by one of them only, the other waits
//! for it and reuses it, and the folder ends as a single run leaves it.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

mod common;
use common::{assert_same_results, run_silent, toy_config};

use std::process::{Command, Stdio};

/// The toy preset, shrunk, with three seeds of FMPC and MAC: 12 episodes.
const SETS: [&str; 13] = [
    "data.rollouts=2",
    "data.rollout_len=30",
    "model.hidden=[8, 8]",
    "reptile.iterations=60",
    "reptile.inner_steps=2",
    "fmpc.population=16",
    "fmpc.horizon=2",
    "mac.population=16",
    "mac.horizon=2",
    "mac.elites=4",
    "test.steps_per_task=40",
    "test.seeds=3",
    r#"test.methods=["fmpc", "mac"]"#,
];

/// Stage lines `<family> · <stage>: computed …` of one process's output.
fn computed(out: &str) -> Vec<String> {
    out.lines()
        .filter_map(|l| {
            let (stage, rest) = l.split_once(": ")?;
            rest.starts_with("computed").then(|| stage.to_string())
        })
        .collect()
}

/// `episodes: N computed, M reused` of one process's output.
fn episodes(out: &str) -> (usize, usize) {
    let line = out
        .lines()
        .find(|l| l.starts_with("episodes: "))
        .unwrap_or_else(|| panic!("no episode count in:\n{out}"));
    let n: Vec<usize> = line
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|w| w.parse().ok())
        .collect();
    (n[0], n[1])
}

#[test]
fn two_processes_on_one_folder_compute_each_piece_once() {
    let base = std::env::temp_dir().join(format!("mac-bench-two-{}", std::process::id()));
    std::fs::remove_dir_all(&base).ok();
    let (shared, single) = (base.join("shared"), base.join("single"));
    let spawn = || {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_mac-bench"));
        cmd.args(["--preset", "toy", "--out"]).arg(&shared);
        for s in SETS {
            cmd.args(["--set", s]);
        }
        cmd.stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let outputs: Vec<String> = [a, b]
        .into_iter()
        .map(|child| {
            let o = child.wait_with_output().unwrap();
            let text = format!(
                "{}{}",
                String::from_utf8_lossy(&o.stdout),
                String::from_utf8_lossy(&o.stderr)
            );
            assert!(o.status.success(), "a process failed:\n{text}");
            text
        })
        .collect();
    let (ca, cb) = (computed(&outputs[0]), computed(&outputs[1]));
    for stage in &ca {
        assert!(
            !cb.contains(stage),
            "`{stage}` computed by both:\n{}\n---\n{}",
            outputs[0],
            outputs[1]
        );
    }
    for stage in ["toy · data", "toy · model enn"] {
        assert!(
            ca.iter().chain(&cb).any(|s| s == stage),
            "`{stage}` computed by neither"
        );
    }
    let ((comp_a, _), (comp_b, _)) = (episodes(&outputs[0]), episodes(&outputs[1]));
    assert_eq!(comp_a + comp_b, 12, "each of the 12 episodes computed once");
    let sets: Vec<&str> = SETS.to_vec();
    run_silent(&toy_config(&sets), &mac_bench::ToyFactory, &single);
    assert_same_results(&single, &shared, "after two writers");
    std::fs::remove_dir_all(&base).ok();
}
