//! Every matrix product of the project goes through here: `C = keep·C + op(A)·op(B)` on
//! row-major `f32` buffers, by the f32 kernels of the `gemm` crate family (`gemm-f32`; AVX-512
//! where the CPU has it, picked at run time; AVX2/FMA otherwise), except the products of few
//! rows that training is made of (weight gradients `Xᵀ·dZ` over a minibatch, forward passes
//! `X·W` and input gradients `dZ·Wᵀ` of a minibatch), which a register-tiled kernel of ours runs
//! 1.3-4× faster than gemm (see [`matmul`]; same bits as gemm on AVX-512, tested), and the
//! small products for which gemm would sum by vector lanes (`special_in_gemm`).
//!
//! Every product sums each output term after term from zero, one fused multiply-add per term,
//! then adds `keep·C` (tested against a scalar loop of that order), so no product's bits depend
//! on the CPU's vector width, as some of gemm's did (8 lanes on AVX2, 16 on AVX-512). Sums of
//! more than 512 terms are one chain too when the product overwrites `C` and neither operand is
//! transposed (our kernel blocks them, the partial sums kept in `C`); otherwise gemm blocks
//! them by the cache sizes and adds the blocks' sums. The presets' networks and minibatches
//! have no such sums. A GPU device would replace this module.

mod ordered;
mod tiled;

use std::cell::RefCell;

use gemm_common::Parallelism;
use rayon::prelude::*;

use ordered::{Block, ordered_block};
use tiled::{Tiled, tiled_product};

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
    // A long sum overwriting a plain product (the roofline's 4096³): our kernel blocks it and
    // keeps one ordered chain per output; gemm's blocks add partial sums, and ran at 0.64× of
    // PyTorch's speed on the AVX2 machine.
    let long = !a_t && !b_t && k > LONG_K && keep == 0.0;
    // Which product our register-tiled kernel may take (see `Tiled`), and in which layout.
    let route = if !b_t && (a_t || m <= SMALL_FWD_M || long) {
        Some(Route::Direct)
    } else if b_t && !a_t && m <= SMALL_M && n >= 4 * m {
        Some(Route::Transposed)
    } else if b_t && !a_t && m <= SMALL_FWD_M && crate::nn::uses_avx512() {
        // An input gradient `dZ·Wᵀ` of a minibatch: the kernel writes `Wᵀ` out panel by panel.
        // Measured faster than gemm on the AVX-512 kernel only; on AVX2 an earlier version that
        // wrote all of `Wᵀ` out first was slower than gemm, and this one is not measured there.
        Some(Route::Direct)
    } else {
        None
    };
    // The kernel, when this CPU has one, the sum is short enough to give gemm's bits, and the
    // product holds at least one tile.
    let kernel = route
        .filter(|_| (3..=LONG_K).contains(&k) || long)
        .and_then(|r| {
            let kernel = Tiled::detect()?;
            // The transposed route computes Cᵀ (n × m); the direct one C (m × n).
            let (rows, cols) = if r == Route::Transposed {
                (n, m)
            } else {
                (m, n)
            };
            let (mr, nr) = kernel.tile(cols);
            (rows >= mr && cols >= nr).then_some(kernel)
        });
    match (route, kernel) {
        (Some(Route::Direct), Some(kernel)) => {
            // A weight gradient `Xᵀ·dZ` summed over few rows, or a forward pass `X·W` of few
            // rows: gemm runs them at 5-16 and 17-40 GF/s, a kernel that keeps a tile of outputs
            // in registers while it sums at 31-77 and 37-89 GF/s on one thread (measured,
            // 512 × 512 × 16-32 and 16-256 × 256-512 × 256-512).
            // SAFETY: `detect` found the kernel; the lengths are asserted above.
            unsafe {
                let c = c.as_mut_ptr();
                tiled_product(
                    kernel,
                    m,
                    n,
                    k,
                    c,
                    keep,
                    (a.ptr, a_t),
                    (b.ptr, b_t),
                    threads,
                )
            };
        }
        (Some(Route::Transposed), kernel) => {
            // A few rows times a transposed matrix (the backward pass's `dZ·Wᵀ`): gemm runs this
            // shape at less than half the speed of its transpose `B·op(A)ᵀ` (measured 16 × 512 ×
            // 512: 697 µs against 325 µs on one thread), and our kernel runs that transpose
            // faster still once `A` is transposed (m·k elements), so compute `Cᵀ` into scratch
            // and transpose it back (m·n elements, a few µs).
            SCRATCH.with(|cell| {
                let (t, at) = &mut *cell.borrow_mut();
                if t.len() < m * n {
                    t.resize(m * n, 0.0);
                }
                match kernel {
                    Some(kernel) => {
                        if at.len() < m * k {
                            at.resize(m * k, 0.0);
                        }
                        // SAFETY: `matmul`'s assertion: `a` holds m·k elements.
                        let a = unsafe { std::slice::from_raw_parts(a.ptr as *const f32, m * k) };
                        for (r, row) in a.chunks_exact(k).enumerate() {
                            for (i, &v) in row.iter().enumerate() {
                                at[i * m + r] = v;
                            }
                        }
                        let (t, at) = (t.as_mut_ptr(), at.as_ptr() as usize);
                        // SAFETY: `detect` found the kernel; `b` holds n·k, `at` k·m, `t` n·m.
                        unsafe {
                            let (lhs, rhs) = ((b.ptr, false), (at, false));
                            tiled_product(kernel, n, m, k, t, 0.0, lhs, rhs, threads)
                        };
                    }
                    None => {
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
                        let dst = t.as_mut_ptr() as usize;
                        product(n, m, k, dst, 0.0, lhs, rhs, threads, Split::Rows);
                    }
                }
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
        }
        _ => product(
            m,
            n,
            k,
            c.as_mut_ptr() as usize,
            keep,
            a,
            b,
            threads,
            Split::Columns,
        ),
    }
}

/// Products that [`tiled_product`] takes sum over 3 to this many terms: gemm sums up to 512
/// terms in one block (its `kernel_params` never picks a smaller block), one after the other as
/// ours, so up to there both give the same bits on AVX-512: a drop-in, the quick table
/// unchanged. (Over 2 terms gemm rounds differently.)
const LONG_K: usize = 512;

/// Products `keep·C + A·B` (neither transposed: a layer's forward pass `X·W`) with at most this
/// many rows use [`tiled_product`] (beyond, gemm's packed tiles catch up); weight gradients
/// `keep·C + Aᵀ·B` use it at every size.
const SMALL_FWD_M: usize = 256;

/// Products with at most this many rows may be computed as their transpose (see [`matmul`]).
const SMALL_M: usize = 64;

/// How [`matmul`] computes a product it does not leave to gemm as it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Route {
    /// `C` by [`tiled_product`].
    Direct,
    /// `Cᵀ = B·Aᵀ`, then transposed back: by [`tiled_product`] after transposing `A` when it
    /// takes the product, else by gemm.
    Transposed,
}

thread_local! {
    /// The transposed result of a few-row product and the transposed `A` it was computed
    /// from, reused across calls.
    static SCRATCH: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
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
        if special_in_gemm(h, w, k, a, b) {
            // SAFETY: as for the gemm call below.
            unsafe {
                ordered_block(Block {
                    h,
                    w,
                    k,
                    c: c.wrapping_add(r0 * n + c0),
                    ldc: n,
                    keep,
                    a: a_p.wrapping_offset(r0 as isize * a.rs),
                    sa: a,
                    b: b_p.wrapping_offset(c0 as isize * b.cs),
                    sb: b,
                })
            };
            return;
        }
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

/// Whether gemm would compute an `h×w` product of these operands, summing over `k`, by one of
/// its special kernels rather than its packed one. Its horizontal kernels (`A` and `B` both
/// contiguous along `k`, at most 256 outputs) and its row-major matrix-vector kernel (the same
/// layout, one row or one column) keep one partial sum per vector lane and add them up at the
/// end, so their bits depend on the vector width (8 lanes on AVX2, 16 on AVX-512); its other
/// matrix-vector kernel and its kernel for sums of one or two terms start from `keep·C`
/// instead of zero. A critic's one-output layer is such a product, and so is adaptation's backward
/// pass on a window of one transition: through gemm, SAC and MAC came out differently on this
/// project's AMD EPYC (AVX2) and Xeon (AVX-512) machines. The packed
/// kernel, like our tiled ones, sums term after term from zero with one fused multiply-add
/// each (up to [`LONG_K`] terms; gemm blocks longer sums by the cache sizes).
fn special_in_gemm(h: usize, w: usize, k: usize, a: Operand, b: Operand) -> bool {
    k <= 2 || h <= 1 || w <= 1 || (a.cs == 1 && b.rs == 1 && h * w <= 256)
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

    /// Deterministic operands `A` (m·k elements) and `B` (k·n) with `freq` the phase step of
    /// `A` (the sines and cosines keep every product distinct and its sums rounded).
    fn inputs(m: usize, k: usize, n: usize, freq: f32) -> (Vec<f32>, Vec<f32>) {
        let a = (0..m * k).map(|i| (i as f32 * freq).sin()).collect();
        let b = (0..k * n)
            .map(|i| (i as f32 * (freq - 0.14)).cos())
            .collect();
        (a, b)
    }

    #[test]
    fn transposes_and_accumulation_match_the_definition() {
        // The second and third shapes take the few-rows-times-transpose path (threaded in the
        // third, with a width that is no multiple of 16), the last two too (a narrow tile with
        // leftover columns; a sum too long for our kernel).
        for (m, n, k) in [
            (5, 7, 3),
            (3, 40, 6),
            (16, 520, 130),
            (37, 90, 16),
            (64, 520, 33),
            (24, 200, 40),
            (16, 520, 600),
        ] {
            let (a, b) = inputs(m, k, n, 0.31);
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

    /// `keep·c + op(a)·op(b)`, each output summed term after term from zero with one fused
    /// multiply-add per term: what every product must give, bit for bit, on every CPU.
    #[allow(clippy::too_many_arguments)]
    fn ordered(
        m: usize,
        n: usize,
        k: usize,
        c: &[f32],
        keep: f32,
        a: &[f32],
        a_t: bool,
        b: &[f32],
        b_t: bool,
    ) -> Vec<f32> {
        let mut out = c.to_vec();
        for i in 0..m {
            for j in 0..n {
                let mut s = 0.0f32;
                for p in 0..k {
                    let x = if a_t { a[p * m + i] } else { a[i * k + p] };
                    let y = if b_t { b[j * k + p] } else { b[p * n + j] };
                    s = x.mul_add(y, s);
                }
                let d = &mut out[i * n + j];
                *d = if keep == 0.0 { s } else { keep * *d + s };
            }
        }
        out
    }

    #[test]
    fn every_product_gives_the_bits_of_one_ordered_sum() {
        // The bits must not depend on the CPU's vector width: one-output layers (a critic's Q,
        // through gemm's lane-summing kernels before), single rows, tiny products, products
        // computed as their transpose, our tiled kernels' shapes and gemm's packed ones, with
        // sums up to the longest a network here has (512).
        let shapes = [
            (256, 1, 128),
            (128, 1, 256),
            (600, 1, 256),
            (1, 1, 300),
            (1, 64, 200),
            (1, 12, 128),
            (8, 16, 100),
            (5, 7, 33),
            (16, 18, 512),
            (3, 40, 6),
            (16, 520, 130),
            (37, 90, 16),
            (64, 520, 33),
            (300, 29, 256),
            (1024, 18, 512),
            (40, 24, 512),
            (160, 72, 130),
            // An input gradient of a minibatch through the tiled kernel with B written out, and
            // the one- and two-term sums of a one-output layer's input gradient.
            (200, 48, 256),
            (96, 256, 1),
            (24, 40, 2),
        ];
        for (m, n, k) in shapes {
            let (a, b) = inputs(m, k, n, 0.37);
            let old: Vec<f32> = (0..m * n).map(|i| (i as f32 * 0.3).cos()).collect();
            for (a_t, b_t) in [(false, false), (true, false), (false, true), (true, true)] {
                for keep in [0.0f32, 1.0, 0.5] {
                    let want = ordered(m, n, k, &old, keep, &a, a_t, &b, b_t);
                    for threads in [Threads::One, Threads::Auto] {
                        let mut got = old.clone();
                        matmul(m, n, k, &mut got, keep, &a, a_t, &b, b_t, threads);
                        let bad = got
                            .iter()
                            .zip(&want)
                            .filter(|(g, w)| g.to_bits() != w.to_bits())
                            .count();
                        assert_eq!(
                            bad,
                            0,
                            "{m}×{n}×{k}, a_t {a_t}, b_t {b_t}, keep {keep}, {threads:?}: \
                             {bad} of {} outputs differ from the ordered sum",
                            m * n
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn long_sums_that_overwrite_are_one_ordered_chain_per_output() {
        // Sums past `LONG_K` are blocked by our kernel (several blocks of `KC` terms and of
        // `MC_TILES` row tiles, a last block of another length), each output still one chain
        // of fused multiply-adds from zero: the bits of the ordered sum, on one and two
        // threads; shapes the tiles cover whole on both kernels (rows a multiple of 48,
        // columns of 32), and with rows and columns left over.
        for (m, n, k) in [
            (48, 64, 1300),
            (288, 96, 600),
            (144, 32, 2 * LONG_K + 1),
            (50, 70, 1300),
            (131, 18, 700),
        ] {
            let (a, b) = inputs(m, k, n, 0.41);
            let want = ordered(m, n, k, &vec![0.0; m * n], 0.0, &a, false, &b, false);
            for threads in [Threads::One, Threads::Auto] {
                let mut got = vec![f32::NAN; m * n];
                matmul(m, n, k, &mut got, 0.0, &a, false, &b, false, threads);
                let bad = got
                    .iter()
                    .zip(&want)
                    .filter(|(g, w)| g.to_bits() != w.to_bits())
                    .count();
                assert_eq!(bad, 0, "{m}×{n}×{k}, {threads:?}: {bad} outputs differ");
            }
        }
    }

    #[test]
    fn the_avx512_tiled_kernel_gives_gemms_bits() {
        if !Tiled::Avx512.runs_here() {
            return;
        }
        // Weight gradients Aᵀ·B over every routed k; forward products A·B over short and long
        // sums up to the longest routed one (gemm splits longer sums into blocks); narrow C.
        let fwd_k = [
            3, 4, 7, 16, 31, 33, 34, 64, 100, 255, 256, 257, 300, 511, LONG_K,
        ];
        let cases = [(true, 8, 32), (true, 29, 200), (true, 512, 64)]
            .into_iter()
            .flat_map(|(t, m, n)| (3..=64).chain(fwd_k).map(move |k| (t, m, n, k)))
            .chain(
                [
                    (false, 8, 32),
                    (false, 16, 512),
                    (false, 29, 200),
                    (false, 64, 96),
                    (false, 512, 16),
                    (false, 40, 24),
                    (true, 40, 24),
                    // One row left over by the tiles (gemm's one-row path rounds otherwise).
                    (false, 9, 200),
                    (false, 25, 200),
                    (false, 65, 18),
                    (true, 17, 48),
                ]
                .into_iter()
                .flat_map(|(t, m, n)| fwd_k.into_iter().map(move |k| (t, m, n, k))),
            );
        for (a_t, m, n, k) in cases {
            for keep in [0.0f32, 0.9, 1.0] {
                let (a, b) = inputs(m, k, n, 0.29);
                let old: Vec<f32> = (0..m * n).map(|i| (i as f32 * 0.7).sin()).collect();
                let (pa, pb) = (a.as_ptr() as usize, b.as_ptr() as usize);
                let mut ours = old.clone();
                let (c, kernel) = (ours.as_mut_ptr(), Tiled::Avx512);
                // SAFETY: the kernel runs here; the buffers have the lengths.
                unsafe { tiled_product(kernel, m, n, k, c, keep, (pa, a_t), (pb, false), 1) };
                let mut theirs = old;
                let (cs, rs) = if a_t {
                    (m as isize, 1)
                } else {
                    (1, k as isize)
                };
                let aa = Operand { ptr: pa, cs, rs };
                let bb = Operand {
                    ptr: pb,
                    cs: 1,
                    rs: n as isize,
                };
                let dst = theirs.as_mut_ptr() as usize;
                product(m, n, k, dst, keep, aa, bb, 1, Split::Columns);
                assert!(
                    ours == theirs,
                    "{m}×{n}×{k}, a_t {a_t}, keep {keep}: not gemm's bits"
                );
            }
        }
        // The backward pass's `dZ·Wᵀ`, computed as `(W·dZᵀ)ᵀ` by the kernel, against the
        // same transpose computed by gemm.
        for (m, n, k) in [
            (16, 512, 512),
            (32, 520, 256),
            (16, 200, 34),
            (64, 300, 100),
        ] {
            let (a, b) = inputs(m, k, n, 0.29);
            let mut ours = vec![0.0f32; m * n];
            matmul(m, n, k, &mut ours, 0.0, &a, false, &b, true, Threads::One);
            let mut t = vec![0.0f32; m * n];
            let lhs = Operand {
                ptr: b.as_ptr() as usize,
                cs: 1,
                rs: k as isize,
            };
            let rhs = Operand {
                ptr: a.as_ptr() as usize,
                cs: k as isize,
                rs: 1,
            };
            product(
                n,
                m,
                k,
                t.as_mut_ptr() as usize,
                0.0,
                lhs,
                rhs,
                1,
                Split::Rows,
            );
            let theirs: Vec<f32> = (0..m * n).map(|e| t[(e % n) * m + e / n]).collect();
            assert!(
                ours == theirs,
                "{m}×{n}×{k} times a transpose: not gemm's bits"
            );
        }
    }

    #[test]
    fn weight_gradient_kernels_match_the_definition() {
        // Every kernel this CPU runs, not only the one `matmul` picks: an AVX-512 machine also
        // checks the AVX2 kernel the AVX2-only machines use. Shapes with leftover rows and columns
        // for both tile sizes, and one made only of leftovers for the AVX-512 kernel.
        let kernels: Vec<_> = [Tiled::Avx512, Tiled::Avx2]
            .into_iter()
            .filter(|k| k.runs_here())
            .collect();
        #[cfg(target_arch = "x86_64")]
        assert!(
            !kernels.is_empty() || !std::arch::is_x86_feature_detected!("avx2"),
            "an AVX2 CPU runs at least the AVX2 kernel"
        );
        let shapes = [
            (6, 16, 1),
            (37, 90, 16),
            (512, 70, 33),
            (13, 200, 64),
            (7, 31, 5),
            (17, 100, 300),
            (40, 24, 300),
            (512, 16, 512),
        ];
        // Both layouts of A and of B (a transposed B is written out panel by panel).
        let layouts = [(true, false), (false, false), (false, true), (true, true)];
        for (kernel, (a_t, b_t), (m, n, k)) in kernels
            .iter()
            .flat_map(|&kl| layouts.map(|t| (kl, t)))
            .flat_map(|(kl, t)| shapes.map(|s| (kl, t, s)))
        {
            let (a, b) = inputs(m, k, n, 0.29);
            let want = naive(m, n, k, &a, a_t, &b, b_t);
            let tol = 1e-5 * k as f32;
            let (pa, pb) = ((a.as_ptr() as usize, a_t), (b.as_ptr() as usize, b_t));
            let mut c: Vec<f32> = (0..m * n).map(|i| (i % 7) as f32).collect();
            // SAFETY: the kernel runs here; the buffers have the lengths.
            unsafe { tiled_product(kernel, m, n, k, c.as_mut_ptr(), 0.5, pa, pb, 1) };
            for (i, (x, w)) in c.iter().zip(&want).enumerate() {
                let w = 0.5 * (i % 7) as f32 + w;
                assert!(
                    (x - w).abs() < tol,
                    "{kernel:?} {a_t} {b_t} {m}×{n}×{k}: {x} vs {w}"
                );
            }
            let mut one = vec![f32::NAN; m * n];
            // SAFETY: the kernel runs here; the buffers have the lengths.
            unsafe { tiled_product(kernel, m, n, k, one.as_mut_ptr(), 0.0, pa, pb, 1) };
            for (x, w) in one.iter().zip(&want) {
                assert!(
                    (x - w).abs() < tol,
                    "{kernel:?} {a_t} {b_t} overwrite: {x} vs {w}"
                );
            }
            let mut two = vec![f32::NAN; m * n];
            // SAFETY: the kernel runs here; the buffers have the lengths.
            unsafe { tiled_product(kernel, m, n, k, two.as_mut_ptr(), 0.0, pa, pb, 2) };
            assert_eq!(
                one, two,
                "{kernel:?} {a_t} {b_t} {m}×{n}×{k}: two threads changed it"
            );
        }
    }
}
