//! A torn or corrupted meta-test episode file is reported and computed again: the run goes on
//! and its results equal those of a run that never saw the damage.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

mod common;
use common::{FMPC_SECONDS, assert_same_results, run_silent, stage_dir, toy_config};

use mac_bench::ToyFactory;

#[test]
fn a_damaged_episode_file_is_computed_again() {
    let cfg = toy_config(&FMPC_SECONDS);
    let base = std::env::temp_dir().join(format!("mac-bench-corrupt-{}", std::process::id()));
    std::fs::remove_dir_all(&base).ok();
    let (clean, damaged) = (base.join("clean"), base.join("damaged"));
    let first = run_silent(&cfg, &ToyFactory, &clean);
    run_silent(&cfg, &ToyFactory, &damaged);
    let episode = stage_dir(&damaged, "toy", "metatest-fmpc").join("task0-seed0.json");
    let bytes = std::fs::read(&episode).unwrap();
    for (what, damage) in [
        ("truncated", bytes[..bytes.len() / 2].to_vec()),
        ("not JSON", b"\x00\xff garbage".to_vec()),
        ("another record", b"{\"format\": 1}".to_vec()),
    ] {
        std::fs::write(&episode, &damage).unwrap();
        let again = run_silent(&cfg, &ToyFactory, &damaged);
        assert_eq!(
            again.episodes_computed, 1,
            "{what}: only the damaged episode is computed"
        );
        assert_eq!(
            again.episodes_reused + again.episodes_computed,
            first.episodes_computed,
            "{what}"
        );
        let back: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&episode).unwrap()).unwrap();
        let orig: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(
            back["rewards"], orig["rewards"],
            "{what}: the same episode again"
        );
        assert_same_results(&clean, &damaged, &format!("after a {what} episode file"));
    }
    std::fs::remove_dir_all(&base).ok();
}
