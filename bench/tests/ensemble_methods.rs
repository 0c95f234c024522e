//! The methods beyond the paper in the runner: FMPC and MAC on an ensemble of ENNs. Each member
//! is its own cached REPTILE stage (a larger ensemble reuses a smaller one's members), the
//! ensemble's planner and propagation are configuration, the table reports the new columns and
//! their paired differences, and settings the members cannot train under are errors.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::path::Path;

mod common;
use common::{FMPC_SECONDS, run_silent, toy_config};

use mac_bench::{
    ConfigLoader, Provenance, Run, RunSummary, Shard, Silent, StageKind, StageStatus, ToyFactory,
    missing_work, run_shard,
};

fn sets(extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = FMPC_SECONDS
        .iter()
        .filter(|s| !s.starts_with("test.methods"))
        .map(|s| s.to_string())
        .collect();
    v.push(r#"test.methods=["fmpc", "fmpc_ensemble", "mac_ensemble"]"#.into());
    v.extend(
        [
            "mac.population=16",
            "mac.horizon=2",
            "mac.elites=4",
            // The ensemble FMPC plans with iCEM, FMPC with random shooting.
            "fmpc_ensemble.population=8",
            "fmpc_ensemble.horizon=2",
            "fmpc_ensemble.icem.iterations=2",
            "fmpc_ensemble.icem.elites=2",
            "ensemble.propagation=\"ts_inf\"",
            "ensemble.kappa=0.5",
        ]
        .map(String::from),
    );
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

fn go(out: &Path, extra: &[&str]) -> RunSummary {
    let s = sets(extra);
    let s: Vec<&str> = s.iter().map(String::as_str).collect();
    run_silent(&toy_config(&s), &ToyFactory, out)
}

fn status(s: &RunSummary, stage: &str) -> Option<(StageStatus, String)> {
    s.stages
        .iter()
        .find(|r| r.stage == stage)
        .map(|r| (r.status, r.key.clone()))
}

#[test]
fn members_are_cached_stages_and_the_table_has_the_new_columns() {
    let root = std::env::temp_dir().join(format!("mac-bench-ensemble-{}", std::process::id()));
    std::fs::remove_dir_all(&root).ok();
    let out = root.join("run");

    let first = go(&out, &["ensemble.members=2"]);
    let enn = status(&first, "model enn").unwrap();
    let m0 = status(&first, "model enn-member0").unwrap();
    let m1 = status(&first, "model enn-member1").unwrap();
    assert!(status(&first, "model enn-member2").is_none());
    assert_eq!(m0.0, StageStatus::Computed);
    // Each member is its own network: other seeds and another bootstrap than the ENN's.
    assert_ne!(m0.1, enn.1);
    assert_ne!(m0.1, m1.1);
    for m in ["fmpc_ensemble", "mac_ensemble"] {
        let (st, _) = status(&first, &format!("meta-test {m}")).unwrap();
        assert_eq!(st, StageStatus::Computed, "{m}");
    }
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    let header = table
        .lines()
        .find(|l| l.starts_with("| Environment"))
        .unwrap();
    assert!(header.contains(" FMPC ensemble |"), "{header}");
    assert!(header.contains(" MAC ensemble |"), "{header}");
    // The paper reports no ensemble: no paper column for them.
    assert!(!header.contains("paper FMPC ensemble"), "{header}");
    assert!(table.contains("FMPC ensemble − FMPC"), "{table}");
    assert!(table.contains("MAC ensemble − FMPC ensemble"), "{table}");

    // A third member: the first two are reused, the new one trains, and the ensemble's
    // episodes are computed again (their model changed).
    let more = go(&out, &["ensemble.members=3"]);
    assert_eq!(
        status(&more, "model enn-member0").unwrap(),
        (StageStatus::Reused, m0.1.clone())
    );
    assert_eq!(
        status(&more, "model enn-member1").unwrap().0,
        StageStatus::Reused
    );
    assert_eq!(
        status(&more, "model enn-member2").unwrap().0,
        StageStatus::Computed
    );
    assert_eq!(
        status(&more, "meta-test fmpc").unwrap().0,
        StageStatus::Reused
    );
    assert_eq!(
        status(&more, "meta-test fmpc_ensemble").unwrap().0,
        StageStatus::Computed
    );
    // The propagation shapes the episodes, not the members.
    let ts1 = go(
        &out,
        &["ensemble.members=3", "ensemble.propagation=\"ts1\""],
    );
    assert_eq!(
        status(&ts1, "model enn-member2").unwrap().0,
        StageStatus::Reused
    );
    assert_eq!(
        status(&ts1, "meta-test mac_ensemble").unwrap().0,
        StageStatus::Computed
    );
    // The ensemble methods alone still read the data and train the members.
    let alone = go(
        &out,
        &["ensemble.members=3", r#"test.methods=["fmpc_ensemble"]"#],
    );
    assert_eq!(
        status(&alone, "model enn-member2").unwrap().0,
        StageStatus::Reused
    );
    assert!(status(&alone, "model enn").is_none());
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn settings_the_members_cannot_run_under_are_errors_naming_the_field() {
    let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("../presets/toy.toml");
    for (extra, field) in [
        (vec!["ensemble.members=0"], "ensemble"),
        (vec!["ensemble.kappa=-1"], "ensemble"),
        (
            vec!["aggregate.rounds=1", "aggregate.rollouts=1"],
            "aggregate.rounds",
        ),
        (
            vec!["fmpc_ensemble.icem.noise_beta=-1"],
            "fmpc_ensemble.icem",
        ),
        (vec!["ensemble.sample=true"], "ensemble.sample"),
    ] {
        let mut l = ConfigLoader::from_file(&preset).unwrap();
        for s in sets(&extra) {
            l.set(&s).unwrap();
        }
        let err = l
            .build()
            .and_then(|c| c.validate())
            .unwrap_err()
            .to_string();
        assert!(err.contains(field), "{extra:?}: {err}");
    }
}

/// The members are one shard (one cluster job): a survey lists the `ensemble` stage once, and
/// running it trains every member, after which the survey lists the episodes only.
#[test]
fn the_members_are_one_shard() {
    let root =
        std::env::temp_dir().join(format!("mac-bench-ensemble-shard-{}", std::process::id()));
    std::fs::remove_dir_all(&root).ok();
    let s = sets(&["ensemble.members=3"]);
    let s: Vec<&str> = s.iter().map(String::as_str).collect();
    let cfg = toy_config(&s);
    let spec = Run {
        config: &cfg,
        factory: &ToyFactory,
        out_dir: root.join("run"),
        cache_dir: None,
        observer: &Silent,
        provenance: Provenance::default(),
    };
    let todo = missing_work(&spec).unwrap();
    let ensemble: Vec<&Shard> = todo
        .iter()
        .filter(|s| s.stage == StageKind::Ensemble)
        .collect();
    assert_eq!(
        ensemble,
        [&Shard::stage(StageKind::Ensemble, "toy")],
        "{todo:?}"
    );
    let done = run_shard(&spec, &Shard::stage(StageKind::Ensemble, "toy")).unwrap();
    for k in 0..3 {
        assert_eq!(
            status(&done, &format!("model enn-member{k}")).unwrap().0,
            StageStatus::Computed
        );
    }
    let left = missing_work(&spec).unwrap();
    assert!(
        left.iter()
            .all(|s| s.stage != StageKind::Ensemble && s.stage != StageKind::Data),
        "{left:?}"
    );
    std::fs::remove_dir_all(&root).ok();
}
