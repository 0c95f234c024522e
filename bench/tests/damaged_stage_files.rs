//! A stage's files are checked against the checksums its `done.json` recorded before they are
//! reused: a truncated or bit-flipped dataset, model or reference file, or one copied from
//! another run, is computed again, to the bytes an undamaged run holds. (The toy preset trains
//! no SAC reference; the reference stage seals its files the same way.)

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

mod common;
use common::{FMPC_SECONDS, assert_same_results, run_silent, stage_dir, toy_config};

use mac_bench::{StageStatus, ToyFactory};

#[test]
fn damaged_data_and_model_files_are_computed_again() {
    let cfg = toy_config(&FMPC_SECONDS);
    let base = std::env::temp_dir().join(format!("mac-bench-damaged-{}", std::process::id()));
    std::fs::remove_dir_all(&base).ok();
    let (clean, damaged) = (base.join("clean"), base.join("damaged"));
    run_silent(&cfg, &ToyFactory, &clean);
    run_silent(&cfg, &ToyFactory, &damaged);
    let flip = |bytes: &mut Vec<u8>| {
        let k = bytes.len() / 2;
        bytes[k] ^= 0x10;
    };
    for (stage, folder, file) in [
        ("data", "data", "task0.safetensors"),
        ("model enn", "model-enn", "model.safetensors"),
    ] {
        let path = stage_dir(&damaged, "toy", folder).join(file);
        let original = std::fs::read(&path).unwrap();
        for (what, damage) in [
            ("a flipped bit", {
                let mut b = original.clone();
                flip(&mut b);
                b
            }),
            ("a truncated file", original[..original.len() / 3].to_vec()),
        ] {
            std::fs::write(&path, &damage).unwrap();
            let again = run_silent(&cfg, &ToyFactory, &damaged);
            let status = again
                .stages
                .iter()
                .find(|s| s.stage == stage)
                .map(|s| s.status);
            assert!(
                matches!(status, Some(StageStatus::Computed | StageStatus::Resumed)),
                "{stage} with {what}: computed again, not reused ({status:?})"
            );
            assert_eq!(
                std::fs::read(&path).unwrap(),
                original,
                "{stage} with {what}: the same bytes again"
            );
            assert_same_results(&clean, &damaged, &format!("{stage} with {what}"));
        }
    }
    std::fs::remove_dir_all(&base).ok();
}
