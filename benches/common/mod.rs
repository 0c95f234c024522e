//! What both benchmarks share: the machine's own GEMM roofline they report shares of, and the
//! random datasets they train and normalise on. Each bench includes it as `mod common;`.

use std::time::Instant;

use mac_rl::data::Dataset;
use mac_rl::nn::Threads;
use mac_rl::nn::gemm::matmul;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// `n` random transitions of a task with `s` states and `a` actions, seeded by `seed`: states
/// and actions uniform in [-1, 1), next states within 0.1 of the states.
pub fn random_dataset(s: usize, a: usize, n: usize, seed: u64) -> Dataset {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut d = Dataset::new(s, a);
    for _ in 0..n {
        let st: Vec<f64> = (0..s).map(|_| rng.random_range(-1.0..1.0)).collect();
        let ac: Vec<f64> = (0..a).map(|_| rng.random_range(-1.0..1.0)).collect();
        let s2: Vec<f64> = st.iter().map(|v| v + rng.random_range(-0.1..0.1)).collect();
        d.push(&st, &ac, &s2);
    }
    d
}

/// Measures [`mac_rl::nn::gemm::matmul`] on an `m×k · k×n` product (overwriting, as the trainer's gradient
/// products do): GFLOP/s (2 per multiply-add), the best of three rounds of at least `min_secs`
/// each after a warm-up. This is the roofline that benchmarks report their shares of.
pub fn measure(m: usize, n: usize, k: usize, threads: Threads, min_secs: f64) -> f64 {
    let a: Vec<f32> = (0..m * k)
        .map(|i| ((i % 97) as f32 - 48.0) / 97.0)
        .collect();
    let b: Vec<f32> = (0..k * n)
        .map(|i| ((i % 89) as f32 - 44.0) / 89.0)
        .collect();
    let mut c = vec![0.0f32; m * n];
    matmul(m, n, k, &mut c, 0.0, &a, false, &b, false, threads);
    let flops = 2.0 * (m * n * k) as f64;
    let mut best = 0.0f64;
    for _ in 0..3 {
        let t = Instant::now();
        let mut reps = 0u32;
        while reps == 0 || t.elapsed().as_secs_f64() < min_secs {
            matmul(m, n, k, &mut c, 0.0, &a, false, &b, false, threads);
            reps += 1;
        }
        best = best.max(flops * f64::from(reps) / t.elapsed().as_secs_f64() / 1e9);
    }
    std::hint::black_box(&c);
    best
}

/// The roofline now: a 4096³ product on all threads, best of three (a few seconds). Benchmarks
/// take it right after each figure, since a shared machine's speed drifts between minutes.
pub fn roofline_now() -> f64 {
    measure(4096, 4096, 4096, Threads::Auto, 0.0)
}

/// Measures and prints the roofline benchmarks report against: a 4096³ product on all threads
/// (returned, GFLOP/s), then each of `shapes` `(m, n, k, threads)` for comparison.
pub fn print_roofline(shapes: &[(usize, usize, usize, Threads)]) -> f64 {
    println!("== roofline: f32 GEMM through mac_rl::nn::gemm (best of 3) ==");
    let roof = measure(4096, 4096, 4096, Threads::Auto, 0.5);
    println!("4096×4096×4096, all threads       {roof:>7.1} GFLOP/s  (the roofline below)");
    for &(m, n, k, t) in shapes {
        println!(
            "{m:>5}×{n:>4}×{k:>4}, {:<13}       {:>7.1} GFLOP/s",
            format!("{t:?}"),
            measure(m, n, k, t, 0.2)
        );
    }
    roof
}
