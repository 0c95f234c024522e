//! `[policy_data]`: rollouts of a saved SAC policy join every training task's random-action
//! data; the policy's files are part of the data stage's key (a replaced policy recomputes the
//! data, the same policy reuses it); rollouts without a policy are a configuration error.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::path::Path;

mod common;
use common::{FMPC_SECONDS, run_silent, toy_config};

use mac_bench::{RunConfig, RunSummary, StageStatus, ToyFactory};
use mac_rl::env::BoxSpace;
use mac_rl::policy::{Sac, SacConfig};

/// The toy preset shrunk to seconds, with `extra` settings.
fn config(extra: &[&str]) -> RunConfig {
    toy_config(&[&FMPC_SECONDS[..], extra].concat())
}

fn go(out: &Path, cfg: &RunConfig) -> RunSummary {
    run_silent(cfg, &ToyFactory, out)
}

/// The data stage's status and detail ("N transitions").
fn data_stage(s: &RunSummary) -> (StageStatus, String) {
    let st = s.stages.iter().find(|st| st.stage == "data").unwrap();
    (st.status, st.detail.clone())
}

/// An untrained SAC policy for the toy robot (2 observations, 2 actions), saved to `dir`.
fn save_policy(dir: &Path, seed: u64) {
    let space = BoxSpace {
        low: vec![-1.0; 2],
        high: vec![1.0; 2],
    };
    let cfg = SacConfig {
        hidden: vec![8, 8],
        seed,
        ..SacConfig::default()
    };
    Sac::new(2, &space, cfg)
        .unwrap()
        .save_with(dir, false)
        .unwrap();
}

#[test]
fn policy_rollouts_join_the_data_and_key_it() {
    let root = std::env::temp_dir().join(format!("mac-bench-policy-data-{}", std::process::id()));
    std::fs::remove_dir_all(&root).ok();
    let (out, policy) = (root.join("run"), root.join("policy"));
    save_policy(&policy, 1);
    let p = format!("policy_data.policy={:?}", policy.display().to_string());

    let plain = go(&out, &config(&[]));
    let (_, plain_detail) = data_stage(&plain);
    // 6 training tasks × 2 random rollouts × 30 steps (the toy never ends early).
    assert_eq!(plain_detail, "360 transitions");

    let with = config(&[&p, "policy_data.rollouts=3"]);
    let s = go(&out, &with);
    assert_eq!(
        data_stage(&s),
        (StageStatus::Computed, "900 transitions".to_string()),
        "3 policy rollouts of 30 steps join each task's 60 random steps"
    );
    assert_eq!(data_stage(&go(&out, &with)).0, StageStatus::Reused);

    // The same path with another policy in it is other data.
    std::fs::remove_dir_all(&policy).unwrap();
    save_policy(&policy, 2);
    assert_eq!(data_stage(&go(&out, &with)).0, StageStatus::Computed);
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn rollouts_without_a_policy_are_an_error() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../presets/toy.toml");
    let mut l = mac_bench::ConfigLoader::from_file(&path).unwrap();
    l.set("policy_data.rollouts=3").unwrap();
    let err = l.build().unwrap_err().to_string();
    assert!(err.contains("policy_data.policy"), "{err}");
}
