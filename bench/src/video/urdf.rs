//! Videos of a user's URDF robot on Rapier: a seeded random-control rollout, or an episode that
//! the `custom_urdf` example saved (`--save-episodes`), replayed and drawn as the collision
//! shapes Rapier simulates.

use std::path::Path;

use mac_mujoco::render::CameraView;
use mac_rapier::CustomRobot;
use mac_rapier::tasks::joint_reach;
use mac_rl::env::{ControlEnv, Environment};
use mac_rl::physics::TaskParams;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use super::rapier::RapierDrawing;
use super::{VideoFiles, VideoOptions, record};
use crate::{EpisodeResult, EpisodeSpec, Method, RunnerError, RunnerResult};

/// An episode of a URDF robot as `custom_urdf --save-episodes` writes it: the task (a gravity
/// of its family, the joint-reach reward), the environment seed and what was done.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UrdfEpisode {
    /// Task name.
    pub task: String,
    /// Its perturbations (the gravity).
    pub params: TaskParams,
    /// Environment seed of the reset.
    pub seed: u64,
    /// The action of every control step.
    pub actions: Vec<Vec<f64>>,
    /// The reward of every control step.
    pub rewards: Vec<f64>,
    /// Steps after which the environment was reset (none for `custom_urdf`'s episodes, which
    /// stop at the end of the environment's episode).
    #[serde(default)]
    pub resets: Vec<usize>,
}

/// What to draw of a URDF robot: a saved episode, or `steps` seeded random controls.
#[derive(Debug, Clone, PartialEq)]
pub enum UrdfSource {
    /// An episode saved by `custom_urdf`.
    Episode(UrdfEpisode),
    /// Uniformly random controls in [−1, 1] under the nominal gravity.
    Random {
        /// Control steps.
        steps: usize,
        /// Seed of the controls and of the reset.
        seed: u64,
    },
}

/// Loads `urdf` with `robot`'s choices, plays `source` on Rapier and writes
/// `<out>/<stem>.mp4` and `<out>/<stem>.png`.
pub fn render_urdf(
    urdf: &Path,
    robot: &CustomRobot,
    source: &UrdfSource,
    out: &Path,
    stem: &str,
    opts: &VideoOptions,
) -> RunnerResult<VideoFiles> {
    let physics = robot
        .load(urdf)
        .map_err(|e| RunnerError::Config(format!("video: loading {}: {e}", urdf.display())))?;
    let task = std::sync::Arc::new(joint_reach(&physics, None));
    let env_err = |e: mac_rl::env::EnvError| RunnerError::Env {
        family: "custom_urdf".into(),
        task: urdf.display().to_string(),
        source: Box::new(e),
    };
    let params = match source {
        UrdfSource::Episode(e) => e.params.clone(),
        UrdfSource::Random { .. } => TaskParams::nominal(),
    };
    let mut env = ControlEnv::with_params(physics, task, params).map_err(env_err)?;
    let ep = match source {
        UrdfSource::Episode(e) => episode_record(e, &env),
        UrdfSource::Random { steps, seed } => random_episode(&env, *steps, *seed)?,
    };
    // The camera follows the first moving part, from a distance that fits the robot.
    let view = CameraView {
        elevation: -20.0,
        ..CameraView::side("", 0.0)
    };
    let mut draw = RapierDrawing::new(env.physics(), opts, view)?;
    let what = match source {
        UrdfSource::Episode(_) => "MAC",
        UrdfSource::Random { .. } => "random controls",
    };
    let caption = [
        format!("{}  {what}  seed {}", ep.family, ep.seed),
        ep.task_name.clone(),
    ];
    record(&ep, &mut env, out, stem, opts, &caption, |env| {
        draw.frame(env.physics())
    })
}

/// The record a replay needs of a saved episode.
fn episode_record(e: &UrdfEpisode, env: &ControlEnv<mac_rapier::RapierPhysics>) -> EpisodeResult {
    let mut ep = blank(env, Method::Mac, &e.task, e.seed, e.actions.len());
    ep.actions = e.actions.clone();
    ep.rewards = e.rewards.clone();
    ep.resets = e.resets.clone();
    ep
}

/// The robot's name (its file's stem), which stands for the family in captions and files.
fn robot_name(env: &ControlEnv<mac_rapier::RapierPhysics>) -> String {
    Path::new(env.physics().source_label())
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("robot")
        .to_string()
}

/// An empty record of the robot's episode, as the meta-test starts one.
fn blank(
    env: &ControlEnv<mac_rapier::RapierPhysics>,
    method: Method,
    task: &str,
    seed: u64,
    steps: usize,
) -> EpisodeResult {
    use mac_rl::physics::Physics as _;
    let family = robot_name(env);
    let spec = episode_spec(&family, method, task, seed, steps);
    EpisodeResult::empty(&spec, env.physics().model_hash())
}

fn episode_spec<'a>(
    family: &'a str,
    method: Method,
    task: &'a str,
    seed: u64,
    steps: usize,
) -> EpisodeSpec<'a> {
    EpisodeSpec {
        family,
        method,
        task: (0, task),
        seed,
        planner_seed: 0,
        steps,
        window: 0,
    }
}

/// `steps` uniformly random controls from a reset with `seed`, booked (resets after falls and
/// divergences) by the meta-test's own episode runner, on a copy of `env`.
fn random_episode(
    env: &ControlEnv<mac_rapier::RapierPhysics>,
    steps: usize,
    seed: u64,
) -> RunnerResult<EpisodeResult> {
    use mac_rl::physics::Physics as _;
    let copy = ControlEnv::with_params(
        env.physics().clone(),
        env.task().clone(),
        env.params().clone(),
    )
    .map_err(|e| RunnerError::Env {
        family: robot_name(env),
        task: "nominal gravity".into(),
        source: Box::new(e),
    })?;
    let built = crate::BuiltEnv {
        model_hash: copy.physics().model_hash(),
        env: Box::new(copy),
    };
    let (n_obs, n_act) = (env.observation_dim(), env.action_dim());
    // A policy draws from its generator in call order, which the episode fixes.
    let rng = std::sync::Mutex::new(StdRng::seed_from_u64(seed));
    let policy = mac_rl::policy::FnPolicy::new(n_obs, n_act, move |_: &[f64]| {
        let mut rng = rng.lock().unwrap_or_else(|p| p.into_inner());
        (0..n_act).map(|_| rng.random_range(-1.0..=1.0)).collect()
    });
    let family = robot_name(env);
    let spec = episode_spec(&family, Method::Reference, "nominal gravity", seed, steps);
    // The backend's posture probe knows only the paper robots: none here.
    crate::run_reference_episode(&spec, built, &crate::backends::rapier(), &policy, |_, _| {})
}
