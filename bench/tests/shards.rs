//! Shards run in any order (meta-test episodes before the models they need, the reference
//! first, the data last) fill a run folder whose report is byte for byte the single-process
//! run's; a folder that lacks work lists exactly what is missing.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::path::{Path, PathBuf};

mod common;

use common::{assert_same_results, stage_dir, toy_config};
use mac_bench::{
    Method, Provenance, Run, RunConfig, Shard, Silent, StageKind, ToyFactory, missing_work,
    report_folder, run, run_shard,
};

/// The toy preset, shrunk to a few seconds.
fn config() -> RunConfig {
    toy_config(&[
        "data.rollouts=2",
        "data.rollout_len=40",
        "model.hidden=[16, 16]",
        "reptile.iterations=20",
        "reptile.inner_steps=2",
        "adapt.window=6",
        "adapt.steps=1",
        "rmpc.population=32",
        "fmpc.population=32",
        "mac.population=32",
        "mac.elites=4",
        "rmpc.horizon=3",
        "fmpc.horizon=3",
        "mac.horizon=3",
        "test.steps_per_task=15",
        "test.seeds=2",
        r#"test.methods=["rmpc", "fmpc", "mac"]"#,
    ])
}

fn folder(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mac-bench-shards-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

fn spec<'a>(cfg: &'a RunConfig, out: &Path) -> Run<'a> {
    Run {
        config: cfg,
        factory: &ToyFactory,
        out_dir: out.to_path_buf(),
        cache_dir: None,
        observer: &Silent,
        provenance: Provenance::default(),
    }
}

#[test]
fn shards_in_any_order_give_the_single_process_tables() {
    let cfg = config();
    let whole = folder("whole");
    run(&spec(&cfg, &whole)).unwrap();

    let parts = folder("parts");
    let run_parts = spec(&cfg, &parts);
    let todo = missing_work(&run_parts).unwrap();
    // Nothing is there yet: data, both models and 3 methods × 2 tasks × 2 seeds; the toy's
    // built-in reference needs no stage.
    assert_eq!(todo.len(), 3 + 12, "{todo:?}");
    assert!(!parts.exists(), "a survey writes nothing");
    let episodes: Vec<&Shard> = todo
        .iter()
        .filter(|s| s.stage == StageKind::Metatest)
        .collect();
    assert!(
        episodes
            .iter()
            .all(|s| s.seed.is_some() && s.task.is_some())
    );

    // MAC's last episode first: it trains the ENN (and makes the data) on its way.
    let mut order: Vec<Shard> = vec![
        Shard::stage(StageKind::Reference, "toy"),
        Shard::episode("toy", Method::Mac, 1, 1),
        Shard::stage(StageKind::Data, "toy"),
    ];
    order.extend(episodes.iter().rev().map(|s| (*s).clone()));
    order.push(Shard::stage(StageKind::Mlp, "toy"));
    for s in &order {
        run_shard(&run_parts, s).unwrap();
    }
    let mac_again = run_shard(&run_parts, &Shard::episode("toy", Method::Mac, 1, 1)).unwrap();
    assert_eq!(
        (mac_again.episodes_computed, mac_again.episodes_reused),
        (0, 1)
    );
    assert!(missing_work(&run_parts).unwrap().is_empty());
    let report = report_folder(&run_parts).unwrap();
    assert!(report.missing.is_empty());
    assert_eq!(report.summary.episodes_reused, 12);
    assert_same_results(&whole, &parts, "between the whole run and the shards");

    // A lost episode is reported, the table says it is incomplete, and a shard restores it.
    let lost = stage_dir(&parts, "toy", "metatest-fmpc").join("task0-seed1.json");
    std::fs::remove_file(&lost).unwrap();
    let report = report_folder(&run_parts).unwrap();
    assert_eq!(
        report.missing,
        vec![Shard::episode("toy", Method::Fmpc, 0, 1)]
    );
    assert!(report.summary.table_markdown.contains("**Incomplete:** 1 "));
    run_shard(&run_parts, &report.missing[0]).unwrap();
    let report = report_folder(&run_parts).unwrap();
    assert!(report.missing.is_empty());
    assert_same_results(&whole, &parts, "after the episode was recomputed");

    // Selections outside the run are errors that name them.
    let bad = |s: Shard| run_shard(&run_parts, &s).unwrap_err().to_string();
    assert!(bad(Shard::stage(StageKind::Data, "ant")).contains("--family ant"));
    assert!(bad(Shard::episode("toy", Method::Mac, 5, 0)).contains("--task 5"));
    assert!(bad(Shard::episode("toy", Method::Mac, 0, 7)).contains("--seed 7"));
    std::fs::remove_dir_all(&whole).ok();
    std::fs::remove_dir_all(&parts).ok();
}
