//! The physics backends the benchmark knows, as [`EnvFactory`]s: the paper's benchmarks on MuJoCo
//! and on Rapier (through [`PaperFactory`] and each backend's robot loader), and the physics-free
//! toy family. The dependency points from the runner to the backends: they know nothing of it.

use mac_mujoco::MujocoPhysics;
use mac_rapier::RapierPhysics;

use crate::paper::PaperFactory;
use crate::{EnvFactory, RunnerError, RunnerResult, ToyFactory};

/// Names accepted by [`factory`], in the order they are listed to the user.
pub const BACKENDS: [&str; 3] = ["mujoco", "rapier", "toy"];

/// The paper's benchmarks on MuJoCo (`robots/mujoco/*.xml`).
pub fn mujoco() -> PaperFactory<MujocoPhysics> {
    PaperFactory::new(
        "mujoco",
        &mac_mujoco::robots::ROBOTS,
        mac_mujoco::robots::load,
    )
    .with_version("mujoco library", mac_mujoco::MUJOCO_VERSION)
}

/// The paper's benchmarks on Rapier (the URDF robots of `robots/urdf/`).
pub fn rapier() -> PaperFactory<RapierPhysics> {
    PaperFactory::new(
        "rapier",
        &mac_rapier::robots::ROBOTS,
        mac_rapier::robots::load,
    )
}

/// The factory of backend `name` (one of [`BACKENDS`]).
pub fn factory(name: &str) -> RunnerResult<Box<dyn EnvFactory>> {
    match name {
        "toy" => Ok(Box::new(ToyFactory)),
        "mujoco" => Ok(Box::new(mujoco())),
        "rapier" => Ok(Box::new(rapier())),
        other => Err(RunnerError::Config(format!(
            "unknown backend `{other}` (known: {})",
            BACKENDS.join(", ")
        ))),
    }
}
