//! # mac-mujoco
//!
//! The MuJoCo backend of mac-rl: [`MujocoPhysics`] implements [`mac_rl::physics::Physics`] over
//! [mujoco-rs](https://crates.io/crates/mujoco-rs) 7 (MuJoCo 3.17.0) for any MJCF model, and
//! [`robots`] opens the project's HalfCheetah, HalfCheetah-pier and Ant models and builds the
//! environments of the paper's benchmarks (the `mac-bench` runner offers them through its
//! generic paper factory).
//!
//! ```no_run
//! use mac_mujoco::robots;
//! use mac_rl::prelude::*;
//!
//! let bench = mac_rl::task::paper::benchmark("half_cheetah_disabled").expect("known benchmark");
//! let mut env = robots::benchmark_env(&bench, &bench.family.test[0].params)?;
//! let obs = env.reset(Some(0))?;
//! let step = env.step(&vec![0.0; env.action_dim()])?;
//! # let _ = (obs, step);
//! # Ok::<(), EnvError>(())
//! ```
//!
//! ## Features
//! - Perturbations are exact and absolute: [`Physics::apply`](mac_rl::physics::Physics::apply)
//!   parses the nominal MJCF again, writes gravity, joint damping and limb scaling into the model
//!   specification (`mjSpec`) and recompiles, so masses, inertias and collision bounds of scaled
//!   geoms are recomputed. Actuator gains multiply the control.
//! - Full-state snapshots (`mjSTATE_INTEGRATION`): restore → step replays bit-exactly.
//! - Divergence (MuJoCo's bad-position/velocity/acceleration warnings, non-finite state) is a
//!   [`PhysicsError::Diverged`](mac_rl::physics::PhysicsError::Diverged); a missing, malformed or
//!   uncompilable MJCF is a [`PhysicsError::Model`](mac_rl::physics::PhysicsError::Model) naming the
//!   file. Neither panics.
//! - [`Physics::model_hash`](mac_rl::physics::Physics::model_hash) hashes the compiled model's
//!   binary image (and the actuator gains), so two runs can prove they simulated the same robot.
//! - Feature `render` (off by default: it brings glutin): `render` draws frames offscreen with
//!   MuJoCo's own renderer over EGL, headless, with a camera that follows a body, and draws
//!   robots another engine simulates as posed mocap bodies.
//!
//! ## Setup
//! mujoco-rs links the MuJoCo 3.17.0 shared library dynamically. `bash scripts/setup-mujoco.sh`
//! (run by the Makefile) fetches it from the pinned PyPI wheel into `.mujoco/lib/`;
//! `.cargo/config.toml` points `MUJOCO_DYNAMIC_LINK_DIR` there, and this crate's build script adds
//! the folder as an rpath, so tests, examples and benches run without `LD_LIBRARY_PATH`.
//!
//! ## Limitations
//! - `LimbScale` scales geoms, joints, sites and child bodies attached directly to bodies of the
//!   limb; elements inside `<frame>`s, meshes' vertices and explicitly authored inertias are not
//!   scaled. Box and ellipsoid half-sizes all scale with `size`.
//! - Actuator gains multiply the control before MuJoCo clamps it to `ctrlrange`, so a gain above 1
//!   cannot exceed the control range.
//! - MuJoCo's own fatal errors (such as running out of its memory arena) end the process, as in
//!   every MuJoCo binding; the shipped models stay far from those limits.
//! - One [`MujocoPhysics`] per thread: it is `Send` but not `Sync`.
//! - The robot paths of [`robots`] point into this repository's `robots/` folder.

mod edit;
mod physics;
#[cfg(feature = "render")]
pub mod render;
pub mod robots;

pub use mujoco_rs;
pub use physics::{MUJOCO_VERSION, MujocoPhysics};
