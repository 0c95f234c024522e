//! Every matrix product of the project goes through here: `C = keep·C + op(A)·op(B)` on
//! row-major `f32` buffers, by the `gemm` crate (AVX-512 kernels where the CPU has them, picked
//! at run time; AVX2/FMA otherwise). A GPU device would replace this module.

use std::time::Instant;

use gemm::Parallelism;
use rayon::prelude::*;

/// Products below this many multiply-adds run on the calling thread: waking rayon's workers
/// costs more than it saves there (measured: a 32 × 512 × 512 product gains from two threads,
/// a 16 × 512 × 34 one loses).
const PARALLEL_MIN_MACS: usize = 1 << 20;

/// How a product may use threads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Threads {
    /// On the calling thread only (the caller spreads work over the cores itself).
    One,
    /// On rayon's pool when the product is large enough to gain from it: the columns of `C` are
    /// split into one block per thread, each a single-threaded `gemm` call.
    Auto,
}

/// `c (m×n) = keep·c + op(a)·op(b)` where `op(a)` is `m×k` and `op(b)` is `k×n`.
///
/// `a` is stored row-major as `m×k`, or as `k×m` when `a_t` (then `op(a) = aᵀ`); likewise `b` is
/// `k×n`, or `n×k` when `b_t`. `keep == 0` overwrites `c` without reading it. The result does not
/// depend on the thread count: threads split the output columns, never the sum over `k`.
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    m: usize,
    n: usize,
    k: usize,
    c: &mut [f32],
    keep: f32,
    a: &[f32],
    a_t: bool,
    b: &[f32],
    b_t: bool,
    threads: Threads,
) {
    assert!(
        c.len() >= m * n && a.len() >= m * k && b.len() >= k * n,
        "matmul: buffers too short for {m}×{k}·{k}×{n}"
    );
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        c[..m * n].iter_mut().for_each(|v| *v *= keep);
        return;
    }
    let (a_cs, a_rs) = if a_t {
        (m as isize, 1)
    } else {
        (1, k as isize)
    };
    let (b_cs, b_rs) = if b_t {
        (k as isize, 1)
    } else {
        (1, n as isize)
    };
    // Column block [j0, j0 + w) of C from the same block of op(B), on the calling thread.
    // Addresses travel as usize so the closure is Send; each block writes disjoint columns.
    let (cp, ap, bp) = (
        c.as_mut_ptr() as usize,
        a.as_ptr() as usize,
        b.as_ptr() as usize,
    );
    let block = move |j0: usize, w: usize| {
        let (c, a, b) = (cp as *mut f32, ap as *const f32, bp as *const f32);
        // SAFETY: the three buffers are distinct slices (one is `&mut`), each at least as long
        // as the strides address (checked by the assertion): row r, column j of a row-major
        // `rows×cols` matrix is at `r·cols + j`, and a transposed operand swaps the two
        // strides. Blocks cover disjoint column ranges of C, so concurrent blocks never write
        // the same element, and A and B are only read.
        unsafe {
            gemm::gemm(
                m,
                w,
                k,
                c.wrapping_add(j0),
                1,
                n as isize,
                keep != 0.0,
                a,
                a_cs,
                a_rs,
                b.wrapping_offset(j0 as isize * b_cs),
                b_cs,
                b_rs,
                keep,
                1.0f32,
                false,
                false,
                false,
                Parallelism::None,
            );
        }
    };
    let threads = match threads {
        Threads::Auto if m * n * k >= PARALLEL_MIN_MACS => {
            rayon::current_num_threads().min(n / 16).max(1)
        }
        _ => 1,
    };
    if threads == 1 {
        block(0, n);
    } else {
        // Split the columns, in multiples of 16 (one AVX-512 register), one block per thread:
        // one rayon dispatch per product instead of gemm's finer jobs, each of which re-packs
        // its operand on every thread.
        let per = n.div_ceil(threads).next_multiple_of(16);
        (0..threads).into_par_iter().for_each(|t| {
            let j0 = t * per;
            if j0 < n {
                block(j0, per.min(n - j0));
            }
        });
    }
}

/// Measures [`matmul`] on an `m×k · k×n` product (overwriting, as the trainer's gradient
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

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(m: usize, n: usize, k: usize, a: &[f32], a_t: bool, b: &[f32], b_t: bool) -> Vec<f32> {
        let mut c = vec![0.0f32; m * n];
        for i in 0..m {
            for j in 0..n {
                for p in 0..k {
                    let x = if a_t { a[p * m + i] } else { a[i * k + p] };
                    let y = if b_t { b[j * k + p] } else { b[p * n + j] };
                    c[i * n + j] += x * y;
                }
            }
        }
        c
    }

    #[test]
    fn transposes_and_accumulation_match_the_definition() {
        let (m, n, k) = (5, 7, 3);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.31).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.17).cos()).collect();
        for (a_t, b_t) in [(false, false), (true, false), (false, true), (true, true)] {
            let want = naive(m, n, k, &a, a_t, &b, b_t);
            let mut c = vec![1.0f32; m * n];
            matmul(m, n, k, &mut c, 0.5, &a, a_t, &b, b_t, Threads::Auto);
            for (x, w) in c.iter().zip(&want) {
                assert!(
                    (x - (0.5 + w)).abs() < 1e-5,
                    "{a_t} {b_t}: {x} vs {}",
                    0.5 + w
                );
            }
            let mut c = vec![f32::NAN; m * n];
            matmul(m, n, k, &mut c, 0.0, &a, a_t, &b, b_t, Threads::One);
            for (x, w) in c.iter().zip(&want) {
                assert!(
                    (x - w).abs() < 1e-5,
                    "overwrite ignores the old NaN: {x} vs {w}"
                );
            }
        }
    }
}
