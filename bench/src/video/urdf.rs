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
use crate::{EpisodeResult, Method, RunnerError, RunnerResult};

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
        UrdfSource::Random { steps, seed } => random_episode(&mut env, *steps, *seed)?,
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
    let mut ep = blank(env, &e.task, e.seed);
    ep.method = Method::Mac;
    ep.actions = e.actions.clone();
    ep.rewards = e.rewards.clone();
    ep.resets = e.resets.clone();
    ep
}

fn blank(env: &ControlEnv<mac_rapier::RapierPhysics>, task: &str, seed: u64) -> EpisodeResult {
    use mac_rl::physics::Physics as _;
    let name = env.physics().source_label();
    let name = Path::new(name)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("robot");
    EpisodeResult {
        family: name.to_string(),
        method: Method::Reference,
        task: 0,
        task_name: task.to_string(),
        seed,
        planner_seed: 0,
        model_hash: format!("{:016x}", env.physics().model_hash()),
        rewards: Vec::new(),
        resets: Vec::new(),
        terminations: 0,
        up_z: Vec::new(),
        tilt_rate: Vec::new(),
        likely_task: Vec::new(),
        predicted_rewards: Vec::new(),
        divergences: Vec::new(),
        actions: Vec::new(),
        seconds: 0.0,
    }
}

/// `steps` uniformly random controls from a reset with `seed`, resetting where the
/// environment's episode ends, recorded for the replay that draws them.
fn random_episode(
    env: &mut ControlEnv<mac_rapier::RapierPhysics>,
    steps: usize,
    seed: u64,
) -> RunnerResult<EpisodeResult> {
    let mut ep = blank(env, "nominal gravity", seed);
    let fail = |e: mac_rl::env::EnvError| RunnerError::Env {
        family: ep.family.clone(),
        task: ep.task_name.clone(),
        source: Box::new(e),
    };
    let mut rng = StdRng::seed_from_u64(seed);
    env.reset(Some(seed)).map_err(fail)?;
    let n = env.action_dim();
    let (mut actions, mut rewards, mut resets) = (Vec::new(), Vec::new(), Vec::new());
    for t in 0..steps {
        let a: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..=1.0)).collect();
        let (reward, done) = match env.step(&a) {
            Ok(s) => (s.reward, s.done()),
            Err(e) if crate::metatest::ends_episode(&e) => (0.0, true),
            Err(e) => return Err(fail(e)),
        };
        actions.push(a);
        rewards.push(reward);
        if done && t + 1 < steps {
            resets.push(t);
            env.reset(None).map_err(fail)?;
        }
    }
    ep.actions = actions;
    ep.rewards = rewards;
    ep.resets = resets;
    Ok(ep)
}
