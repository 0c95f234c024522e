//! `[transfer]`: with `train_backend` set, the training data comes from that engine while the
//! meta-test runs on the run's backend. A Rapier run trained on MuJoCo collects, byte for byte,
//! the data a MuJoCo run collects; without it, Rapier collects its own.

use std::path::{Path, PathBuf};
use std::process::Command;

const EXE: &str = env!("CARGO_BIN_EXE_mac-bench");

/// A tiny quick-preset run of HalfCheetah-disabled on `backend` into `out`.
fn tiny(out: &Path, backend: &str, extra: &[&str]) -> std::process::Output {
    Command::new(EXE)
        .args([
            "--preset",
            "quick",
            "--env",
            "half_cheetah_disabled",
            "--quiet",
        ])
        .args(["--backend", backend, "--out"])
        .arg(out)
        .args(["--set", "data.rollouts=2", "--set", "data.rollout_len=30"])
        .args([
            "--set",
            "overrides.half_cheetah_disabled.policy_data.rollouts=0",
        ])
        .args([
            "--set",
            "overrides.half_cheetah_disabled.aggregate.rounds=0",
        ])
        .args([
            "--set",
            "reptile.iterations=3",
            "--set",
            "reptile.inner_steps=2",
        ])
        .args(["--set", "test.steps_per_task=3", "--set", "test.seeds=1"])
        .args([
            "--set",
            "test.tasks=[0]",
            "--set",
            "test.methods=[\"fmpc\"]",
        ])
        .args(extra)
        .output()
        .expect("mac-bench starts")
}

/// The first training task's dataset of the run in `out`.
fn data_file(out: &Path) -> PathBuf {
    let family = out.join("cache/half_cheetah_disabled");
    let dir = std::fs::read_dir(&family)
        .expect("cache")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("data-"))
        })
        .expect("a data stage");
    dir.join("task0.safetensors")
}

#[test]
fn training_on_another_engine_collects_that_engines_data() {
    let dir = tempfile::tempdir().expect("temp dir");
    let run = |name: &str, backend: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let o = tiny(&out, backend, extra);
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        std::fs::read(data_file(&out)).expect("dataset")
    };
    let mujoco = run("mujoco", "mujoco", &[]);
    let rapier = run("rapier", "rapier", &[]);
    let crossed = run(
        "crossed",
        "rapier",
        &["--set", "transfer.train_backend=\"mujoco\""],
    );
    assert_ne!(mujoco, rapier, "the two engines collect different data");
    assert_eq!(
        crossed, mujoco,
        "trained on MuJoCo: MuJoCo's data, to the byte"
    );

    // The family must exist on the training engine.
    let o = tiny(
        &dir.path().join("pier"),
        "mujoco",
        &[
            "--env",
            "half_cheetah_pier",
            "--set",
            "transfer.train_backend=\"rapier\"",
        ],
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("has no family half_cheetah_pier"), "{err}");
}
