//! # mac-rl
//!
//! Model-based meta-reinforcement learning for robots: the Meta Adaptation Controller (MAC) of
//! Daaboul, Ikels and Zöllner, "Robotic Control Using Model Based Meta Adaption", with its
//! baselines, on any physics engine that implements [`physics::Physics`].
//!
//! ## What is inside
//! - [`physics`], [`task`], [`env`](mod@env): the contracts (and [`task::generic`]: a posture
//!   task and a gravity family for any robot). A backend implements `Physics`; tasks are
//!   written once against it; [`env::ControlEnv`] joins them with Gymnasium step semantics.
//! - [`nn`]: the project's networks on plain `f32` buffers and the fused CPU trainer (forward
//!   keeping activations, backward as GEMMs, in-place SGD-with-momentum and Adam) that REPTILE,
//!   online adaptation and SAC all train with.
//! - [`model`]: running normaliser, MLP and Embedding Neural Network (ENN) dynamics models,
//!   FAMLE online adaptation (most likely embedding, then gradient steps on weights and
//!   embedding), [`model::Ensemble`], K members on bootstrapped data with PETS's propagations
//!   (expectation, TS1, TS∞ with an optional `mean − κ·std` score), optional Gaussian heads
//!   trained on the negative log-likelihood (planning uses their mean, or draws from them:
//!   PETS's trajectory sampling), and
//!   [`model::FrozenNet`], the fused inference network planners use.
//! - [`meta`]: REPTILE meta-training (paper Alg. 1) for the MLP (RMPC) and the ENN (FMPC, MAC).
//! - [`planner`]: random shooting, CEM, MPPI and iCEM MPC, MAC (paper Alg. 3) with a reference
//!   policy, and [`planner::PolicyPlanner`], any policy behind the planner trait (the reference
//!   alone).
//! - [`agent`]: the meta-testing loop (adapt every step, plan, act).
//! - [`policy`]: the `Policy` trait, closure policies, and soft actor-critic ([`policy::Sac`]),
//!   which trains reference policies on any environment and saves them as [`policy::SacPolicy`].
//! - [`data`]: transitions, per-task datasets, random-action collection.
//! - [`testing`]: a physics-free toy robot and the conformance suite every backend runs.
//!
//! ## Features
//! - Every random draw comes from a generator seeded by the caller: the same seed gives
//!   bit-identical training and actions.
//! - Planners score the whole population with one batched model call per horizon step.
//!
//! - Every matrix product goes through [`nn::gemm`] (the `gemm` crate, AVX-512 kernels chosen at
//!   run time where the CPU has them); training and planning are measured against that roofline
//!   in `benches/training.rs` and `benches/planning.rs`.
//! - Feature `candle` (off by default): conversions of the networks to candle tensors
//!   (`nn::candle`), the reference the trainer is tested against and a way to candle's devices.
//!
//! ## Using it from your crate
//! Add `[profile.dev.package."*"] opt-level = 3` to your `Cargo.toml`: without it, debug builds
//! and `cargo test` run the matrix kernels and `rayon` unoptimised, and training crawls. A new
//! backend starts from the template crate `examples/custom_backend/` of the repository (a
//! pendulum, its task, the conformance tests, a MAC program).
//!
//! ## Limitations
//! - CPU only; at the paper's scale a MAC step takes seconds on 2 cores, so the CPU presets
//!   shrink population, horizon and width.
//! - The core ships no physics engine: see the `mac-mujoco` and `mac-rapier` crates; the paper
//!   benchmark runner (Table I) is the `mac-bench` crate.

pub mod agent;
pub mod data;
pub mod env;
pub mod meta;
pub mod model;
pub mod nn;
pub mod physics;
pub mod planner;
pub mod policy;
pub mod task;
pub mod testing;

/// The `rand` this crate is built against (0.9): [`task::Task::initialize`] takes its
/// `RngCore`, so a backend or task crate can use this one instead of pinning the same version.
pub use rand;

/// The names most programs need.
pub mod prelude {
    pub use crate::agent::{Agent, StepRecord};
    pub use crate::data::{CollectConfig, Dataset, Transition, collect_policy, collect_random};
    pub use crate::env::{ControlEnv, EnvError, Environment, Step};
    pub use crate::meta::{ReptileConfig, reptile_train};
    pub use crate::model::{
        AdaptConfig, Context, DynamicsModel, EmbeddingSelection, Ensemble, EnsembleConfig,
        ModelConfig, NeuralModel, Propagation, Window,
    };
    pub use crate::nn::Activation;
    pub use crate::physics::{
        Perturbation, Physics, PhysicsError, PhysicsResult, Snapshot, TaskParams,
    };
    pub use crate::planner::{
        Cem, CemConfig, Icem, IcemConfig, Mac, MacConfig, Mppi, MppiConfig, PlanError, Planner,
        PolicyPlanner, RandomShooting, ShootingConfig,
    };
    pub use crate::policy::{FnPolicy, Policy};
    pub use crate::task::generic::{JointReach, gravity_family};
    pub use crate::task::{MetaTask, Task, TaskFamily};
    pub use rand::RngCore;
}
