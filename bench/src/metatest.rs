//! One meta-test episode: a method on one test task with one environment seed, online adaptation
//! every control step.

use serde::{Deserialize, Serialize};

use super::{BuiltEnv, EnvFactory, Method, PostureConfig, RunnerError, RunnerResult};
use mac_rl::agent::{Agent, AgentError};
use mac_rl::model::DynamicsModel;
use mac_rl::planner::Planner;

/// The record of one meta-test episode, saved as one JSON file so an interruption loses at most
/// the episode that was running.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Family name.
    pub family: String,
    /// Method.
    pub method: Method,
    /// Test task index.
    pub task: usize,
    /// Test task name.
    pub task_name: String,
    /// Environment seed of the first reset (later resets continue its stream).
    pub seed: u64,
    /// Seed of the planner's sampler.
    pub planner_seed: u64,
    /// Hash of the robot model as compiled for this task (hex).
    pub model_hash: String,
    /// Reward of every control step.
    pub rewards: Vec<f64>,
    /// Steps (0-based) after which the environment episode ended (fell or hit its time limit)
    /// and was reset; the run continues until all steps are done.
    pub resets: Vec<usize>,
    /// Steps that ended in a termination (a fall), including one at the very last step.
    pub terminations: usize,
    /// World z of the torso's up axis after every step (empty without a posture probe).
    pub up_z: Vec<f32>,
    /// Torso angular speed about horizontal axes after every step, rad/s (empty without a probe).
    pub tilt_rate: Vec<f32>,
    /// The training embedding the adaptation of every step started from (−1 for the MLP): the
    /// argmax, or the drawn one when `adapt.selection` samples.
    pub likely_task: Vec<i32>,
    /// Wall time of the episode in seconds.
    pub seconds: f64,
}

/// Upside-down and rolling step counts of some episodes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PostureCounts {
    /// Steps with the torso upside down.
    pub upside_down: usize,
    /// Steps with the torso rolling or tumbling.
    pub rolling: usize,
    /// Steps with either.
    pub either: usize,
}

impl EpisodeResult {
    /// Total reward.
    pub fn total(&self) -> f64 {
        self.rewards.iter().sum()
    }

    /// Upside-down / rolling counts, if the episode has posture data.
    pub fn posture_counts(&self, cfg: &PostureConfig) -> Option<PostureCounts> {
        if self.up_z.is_empty() {
            return None;
        }
        let mut c = PostureCounts::default();
        for (&u, &w) in self.up_z.iter().zip(&self.tilt_rate) {
            let flipped = f64::from(u) < cfg.upside_down_below;
            let rolling = f64::from(w) > cfg.rolling_rate;
            c.upside_down += usize::from(flipped);
            c.rolling += usize::from(rolling);
            c.either += usize::from(flipped || rolling);
        }
        Some(c)
    }
}

/// What identifies an episode.
pub struct EpisodeSpec<'a> {
    /// Family name.
    pub family: &'a str,
    /// Method.
    pub method: Method,
    /// Test task index and name.
    pub task: (usize, &'a str),
    /// Environment seed.
    pub seed: u64,
    /// Seed the planner was built with (recorded for provenance).
    pub planner_seed: u64,
    /// Control steps.
    pub steps: usize,
    /// Adaptation window `o`.
    pub window: usize,
}

/// Runs one episode: reset with `spec.seed`, then `spec.steps` control steps of adapt → plan →
/// act → remember. When the environment's episode ends early (the Ant falls, a time limit), it is
/// reset — continuing its seeded stream — and the run goes on with the same window (the task has
/// not changed) until all steps are done. `on_step` sees the step index and reward.
pub fn run_episode(
    spec: &EpisodeSpec<'_>,
    built: BuiltEnv,
    factory: &dyn EnvFactory,
    model: &dyn DynamicsModel,
    planner: &mut dyn Planner,
    mut on_step: impl FnMut(usize, f64),
) -> RunnerResult<EpisodeResult> {
    let start = std::time::Instant::now();
    let BuiltEnv {
        mut env,
        model_hash,
    } = built;
    let fail = |source: AgentError| RunnerError::Agent {
        family: spec.family.to_string(),
        method: spec.method,
        task: spec.task.0,
        seed: spec.seed,
        source: Box::new(source),
    };
    let mut agent = Agent::new(model, planner, spec.window);
    let mut obs = env
        .reset(Some(spec.seed))
        .map_err(|e| fail(AgentError::Env(e)))?;
    let mut out = EpisodeResult {
        family: spec.family.to_string(),
        method: spec.method,
        task: spec.task.0,
        task_name: spec.task.1.to_string(),
        seed: spec.seed,
        planner_seed: spec.planner_seed,
        model_hash: format!("{model_hash:016x}"),
        rewards: Vec::with_capacity(spec.steps),
        resets: Vec::new(),
        terminations: 0,
        up_z: Vec::new(),
        tilt_rate: Vec::new(),
        likely_task: Vec::with_capacity(spec.steps),
        seconds: 0.0,
    };
    for t in 0..spec.steps {
        let (action, ctx) = agent.act(&obs).map_err(fail)?;
        let step = env.step(&action).map_err(|e| fail(AgentError::Env(e)))?;
        agent.observe(&obs, &action, &step.obs);
        out.rewards.push(step.reward);
        out.likely_task
            .push(ctx.likely_task.map_or(-1, |i| i as i32));
        if let Some(p) = factory.posture(spec.family, &step.obs) {
            out.up_z.push(p.up_z as f32);
            out.tilt_rate.push(p.tilt_rate as f32);
        }
        on_step(t, step.reward);
        out.terminations += usize::from(step.terminated);
        if step.done() && t + 1 < spec.steps {
            out.resets.push(t);
            obs = env.reset(None).map_err(|e| fail(AgentError::Env(e)))?;
        } else {
            obs = step.obs;
        }
    }
    if !out.up_z.is_empty() && out.up_z.len() != out.rewards.len() {
        // A probe that answers only sometimes would misalign the counts; drop it.
        out.up_z.clear();
        out.tilt_rate.clear();
    }
    out.seconds = start.elapsed().as_secs_f64();
    Ok(out)
}
