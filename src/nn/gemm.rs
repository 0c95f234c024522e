//! Every matrix product of the project goes through here: `C = keep·C + op(A)·op(B)` on
//! row-major `f32` buffers, by the f32 kernels of the `gemm` crate family (`gemm-f32`; AVX-512
//! where the CPU has it, picked at run time; AVX2/FMA otherwise). A GPU device would replace
//! this module.

use std::cell::RefCell;
use std::time::Instant;

use gemm_common::Parallelism;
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
/// depend on the thread count: threads split the output's columns (or, for a product computed as
/// its transpose, its rows), never the sum over `k`.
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
        let c = &mut c[..m * n];
        if keep == 0.0 {
            c.fill(0.0);
        } else {
            c.iter_mut().for_each(|v| *v *= keep);
        }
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
    let threads = match threads {
        Threads::Auto if m * n * k >= PARALLEL_MIN_MACS => rayon::current_num_threads(),
        _ => 1,
    };
    let a = Operand {
        ptr: a.as_ptr() as usize,
        cs: a_cs,
        rs: a_rs,
    };
    let b = Operand {
        ptr: b.as_ptr() as usize,
        cs: b_cs,
        rs: b_rs,
    };
    if b_t && !a_t && m <= SMALL_M && n >= 4 * m {
        // A few rows times a transposed matrix (the backward pass's `dZ·Wᵀ`): gemm runs this
        // shape at less than half the speed of its transpose `B·op(A)ᵀ` (measured 16 × 512 × 512:
        // 697 µs against 325 µs on one thread), so compute `Cᵀ` into scratch and transpose it
        // back (m·n elements, a few µs).
        SCRATCH.with(|cell| {
            let mut t = cell.borrow_mut();
            if t.len() < m * n {
                t.resize(m * n, 0.0);
            }
            let lhs = Operand {
                ptr: b.ptr,
                cs: b.rs,
                rs: b.cs,
            };
            let rhs = Operand {
                ptr: a.ptr,
                cs: a.rs,
                rs: a.cs,
            };
            product(
                n,
                m,
                k,
                t.as_mut_ptr() as usize,
                0.0,
                lhs,
                rhs,
                threads,
                Split::Rows,
            );
            let t = &t[..m * n];
            for (i, row) in c[..m * n].chunks_exact_mut(n).enumerate() {
                let col = t[i..].iter().step_by(m);
                if keep == 0.0 {
                    row.iter_mut().zip(col).for_each(|(c, t)| *c = *t);
                } else {
                    row.iter_mut()
                        .zip(col)
                        .for_each(|(c, t)| *c = keep * *c + t);
                }
            }
        });
    } else {
        product(
            m,
            n,
            k,
            c.as_mut_ptr() as usize,
            keep,
            a,
            b,
            threads,
            Split::Columns,
        );
    }
}

/// Products with at most this many rows may be computed as their transpose (see [`matmul`]).
const SMALL_M: usize = 64;

thread_local! {
    /// The transposed result of a few-row product, reused across calls.
    static SCRATCH: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// A row-major-or-not operand of [`product`]: its address (as `usize`, so closures holding it
/// are `Send`) and its column and row strides.
#[derive(Clone, Copy)]
struct Operand {
    ptr: usize,
    cs: isize,
    rs: isize,
}

/// How [`product`] shares the output between threads.
#[derive(Clone, Copy, PartialEq)]
enum Split {
    Columns,
    Rows,
}

/// `dst (m×n, row-major, contiguous) = keep·dst + a·b` on `threads` threads, each computing one
/// block of `split` (rows or columns, in multiples of 16 = one AVX-512 register) with a
/// single-threaded `gemm` call: one rayon dispatch per product instead of gemm's finer jobs,
/// each of which re-packs its operand on every thread.
#[allow(clippy::too_many_arguments)]
fn product(
    m: usize,
    n: usize,
    k: usize,
    dst: usize,
    keep: f32,
    a: Operand,
    b: Operand,
    threads: usize,
    split: Split,
) {
    // Rows [r0, r0 + h) × columns [c0, c0 + w) of dst, on the calling thread.
    let block = move |r0: usize, h: usize, c0: usize, w: usize| {
        let (c, a_p, b_p) = (dst as *mut f32, a.ptr as *const f32, b.ptr as *const f32);
        // SAFETY: the three buffers are distinct slices (the destination is `&mut` or owned
        // scratch), each at least as long as the strides address (checked by `matmul`'s
        // assertion): element (r, j) of an operand is at `r·rs + j·cs`. Blocks cover disjoint
        // parts of dst, so concurrent blocks never write the same element, and A and B are
        // only read.
        unsafe {
            gemm_f32::gemm::f32::get_gemm_fn()(
                h,
                w,
                k,
                c.wrapping_add(r0 * n + c0),
                1,
                n as isize,
                keep != 0.0,
                a_p.wrapping_offset(r0 as isize * a.rs),
                a.cs,
                a.rs,
                b_p.wrapping_offset(c0 as isize * b.cs),
                b.cs,
                b.rs,
                keep,
                1.0f32,
                false,
                false,
                false,
                Parallelism::None,
            );
        }
    };
    let len = if split == Split::Columns { n } else { m };
    let threads = threads.min(len / 16).max(1);
    if threads == 1 {
        block(0, m, 0, n);
        return;
    }
    let per = len.div_ceil(threads).next_multiple_of(16);
    (0..threads).into_par_iter().for_each(|t| {
        let s0 = t * per;
        if s0 < len {
            let w = per.min(len - s0);
            match split {
                Split::Columns => block(0, m, s0, w),
                Split::Rows => block(s0, w, 0, n),
            }
        }
    });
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
        // The second and third shapes take the few-rows-times-transpose path (threaded in the
        // third, with a width that is no multiple of 16).
        for (m, n, k) in [(5, 7, 3), (3, 40, 6), (16, 520, 130)] {
            let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.31).sin()).collect();
            let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.17).cos()).collect();
            for (a_t, b_t) in [(false, false), (true, false), (false, true), (true, true)] {
                let want = naive(m, n, k, &a, a_t, &b, b_t);
                let tol = 1e-5 * k as f32;
                let mut c = vec![1.0f32; m * n];
                matmul(m, n, k, &mut c, 0.5, &a, a_t, &b, b_t, Threads::Auto);
                for (x, w) in c.iter().zip(&want) {
                    assert!(
                        (x - (0.5 + w)).abs() < tol,
                        "{m}×{n}×{k} {a_t} {b_t}: {x} vs {}",
                        0.5 + w
                    );
                }
                let mut one = vec![f32::NAN; m * n];
                matmul(m, n, k, &mut one, 0.0, &a, a_t, &b, b_t, Threads::One);
                for (x, w) in one.iter().zip(&want) {
                    assert!(
                        (x - w).abs() < tol,
                        "overwrite ignores the old NaN: {x} vs {w}"
                    );
                }
                let mut auto = vec![f32::NAN; m * n];
                matmul(m, n, k, &mut auto, 0.0, &a, a_t, &b, b_t, Threads::Auto);
                assert_eq!(
                    one, auto,
                    "{m}×{n}×{k} {a_t} {b_t}: thread count changed the result"
                );
            }
        }
    }
}
