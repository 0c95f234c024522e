//! # mac-bench
//!
//! The paper benchmark runner of mac-rl: reproduces the paper's Table I (meta-test total reward
//! of RMPC, FMPC and MAC, ours and the paper's MAC side by side, and optionally the reference
//! policy alone) on any backend, stage by stage, with checkpoints, and writes our numbers
//! beside the paper's. The `mac-bench` program (`src/main.rs`) is its command line.
//!
//! The pipeline is physics-agnostic: a backend plugs in through [`EnvFactory`] (build the
//! environment of a family's meta-task and report the compiled model's hash). [`backends`] wires
//! the MuJoCo and Rapier backends (which know nothing of the runner) and [`ToyFactory`] runs the
//! whole pipeline on the toy family of [`mac_rl::testing`] in seconds.
//!
//! ## Stages
//! For every family of [`RunConfig::families`]:
//! 1. **data**: random-action rollouts in every meta-training task ([`mac_rl::data::collect_random`]);
//! 2. **models**: REPTILE meta-training of the plain MLP (RMPC) and of the ENN (FMPC, MAC), then
//!    optional rounds on the planners' own rollouts ([`AggregateConfig`]); for the methods
//!    beyond the paper ([`Method::BEYOND`]), each member of the ENN ensemble on its own bootstrap
//!    of the data (`[ensemble]`);
//! 3. **reference**: the reference policy of the reference task (SAC trained there, a saved SAC
//!    folder, or the backend's hand-written controller), only when MAC or the reference alone
//!    ([`Method::Reference`]) is run;
//! 4. **meta-test**: every method × test task × seed, [`TestConfig::steps_per_task`] control steps
//!    with online adaptation every step ([`mac_rl::agent::Agent`]).
//!
//! Each stage's output lives under `cache/<family>/` in a folder named after a hash of the
//! configuration it depends on (and of the robot models as compiled), so a rerun with the same
//! configuration reuses it and a change of, say, the MAC horizon reruns only MAC's meta-test.
//! Every file is written atomically ([`mac_rl::data::write_atomic`]); datasets are saved per task,
//! REPTILE every [`CheckpointConfig::reptile_every`] iterations (resumed through the `start`
//! argument of [`mac_rl::meta::reptile_train`]), and meta-test results per (method, task, seed)
//! episode, so an interrupted run loses at most one episode (or one checkpoint period of
//! training) and resumes where it stopped.
//!
//! ## Outputs (in the run folder)
//! - `table.md`, `table.csv`, `table.json`: Table I with our total reward (with its 95 %
//!   bootstrap interval over seeds, on the paper's scale — see [`stats`]) beside the paper's
//!   numbers;
//! - `rewards/<family>.csv`: per-step rewards of every episode, so anyone can recompute the table;
//! - `plots/<family>-task<i>.svg`: reward per step of each method (mean over seeds);
//! - `manifest.json`: git commit, crate and library versions, the resolved configuration of every
//!   family, all seeds, the hash of every robot model as compiled after its task's perturbation,
//!   stage keys and wall times;
//! - `config.toml`: the resolved configuration, loadable with `--preset <run>/config.toml`;
//! - `missing.txt` (only from `mac-bench report` over an unfinished folder): what is missing;
//! - `slurm/` (only from `mac-bench slurm`): the sbatch scripts, their task lists, `submit.sh`
//!   and the jobs' logs.
//!
//! ## Features
//! - Presets are TOML files ([`RunConfig::from_toml`]); any field can be overridden with
//!   `key.path=value` ([`ConfigLoader::set`]), per family through `[overrides.<family>]` tables.
//! - Unknown fields, unknown families and impossible values are errors naming the field.
//! - The upside-down / rolling count for floating-base robots ([`Posture`]) tests the paper's claim
//!   that MAC keeps the Ant from jumping and rolling in low gravity.
//! - Shards ([`run_shard`]): one stage of one family, or single meta-test episodes, computed on
//!   their own in any order into a shared folder; [`report_folder`] makes the tables from it
//!   (byte for byte those of [`run`]) and lists what is missing ([`missing_work`]).
//! - [`slurm`]: the stages as Slurm job arrays chained by `afterok`; resubmitting runs only the
//!   unfinished work.
//! - RMPC and FMPC plan with random shooting, CEM, MPPI or iCEM ([`MpcConfig`]); [`oracle`]
//!   compares those planners on the engine's own dynamics at equal model rows.
//! - Every meta-test episode keeps its actions, and [`replay`] earns its rewards again to the
//!   bit. Feature `video` (default; it brings glutin through mac-mujoco's `render`): `video`
//!   draws a replayed episode with MuJoCo's renderer, headless over EGL, into an MP4 and a
//!   contact sheet; Rapier episodes are drawn as the collision shapes Rapier simulates.
//!
//! ## Limitations
//! - In one process the meta-test episodes share one thread pool; to use more machines, run
//!   shards (by hand or through [`slurm`]).
//! - Videos need Debian's `libegl1`, `libegl-mesa0`, `libgl1-mesa-dri` and `ffmpeg`
//!   (`scripts/setup-video.sh`); episodes recorded before actions were kept cannot be replayed.
//! - A stage folder is trusted once its completion marker exists and its sealed files match
//!   their checksums; delete `cache/` to force a rerun.

pub mod ablation;
pub mod backends;
mod config;
pub mod corpus;
pub mod deviations;
pub mod fresh_clone;
mod metatest;
pub mod oracle;
pub mod paper;
pub mod parity;
pub mod performance;
mod pipeline;
mod plot;
pub mod report;
pub mod results;
mod shard;
pub mod slurm;
/// Hashes of the source files each stage depends on (shared with the build script).
pub mod source_hash;
pub mod stats;
mod store;
mod toy;
#[cfg(feature = "video")]
pub mod video;

pub use config::{
    AggregateConfig, CheckpointConfig, ConfigLoader, FamilyConfig, Method, MpcCem, MpcConfig,
    MpcIcem, MpcMppi, MpcPlanner, PlotConfig, PostureConfig, ReferenceConfig, ReferenceKind,
    RunConfig, Split, TestConfig, TransferConfig, VALIDATION_SEED_OFFSET,
};
pub use metatest::{EpisodeResult, EpisodeSpec, predicted_step, replay, run_reference_episode};
pub use pipeline::{
    FolderReport, Run, RunSummary, StageRecord, StageStatus, missing_work, report_folder, run,
    run_shard,
};
pub use shard::{Shard, StageKind};
pub use store::{load_dataset, save_dataset};
pub use toy::ToyFactory;

use std::path::PathBuf;
use std::sync::Arc;

use mac_rl::env::Environment;
use mac_rl::physics::TaskParams;
use mac_rl::policy::Policy;
use mac_rl::task::{Task, TaskFamily};

/// Errors of the runner.
#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
    /// The configuration is invalid (the message names the field).
    #[error("configuration: {0}")]
    Config(String),
    /// A family the backend does not offer.
    #[error("unknown family `{name}` for the {backend} backend (available: {available})")]
    UnknownFamily {
        /// The name asked for.
        name: String,
        /// Backend name.
        backend: String,
        /// Comma-separated names the backend offers.
        available: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {message}")]
    File {
        /// The file or folder.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// An environment failed.
    #[error("environment of {family} / {task}: {source}")]
    Env {
        /// Family name.
        family: String,
        /// Meta-task name.
        task: String,
        /// The error.
        source: Box<mac_rl::env::EnvError>,
    },
    /// A model failed.
    #[error(transparent)]
    Model(Box<mac_rl::model::ModelError>),
    /// A planner could not be built.
    #[error(transparent)]
    Plan(Box<mac_rl::planner::PlanError>),
    /// The meta-test loop failed.
    #[error("meta-test {family} / {method} / task {task} / seed {seed}: {source}")]
    Agent {
        /// Family name.
        family: String,
        /// Method.
        method: Method,
        /// Test task index.
        task: usize,
        /// Environment seed.
        seed: u64,
        /// The error.
        source: Box<mac_rl::agent::AgentError>,
    },
    /// Training the reference policy failed.
    #[error("reference policy of {family}: {message}")]
    Reference {
        /// Family name.
        family: String,
        /// What went wrong.
        message: String,
    },
    /// Drawing a plot failed.
    #[error("plot {path}: {message}")]
    Plot {
        /// The SVG file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The observer asked to stop; finished stages and episodes are kept for the next run.
    #[error("interrupted; rerun the same command to resume")]
    Interrupted,
}

impl From<mac_rl::model::ModelError> for RunnerError {
    fn from(e: mac_rl::model::ModelError) -> Self {
        Self::Model(Box::new(e))
    }
}

impl From<mac_rl::planner::PlanError> for RunnerError {
    fn from(e: mac_rl::planner::PlanError) -> Self {
        Self::Plan(Box::new(e))
    }
}

/// Result alias of the runner.
pub type RunnerResult<T> = Result<T, RunnerError>;

/// An environment built by an [`EnvFactory`], with the hash of its robot model as compiled after
/// the meta-task's perturbation ([`mac_rl::physics::Physics::model_hash`]).
pub struct BuiltEnv {
    /// The environment, perturbation applied.
    pub env: Box<dyn Environment + Send>,
    /// Hash of the compiled, perturbed model (for provenance and stage keys).
    pub model_hash: u64,
}

/// The robot's torso orientation in one observation, for counting upside-down or rolling steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posture {
    /// World z component of the torso's up axis (1 upright, < 0 upside down).
    pub up_z: f64,
    /// Torso angular speed about horizontal world axes (rad/s): tumbling and rolling, as opposed
    /// to turning about the vertical.
    pub tilt_rate: f64,
}

impl Posture {
    /// The posture of a free-joint torso from its orientation quaternion `w, x, y, z` and its
    /// angular velocity in the body frame (MuJoCo's free-joint `qvel[3..6]`).
    pub fn from_free_joint(quat: [f64; 4], body_angvel: [f64; 3]) -> Self {
        let [w, x, y, z] = quat;
        let n = (w * w + x * x + y * y + z * z).sqrt().max(1e-12);
        let (w, x, y, z) = (w / n, x / n, y / n, z / n);
        // Rotation matrix rows 0 and 1 give the world x/y components of a body-frame vector;
        // row 2, column 2 is the world z of the body's z axis.
        let r = [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
        ];
        let up_z = 1.0 - 2.0 * (x * x + y * y);
        let wx: f64 = (0..3).map(|k| r[0][k] * body_angvel[k]).sum();
        let wy: f64 = (0..3).map(|k| r[1][k] * body_angvel[k]).sum();
        Self {
            up_z,
            tilt_rate: (wx * wx + wy * wy).sqrt(),
        }
    }
}

/// A family's task and meta-task split, as a backend offers it.
#[derive(Clone)]
pub struct FamilySpec {
    /// The task (observation, reward, termination).
    pub task: Arc<dyn Task>,
    /// Train / test / reference meta-tasks.
    pub family: TaskFamily,
    /// Validation tasks outside both the training and the test set, run after the test tasks
    /// by the validation split ([`Split::Validation`]); empty where the family's task
    /// distribution has none to spare (a disabled joint or leg: every one is already train or
    /// test).
    pub validation: Vec<mac_rl::task::MetaTask>,
}

/// What the runner needs from a physics backend.
pub trait EnvFactory: Sync {
    /// Backend name ("mujoco", "rapier", "toy").
    fn backend(&self) -> &str;
    /// Names of the families this backend can build, in table order.
    fn families(&self) -> Vec<String>;
    /// The task and meta-task split of family `name`.
    fn family(&self, name: &str) -> RunnerResult<FamilySpec>;
    /// An environment of family `family` with meta-task `params` applied.
    fn make(&self, family: &str, params: &TaskParams) -> RunnerResult<BuiltEnv>;
    /// The torso posture in observation `obs`, for families with a floating torso (`None`
    /// otherwise, and then no upside-down count is reported).
    fn posture(&self, _family: &str, _obs: &[f64]) -> Option<Posture> {
        None
    }
    /// A hand-written reference controller of the family's reference task, used when
    /// [`ReferenceConfig::kind`] is [`ReferenceKind::Builtin`].
    fn builtin_reference(&self, _family: &str) -> Option<Arc<dyn Policy>> {
        None
    }
    /// Versions of the engine and its crates for the manifest, e.g. `("mujoco library", "3.17.0")`.
    fn versions(&self) -> Vec<(String, String)> {
        Vec::new()
    }
    /// The engine's own dynamics of family `family` under `params` as a model
    /// ([`mac_rl::model::PhysicsOracle`], `copies` engines), for planning without a learned
    /// model (`mac-bench oracle`); `None` when the backend offers none.
    fn oracle(
        &self,
        _family: &str,
        _params: &TaskParams,
        _copies: usize,
    ) -> Option<RunnerResult<Box<dyn mac_rl::model::DynamicsModel>>> {
        None
    }
}

/// A progress bar of one long stage, made by an [`Observer`]. It is shared by the meta-test
/// episodes that run in parallel, hence `Sync`.
pub trait StageProgress: Sync {
    /// Work done so far (in the unit of the total given to [`Observer::stage`]).
    fn set(&self, done: u64);
    /// A short status line (current task, loss…).
    fn message(&self, _msg: &str) {}
    /// The stage is over; `summary` says how it went.
    fn finish(&self, _summary: &str) {}
}

/// Receives the runner's progress: one bar per long stage, and notes. The `mac-bench` program
/// shows them with indicatif; tests use [`Silent`].
pub trait Observer: Sync {
    /// A long stage starts: `label` names it, `total` is its amount of work.
    fn stage(&self, label: &str, total: u64) -> Box<dyn StageProgress + '_>;
    /// A line for the log (stage reused, file written…).
    fn note(&self, _line: &str) {}
    /// Whether the run should stop at the next safe point (between episodes or checkpoints).
    fn interrupted(&self) -> bool {
        false
    }
}

/// An [`Observer`] that shows nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

struct NoBar;

impl StageProgress for NoBar {
    fn set(&self, _done: u64) {}
}

impl Observer for Silent {
    fn stage(&self, _label: &str, _total: u64) -> Box<dyn StageProgress + '_> {
        Box::new(NoBar)
    }
}

/// Facts about the build and the checkout that only the program knows, for the manifest.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Provenance {
    /// `git rev-parse HEAD` of the checkout, if known.
    pub git_commit: Option<String>,
    /// Whether the checkout had uncommitted changes.
    pub git_dirty: Option<bool>,
    /// The compiler that built the program.
    pub rustc: Option<String>,
    /// Crate versions (`mac-rl`, `gemm`, `mujoco-rs`, `rapier3d`…) as resolved in
    /// `Cargo.lock`.
    pub crates: Vec<(String, String)>,
    /// The command line.
    pub command: Vec<String>,
    /// Fingerprints of the code each stage runs; part of the stage keys. Default: this build's.
    pub code: CodeFingerprints,
    /// The CPU's model name (`/proc/cpuinfo`), if known.
    #[serde(default)]
    pub cpu_model: Option<String>,
    /// The widest vector instruction set this CPU offers the matrix kernels (`avx512f`,
    /// `avx2+fma`, …): results are bit-identical across them by design, wall times are not.
    #[serde(default)]
    pub isa: Option<String>,
    /// Threads of the pool the stages ran on.
    #[serde(default)]
    pub threads: Option<usize>,
    /// FNV-1a hash of the preset file as read (hex), so a summary names the exact preset.
    #[serde(default)]
    pub preset_hash: Option<String>,
}

impl Provenance {
    /// This machine's CPU model, vector instruction set and thread count, for the manifest.
    pub fn with_machine(mut self) -> Self {
        self.cpu_model = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        });
        self.isa = Some(mac_rl::nn::vector_isa().to_string());
        self.threads = Some(rayon::current_num_threads());
        self
    }
}

/// Fingerprints of the code each stage runs, hashed from the workspace sources when this crate
/// was built ([`source_hash::SOURCE_GROUPS`]). They are part of the stage keys, so after a change
/// to a stage's code (a planner, the adaptation, a task or a reward) a rerun recomputes that
/// stage and every stage after it instead of silently reusing results of the old code.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct CodeFingerprints {
    /// mac-rl's version, beside the hashes.
    pub version: String,
    /// Random-action data: environments, tasks, backends, robot files.
    pub data: String,
    /// REPTILE models: networks, models, meta-training.
    pub model: String,
    /// The SAC reference: networks, policies, environments.
    pub reference: String,
    /// Meta-test episodes: the whole core (planners, adaptation, rewards), backends, runner.
    pub metatest: String,
}

impl CodeFingerprints {
    /// The fingerprints of this build.
    pub fn built() -> Self {
        Self {
            version: env!("CARGO_PKG_VERSION").to_string(),
            data: env!("MAC_BENCH_CODE_DATA").to_string(),
            model: env!("MAC_BENCH_CODE_MODEL").to_string(),
            reference: env!("MAC_BENCH_CODE_REFERENCE").to_string(),
            metatest: env!("MAC_BENCH_CODE_METATEST").to_string(),
        }
    }
}

impl Default for CodeFingerprints {
    fn default() -> Self {
        Self::built()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn posture_of_upright_flipped_and_rolling_torsos() {
        let up = Posture::from_free_joint([1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 3.0]);
        assert!((up.up_z - 1.0).abs() < 1e-12);
        assert!(up.tilt_rate < 1e-12, "yaw is not rolling");
        // Half a turn about x: upside down.
        let flipped = Posture::from_free_joint([0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0]);
        assert!((flipped.up_z + 1.0).abs() < 1e-12);
        // Rolling about the body x axis while yawed 90°: still a horizontal rotation.
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let rolling = Posture::from_free_joint([s, 0.0, 0.0, s], [2.0, 0.0, 0.0]);
        assert!((rolling.tilt_rate - 2.0).abs() < 1e-9);
        assert!((rolling.up_z - 1.0).abs() < 1e-9);
    }
}
