//! Environment steps per second for HalfCheetah and Ant: through mac-rl's `Environment`
//! (`ControlEnv<MujocoPhysics>` with the benchmark task: action checks, gains, 5 substeps,
//! divergence checks, observation, reward, termination) against raw mujoco-rs stepping of the same
//! MJCF file (set `ctrl`, `mj_step` × 5), in the same run.
//!
//! Both loops follow the same schedule: episodes of at most 1000 steps from the same initial state
//! with the same random actions (the Ant's episode also ends when it falls), so they simulate
//! bit-identical trajectories and differ only by our layers. Resets are not timed.
//!
//! Criterion reports each loop (elements = env steps); before that, a paired measurement that
//! alternates the two loops in chunks prints the overhead, which should stay under 5%.
//! Run with `cargo bench -p mac-mujoco --bench env_steps`.

use std::hint::black_box;
use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mac_mujoco::{MujocoPhysics, robots};
use mac_rl::env::{ControlEnv, Environment};
use mac_rl::physics::Physics;
use mac_rl::task::Task;
use mac_rl::task::ant::Ant;
use mac_rl::task::cheetah::HalfCheetah;
use mujoco_rs::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const SUBSTEPS: usize = 5;
const EPISODE: usize = 1000;
const SEED: u64 = 0;

/// The environment loop and the raw loop of one robot, on the same schedule.
struct Pair {
    env: ControlEnv<MujocoPhysics>,
    robot: String,
    actions: Vec<Vec<f64>>,
    start_qpos: Vec<f64>,
    start_qvel: Vec<f64>,
    /// The task's end-of-episode rule, evaluated on the raw loop's state.
    falls: fn(&[f64]) -> bool,
}

/// Progress through the schedule: the step within the episode.
#[derive(Default)]
struct Cursor {
    t: usize,
}

impl Pair {
    fn new(robot: &str, task: Arc<dyn Task>, falls: fn(&[f64]) -> bool) -> Self {
        let mut rng = StdRng::seed_from_u64(1);
        let actions = (0..EPISODE)
            .map(|_| {
                (0..task.action_dim())
                    .map(|_| rng.random_range(-1.0..=1.0))
                    .collect()
            })
            .collect();
        let physics = robots::load(robot).expect("robot loads");
        let mut env = ControlEnv::new(physics, task).expect("environment");
        env.reset(Some(SEED)).expect("reset");
        let start_qpos = env.physics().qpos();
        let start_qvel = env.physics().qvel();
        Self {
            env,
            robot: robot.to_string(),
            actions,
            start_qpos,
            start_qvel,
            falls,
        }
    }

    /// Raw mujoco-rs data on the same MJCF file, at the same initial state.
    fn raw_data(&self) -> Raw {
        let model = MjModel::from_xml(robots::robot_path(&self.robot)).expect("model loads");
        let mut data = MjData::new(Box::new(model));
        reset_raw(&mut data, &self.start_qpos, &self.start_qvel);
        data
    }

    /// Runs `n` environment steps; returns the time spent stepping.
    fn run_env(&mut self, cur: &mut Cursor, n: usize) -> Duration {
        let mut spent = Duration::ZERO;
        for _ in 0..n {
            let t0 = Instant::now();
            let step = self.env.step(&self.actions[cur.t]).expect("step");
            black_box(step.reward);
            spent += t0.elapsed();
            cur.t += 1;
            if step.done() || cur.t == EPISODE {
                self.env.reset(Some(SEED)).expect("reset");
                cur.t = 0;
            }
        }
        spent
    }
}

type Raw = MjData<Box<MjModel>>;

fn reset_raw(data: &mut Raw, qpos: &[f64], qvel: &[f64]) {
    data.reset();
    data.qpos_mut().copy_from_slice(qpos);
    data.qvel_mut().copy_from_slice(qvel);
    data.forward();
}

/// Runs `n` raw steps on `data`; returns the time spent stepping.
fn run_raw(pair: &Pair, data: &mut Raw, cur: &mut Cursor, n: usize) -> Duration {
    let mut spent = Duration::ZERO;
    for _ in 0..n {
        let t0 = Instant::now();
        data.ctrl_mut().copy_from_slice(&pair.actions[cur.t]);
        for _ in 0..SUBSTEPS {
            data.step();
        }
        black_box(data.qpos()[0]);
        spent += t0.elapsed();
        cur.t += 1;
        if (pair.falls)(data.qpos()) || cur.t == EPISODE {
            reset_raw(data, &pair.start_qpos, &pair.start_qvel);
            cur.t = 0;
        }
    }
    spent
}

/// Alternates the two loops over the same short chunks of the schedule (so machine load hits
/// both alike) and prints the rates and the median per-chunk overhead.
fn paired(robot: &str, pair: &mut Pair) {
    let mut raw = pair.raw_data();
    let (mut ce, mut cr) = (Cursor::default(), Cursor::default());
    // Same schedule, same states: both loops must see the same trajectory.
    pair.run_env(&mut ce, 300);
    run_raw(pair, &mut raw, &mut cr, 300);
    let same = pair.env.physics().qpos() == raw.qpos();
    let (chunk, rounds) = (50, 400);
    let (mut te, mut tr) = (Duration::ZERO, Duration::ZERO);
    let mut ratios = Vec::with_capacity(rounds);
    for r in 0..rounds {
        // Alternate which loop goes first; both run the same 50 steps of the schedule.
        let (e, w) = if r % 2 == 0 {
            let e = pair.run_env(&mut ce, chunk);
            (e, run_raw(pair, &mut raw, &mut cr, chunk))
        } else {
            let w = run_raw(pair, &mut raw, &mut cr, chunk);
            (pair.run_env(&mut ce, chunk), w)
        };
        te += e;
        tr += w;
        ratios.push(e.as_secs_f64() / w.as_secs_f64());
    }
    ratios.sort_by(f64::total_cmp);
    let steps = (chunk * rounds) as f64;
    let (se, sr) = (steps / te.as_secs_f64(), steps / tr.as_secs_f64());
    println!(
        "{robot}: environment {se:.0} steps/s, raw mujoco-rs {sr:.0} steps/s; median per-chunk \
         overhead {:.2}% (identical trajectories: {same})",
        100.0 * (ratios[rounds / 2] - 1.0)
    );
}

fn bench_robot(c: &mut Criterion, robot: &str, task: Arc<dyn Task>, falls: fn(&[f64]) -> bool) {
    let mut pair = Pair::new(robot, task, falls);
    paired(robot, &mut pair);

    let mut group = c.benchmark_group(robot);
    group.throughput(Throughput::Elements(1));
    // Back to the start of the schedule, as the fresh raw data below.
    pair.env.reset(Some(SEED)).expect("reset");
    let mut ce = Cursor::default();
    group.bench_function("environment", |b| {
        b.iter_custom(|iters| pair.run_env(&mut ce, iters as usize))
    });
    let mut raw = pair.raw_data();
    let mut cr = Cursor::default();
    group.bench_function("raw_mujoco_rs", |b| {
        b.iter_custom(|iters| run_raw(&pair, &mut raw, &mut cr, iters as usize))
    });
    group.finish();
}

fn env_steps(c: &mut Criterion) {
    let cheetah = HalfCheetah::new().with_max_steps(None);
    bench_robot(c, "half_cheetah", Arc::new(cheetah), |_| false);
    let ant = Ant::new().with_max_steps(None);
    bench_robot(c, "ant", Arc::new(ant), |q| !(0.2..=1.0).contains(&q[2]));
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(40);
    targets = env_steps
}
criterion_main!(benches);
