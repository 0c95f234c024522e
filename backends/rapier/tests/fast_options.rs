//! `RapierOptions::fast()`: one solver substep with more Gauss-Seidel passes.

#![allow(clippy::unwrap_used)]

use mac_rapier::{Base, RapierOptions, RapierPhysics, robots};
use mac_rl::physics::Physics;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// The shipped ant on a floating base with the URDF defaults of `options` (rated-speed drive,
/// effort-scaled armature, soft CCD), under uniformly random full-effort controls redrawn every
/// 0.05 s for `seconds`: the deepest any collision shape went below the floor (m).
fn random_ant(options: RapierOptions, seconds: f64, seed: u64) -> f64 {
    let mut p = robots::ant_with(RapierOptions {
        base: Base::Floating,
        ..options
    })
    .unwrap();
    let mut rng = StdRng::seed_from_u64(seed);
    let mut deepest: f64 = 0.0;
    for _ in 0..(seconds / 0.05).round() as usize {
        let u: Vec<f64> = (0..p.n_actuators())
            .map(|_| rng.random_range(-1.0..=1.0))
            .collect();
        p.set_control(&u).unwrap();
        p.step(5).unwrap();
        deepest = deepest.max(-p.lowest_point().unwrap());
    }
    assert!((p.time() - seconds).abs() < 1e-9, "{}", p.time());
    deepest
}

#[test]
fn fast_changes_only_the_solver_passes() {
    let (fast, default) = (RapierOptions::fast(), RapierOptions::default());
    assert_eq!((fast.solver_iterations, fast.pgs_iterations), (1, 4));
    let put_back = RapierOptions {
        solver_iterations: default.solver_iterations,
        pgs_iterations: default.pgs_iterations,
        ..fast
    };
    assert_eq!(put_back, default);
}

#[test]
fn a_floating_legged_robot_stays_within_bounds_and_above_the_floor_under_fast() {
    // Every step is checked by the watchdog (`step` fails on a divergence); no shape may go
    // deeper into the floor than the corpus's check allows (5 cm) in three random full-effort
    // rollouts. Measured: at most 3.8 cm with `fast()` (the defaults 1.9 cm); one substep with
    // one pass instead of four went 5.3 cm deep under seed 2, so the passes are what holds it.
    for seed in 0..3 {
        let deepest = random_ant(RapierOptions::fast(), 5.0, seed);
        assert!(deepest < 0.05, "seed {seed}: {deepest} m below the floor");
    }
}

#[test]
fn fast_steps_the_same_robot_differently_from_the_defaults() {
    // The options reach the solver: one substep instead of four moves the same rollout.
    let physics = |options: RapierOptions| {
        let mut p = RapierPhysics::from_urdf_str(
            robots::PENDULUM_URDF,
            RapierOptions {
                floor: None,
                ..options
            },
        )
        .unwrap();
        p.set_control(&[1.0]).unwrap();
        p.step(20).unwrap();
        p.qpos()[0]
    };
    let (fast, default) = (
        physics(RapierOptions::fast()),
        physics(RapierOptions::default()),
    );
    assert!((fast - default).abs() > 1e-6, "{fast} {default}");
}
