//! Helpers shared by the integration tests (included with `mod common;`).
#![allow(dead_code)]

use mac_mujoco::{MujocoPhysics, robots};
use mac_rl::env::ControlEnv;
use mac_rl::physics::TaskParams;
use mac_rl::task::paper::{BENCHMARKS, Benchmark, benchmark};

/// Every benchmark of the paper.
pub fn benchmarks() -> Vec<Benchmark> {
    BENCHMARKS
        .iter()
        .map(|n| benchmark(n).expect("listed benchmark"))
        .collect()
}

/// The environment of `bench` with `params`.
pub fn env(bench: &Benchmark, params: &TaskParams) -> ControlEnv<MujocoPhysics> {
    robots::benchmark_env(bench, params).expect("benchmark environment")
}
