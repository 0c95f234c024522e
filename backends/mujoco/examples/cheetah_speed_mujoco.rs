//! Steps the MuJoCo half-cheetah under random controls: the same loop as mac-rapier's
//! `profile_cheetah`, for a side-by-side speed figure.
use mac_rl::physics::Physics;
use rand::{Rng, SeedableRng};
fn main() {
    let mut p = mac_mujoco::robots::load("half_cheetah").expect("cheetah");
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
