//! Steps the Rapier half-cheetah under random controls, for a profiler (`perf record`).
use mac_rl::physics::Physics;
use rand::{Rng, SeedableRng};
fn main() {
    // `profile_cheetah [SOLVER_ITERATIONS]`: Rapier's substeps per physics step (default the
    // shipped options').
    let mut opts = mac_rapier::robots::half_cheetah_options();
    if let Some(k) = std::env::args().nth(1) {
        opts.solver_iterations = k.parse().expect("solver iterations");
    }
    let mut p = mac_rapier::robots::half_cheetah_with(opts).expect("cheetah");
    let mut rng = rand::rngs::StdRng::seed_from_u64(0);
    let t = std::time::Instant::now();
    let n = 20_000;
    for i in 0..n {
        let u: Vec<f64> = (0..6).map(|_| rng.random_range(-1.0..=1.0)).collect();
        p.set_control(&u).expect("control");
        if p.step(5).is_err() || i % 1000 == 999 {
            p.reset().expect("reset");
        }
    }
    let s = t.elapsed().as_secs_f64();
    println!(
        "{n} control steps (5 physics steps each) in {s:.2} s: {:.0} steps/s",
        n as f64 / s
    );
}
