//! Element-wise loops compiled for the widest vector unit the CPU has, picked at run time.
//!
//! The crate is built for baseline x86-64 (SSE2), so a plain loop over `f32`s runs four lanes
//! at a time; Adam's update over the 550 k parameters of a 3 × 512 ENN took 0.84-0.95 ms per
//! adaptation step that way (measured). [`widest`] runs a closure inside a function compiled
//! with AVX-512F or AVX2 + FMA enabled, so the closure, inlined there, is vectorised for it.
//! Results are bit-identical on every path: Rust never contracts `a·b + c` into an FMA by
//! itself, and `+ − × ÷ √` are correctly rounded at every width.

/// The widest vector instruction set of this CPU: `"avx512f"`, `"avx2+fma"`, `"sse2"`, or the
/// architecture's name off x86-64. Run records and benchmark summaries carry it, since the
/// kernels' speed (not their results) depends on it; whether they take the AVX-512 paths on
/// an AVX-512 CPU is [`uses_avx512`].
pub fn vector_isa() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return "avx512f";
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            return "avx2+fma";
        }
        "sse2"
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        std::env::consts::ARCH
    }
}

/// Whether the kernels and element-wise loops take their AVX-512 paths: whenever the CPU has
/// AVX-512F, unless the environment variable `MAC_RL_AVX512=0` keeps them on AVX2 (an A/B on
/// one CPU; `1` is the default). Results are bit-identical on either path; only the speed
/// differs. Read once per process.
pub fn uses_avx512() -> bool {
    static CHOICE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *CHOICE.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx512f")
                && std::env::var("MAC_RL_AVX512").as_deref() != Ok("0")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    })
}

/// Runs `f` compiled for AVX-512F when the kernels take that path ([`uses_avx512`]), else AVX2
/// + FMA when the CPU has them, else the baseline.
#[inline(always)]
pub(crate) fn widest<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if uses_avx512() {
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

/// `eˣ` in `f32` by arithmetic and bit operations only, so that a loop of it vectorises inside
/// [`widest`] (16 lanes on AVX-512), where `f32::exp` calls libm once per value. With libm, SiLU
/// made the planning bench's 8192-row forward pass of a 3 × 512 network take 256 ms against
/// 133 ms for ReLU; with this, 173 ms (AVX-512 Xeon, 2026-12-17).
///
/// Cody-Waite reduction `x = n·ln 2 + r`, `|r| ≤ ln 2 / 2`, Cephes' degree-5 polynomial for
/// `eʳ`, and `2ⁿ` from the exponent bits: within one ulp of the exact value (tested over the
/// whole range). Inputs are clamped to [−87, 88], where `eˣ` stays a normal `f32` (`e⁸⁸` ≈
/// 1.7·10³⁸): beyond it the result is `e⁻⁸⁷` or `e⁸⁸` instead of 0 or ∞, which is what a
/// sigmoid needs. NaN stays NaN.
#[inline(always)]
pub(crate) fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split so that n·LN2_HI is exact for |n| ≤ 128 (no FMA: Rust never contracts).
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // Adding 1.5·2²³ rounds to an integer held in the low mantissa bits.
    const SHIFTER: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 88.0);
    let t = x * LOG2E + SHIFTER;
    let n = t - SHIFTER;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let z = r * r;
    let p = ((((1.987_569_2e-4 * r + 1.398_2e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r
        + 1.666_666_5e-1)
        * r
        + 0.5;
    let er = p * z + r + 1.0;
    let k = t.to_bits().wrapping_sub(SHIFTER.to_bits());
    er * f32::from_bits(k.wrapping_add(127).wrapping_shl(23))
}

/// `tanh x` in `f32`, vectorisable as [`exp`] is (with `f32::tanh` the same forward pass took
/// 426 ms, with this 132 ms, as ReLU): Cephes' odd polynomial for `|x| < 0.625`, where `1 − 2/(e²ˣ + 1)` would
/// lose the low bits to cancellation, and that formula beyond; both are computed and one is
/// selected, so the loop has no branch. Within two ulp (tested); ±1 for `|x| ≥ 44`; NaN stays NaN.
#[inline(always)]
pub(crate) fn tanh(x: f32) -> f32 {
    let a = x.abs();
    let big = 1.0 - 2.0 / (exp(2.0 * a) + 1.0);
    let z = x * x;
    let small =
        ((((-5.704_988_7e-3 * z + 2.063_909e-2) * z - 5.373_971_6e-2) * z + 1.333_144_2e-1) * z
            - 3.333_328e-1)
            * z
            * x
            + x;
    if a < 0.625 { small } else { big.copysign(x) }
}

#[cfg(test)]
mod tests {
    /// The largest error of `f` against `exact` over `n + 1` evenly spaced points of
    /// `[lo, hi]`, in ulp of the exact value (as an `f32`); exact zeros must come out zero.
    fn worst_ulp(f: fn(f32) -> f32, exact: fn(f64) -> f64, lo: f32, hi: f32) -> f64 {
        let n = 200_000;
        let mut worst = 0.0f64;
        for i in 0..=n {
            let x = lo + (hi - lo) * i as f32 / n as f32;
            let (want, got) = (exact(f64::from(x)), f64::from(f(x)));
            if want == 0.0 {
                assert_eq!(got, 0.0, "at {x}");
                continue;
            }
            let ulp = f64::from(f32::EPSILON) * 2f64.powi(want.abs().log2().floor() as i32);
            worst = worst.max((got - want).abs() / ulp);
        }
        worst
    }

    #[test]
    fn exp_is_within_one_ulp_and_keeps_nan() {
        let worst = worst_ulp(super::exp, f64::exp, -87.0, 88.0);
        assert!(worst <= 1.0, "worst error {worst} ulp");
        assert_eq!(super::exp(0.0), 1.0);
        assert!(super::exp(f32::NAN).is_nan());
        assert_eq!(super::exp(-1000.0), super::exp(-87.0));
        assert_eq!(super::exp(1000.0), super::exp(88.0));
        assert!(super::exp(88.0).is_finite() && super::exp(-87.0) > 0.0);
    }

    #[test]
    fn tanh_is_within_two_ulp_and_odd() {
        let worst = worst_ulp(super::tanh, f64::tanh, -12.0, 12.0);
        assert!(worst <= 2.0, "worst error {worst} ulp");
        for i in 0..=200_000 {
            let x = -12.0 + 24.0 * i as f32 / 200_000.0;
            assert_eq!(super::tanh(-x), -super::tanh(x));
        }
        assert_eq!(super::tanh(1e-30), 1e-30);
        assert_eq!(super::tanh(100.0), 1.0);
        assert_eq!(super::tanh(-100.0), -1.0);
        assert!(super::tanh(f32::NAN).is_nan());
    }
}
