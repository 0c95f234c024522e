//! One meta-test episode: a method on one test task with one environment seed, online adaptation
//! every control step.

use serde::{Deserialize, Serialize};

use super::{BuiltEnv, EnvFactory, Method, PostureConfig, RunnerError, RunnerResult};
use mac_rl::agent::{Agent, AgentError};
use mac_rl::env::{EnvError, Environment, Step};
use mac_rl::model::{Context, DynamicsModel, ModelError};
use mac_rl::physics::PhysicsError;
use mac_rl::planner::Planner;
use mac_rl::policy::Policy;
use mac_rl::task::Task;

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
    /// The reward of every control step as the adapted model predicted it when the step was
    /// planned: the task's reward of the executed action and the model's next state (empty in
    /// results written before it was recorded). Against `rewards`, it shows where the planner
    /// exploits the model's errors. A non-finite prediction (a diverging model) is written as
    /// `null` and read back as NaN.
    #[serde(default, deserialize_with = "nan_for_null")]
    pub predicted_rewards: Vec<f64>,
    /// Steps whose simulation diverged (booked with reward 0 and followed by a reset, like a
    /// fall) with the backend's reason; empty in results written before it was recorded.
    #[serde(default)]
    pub divergences: Vec<Divergence>,
    /// The action sent to the environment at every control step (empty in results written
    /// before it was recorded). With `seed` and `resets` it is all a replay needs: the engines
    /// are deterministic, so replaying it earns `rewards` again to the bit ([`crate::video`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub actions: Vec<Vec<f64>>,
    /// Wall time of the episode in seconds.
    pub seconds: f64,
}

/// A control step whose simulation diverged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Divergence {
    /// The step (0-based).
    pub step: usize,
    /// What the backend said.
    pub reason: String,
}

/// Numbers that JSON wrote as `null` (serde_json's NaN and ±∞) read back as NaN, so that an
/// episode file with a diverged prediction still loads.
fn nan_for_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    let v: Vec<Option<f64>> = Vec::deserialize(d)?;
    Ok(v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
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

/// The rewards the adapted model predicted for some executed steps, against what they earned.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Promise {
    /// Steps counted.
    pub steps: usize,
    /// Sum of the predicted rewards.
    pub predicted: f64,
    /// Sum of the obtained rewards.
    pub obtained: f64,
}

impl Promise {
    /// Adds the counts of `other`.
    pub fn merge(&mut self, other: &Self) {
        self.steps += other.steps;
        self.predicted += other.predicted;
        self.obtained += other.obtained;
    }
}

/// [`Promise`]s of the upright steps and of the steps upside down or rolling (all steps count
/// as upright without a posture probe).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Promises {
    /// Steps neither upside down nor rolling.
    pub upright: Promise,
    /// Steps upside down or rolling.
    pub flipped: Promise,
}

impl Promises {
    /// Adds the counts of `other`.
    pub fn merge(&mut self, other: &Self) {
        self.upright.merge(&other.upright);
        self.flipped.merge(&other.flipped);
    }
}

/// Whether a failed step ends the environment episode (the simulation diverged, or its state
/// is no longer finite) rather than the run: the next step starts from a reset, as after a fall.
pub(crate) fn ends_episode(e: &EnvError) -> bool {
    matches!(
        e,
        EnvError::NonFiniteState { .. } | EnvError::Physics(PhysicsError::Diverged { .. })
    )
}

impl EpisodeResult {
    /// Books step `t` whose simulation diverged: reward 0, the posture of the state before it
    /// (the probe cannot read a diverged one), a reset, and the reason in `divergences`.
    /// Whether the caller must reset (not after the last step).
    fn diverge(&mut self, spec: &EpisodeSpec<'_>, t: usize, e: &EnvError) -> bool {
        self.rewards.push(0.0);
        if let (Some(z), Some(r)) = (self.up_z.last().copied(), self.tilt_rate.last().copied()) {
            self.up_z.push(z);
            self.tilt_rate.push(r);
        }
        self.divergences.push(Divergence {
            step: t,
            reason: e.to_string(),
        });
        let again = t + 1 < spec.steps;
        if again {
            self.resets.push(t);
        }
        again
    }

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
        for t in 0..self.up_z.len() {
            let Some((flipped, rolling)) = self.posture(t, cfg) else {
                break;
            };
            c.upside_down += usize::from(flipped);
            c.rolling += usize::from(rolling);
            c.either += usize::from(flipped || rolling);
        }
        Some(c)
    }

    /// Whether the torso was upside down and whether it was rolling at step `t`, if the
    /// episode has posture data for that step.
    fn posture(&self, t: usize, cfg: &PostureConfig) -> Option<(bool, bool)> {
        let (&u, &w) = self.up_z.get(t).zip(self.tilt_rate.get(t))?;
        Some((
            f64::from(u) < cfg.upside_down_below,
            f64::from(w) > cfg.rolling_rate,
        ))
    }

    /// Predicted against obtained rewards, split by posture, if the episode recorded its
    /// predictions. Steps whose prediction is not finite are left out of both sums.
    pub fn promises(&self, cfg: &PostureConfig) -> Option<Promises> {
        if self.predicted_rewards.len() != self.rewards.len() || self.rewards.is_empty() {
            return None;
        }
        let mut out = Promises::default();
        for (t, (&p, &r)) in self.predicted_rewards.iter().zip(&self.rewards).enumerate() {
            if !p.is_finite() {
                continue;
            }
            let flipped = self
                .posture(t, cfg)
                .is_some_and(|(upside_down, rolling)| upside_down || rolling);
            let c = if flipped {
                &mut out.flipped
            } else {
                &mut out.upright
            };
            c.steps += 1;
            c.predicted += p;
            c.obtained += r;
        }
        Some(out)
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

impl EpisodeSpec<'_> {
    /// `source`, as the error of this episode.
    fn error(&self, source: AgentError) -> RunnerError {
        RunnerError::Agent {
            family: self.family.to_string(),
            method: self.method,
            task: self.task.0,
            seed: self.seed,
            source: Box::new(source),
        }
    }
}

/// The next state `model` predicts under `ctx` for `action` in `obs`, and the reward `task`
/// gives that transition: what the planner was promised for the step.
pub fn predicted_step(
    model: &dyn DynamicsModel,
    ctx: &Context,
    task: &dyn Task,
    obs: &[f64],
    action: &[f64],
) -> Result<(f64, Vec<f64>), ModelError> {
    let as_f32 = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let mut next = vec![0.0f32; model.state_dim()];
    model.predict(ctx, &as_f32(obs), &as_f32(action), &mut next)?;
    let next: Vec<f64> = next.iter().map(|&x| f64::from(x)).collect();
    Ok((task.reward(obs, action, &next), next))
}

/// Runs one episode: reset with `spec.seed`, then `spec.steps` control steps of adapt → plan →
/// act → remember; `task` scores the model's prediction of every executed step
/// ([`predicted_step`]). When the environment's episode ends early (the Ant falls, a time
/// limit), it is reset — continuing its seeded stream — and the run goes on with the same window
/// (the task has not changed) until all steps are done. `on_step` sees the step index and
/// reward.
pub fn run_episode(
    spec: &EpisodeSpec<'_>,
    built: BuiltEnv,
    factory: &dyn EnvFactory,
    model: &dyn DynamicsModel,
    task: &dyn Task,
    planner: &mut dyn Planner,
    mut on_step: impl FnMut(usize, f64),
) -> RunnerResult<EpisodeResult> {
    let start = std::time::Instant::now();
    let BuiltEnv {
        mut env,
        model_hash,
    } = built;
    let fail = |source: AgentError| spec.error(source);
    let mut agent = Agent::with_window(model, planner, spec.window);
    let mut obs = env
        .reset(Some(spec.seed))
        .map_err(|e| fail(AgentError::Env(e)))?;
    let mut out = EpisodeResult::empty(spec, model_hash);
    for t in 0..spec.steps {
        let (action, ctx) = agent.act(&obs).map_err(fail)?;
        let stepped = env.step(&action);
        out.actions.push(action.clone());
        let (promised, _) = predicted_step(model, &ctx, task, &obs, &action)
            .map_err(|e| fail(AgentError::Model(e)))?;
        out.predicted_rewards.push(promised);
        out.likely_task
            .push(ctx.likely_task.map_or(-1, |i| i as i32));
        let step = match stepped {
            Ok(step) => step,
            Err(e) if ends_episode(&e) => {
                on_step(t, 0.0);
                if out.diverge(spec, t, &e) {
                    obs = env.reset(None).map_err(|e| fail(AgentError::Env(e)))?;
                }
                continue;
            }
            Err(e) => return Err(fail(AgentError::Env(e))),
        };
        agent.observe(&obs, &action, &step.obs);
        on_step(t, step.reward);
        obs = match out.book(factory, spec, t, step) {
            Some(next) => next,
            None => env.reset(None).map_err(|e| fail(AgentError::Env(e)))?,
        };
    }
    out.finish(start);
    Ok(out)
}

/// Runs one episode of `policy` alone ([`Method::Reference`]): no model, no planner, no
/// adaptation, the same resets and bookkeeping as the meta-test of a method (no predictions, no
/// embedding choice).
pub fn run_reference_episode(
    spec: &EpisodeSpec<'_>,
    built: BuiltEnv,
    factory: &dyn EnvFactory,
    policy: &dyn Policy,
    mut on_step: impl FnMut(usize, f64),
) -> RunnerResult<EpisodeResult> {
    let start = std::time::Instant::now();
    let BuiltEnv {
        mut env,
        model_hash,
    } = built;
    let fail = |source: EnvError| spec.error(AgentError::Env(source));
    let mut obs = env.reset(Some(spec.seed)).map_err(fail)?;
    let mut out = EpisodeResult::empty(spec, model_hash);
    for t in 0..spec.steps {
        let action = policy.act(&obs);
        let stepped = env.step(&action);
        out.actions.push(action);
        let step = match stepped {
            Ok(step) => step,
            Err(e) if ends_episode(&e) => {
                on_step(t, 0.0);
                if out.diverge(spec, t, &e) {
                    obs = env.reset(None).map_err(fail)?;
                }
                continue;
            }
            Err(e) => return Err(fail(e)),
        };
        on_step(t, step.reward);
        obs = match out.book(factory, spec, t, step) {
            Some(next) => next,
            None => env.reset(None).map_err(fail)?,
        };
    }
    out.finish(start);
    Ok(out)
}

/// Replays the recorded episode `ep` in `env` (built for the episode's task): the reset with
/// `ep.seed`, then the recorded actions, resetting where the meta-test reset (after a fall, a
/// time limit or a divergence). `after_step` sees each step's index, reward and environment
/// before any reset, so that a renderer can draw the fall itself. Returns the rewards earned;
/// the engines are deterministic, so they equal `ep.rewards` to the bit when `env` is the
/// episode's environment.
pub fn replay<E: Environment + ?Sized>(
    ep: &EpisodeResult,
    env: &mut E,
    mut after_step: impl FnMut(usize, f64, &E) -> RunnerResult<()>,
) -> RunnerResult<Vec<f64>> {
    let fail = |e: EnvError| RunnerError::Env {
        family: ep.family.clone(),
        task: ep.task_name.clone(),
        source: Box::new(e),
    };
    if ep.actions.len() != ep.rewards.len() {
        return Err(RunnerError::Config(format!(
            "episode {} {} task {} seed {} holds {} actions for {} steps: it was recorded before \
             episodes kept their actions; run its meta-test again to replay it",
            ep.family,
            ep.method.as_str(),
            ep.task,
            ep.seed,
            ep.actions.len(),
            ep.rewards.len()
        )));
    }
    env.reset(Some(ep.seed)).map_err(fail)?;
    let resets: std::collections::BTreeSet<usize> = ep.resets.iter().copied().collect();
    let mut rewards = Vec::with_capacity(ep.actions.len());
    for (t, action) in ep.actions.iter().enumerate() {
        let reward = match env.step(action) {
            Ok(step) => step.reward,
            Err(e) if ends_episode(&e) => 0.0,
            Err(e) => return Err(fail(e)),
        };
        rewards.push(reward);
        after_step(t, reward, env)?;
        if resets.contains(&t) {
            env.reset(None).map_err(fail)?;
        }
    }
    Ok(rewards)
}

impl EpisodeResult {
    /// The record of `spec` before its first step.
    pub(crate) fn empty(spec: &EpisodeSpec<'_>, model_hash: u64) -> Self {
        EpisodeResult {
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
            predicted_rewards: Vec::with_capacity(spec.steps),
            divergences: Vec::new(),
            actions: Vec::with_capacity(spec.steps),
            seconds: 0.0,
        }
    }

    /// Books step `t`'s reward, posture and termination; the next observation, or `None` when
    /// the environment's episode ended before the last step and must be reset.
    fn book(
        &mut self,
        factory: &dyn EnvFactory,
        spec: &EpisodeSpec<'_>,
        t: usize,
        step: Step,
    ) -> Option<Vec<f64>> {
        self.rewards.push(step.reward);
        if let Some(p) = factory.posture(spec.family, &step.obs) {
            self.up_z.push(p.up_z as f32);
            self.tilt_rate.push(p.tilt_rate as f32);
        }
        self.terminations += usize::from(step.terminated);
        if step.done() && t + 1 < spec.steps {
            self.resets.push(t);
            None
        } else {
            Some(step.obs)
        }
    }

    /// Closes the record: drops a posture probe that did not answer every step, sets the time.
    fn finish(&mut self, start: std::time::Instant) {
        if !self.up_z.is_empty() && self.up_z.len() != self.rewards.len() {
            // A probe that answers only sometimes would misalign the counts; drop it.
            self.up_z.clear();
            self.tilt_rate.clear();
        }
        self.seconds = start.elapsed().as_secs_f64();
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::ToyFactory;
    use mac_rl::model::PhysicsOracle;
    use mac_rl::physics::{Perturbation, TaskParams};
    use mac_rl::planner::{RandomShooting, ShootingConfig};
    use mac_rl::testing::{ToyPhysics, ToyReach, toy_env};

    /// 40 steps of random shooting on the toy reach task, planned with the exact dynamics of
    /// `model_params` while the world runs the nominal task.
    fn episode(model_params: &TaskParams) -> EpisodeResult {
        let task: Arc<dyn Task> = Arc::new(ToyReach::default());
        let oracle =
            PhysicsOracle::new(ToyPhysics::default, task.clone(), model_params, 1).expect("oracle");
        let env = toy_env(task.clone(), &TaskParams::nominal()).expect("env");
        let built = BuiltEnv {
            env: Box::new(env),
            model_hash: 0,
        };
        let cfg = ShootingConfig {
            population: 64,
            horizon: 4,
            seed: 5,
            ..ShootingConfig::default()
        };
        let mut planner = RandomShooting::new(cfg, task.clone()).expect("planner");
        let spec = EpisodeSpec {
            family: "toy",
            method: Method::Rmpc,
            task: (0, "nominal"),
            seed: 2,
            planner_seed: 5,
            steps: 40,
            window: 4,
        };
        run_episode(
            &spec,
            built,
            &ToyFactory,
            &oracle,
            task.as_ref(),
            &mut planner,
            |_, _| {},
        )
        .expect("episode")
    }

    /// The toy environment, diverging at its `at`-th step after each reset.
    struct Diverging {
        inner: Box<dyn mac_rl::env::Environment + Send>,
        at: usize,
        since_reset: usize,
    }

    impl mac_rl::env::Environment for Diverging {
        fn observation_dim(&self) -> usize {
            self.inner.observation_dim()
        }
        fn action_space(&self) -> &mac_rl::env::BoxSpace {
            self.inner.action_space()
        }
        fn control_dt(&self) -> f64 {
            self.inner.control_dt()
        }
        fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f64>, EnvError> {
            self.since_reset = 0;
            self.inner.reset(seed)
        }
        fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
            self.since_reset += 1;
            if self.since_reset == self.at {
                return Err(EnvError::Physics(PhysicsError::Diverged {
                    time: 0.5,
                    reason: "injected".into(),
                }));
            }
            self.inner.step(action)
        }
    }

    #[test]
    fn a_diverging_simulation_ends_its_episode_not_the_run() {
        let task: Arc<dyn Task> = Arc::new(ToyReach::default());
        let env = toy_env(task.clone(), &TaskParams::nominal()).expect("env");
        use mac_rl::env::Environment as _;
        let (n_obs, n_act) = (env.observation_dim(), env.action_dim());
        let built = BuiltEnv {
            env: Box::new(Diverging {
                inner: Box::new(env),
                at: 7,
                since_reset: 0,
            }),
            model_hash: 0,
        };
        let spec = EpisodeSpec {
            family: "toy",
            method: Method::Reference,
            task: (0, "nominal"),
            seed: 2,
            planner_seed: 0,
            steps: 20,
            window: 4,
        };
        let policy =
            mac_rl::policy::FnPolicy::new(n_obs, n_act, move |_obs: &[f64]| vec![0.1; n_act]);
        let ep = run_reference_episode(&spec, built, &ToyFactory, &policy, |_, _| {})
            .expect("the run goes on");
        assert_eq!(ep.rewards.len(), 20, "every step is booked");
        // Steps 6 and 13 diverge (the 7th after the start and after the reset); 20 has no
        // third because the episode ends first.
        let at: Vec<usize> = ep.divergences.iter().map(|d| d.step).collect();
        assert_eq!(at, vec![6, 13]);
        assert_eq!(ep.rewards[6], 0.0);
        assert_ne!(ep.rewards[5], 0.0);
        assert!(
            ep.resets.contains(&6) && ep.resets.contains(&13),
            "{:?}",
            ep.resets
        );
        assert!(ep.divergences[0].reason.contains("injected"));
    }

    #[test]
    fn a_replay_earns_the_recorded_rewards_to_the_bit_through_resets() {
        let ep = episode(&TaskParams::nominal());
        assert_eq!(ep.actions.len(), 40, "every executed action is recorded");
        let task: Arc<dyn Task> = Arc::new(ToyReach::default());
        let mut env = toy_env(task.clone(), &TaskParams::nominal()).expect("env");
        let mut seen = Vec::new();
        let rewards = replay(&ep, &mut env, |t, r, _| {
            seen.push((t, r));
            Ok(())
        })
        .expect("replay");
        assert_eq!(rewards.len(), 40);
        for (a, b) in rewards.iter().zip(&ep.rewards) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert_eq!(seen.len(), 40);

        // Through divergences and their resets: the same diverging world, replayed.
        let diverging = || Diverging {
            inner: Box::new(toy_env(task.clone(), &TaskParams::nominal()).expect("env")),
            at: 7,
            since_reset: 0,
        };
        let spec = EpisodeSpec {
            family: "toy",
            method: Method::Reference,
            task: (0, "nominal"),
            seed: 3,
            planner_seed: 0,
            steps: 20,
            window: 4,
        };
        let policy = mac_rl::policy::FnPolicy::new(4, 2, |obs: &[f64]| {
            vec![(obs[0] * 3.0).sin(), (obs[1] * 2.0).cos()]
        });
        let built = BuiltEnv {
            env: Box::new(diverging()),
            model_hash: 0,
        };
        let rec =
            run_reference_episode(&spec, built, &ToyFactory, &policy, |_, _| {}).expect("episode");
        assert!(!rec.resets.is_empty());
        let again = replay(&rec, &mut diverging(), |_, _, _| Ok(())).expect("replay");
        assert_eq!(again, rec.rewards);
        // Another seed is another episode: the replay is not trivially equal.
        let mut other = rec.clone();
        other.seed = 4;
        let moved = replay(&other, &mut diverging(), |_, _, _| Ok(())).expect("replay");
        assert_ne!(moved, rec.rewards);
        // An episode without its actions is refused with the reason.
        other.actions.clear();
        let err = replay(&other, &mut diverging(), |_, _, _| Ok(())).unwrap_err();
        assert!(err.to_string().contains("run its meta-test again"), "{err}");
    }

    /// An episode of five steps: upright; upside down; rolling upright; both; upright with a
    /// diverged prediction.
    fn five_steps() -> EpisodeResult {
        EpisodeResult {
            family: "toy".into(),
            method: Method::Fmpc,
            task: 0,
            task_name: "nominal".into(),
            seed: 0,
            planner_seed: 0,
            model_hash: String::new(),
            rewards: vec![1.0, 2.0, 3.0, 4.0, 5.0],
            resets: Vec::new(),
            terminations: 0,
            up_z: vec![0.9, -0.5, 0.8, -0.9, 0.9],
            tilt_rate: vec![0.1, 0.2, 6.0, 7.0, 0.1],
            likely_task: vec![0; 5],
            predicted_rewards: vec![1.5, 2.5, 3.5, 4.5, f64::NAN],
            divergences: Vec::new(),
            actions: Vec::new(),
            seconds: 0.0,
        }
    }

    #[test]
    fn posture_counts_and_promises_split_the_same_steps() {
        let mut ep = five_steps();
        let cfg = PostureConfig::default();
        let c = ep.posture_counts(&cfg).expect("probed");
        assert_eq!((c.upside_down, c.rolling, c.either), (2, 2, 3));
        // The diverged prediction counts in neither sum.
        let p = ep.promises(&cfg).expect("recorded");
        assert_eq!(
            (p.upright.steps, p.upright.predicted, p.upright.obtained),
            (1, 1.5, 1.0)
        );
        assert_eq!(
            (p.flipped.steps, p.flipped.predicted, p.flipped.obtained),
            (3, 10.5, 9.0)
        );
        ep.up_z.clear();
        ep.tilt_rate.clear();
        assert!(ep.posture_counts(&cfg).is_none());
        assert_eq!(ep.promises(&cfg).expect("recorded").upright.steps, 4);
    }

    #[test]
    fn an_episode_with_a_diverged_prediction_reads_back() {
        let ep = five_steps();
        let text = serde_json::to_string(&ep).expect("write");
        assert!(text.contains("4.5,null]"), "{text}");
        let back: EpisodeResult = serde_json::from_str(&text).expect("read");
        assert!(back.predicted_rewards[4].is_nan());
        assert_eq!(back.predicted_rewards[..4], ep.predicted_rewards[..4]);
        assert_eq!(back.rewards, ep.rewards);
    }

    #[test]
    fn an_exact_model_predicts_the_rewards_the_steps_earn() {
        let ep = episode(&TaskParams::nominal());
        assert_eq!(ep.predicted_rewards.len(), 40);
        for (p, r) in ep.predicted_rewards.iter().zip(&ep.rewards) {
            assert!((p - r).abs() < 1e-4 * r.abs().max(1.0), "{p} vs {r}");
        }
        let promises = ep.promises(&PostureConfig::default()).expect("recorded");
        assert_eq!((promises.upright.steps, promises.flipped.steps), (40, 0));
        assert!((promises.upright.predicted - ep.total()).abs() < 1e-3 * ep.total().abs());
    }

    #[test]
    fn a_model_of_another_task_promises_what_the_steps_do_not_earn() {
        // The model believes the first actuator pushes the other way.
        let reversed = TaskParams::nominal().with(Perturbation::ActuatorGain {
            index: 0,
            gain: -1.0,
        });
        let ep = episode(&reversed);
        let gap: f64 = ep
            .predicted_rewards
            .iter()
            .zip(&ep.rewards)
            .map(|(p, r)| p - r)
            .sum::<f64>()
            / 40.0;
        let scale = ep.rewards.iter().map(|r| r.abs()).sum::<f64>() / 40.0;
        // One step moves the toy little, so the gap is small against the reward itself, but
        // it is one-sided and 10× the exact model's round-off bound (1e-4 of the reward).
        assert!(
            gap > 1e-3 * scale,
            "the planner picks what the wrong model overrates: gap {gap}, reward scale {scale}"
        );
    }
}
