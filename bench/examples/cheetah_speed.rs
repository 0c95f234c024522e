//! The same random-control loop on the MuJoCo and the Rapier half-cheetah, for a side-by-side
//! speed figure (and for a profiler: `perf record` on it):
//!
//! ```text
//! cargo run --release -p mac-bench --example cheetah_speed            # both engines
//! cargo run --release -p mac-bench --example cheetah_speed -- 1       # Rapier: 1 solver iteration
//! ```
//! The argument replaces Rapier's solver iterations (its substeps per physics step).

use mac_rl::physics::Physics;
use rand::{Rng, SeedableRng};

/// Control steps of 5 physics steps each, a reset every 1 000 (or at a divergence).
const STEPS: usize = 20_000;

fn run(name: &str, p: &mut dyn Physics) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(0);
    let nu = p.n_actuators();
    let t = std::time::Instant::now();
    for i in 0..STEPS {
        let u: Vec<f64> = (0..nu).map(|_| rng.random_range(-1.0..=1.0)).collect();
        p.set_control(&u).expect("control");
        if p.step(5).is_err() || i % 1000 == 999 {
            p.reset().expect("reset");
        }
    }
    let s = t.elapsed().as_secs_f64();
    println!(
        "{name}: {STEPS} control steps (5 physics steps each) in {s:.2} s: {:.0} per second",
        STEPS as f64 / s
    );
}

fn main() {
    let iterations: Option<usize> = std::env::args()
        .nth(1)
        .map(|k| k.parse().expect("solver iterations"));
    let mut mujoco = mac_mujoco::robots::load("half_cheetah").expect("MuJoCo cheetah");
    run("mujoco", &mut mujoco);
    let mut rapier = mac_rapier::robots::load_with("half_cheetah", |o| {
        if let Some(k) = iterations {
            o.solver_iterations = k;
        }
    })
    .expect("Rapier cheetah");
    run(
        &format!(
            "rapier ({} solver iterations)",
            rapier.options().solver_iterations
        ),
        &mut rapier,
    );
}
