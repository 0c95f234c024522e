//! The reference policies shipped in `references/` load and still run: each one's deterministic
//! return in its reference task stays near the figure its README records.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::path::Path;

use mac_bench::{EnvFactory, backends};
use mac_rl::policy::{SacPolicy, evaluate};

/// Deterministic returns of the policy in `dir` on `family`'s reference task: `episodes`
/// episodes of 1000 steps.
fn reference_returns(family: &str, dir: &str, episodes: usize) -> Vec<f64> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(dir);
    let policy = SacPolicy::load(&path).unwrap();
    let factory = backends::mujoco();
    let spec = factory.family(family).unwrap();
    let mut built = factory.make(family, &spec.family.reference.params).unwrap();
    evaluate(&policy, built.env.as_mut(), episodes, 0, 1000).unwrap()
}

#[test]
fn the_half_cheetah_reference_runs() {
    // README of references/half_cheetah: 4224-4297 over three evaluation episodes.
    let r = reference_returns("half_cheetah_disabled", "references/half_cheetah", 1)[0];
    assert!(r > 3500.0, "return {r}");
}

#[test]
fn the_pier_reference_runs_over_the_blocks() {
    // README of references/half_cheetah_pier: 4195 per 1000 steps over ten evaluation episodes
    // (25-6052); these five, seeded 0: 3968 (444-6019). Now and then an episode gets almost
    // nowhere, so the test checks the mean and that most episodes run.
    let r = reference_returns("half_cheetah_pier", "references/half_cheetah_pier", 5);
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    assert!(mean > 3000.0, "mean {mean}, returns {r:?}");
    assert!(
        r.iter().filter(|&&x| x > 2500.0).count() >= 3,
        "returns {r:?}"
    );
}

#[test]
fn the_ant_reference_walks() {
    // README of references/ant: 1235 per 1000 steps over ten evaluation episodes seeded
    // 1 000 000 on (320-2389); these twenty, seeded 0-19: mean 822 (32-2345), and 918 with the
    // summation order of one-row products before `special_in_gemm` (the same policy: the Ant's
    // contacts turn a last-bit change into another trajectory). Three of them (seeds 9, 10, 13)
    // fall within 70 steps either way, so the test checks the mean and that most episodes walk.
    let r = reference_returns("ant_disabled", "references/ant", 20);
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    assert!(mean > 650.0, "mean {mean}, returns {r:?}");
    assert!(
        r.iter().filter(|&&x| x > 250.0).count() >= 12,
        "returns {r:?}"
    );
}
