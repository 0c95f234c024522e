//! Environment steps per second for the Rapier half-cheetah and ant: `ControlEnv<RapierPhysics>`
//! with the core's `HalfCheetah` and `Ant` tasks (action checks, 5 physics substeps of 0.01 s with
//! torques and the watchdog, observation, reward, termination), random actions, and a reset when
//! an episode ends (1000 steps, or the ant falling). Resets are inside the timed loop but rare.
//!
//! Run with `cargo bench -p mac-rapier --bench env_steps`.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mac_rapier::{RapierPhysics, robots};
use mac_rl::env::{ControlEnv, Environment};
use mac_rl::task::Task;
use mac_rl::task::ant::Ant;
use mac_rl::task::cheetah::HalfCheetah;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn bench_robot(c: &mut Criterion, robot: &str, task: Arc<dyn Task>) {
    let physics: RapierPhysics = robots::load(robot).expect("robot loads");
    let mut env = ControlEnv::new(physics, task).expect("environment");
    let mut rng = StdRng::seed_from_u64(1);
    let actions: Vec<Vec<f64>> = (0..1000)
        .map(|_| {
            (0..env.action_dim())
                .map(|_| rng.random_range(-1.0..=1.0))
                .collect()
        })
        .collect();
    env.reset(Some(0)).expect("reset");
    let mut k = 0;
    let mut group = c.benchmark_group("rapier_env_steps");
    group.throughput(Throughput::Elements(1));
    group.bench_function(robot, |b| {
        b.iter(|| {
            let s = env.step(&actions[k % actions.len()]).expect("step");
            k += 1;
            if s.done() {
                env.reset(None).expect("reset");
            }
            black_box(s.reward)
        })
    });
    group.finish();
}

fn env_steps(c: &mut Criterion) {
    bench_robot(c, "half_cheetah", Arc::new(HalfCheetah::new()));
    bench_robot(c, "ant", Arc::new(Ant::new()));
}

criterion_group!(benches, env_steps);
criterion_main!(benches);
