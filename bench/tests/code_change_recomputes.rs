//! Stage keys hold a fingerprint of the code each stage runs: after a change to the meta-test
//! code a rerun recomputes the episodes and reuses data, models and reference; after a change to
//! the data code it recomputes everything.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::path::Path;

mod common;
use common::{FMPC_SECONDS, toy_config};

use mac_bench::{
    CodeFingerprints, Provenance, Run, RunConfig, RunSummary, Silent, StageStatus, ToyFactory, run,
};

fn config() -> RunConfig {
    toy_config(&FMPC_SECONDS)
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
