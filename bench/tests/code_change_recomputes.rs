//! Stage keys hold a fingerprint of the code each stage runs: after a change to the meta-test
//! code a rerun recomputes the episodes and reuses data, models and reference; after a change to
//! the data code it recomputes everything.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::path::Path;

use mac_bench::{
    CodeFingerprints, ConfigLoader, Provenance, Run, RunConfig, RunSummary, Silent, StageStatus,
    ToyFactory, run,
};

/// The toy preset, shrunk to seconds: FMPC only (it reads data and the ENN).
fn config() -> RunConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../presets/toy.toml");
    let mut l = ConfigLoader::from_file(&path).unwrap();
    for set in [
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
    ] {
        l.set(set).unwrap();
    }
    l.build().unwrap()
}

fn go(out: &Path, code: CodeFingerprints) -> RunSummary {
    let cfg = config();
    run(&Run {
        config: &cfg,
        factory: &ToyFactory,
        out_dir: out.to_path_buf(),
        cache_dir: None,
        observer: &Silent,
        provenance: Provenance {
            code,
            ..Provenance::default()
        },
    })
    .unwrap()
}

/// The status of each stage, by the stage's name.
fn statuses(s: &RunSummary) -> Vec<(String, StageStatus)> {
    s.stages
        .iter()
        .map(|st| (st.stage.clone(), st.status))
        .collect()
}

fn status(s: &RunSummary, prefix: &str) -> StageStatus {
    statuses(s)
        .into_iter()
        .find(|(n, _)| n.starts_with(prefix))
        .unwrap_or_else(|| panic!("no stage {prefix}: {:?}", statuses(s)))
        .1
}

#[test]
fn a_code_change_recomputes_the_stages_that_run_it() {
    let out = std::env::temp_dir().join(format!("mac-bench-code-{}", std::process::id()));
    std::fs::remove_dir_all(&out).ok();
    let built = CodeFingerprints::built();
    let first = go(&out, built.clone());
    assert_eq!(first.episodes_computed, 2, "{:?}", statuses(&first));
    let again = go(&out, built.clone());
    assert_eq!(again.episodes_computed, 0, "same code: everything reused");

    let planner_edit = CodeFingerprints {
        metatest: "edited".into(),
        ..built.clone()
    };
    let s = go(&out, planner_edit);
    assert_eq!(
        s.episodes_computed,
        2,
        "meta-test code changed: {:?}",
        statuses(&s)
    );
    assert_eq!(status(&s, "data"), StageStatus::Reused);
    assert_eq!(status(&s, "model enn"), StageStatus::Reused);

    let data_edit = CodeFingerprints {
        data: "edited".into(),
        ..built
    };
    let s = go(&out, data_edit);
    assert_eq!(status(&s, "data"), StageStatus::Computed);
    assert_eq!(status(&s, "model enn"), StageStatus::Computed);
    assert_eq!(s.episodes_computed, 2);
    std::fs::remove_dir_all(&out).ok();
}
