//! The register-tiled kernels of [`super::matmul`]: tiles of `C` kept in vector registers while
//! they sum, for the products of few rows that training and planning are made of and for long
//! sums that overwrite `C` (blocked by the cache sizes), one body for every instruction set
//! (AVX-512, AVX2 + FMA); the rows and columns the tiles leave go through one single-threaded
//! gemm call.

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
    /// The kernel to use: the AVX-512 one where the kernels take that path
    /// ([`crate::nn::uses_avx512`]), else the AVX2 one where the CPU runs it.
    pub(super) fn detect() -> Option<Self> {
        [Self::Avx512, Self::Avx2]
            .into_iter()
            .filter(|k| *k != Self::Avx512 || crate::nn::uses_avx512())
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

/// `C (m×n) = keep·C + op(A)·op(B)` with `A` stored `k×m` when `a_t` (then `op(A) = Aᵀ`), else
/// `m×k`, and `B` stored `n×k` when `b_t` (then `op(B) = Bᵀ`), else `k×n` (row-major, at the
/// addresses `a`, `b`) by `kernel`, on up to `threads` threads, each owning a block of whole
/// tile columns.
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
    (b, b_t): (usize, bool),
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
            let pick = |narrow: bool| match (kernel, a_t, narrow) {
                (Tiled::Avx512, true, false) => tiled_avx512::<true, 8, 2>,
                (Tiled::Avx512, false, false) => tiled_avx512::<false, 8, 2>,
                (Tiled::Avx512, true, true) => tiled_avx512::<true, 16, 1>,
                (Tiled::Avx512, false, true) => tiled_avx512::<false, 16, 1>,
                (Tiled::Avx2, true, false) => tiled_avx2::<true, 6, 2>,
                (Tiled::Avx2, false, false) => tiled_avx2::<false, 6, 2>,
                (Tiled::Avx2, true, true) => tiled_avx2::<true, 12, 1>,
                (Tiled::Avx2, false, true) => tiled_avx2::<false, 12, 1>,
            };
            // Whole panels, then the columns left (a state delta's 18 = 16 + 2): in a
            // one-register tile when they fit one register, so that less of it is padding.
            let (full, lanes) = (w / nr * nr, kernel.lanes());
            if full > 0 {
                pick(narrow)(m, n, k, c, keep, a, (b, b_t), c0, full);
            }
            if w > full {
                let tail = pick(narrow || w - full <= lanes);
                tail(m, n, k, c, keep, a, (b, b_t), c0 + full, w - full);
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = (kernel, m, k, c, keep, a, a_t, b, b_t, c0, w, narrow);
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

thread_local! {
    /// The tiled kernels' contiguous copy of a panel of B, reused across calls.
    static PANEL: std::cell::Cell<Vec<f32>> = const { std::cell::Cell::new(Vec::new()) };
    /// The tiled kernels' MR-interleaved copy of a block of A's rows, reused across calls.
    static APACK: std::cell::Cell<Vec<f32>> = const { std::cell::Cell::new(Vec::new()) };
}

/// Products of fewer rows read whole panels of B in place rather than copy them (the copy
/// costs about what a tile of rows does with it).
const COPY_B_MIN_ROWS: usize = 16;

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
    ($(#[$doc:meta])* $name:ident, $feature:literal, $lanes:literal, $vt:ty,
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
            (b, b_t): (*const f32, bool),
            c0: usize,
            w: usize,
        ) {
            use std::arch::x86_64::*;
            /// The sum over the k terms of one tile, `acc` passed and returned by value so that
            /// it stays in registers (kept in the caller's frame, the compiler stored every
            /// accumulator to the stack after each multiply-add of the non-transposed
            /// AVX-512 kernel, seen under `perf annotate`). Element (q, i) of
            /// the tile of op(A) is at `xs + i·step + q·qs`; row i of the panel of B at
            /// `bp + i·bs`.
            #[target_feature(enable = $feature)]
            #[inline]
            unsafe fn sum_tile<const MR: usize, const NV: usize>(
                mut acc: [[$vt; NV]; MR],
                xs: *const f32,
                step: usize,
                qs: usize,
                bp: *const f32,
                bs: usize,
                kb: usize,
            ) -> [[$vt; NV]; MR] {
                // SAFETY: the caller's offsets, as in the kernel's body.
                unsafe {
                    for i in 0..kb {
                        let mut g = [$zero(); NV];
                        for (v, g) in g.iter_mut().enumerate() {
                            *g = $load(bp.add(i * bs + v * $lanes));
                        }
                        let x = xs.add(i * step);
                        for (q, acc) in acc.iter_mut().enumerate() {
                            let xv = $set1(*x.add(q * qs));
                            for (acc, g) in acc.iter_mut().zip(g) {
                                *acc = $fmadd(xv, g, *acc);
                            }
                        }
                    }
                }
                acc
            }
            let nr = NV * $lanes;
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
                let (kc, mc) = if blocked { (KC, MR * MC_TILES) } else { (k, m.next_multiple_of(MR)) };
                let mut guard = PANEL.with(|cell| cell.take());
                if guard.len() < kc * nr {
                    guard.resize(kc * nr, 0.0);
                }
                let panel = guard.as_mut_ptr();
                let mut aguard = APACK.with(|cell| cell.take());
                // The last tile of rows when MR does not divide m: copied MR-interleaved with
                // zero rows after it (as a blocked sum's tiles), so that it runs in registers
                // too and its padding rows are never stored.
                let edge = m % MR != 0;
                let pack_a = blocked && !A_T;
                let need = if pack_a { mc * kc } else if edge { MR * kc } else { 0 };
                if aguard.len() < need {
                    aguard.resize(need, 0.0);
                }
                let apack = aguard.as_mut_ptr();
                for pc in (0..k).step_by(kc) {
                    let kb = kc.min(k - pc);
                    let (first, last) = (pc == 0, pc + kb == k);
                    for ic in (0..m).step_by(mc) {
                        let ie = (ic + mc).min(m);
                        // Tile p0 of this block is copied to `apack + (p0 − ic)·kb` (every tile
                        // of a blocked sum; the last tile alone when it is short).
                        let copied = |p0: usize| pack_a || (edge && p0 + MR > m);
                        for p0 in (ic..ie).step_by(MR).filter(|&p0| copied(p0)) {
                            let dst = apack.add(if pack_a { (p0 - ic) * kb } else { 0 });
                            for q in 0..MR {
                                for i in 0..kb {
                                    *dst.add(i * MR + q) = if p0 + q >= m {
                                        0.0
                                    } else if A_T {
                                        *a.add((pc + i) * m + p0 + q)
                                    } else {
                                        *a.add((p0 + q) * k + pc + i)
                                    };
                                }
                            }
                        }
                        // Columns outside, rows inside: a panel of B (kb × nr) is read once
                        // from memory and then from cache for every tile of rows, copied to
                        // contiguous memory first (at B's own stride, a power of two for the
                        // networks' widths, its rows fall into a few cache sets and evict each
                        // other: 256 × 512 × 512 on one AVX2 thread ran at 65 GFLOP/s
                        // without the copy and 89 with it, measured beside another job). A
                        // last, narrower panel is padded with zero columns, never stored.
                        for j in (c0..c0 + w).step_by(nr) {
                            let wj = nr.min(c0 + w - j);
                            // Few rows would not pay for the copy: they read B in place (a
                            // whole panel; a narrower last one is copied and padded). A
                            // transposed B is always copied: the copy writes it out.
                            let copy_b = b_t || m >= COPY_B_MIN_ROWS || wj < nr;
                            let (bp, bs) = if copy_b {
                                (panel.cast_const(), nr)
                            } else {
                                (b.add(pc * n + j), n)
                            };
                            if b_t {
                                // Column l of the panel is row j + l of the stored B, read
                                // along it; the panel (kb × nr) stays in the first-level cache
                                // while it is written across. Padding columns are zero.
                                for l in 0..nr {
                                    let dst = panel.add(l);
                                    if l < wj {
                                        let src = b.add((j + l) * k + pc);
                                        for i in 0..kb {
                                            *dst.add(i * nr) = *src.add(i);
                                        }
                                    } else {
                                        for i in 0..kb {
                                            *dst.add(i * nr) = 0.0;
                                        }
                                    }
                                }
                            }
                            for i in (0..kb).filter(|_| copy_b && !b_t) {
                                let (src, dst) = (b.add((pc + i) * n + j), panel.add(i * nr));
                                if wj == nr {
                                    // A length known when compiled: moves, not a memmove call.
                                    std::ptr::copy_nonoverlapping(src, dst, NV * $lanes);
                                } else {
                                    for l in 0..NV * $lanes {
                                        *dst.add(l) = if l < wj { *src.add(l) } else { 0.0 };
                                    }
                                }
                            }
                            for p0 in (ic..ie).step_by(MR) {
                                let hp = MR.min(m - p0);
                                let whole = hp == MR && wj == nr;
                                let mut acc = [[$zero(); NV]; MR];
                                // A short tile goes through this buffer on its way to and
                                // from C.
                                let mut tmp = [[[0.0f32; $lanes]; NV]; MR];
                                if !first {
                                    for (q, acc) in acc.iter_mut().enumerate() {
                                        for (v, acc) in acc.iter_mut().enumerate() {
                                            let at = c.add((p0 + q) * n + j + v * $lanes);
                                            *acc = if whole {
                                                $load(at)
                                            } else {
                                                let t = &mut tmp[q][v];
                                                for (l, t) in t.iter_mut().enumerate() {
                                                    let col = v * $lanes + l;
                                                    if q < hp && col < wj {
                                                        *t = *at.add(l);
                                                    }
                                                }
                                                $load(t.as_ptr())
                                            };
                                        }
                                    }
                                }
                                let (xs, step) = if A_T && !copied(p0) {
                                    (a.add(pc * m + p0), m)
                                } else if copied(p0) {
                                    let off = if pack_a { (p0 - ic) * kb } else { 0 };
                                    (apack.add(off).cast_const(), MR)
                                } else {
                                    (a.add(p0 * k + pc), 1)
                                };
                                // Element (q, i) of the tile of op(A): at `xs + i·step + q·qs`.
                                let qs = if A_T || copied(p0) { 1 } else { k };
                                let acc = sum_tile(acc, xs, step, qs, bp, bs, kb);
                                for (q, acc) in acc.iter().enumerate().take(hp) {
                                    for (v, acc) in acc.iter().enumerate() {
                                        let out = c.add((p0 + q) * n + j + v * $lanes);
                                        let plain = keep == 0.0 || !last;
                                        if whole && plain {
                                            $store(out, *acc);
                                        } else if whole {
                                            let old = $mul(kv, $load(out));
                                            $store(out, $add(old, *acc));
                                        } else {
                                            // Element by element: `keep·old + sum` rounds as
                                            // the vector lanes do.
                                            let t = &mut tmp[q][v];
                                            $store(t.as_mut_ptr(), *acc);
                                            let valid = wj.saturating_sub(v * $lanes).min($lanes);
                                            for (l, &t) in t.iter().enumerate().take(valid) {
                                                let o = out.add(l);
                                                *o = if plain { t } else { keep * *o + t };
                                            }
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
                APACK.with(|cell| cell.replace(aguard));
                PANEL.with(|cell| cell.replace(guard));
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
    tiled_avx512, "avx512f", 16, __m512,
    _mm512_setzero_ps, _mm512_set1_ps, _mm512_loadu_ps, _mm512_storeu_ps,
    _mm512_fmadd_ps, _mm512_mul_ps, _mm512_add_ps
);

tiled_kernel!(
    /// [`tiled_kernel`] in ymm registers (8 floats each) for CPUs with AVX2 and FMA but no
    /// AVX-512F.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; `MR · NV` is at most 12; otherwise as for [`tiled_avx512`].
    tiled_avx2, "avx2,fma", 8, __m256,
    _mm256_setzero_ps, _mm256_set1_ps, _mm256_loadu_ps, _mm256_storeu_ps,
    _mm256_fmadd_ps, _mm256_mul_ps, _mm256_add_ps
);
