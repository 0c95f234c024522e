//! Element-wise loops compiled for the widest vector unit the CPU has, picked at run time.
//!
//! The crate is built for baseline x86-64 (SSE2), so a plain loop over `f32`s runs four lanes
//! at a time; Adam's update over the 550 k parameters of a 3 × 512 ENN took 0.84-0.95 ms per
//! adaptation step that way (measured). [`widest`] runs a closure inside a function compiled
//! with AVX-512F or AVX2 + FMA enabled, so the closure, inlined there, is vectorised for it.
//! Results are bit-identical on every path: Rust never contracts `a·b + c` into an FMA by
//! itself, and `+ − × ÷ √` are correctly rounded at every width.

/// Runs `f` compiled for AVX-512F when the CPU has it, else AVX2 + FMA, else the baseline.
#[inline(always)]
pub(crate) fn widest<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, checked just above.
            return unsafe { avx512(f) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has AVX2 and FMA, checked just above.
            return unsafe { avx2(f) };
        }
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}
