//! The register-tiled kernels of [`super::matmul`]: tiles of `C` kept in vector registers while
//! they sum, for the products of few rows that training and planning are made of and for long
//! sums that overwrite `C` (blocked by the cache sizes), one body for every instruction set
//! (AVX-512, AVX2 + FMA); the rows and columns the tiles leave go through one single-threaded
//! gemm call.

use std::cell::RefCell;

use gemm_common::Parallelism;
use rayon::prelude::*;

/// The register-tiled kernels for `keep·C + op(A)·B` (`op(A)` is `A` or `Aᵀ`), by instruction
/// set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Tiled {
    /// 8 rows × 32 columns of `C` in 16 zmm registers, or 16 × 16 for narrow `C`.
    Avx512,
    /// 6 rows × 16 columns of `C` in 12 ymm registers (the rest of the 16 hold the operands),
    /// or 12 × 8 for narrow `C`.
    Avx2,
}

impl Tiled {
    /// The fastest kernel this CPU runs.
    pub(super) fn detect() -> Option<Self> {
        [Self::Avx512, Self::Avx2]
            .into_iter()
            .find(|k| k.runs_here())
    }

    /// Whether this CPU has the kernel's instructions (`is_x86_feature_detected!` caches its
    /// answer, so this is a few loads).
    pub(super) fn runs_here(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            match self {
                Self::Avx512 => has!("avx512f"),
                Self::Avx2 => has!("avx2") && has!("fma"),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// Floats in one vector register.
    fn lanes(self) -> usize {
        match self {
            Self::Avx512 => 16,
            Self::Avx2 => 8,
        }
    }

    /// Rows × columns of `C` one tile holds, for a `C` of `cols` columns: two registers wide,
    /// or one register wide and twice as tall when `C` is narrower than two registers (the
    /// transposed backward product of a 16-row window), so that as many sums stay in flight.
    pub(super) fn tile(self, cols: usize) -> (usize, usize) {
        let lanes = self.lanes();
        let mr = match self {
            Self::Avx512 => 8,
            Self::Avx2 => 6,
        };
        if cols < 2 * lanes {
            (2 * mr, lanes)
        } else {
            (mr, 2 * lanes)
        }
    }
}

/// `C (m×n) = keep·C + op(A)·B` with `B` stored `k×n` and `A` stored `k×m` when `a_t` (then
/// `op(A) = Aᵀ`), else `m×k` (row-major, at the addresses `a`, `b`) by `kernel`, on up to
/// `threads` threads, each owning a block of whole tile columns.
///
/// # Safety
/// `kernel` runs here ([`Tiled::runs_here`]); `c`, `a`, `b` hold `m·n`, `k·m`, `k·n`
/// elements and nothing else accesses `c` meanwhile.
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn tiled_product(
    kernel: Tiled,
    m: usize,
    n: usize,
    k: usize,
    c: *mut f32,
    keep: f32,
    (a, a_t): (usize, bool),
    b: usize,
    threads: usize,
) {
    let nr = kernel.tile(n).1;
    let narrow = nr == kernel.lanes();
    let threads = threads.min(n / nr).max(1);
    let per = n.div_ceil(threads).next_multiple_of(nr);
    let dst = c as usize;
    let cols = move |c0: usize| {
        let w = per.min(n - c0);
        let (c, a, b) = (dst as *mut f32, a as *const f32, b as *const f32);
        // SAFETY: `tiled_product`'s contract; the blocks of columns are disjoint.
        #[cfg(target_arch = "x86_64")]
        unsafe {
            let run = match (kernel, a_t, narrow) {
                (Tiled::Avx512, true, false) => tiled_avx512::<true, 8, 2>,
                (Tiled::Avx512, false, false) => tiled_avx512::<false, 8, 2>,
                (Tiled::Avx512, true, true) => tiled_avx512::<true, 16, 1>,
                (Tiled::Avx512, false, true) => tiled_avx512::<false, 16, 1>,
                (Tiled::Avx2, true, false) => tiled_avx2::<true, 6, 2>,
                (Tiled::Avx2, false, false) => tiled_avx2::<false, 6, 2>,
                (Tiled::Avx2, true, true) => tiled_avx2::<true, 12, 1>,
                (Tiled::Avx2, false, true) => tiled_avx2::<false, 12, 1>,
            };
            run(m, n, k, c, keep, a, b, c0, w)
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = (kernel, m, k, c, keep, a, a_t, b, c0, w, narrow);
            unreachable!("Tiled::detect finds no kernel off x86-64")
        }
    };
    if threads == 1 {
        cols(0);
    } else {
        (0..threads).into_par_iter().for_each(|t| {
            if t * per < n {
                cols(t * per)
            }
        });
    }
}

/// Rows `[r0, r0 + h)` × columns `[j0, j0 + w)` of `C = keep·C + op(A)·B` (the shapes of
/// [`tiled_product`]) by one single-threaded gemm call: the parts a register tile does not
/// cover.
///
/// # Safety
/// As for [`tiled_avx512`].
#[allow(clippy::too_many_arguments)]
unsafe fn tiled_rest(
    m: usize,
    n: usize,
    k: usize,
    c: *mut f32,
    keep: f32,
    (a, a_t): (*const f32, bool),
    b: *const f32,
    (r0, h, j0, w): (usize, usize, usize, usize),
) {
    if h == 0 || w == 0 {
        return;
    }
    // Element (r, i) of op(A) is at i·m + r when A is stored transposed, else at r·k + i.
    let (a_cs, a_rs) = if a_t {
        (m as isize, 1)
    } else {
        (1, k as isize)
    };
    let row = |r: usize| a.wrapping_offset(r as isize * a_rs);
    // Rows starting at A's row `r`, written to `dst` with row stride `dst_rs`.
    let gemm = |h: usize, dst: *mut f32, dst_rs: usize, r: usize| {
        // SAFETY: the caller's contract; element (r, j) of B is at r·n + j, and `dst` holds
        // h rows of w columns at stride `dst_rs`.
        unsafe {
            gemm_f32::gemm::f32::get_gemm_fn()(
                h,
                w,
                k,
                dst,
                1,
                dst_rs as isize,
                keep != 0.0,
                row(r),
                a_cs,
                a_rs,
                b.add(j0),
                1,
                n as isize,
                keep,
                1.0,
                false,
                false,
                false,
                Parallelism::None,
            )
        }
    };
    if h == 1 && r0 > 0 {
        // gemm's one-row path rounds `keep·C + Σ` differently from its tiles, and from ours
        // (measured: a 9-row product with keep 1 differed in its last row). Compute the row
        // before too, in scratch, and keep only the second one.
        REST.with(|cell| {
            let mut t = cell.borrow_mut();
            t.clear();
            t.resize(2 * w, 0.0);
            // SAFETY: the caller's contract: C holds rows r0 - 1 and r0, columns j0..j0 + w.
            let old = |r: usize| unsafe { std::slice::from_raw_parts(c.add(r * n + j0), w) };
            t[..w].copy_from_slice(old(r0 - 1));
            t[w..].copy_from_slice(old(r0));
            gemm(2, t.as_mut_ptr(), w, r0 - 1);
            // SAFETY: as above; nothing else writes row r0's columns meanwhile.
            unsafe { std::slice::from_raw_parts_mut(c.add(r0 * n + j0), w) }
                .copy_from_slice(&t[w..]);
        });
    } else {
        // SAFETY: the caller's contract.
        gemm(h, unsafe { c.add(r0 * n + j0) }, n, r0);
    }
}

thread_local! {
    /// Two rows of [`tiled_rest`]'s output, reused across calls.
    static REST: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
    /// The tiled kernels' contiguous copy of a panel of B, reused across calls.
    static PANEL: std::cell::Cell<Vec<f32>> = const { std::cell::Cell::new(Vec::new()) };
    /// The tiled kernels' MR-interleaved copy of a block of A's rows, reused across calls.
    static APACK: std::cell::Cell<Vec<f32>> = const { std::cell::Cell::new(Vec::new()) };
}

/// Terms per block of a sum longer than [`super::LONG_K`]: a panel of B (`KC × nr`) stays in
/// the first-level cache.
const KC: usize = 256;

/// Row tiles per block of a sum longer than [`super::LONG_K`]: a block of A (`MR · MC_TILES ×
/// KC`) stays in the second-level cache.
const MC_TILES: usize = 20;

/// Defines a kernel `$name::<A_T, MR, NV>(m, n, k, c, keep, a, b, c0, w)` for columns
/// `[c0, c0 + w)` of `C (m×n) = keep·C + op(A)·B` (the layouts of [`tiled_product`]; `A_T`
/// says whether `A` is stored transposed): tiles of `MR` rows × `NV` registers of `$lanes`
/// columns summed in registers over the k terms, one after the other as gemm sums them, then
/// added to `keep·C`; the rows and columns the tiles leave go through gemm. One body for every
/// instruction set, so that they cannot drift apart; the intrinsics are passed in.
macro_rules! tiled_kernel {
    ($(#[$doc:meta])* $name:ident, $feature:literal, $lanes:literal,
     $zero:ident, $set1:ident, $load:ident, $store:ident, $fmadd:ident, $mul:ident, $add:ident) => {
        $(#[$doc])*
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $name<const A_T: bool, const MR: usize, const NV: usize>(
            m: usize,
            n: usize,
            k: usize,
            c: *mut f32,
            keep: f32,
            a: *const f32,
            b: *const f32,
            c0: usize,
            w: usize,
        ) {
            use std::arch::x86_64::*;
            let nr = NV * $lanes;
            let (rows, cols) = (m / MR * MR, w / nr * nr);
            // SAFETY (whole body): every offset stays below the lengths of the caller's contract.
            unsafe {
                let kv = $set1(keep);
                // Sums longer than `LONG_K` (only ever overwritten: `keep` 0) are blocked as
                // BLIS blocks them, `KC` terms at a time over `MC` rows, the partial sums kept
                // in C between blocks so that each output is still one chain of fused
                // multiply-adds from zero; the tile of A is then copied MR-interleaved too (its
                // rows are a long power-of-two stride apart). Shorter sums are one block.
                let blocked = k > super::LONG_K;
                debug_assert!(!blocked || keep == 0.0, "a blocked sum overwrites C");
                let (kc, mc) = if blocked { (KC, MR * MC_TILES) } else { (k, rows.max(MR)) };
                let mut guard = PANEL.with(|cell| cell.take());
                if guard.len() < kc * nr {
                    guard.resize(kc * nr, 0.0);
                }
                let panel = guard.as_mut_ptr();
                let mut aguard = APACK.with(|cell| cell.take());
                let pack_a = blocked && !A_T;
                if pack_a && aguard.len() < mc * kc {
                    aguard.resize(mc * kc, 0.0);
                }
                let apack = aguard.as_mut_ptr();
                for pc in (0..k).step_by(kc) {
                    let kb = kc.min(k - pc);
                    let (first, last) = (pc == 0, pc + kb == k);
                    for ic in (0..rows).step_by(mc) {
                        let ie = (ic + mc).min(rows);
                        if pack_a {
                            for p0 in (ic..ie).step_by(MR) {
                                let dst = apack.add((p0 - ic) * kb);
                                for q in 0..MR {
                                    let src = a.add((p0 + q) * k + pc);
                                    for i in 0..kb {
                                        *dst.add(i * MR + q) = *src.add(i);
                                    }
                                }
                            }
                        }
                        // Columns outside, rows inside: a panel of B (kb × nr) is read once
                        // from memory and then from cache for every tile of rows, copied to
                        // contiguous memory first (at B's own stride, a power of two for the
                        // networks' widths, its rows fall into a few cache sets and evict each
                        // other: 256 × 512 × 512 on one AVX2 thread ran at 65 GFLOP/s
                        // without the copy and 89 with it, measured beside another job).
                        for j in (c0..c0 + cols).step_by(nr) {
                            for i in 0..kb {
                                let src = b.add((pc + i) * n + j);
                                std::ptr::copy_nonoverlapping(src, panel.add(i * nr), nr);
                            }
                            for p0 in (ic..ie).step_by(MR) {
                                let mut acc = [[$zero(); NV]; MR];
                                if !first {
                                    for (q, acc) in acc.iter_mut().enumerate() {
                                        for (v, acc) in acc.iter_mut().enumerate() {
                                            *acc = $load(c.add((p0 + q) * n + j + v * $lanes));
                                        }
                                    }
                                }
                                for i in 0..kb {
                                    let mut g = [$zero(); NV];
                                    for (v, g) in g.iter_mut().enumerate() {
                                        *g = $load(panel.add(i * nr + v * $lanes));
                                    }
                                    let (x, step) = if A_T {
                                        (a.add((pc + i) * m + p0), 1)
                                    } else if pack_a {
                                        (apack.add((p0 - ic) * kb + i * MR).cast_const(), 1)
                                    } else {
                                        (a.add(p0 * k + pc + i), k)
                                    };
                                    for (q, acc) in acc.iter_mut().enumerate() {
                                        let xv = $set1(*x.add(q * step));
                                        for (acc, g) in acc.iter_mut().zip(g) {
                                            *acc = $fmadd(xv, g, *acc);
                                        }
                                    }
                                }
                                for (q, acc) in acc.iter().enumerate() {
                                    for (v, acc) in acc.iter().enumerate() {
                                        let out = c.add((p0 + q) * n + j + v * $lanes);
                                        if keep == 0.0 || !last {
                                            $store(out, *acc);
                                        } else {
                                            let old = $mul(kv, $load(out));
                                            $store(out, $add(old, *acc));
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
                APACK.with(|cell| cell.replace(aguard));
                PANEL.with(|cell| cell.replace(guard));
                let a = (a, A_T);
                tiled_rest(m, n, k, c, keep, a, b, (0, m, c0 + cols, w - cols));
                tiled_rest(m, n, k, c, keep, a, b, (rows, m - rows, c0, cols));
            }
        }
    };
}

tiled_kernel!(
    /// [`tiled_kernel`] in zmm registers (16 floats each).
    ///
    /// # Safety
    /// The CPU has AVX-512F; `c`, `a`, `b` hold `m·n`, `k·m`, `k·n` elements; no other thread
    /// writes columns `[c0, c0 + w)` of `c`; `MR · NV` is at most 16 (the accumulators fit in
    /// registers beside the operands).
    tiled_avx512, "avx512f", 16,
    _mm512_setzero_ps, _mm512_set1_ps, _mm512_loadu_ps, _mm512_storeu_ps,
    _mm512_fmadd_ps, _mm512_mul_ps, _mm512_add_ps
);

tiled_kernel!(
    /// [`tiled_kernel`] in ymm registers (8 floats each) for CPUs with AVX2 and FMA only (the
    /// AMD machines).
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; `MR · NV` is at most 12; otherwise as for [`tiled_avx512`].
    tiled_avx2, "avx2,fma", 8,
    _mm256_setzero_ps, _mm256_set1_ps, _mm256_loadu_ps, _mm256_storeu_ps,
    _mm256_fmadd_ps, _mm256_mul_ps, _mm256_add_ps
);
