//! The reference policies shipped in `references/` load and still run: each one's deterministic
//! return in its reference task stays near the figure its README records.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::path::Path;

use mac_bench::{EnvFactory, backends};
use mac_rl::policy::{SacPolicy, evaluate};

/// Deterministic return of the policy in `dir` on `family`'s reference task: one 1000-step
/// episode.
fn reference_return(family: &str, dir: &str) -> f64 {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(dir);
    let policy = SacPolicy::load(&path).unwrap();
    let factory = backends::mujoco();
    let spec = factory.family(family).unwrap();
    let mut built = factory.make(family, &spec.family.reference.params).unwrap();
    evaluate(&policy, built.env.as_mut(), 1, 0, 1000).unwrap()[0]
}

#[test]
fn the_half_cheetah_reference_runs() {
    // README of references/half_cheetah: 4224-4297 over three evaluation episodes.
    let r = reference_return("half_cheetah_disabled", "references/half_cheetah");
    assert!(r > 3500.0, "return {r}");
}
