//! Trains SAC reference policies (MAC's `π_ref`) and plots their learning curves.
//!
//! ```text
//! cargo run --release --example train_reference -- [ENV] [--steps N] [--seed S]
//!     [--out DIR] [--config FILE.toml] [--threads N] [--shaping task|gym]
//!     [--tasks reference|training]
//! ```
//! `ENV` is one or more of:
//! - `half_cheetah`: the HalfCheetah on flat ground, nominal (the reference task of
//!   HalfCheetah-disabled); `half_cheetah_pier`: the cheetah on the pier with the model's own
//!   joint dampings (the reference task of both pier families);
//! - `ant`: the nominal Ant (the reference task of Ant-disabled and Ant-gravity);
//! - any benchmark name of `mac_rl::task::paper::BENCHMARKS` (its family's reference task);
//! - `toy_reach` (the default): the toy point mass of `mac_rl::testing`, a few minutes.
//!
//! The MuJoCo presets are the paper's SAC settings (`SacConfig::default()`: [256, 256], lr 3e-4,
//! batch 256, γ 0.99, τ 0.005, 10k random warm-up steps) with the unbounded absolute positions
//! masked from the networks, 1M steps by default (the authors trained about 2.8M), a checkpoint
//! and a 5-episode evaluation every 25k steps.
//! The learner is written to `DIR/ENV/` (default `checkpoints/ENV/`) with periodic atomic
//! checkpoints; running the same command again continues from the last one, so an interrupted
//! run loses at most one checkpoint period. Next to it go `learning_curve.svg` (training
//! episode returns, their moving average and the deterministic evaluations) and
//! `returns.csv`. The optional TOML file has a `[sac]` table (`SacConfig`) and a `[train]`
//! table (`TrainConfig`); fields left out keep the environment's preset.
//!
//! `--threads N` sets `RAYON_NUM_THREADS` (the trainer's matrix products and element-wise
//! passes use rayon's pool); results do not depend on the thread count.
//!
//! `--shaping gym` (Ant only) trains under Gym's Ant constants instead of the authors' (survive
//! reward 1.0 instead of 0.05, control cost 0.5·‖a‖² instead of 0.005·‖a‖²) and also ends an
//! episode when the torso turns upside down; the learner goes to `DIR/ENV-gym/`. Why: under the
//! authors' constants full torque costs almost nothing and staying alive earns little, and a
//! 300k-step run spent its episodes jumping out of the healthy range (every termination was
//! z > 1 m) or lying on its back until the time limit (62 % of the last 50k transitions). MAC
//! needs a reference that walks, not the authors' reward (the paper allows any controller), so
//! this is a training choice; the run ends with a deterministic evaluation under the task's own
//! reward, the one the benchmark scores.
//!
//! `--tasks training` trains on the family's meta-training tasks instead of its reference task
//! alone: each episode runs on one of them, drawn from the episode's reset seed (so a resumed
//! run draws the same ones). The learner goes to `DIR/ENV-mix/` (`DIR/ENV-gym-mix/` with
//! `--shaping gym`). The test tasks stay held out; the run ends with a deterministic evaluation
//! on every task of the family, test tasks included, under the task's own reward (ten
//! episodes each, seeded 1 000 000 on). Why: the nominal Ant reference is upside down in 62 %
//! of its steps on Ant-disabled's held-out task, and MAC follows it there. Starting from a saved learner is a resume: copy its folder to the
//! learner's (a save without its replay buffer resumes with an empty one).

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::{Parser, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use mac_mujoco::MujocoPhysics;
use mac_mujoco::robots;
use mac_rl::env::{BoxSpace, ControlEnv, EnvError, Environment, Step};
use mac_rl::physics::TaskParams;
use mac_rl::policy::{History, Sac, SacConfig, TrainConfig, TrainEvent, evaluate};
use mac_rl::task::MetaTask;
use mac_rl::task::ant::{CTRL_COST, SURVIVE_REWARD};
use mac_rl::task::paper::Benchmark;
use mac_rl::testing::{ToyReach, toy_env};
use plotters::prelude::*;
use serde::Deserialize;

/// Settings of one reference run (the TOML file's layout).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct Preset {
    /// SAC hyperparameters.
    sac: SacConfig,
    /// Length, checkpoints, evaluation.
    train: TrainConfig,
}

/// The toy preset: small networks and fast learning rates (reaches about −14 in 6k steps).
fn toy_preset() -> Preset {
    Preset {
        sac: SacConfig {
            hidden: vec![64, 64],
            batch_size: 128,
            warmup_steps: 1000,
            actor_lr: 1e-3,
            critic_lr: 1e-3,
            alpha_lr: 1e-3,
            ..SacConfig::default()
        },
        train: TrainConfig {
            total_steps: 10_000,
            checkpoint_every: 2000,
            eval_every: 1000,
            eval_episodes: 5,
            ..TrainConfig::default()
        },
    }
}

#[derive(Parser, Debug)]
#[command(about = "Train SAC reference policies and plot their learning curves")]
struct Args {
    /// Environments: half_cheetah, half_cheetah_pier, ant, a benchmark name, or toy_reach.
    #[arg(default_value = "toy_reach")]
    env: Vec<String>,
    /// Total environment steps (overrides the preset and the config file).
    #[arg(long)]
    steps: Option<usize>,
    /// Seed (overrides the preset and the config file).
    #[arg(long)]
    seed: Option<u64>,
    /// Folder of the checkpoints; the learner goes to OUT/ENV.
    #[arg(long, default_value = "checkpoints")]
    out: PathBuf,
    /// TOML file with `[sac]` and `[train]` tables.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Sets RAYON_NUM_THREADS.
    #[arg(long)]
    threads: Option<usize>,
    /// Reward the reference learns under: the task's own, or Gym's Ant constants (Ant only).
    #[arg(long, value_enum, default_value_t = Shaping::Task)]
    shaping: Shaping,
    /// The tasks SAC trains on: the family's reference task, or its meta-training tasks.
    #[arg(long, value_enum, default_value_t = Tasks::Reference)]
    tasks: Tasks,
}

/// The tasks a MuJoCo reference trains on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Tasks {
    /// The family's reference task (the paper's choice).
    Reference,
    /// Every meta-training task of the family, one per episode.
    Training,
}

/// The reward and termination SAC trains under.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Shaping {
    /// The task's own (the authors' constants).
    Task,
    /// Gym's Ant constants, and an episode end when the torso is upside down.
    Gym,
}

/// Gym's Ant-v4 survive reward and control-cost weight.
const GYM_SURVIVE: f64 = 1.0;
const GYM_CTRL_COST: f64 = 0.5;

/// The environment SAC trains on: each episode runs on one of `tasks`, picked by the reset seed
/// (without a seed, in turn), and under [`Shaping::Gym`] the rewards use Gym's Ant constants
/// and an episode also ends when the torso turns upside down (see the crate doc).
struct TrainEnv {
    inner: ControlEnv<MujocoPhysics>,
    tasks: Vec<MetaTask>,
    /// The index in `tasks` whose parameters `inner` has, if any (`None` after `tasks` changed).
    current: Option<usize>,
    shaping: Shaping,
    unseeded: usize,
}

impl Environment for TrainEnv {
    fn observation_dim(&self) -> usize {
        self.inner.observation_dim()
    }
    fn action_space(&self) -> &BoxSpace {
        self.inner.action_space()
    }
    fn control_dt(&self) -> f64 {
        self.inner.control_dt()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f64>, EnvError> {
        let pick = match seed {
            // SAC's reset seeds are hashed, so their residue is uniform; the evaluations'
            // consecutive seeds take the tasks in turn.
            Some(s) => (s % self.tasks.len() as u64) as usize,
            None => {
                self.unseeded += 1;
                self.unseeded % self.tasks.len()
            }
        };
        // Only a change of task touches the physics: one task trains as it always did.
        if self.current != Some(pick) {
            self.inner.set_params(self.tasks[pick].params.clone())?;
            self.current = Some(pick);
        }
        self.inner.reset(seed)
    }
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        let mut st = self.inner.step(action)?;
        if self.shaping == Shaping::Task {
            return Ok(st);
        }
        let sq: f64 = action.iter().map(|a| a * a).sum();
        st.reward += (GYM_SURVIVE - SURVIVE_REWARD) - (GYM_CTRL_COST - CTRL_COST) * sq;
        // qpos[3..7] is the torso's quaternion (w, x, y, z); the world z of its body z axis is
        // 1 − 2(x² + y²), negative when the back faces the ground.
        let (qx, qy) = (st.obs[4], st.obs[5]);
        if !st.terminated && 1.0 - 2.0 * (qx * qx + qy * qy) < 0.0 {
            st.terminated = true;
            st.truncated = false;
        }
        Ok(st)
    }
}

/// The paper's SAC settings for a MuJoCo robot; `masked` are the absolute-position components.
fn mujoco_preset(masked: Vec<usize>) -> Preset {
    Preset {
        sac: SacConfig {
            masked_observations: masked,
            ..SacConfig::default()
        },
        train: TrainConfig {
            total_steps: 1_000_000,
            checkpoint_every: 25_000,
            eval_every: 25_000,
            eval_episodes: 5,
            ..TrainConfig::default()
        },
    }
}

/// The benchmark whose reference task `name` stands for.
fn benchmark_for(name: &str) -> Option<Benchmark> {
    let bench = match name {
        "half_cheetah" => "half_cheetah_disabled",
        "ant" => "ant_disabled",
        other => other,
    };
    mac_rl::task::paper::benchmark(bench)
}

/// Applies the config file and the command-line overrides to a preset.
fn configure(mut preset: Preset, args: &Args) -> anyhow::Result<Preset> {
    if let Some(path) = &args.config {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        preset = toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    }
    if let Some(steps) = args.steps {
        preset.train.total_steps = steps;
    }
    if let Some(seed) = args.seed {
        preset.sac.seed = seed;
    }
    Ok(preset)
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    if let Some(n) = args.threads {
        // SAFETY: nothing else runs yet: no thread has been started and none reads the
        // environment concurrently.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", n.to_string()) };
    }
    for name in &args.env {
        let dir = args.out.join(name);
        if name == "toy_reach" {
            let preset = configure(toy_preset(), &args)?;
            let mut env = toy_env(Arc::new(ToyReach::default()), &TaskParams::nominal())?;
            train_reference(name, &mut env, &preset, &dir)?;
            continue;
        }
        let Some(bench) = benchmark_for(name) else {
            bail!(
                "unknown environment `{name}` (known: half_cheetah, half_cheetah_pier, ant, \
                 toy_reach, {})",
                mac_rl::task::paper::BENCHMARKS.join(", ")
            );
        };
        // The absolute horizontal position of the root: HalfCheetah's rootx, Ant's torso x, y.
        let masked = if bench.robot == "ant" {
            vec![0, 1]
        } else {
            vec![0]
        };
        let preset = configure(mujoco_preset(masked), &args)?;
        let family = &bench.family;
        let tasks = match args.tasks {
            Tasks::Reference => vec![family.reference.clone()],
            Tasks::Training => family.train.clone(),
        };
        let env = robots::benchmark_env(&bench, &tasks[0].params)?;
        let names: Vec<&str> = tasks.iter().map(|t| t.name.as_str()).collect();
        println!(
            "{name}: {} of {} on robot {}: {}",
            if args.tasks == Tasks::Reference {
                "reference task"
            } else {
                "meta-training tasks"
            },
            bench.name,
            bench.robot,
            names.join(", ")
        );
        if args.shaping == Shaping::Gym && bench.robot != "ant" {
            bail!(
                "--shaping gym is for the Ant only, not {name} (robot {})",
                bench.robot
            );
        }
        let mut env = TrainEnv {
            inner: env,
            tasks,
            current: Some(0),
            shaping: args.shaping,
            unseeded: 0,
        };
        let suffix = match (args.shaping, args.tasks) {
            (Shaping::Task, Tasks::Reference) => "",
            (Shaping::Task, Tasks::Training) => "-mix",
            (Shaping::Gym, Tasks::Reference) => "-gym",
            (Shaping::Gym, Tasks::Training) => "-gym-mix",
        };
        let dir = args.out.join(format!("{name}{suffix}"));
        let sac = train_reference(name, &mut env, &preset, &dir)?;
        if args.shaping == Shaping::Task && args.tasks == Tasks::Reference {
            continue;
        }
        // Every task of the family, under the task's own reward: what the benchmark scores.
        let policy = sac.policy()?;
        let max_steps = preset.train.eval_max_steps;
        let in_train = family.train.iter().any(|t| t.name == family.reference.name);
        let all = std::iter::once(("reference", &family.reference))
            .filter(|_| !in_train)
            .chain(family.train.iter().map(|t| {
                let role = if t.name == family.reference.name {
                    "reference (training)"
                } else {
                    "training"
                };
                (role, t)
            }))
            .chain(family.test.iter().map(|t| ("test", t)));
        env.shaping = Shaping::Task;
        for (role, task) in all {
            env.tasks = vec![task.clone()];
            env.current = None;
            let returns = evaluate(&policy, &mut env, 10, 1_000_000, max_steps)?;
            let mean = returns.iter().sum::<f64>() / returns.len() as f64;
            let each: Vec<String> = returns.iter().map(|r| format!("{r:.1}")).collect();
            println!(
                "{name}: {role} task `{}`: deterministic return, 10 episodes: {mean:.1} ({})",
                task.name,
                each.join(", ")
            );
        }
    }
    Ok(())
}

/// Trains (or resumes) SAC on `env`, draws the progress bar, then writes the curve, prints the
/// timing and returns the learner.
fn train_reference<E: Environment>(
    name: &str,
    env: &mut E,
    preset: &Preset,
    dir: &Path,
) -> anyhow::Result<Sac> {
    let mut tc = preset.train.clone();
    tc.checkpoint_dir = Some(dir.to_path_buf());
    let mut sac = Sac::resume_or_new(
        dir,
        env.observation_dim(),
        env.action_space(),
        preset.sac.clone(),
    )?;
    let start_step = sac.step();
    if start_step > 0 {
        println!(
            "{name}: resuming from the checkpoint at step {start_step} in {}",
            dir.display()
        );
    }
    let bar = ProgressBar::new(tc.total_steps as u64).with_position(start_step as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} {per_sec} eta {eta} {msg}",
        )?
        .progress_chars("=> "),
    );
    bar.set_prefix(name.to_string());
    let mut recent: Vec<f64> = Vec::new();
    let t0 = Instant::now();
    // Time from the end of warm-up: the steady cost of a step with its gradient update.
    let warmup = preset.sac.warmup_steps;
    let mut learning_since = (start_step >= warmup).then(|| (start_step, Instant::now()));
    sac.train(env, &tc, |event| {
        match event {
            TrainEvent::Step { step, .. } => {
                if *step == warmup {
                    learning_since = Some((*step, Instant::now()));
                }
                if step % 50 == 0 {
                    bar.set_position(*step as u64);
                }
            }
            TrainEvent::Episode(e) => {
                recent.push(e.total_reward);
                let k = recent.len().saturating_sub(10);
                let mean = recent[k..].iter().sum::<f64>() / (recent.len() - k) as f64;
                let msg = format!(
                    "episode {} return {:.1} (last 10: {mean:.1})",
                    e.episode, e.total_reward
                );
                if bar.is_hidden() {
                    println!("step {:>8}: {msg}", e.step);
                }
                bar.set_message(msg);
            }
            TrainEvent::Eval(e) => {
                say(
                    &bar,
                    format!("step {:>8}: evaluation {:.1}", e.step, e.mean_return),
                );
            }
            TrainEvent::Checkpoint { step, dir } => {
                say(
                    &bar,
                    format!("step {step:>8}: checkpoint in {}", dir.display()),
                );
            }
        }
        ControlFlow::Continue(())
    })?;
    bar.finish();
    let secs = t0.elapsed().as_secs_f64();
    let steps = sac.step() - start_step;
    if steps > 0 {
        println!(
            "{name}: {steps} steps in {secs:.1} s ({:.0} steps/s, {:.1} min per 100k steps)",
            steps as f64 / secs,
            secs / steps as f64 * 100_000.0 / 60.0
        );
    }
    if let Some((from, t)) = learning_since
        && sac.step() > from
    {
        let (n, secs) = (sac.step() - from, t.elapsed().as_secs_f64());
        println!(
            "{name}: after warm-up {n} steps with updates in {secs:.1} s ({:.1} ms per step, \
             {:.1} min per 100k steps)",
            secs / n as f64 * 1e3,
            secs / n as f64 * 100_000.0 / 60.0
        );
    }
    let h = sac.history();
    if let Some(e) = h.evals.last() {
        println!(
            "{name}: last evaluation at step {}: {:.1}",
            e.step, e.mean_return
        );
    }
    let svg = dir.join("learning_curve.svg");
    plot_curve(&svg, name, h)?;
    write_csv(&dir.join("returns.csv"), h)?;
    println!("{name}: policy and learning curve in {}", dir.display());
    Ok(sac)
}

/// Prints above the bar, or plainly when the bar is hidden (output is not a terminal), where
/// indicatif would drop the line.
fn say(bar: &ProgressBar, msg: String) {
    if bar.is_hidden() {
        println!("{msg}");
    } else {
        bar.println(msg);
    }
}

fn write_csv(path: &Path, h: &History) -> anyhow::Result<()> {
    let mut s = String::from("kind,step,episode,return\n");
    for e in &h.episodes {
        s += &format!("train,{},{},{}\n", e.step, e.episode, e.total_reward);
    }
    for e in &h.evals {
        s += &format!("eval,{},,{}\n", e.step, e.mean_return);
    }
    mac_rl::data::write_atomic(path, s.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

fn moving_average(xs: &[(f64, f64)], k: usize) -> Vec<(f64, f64)> {
    (0..xs.len())
        .map(|i| {
            let lo = (i + 1).saturating_sub(k);
            let w = &xs[lo..=i];
            (xs[i].0, w.iter().map(|p| p.1).sum::<f64>() / w.len() as f64)
        })
        .collect()
}

fn plot_curve(path: &Path, name: &str, h: &History) -> anyhow::Result<()> {
    let train: Vec<(f64, f64)> = h
        .episodes
        .iter()
        .map(|e| (e.step as f64, e.total_reward))
        .collect();
    let evals: Vec<(f64, f64)> = h
        .evals
        .iter()
        .map(|e| (e.step as f64, e.mean_return))
        .collect();
    let all = train.iter().chain(&evals);
    let x_max = all.clone().map(|p| p.0).fold(1.0, f64::max);
    let (mut y_min, mut y_max) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
        (lo.min(p.1), hi.max(p.1))
    });
    if !y_min.is_finite() {
        (y_min, y_max) = (0.0, 1.0);
    }
    let pad = 0.05 * (y_max - y_min).max(1.0);
    let root = SVGBackend::new(path, (900, 540)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("SAC on {name}"), ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..x_max, (y_min - pad)..(y_max + pad))?;
    chart
        .configure_mesh()
        .x_desc("environment steps")
        .y_desc("episode return")
        .draw()?;
    chart
        .draw_series(LineSeries::new(train.iter().copied(), BLUE.mix(0.25)))?
        .label("training episodes")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.mix(0.25)));
    chart
        .draw_series(LineSeries::new(
            moving_average(&train, 10),
            BLUE.stroke_width(2),
        ))?
        .label("moving average (10 episodes)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    if !evals.is_empty() {
        chart
            .draw_series(LineSeries::new(evals.iter().copied(), RED.stroke_width(2)))?
            .label("deterministic evaluation")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
