//! The project's MJCF robots and the environments of the paper's benchmarks on them.

use std::path::{Path, PathBuf};

use mac_rl::env::{ControlEnv, EnvError};
use mac_rl::physics::{PhysicsResult, TaskParams};
use mac_rl::task::paper::Benchmark;

use crate::MujocoPhysics;

/// The robot names with an MJCF file in `robots/mujoco/`.
pub const ROBOTS: [&str; 3] = ["half_cheetah", "half_cheetah_pier", "ant"];

/// The folder holding the project's MJCF files (`<repository>/robots/mujoco`).
pub fn robots_dir() -> PathBuf {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    // backends/mujoco → the repository root.
    let root = crate_dir.ancestors().nth(2).unwrap_or(crate_dir);
    root.join("robots").join("mujoco")
}

/// Path of robot `name`'s MJCF file (`robots/mujoco/<name>.xml`); the file may not exist.
pub fn robot_path(name: &str) -> PathBuf {
    robots_dir().join(format!("{name}.xml"))
}

/// Loads robot `name` (one of [`ROBOTS`], or any other file in `robots/mujoco/`).
pub fn load(name: &str) -> PhysicsResult<MujocoPhysics> {
    MujocoPhysics::from_file(robot_path(name))
}

/// The HalfCheetah (`robots/mujoco/half_cheetah.xml`).
pub fn half_cheetah() -> PhysicsResult<MujocoPhysics> {
    load("half_cheetah")
}

/// The HalfCheetah on floating blocks (`robots/mujoco/half_cheetah_pier.xml`).
pub fn half_cheetah_pier() -> PhysicsResult<MujocoPhysics> {
    load("half_cheetah_pier")
}

/// The Ant (`robots/mujoco/ant.xml`).
pub fn ant() -> PhysicsResult<MujocoPhysics> {
    load("ant")
}

/// The environment of a benchmark's task on its robot, with meta-task `params` applied.
pub fn benchmark_env(
    bench: &Benchmark,
    params: &TaskParams,
) -> Result<ControlEnv<MujocoPhysics>, EnvError> {
    let physics = load(bench.robot)?;
    ControlEnv::with_params(physics, bench.task.clone(), params.clone())
}
