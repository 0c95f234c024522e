//! The ordered-sum kernel of [`super::matmul`]: each output summed term after term from zero,
//! one fused multiply-add per term, for the products gemm would compute by a lane-summing or
//! `keep·C`-first kernel ([`super::special_in_gemm`]).

use super::Operand;

/// One block of a product for [`ordered_block`]: `c (h×w, row stride ldc) = keep·c + a·b`,
/// with `a` and `b` addressed by the strides of `sa` and `sb` (their pointers are not read).
#[derive(Clone, Copy)]
pub(super) struct Block {
    pub(super) h: usize,
    pub(super) w: usize,
    pub(super) k: usize,
    pub(super) c: *mut f32,
    pub(super) ldc: usize,
    pub(super) keep: f32,
    pub(super) a: *const f32,
    pub(super) sa: Operand,
    pub(super) b: *const f32,
    pub(super) sb: Operand,
}

/// `c (h×w, row stride ldc) = keep·c + a·b` with each output summed over `k` term after term
/// from zero, one fused multiply-add per term, then added to `keep·c`: the bits of gemm's
/// packed kernel on every CPU with FMA, for the products that gemm would compute otherwise
/// ([`special_in_gemm`]). Several rows (or, for a few rows of a row-major `b`, several columns)
/// at a time, so that independent sums hide the latency of the multiply-adds.
///
/// # Safety
/// `a` and `b` address `h×k` and `k×w` elements by their strides, `c` `h` rows of `ldc`
/// (at least `w`), and nothing else writes `c` meanwhile.
pub(super) unsafe fn ordered_block(p: Block) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has AVX2 and FMA (checked); `ordered_block`'s contract.
        unsafe { ordered_fma(p) };
        return;
    }
    // SAFETY: `ordered_block`'s contract. (Without FMA, each `mul_add` calls libm's `fmaf`:
    // correctly rounded too, so the same bits, only slower.)
    unsafe { ordered_body(p) };
}

/// [`ordered_body`] compiled with FMA, so that each `mul_add` is one instruction: inside
/// `simd::widest`'s closure it stayed a call to libm's `fmaf` (4-6 ns per term, measured).
///
/// # Safety
/// The CPU has AVX2 and FMA; [`ordered_block`]'s contract.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn ordered_fma(p: Block) {
    // SAFETY: the caller's contract.
    unsafe { ordered_body(p) }
}

/// The loops of [`ordered_block`], with its contract.
#[inline(always)]
unsafe fn ordered_body(p: Block) {
    let Block {
        h,
        w,
        k,
        c,
        ldc,
        keep,
        a,
        sa,
        b,
        sb,
    } = p;
    const ROWS: usize = 8;
    const COLS: usize = 32;
    // SAFETY (every access below): the contract; (r, p) of `a` is at r·rs + p·cs, (p, j) of
    // `b` likewise, and (r, j) of `c` at r·ldc + j.
    let store = |d: *mut f32, s: f32| unsafe {
        *d = if keep == 0.0 { s } else { keep * *d + s };
    };
    if (h < ROWS || k <= 2) && sb.cs == 1 {
        // Few rows of a row-major `b` (a single input through a layer), or a sum of one or two
        // terms (the input gradient `dZ·Wᵀ` of a one-output layer, an outer product): a run of
        // columns at a time, contiguous, so the sums vectorise across them and `c` is written
        // along its rows.
        for r in 0..h {
            let ar = unsafe { a.offset(r as isize * sa.rs) };
            let mut j0 = 0;
            while j0 < w {
                let cols = COLS.min(w - j0);
                let mut acc = [0.0f32; COLS];
                for p in 0..k {
                    let x = unsafe { *ar.offset(p as isize * sa.cs) };
                    let bp = unsafe { b.offset(p as isize * sb.rs).add(j0) };
                    if cols == COLS {
                        for (jj, s) in acc.iter_mut().enumerate() {
                            *s = x.mul_add(unsafe { *bp.add(jj) }, *s);
                        }
                    } else {
                        for (jj, s) in acc[..cols].iter_mut().enumerate() {
                            *s = x.mul_add(unsafe { *bp.add(jj) }, *s);
                        }
                    }
                }
                for (jj, &s) in acc[..cols].iter().enumerate() {
                    store(unsafe { c.add(r * ldc + j0 + jj) }, s);
                }
                j0 += cols;
            }
        }
        return;
    }
    for j in 0..w {
        let bj = unsafe { b.offset(j as isize * sb.cs) };
        let mut r0 = 0;
        while r0 < h {
            let rows = ROWS.min(h - r0);
            let ar = unsafe { a.offset(r0 as isize * sa.rs) };
            let mut acc = [0.0f32; ROWS];
            for p in 0..k {
                let y = unsafe { *bj.offset(p as isize * sb.rs) };
                let ap = unsafe { ar.offset(p as isize * sa.cs) };
                if rows == ROWS {
                    for (i, s) in acc.iter_mut().enumerate() {
                        *s = unsafe { *ap.offset(i as isize * sa.rs) }.mul_add(y, *s);
                    }
                } else {
                    for (i, s) in acc[..rows].iter_mut().enumerate() {
                        *s = unsafe { *ap.offset(i as isize * sa.rs) }.mul_add(y, *s);
                    }
                }
            }
            for (i, &s) in acc[..rows].iter().enumerate() {
                store(unsafe { c.add((r0 + i) * ldc + j) }, s);
            }
            r0 += rows;
        }
    }
}
