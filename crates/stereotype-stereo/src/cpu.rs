//! Run-time CPU probing (once) and the multiversioning macro for hot kernels.
//!
//! Every kernel is written once as safe, bounds-checked Rust in an `#[inline(always)]` body;
//! `kernels!` instantiates it three times: a baseline (`_scalar`, the oracle), an SSE4.1 and
//! an AVX2 build (`#[target_feature]`, so LLVM vectorises the same loops with wider lanes), and a
//! dispatcher that picks one from the [`Isa`] probed at run time. Because the source is shared,
//! integer outputs are identical by construction; the tests still compare them.
//!
//! [`Isa::Avx512`] adds hand-written 512-bit kernels where they were measured faster (BM's band,
//! SGM's Hamming costs and winners); every other kernel runs its AVX2 build at that level.

use std::sync::OnceLock;

/// The instruction-set level a kernel runs with.
///
/// The levels are ordered: each one includes the ones before it, so `isa >= Isa::Avx2` asks
/// whether AVX2 kernels may run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Isa {
    /// Baseline target features only (the reference).
    Scalar,
    /// SSE4.1 (128-bit lanes).
    Sse41,
    /// AVX2 (256-bit lanes).
    Avx2,
    /// AVX2 plus AVX-512 F, BW and VL (512-bit lanes and mask registers).
    Avx512,
}

impl Isa {
    /// The levels this CPU supports, best last.
    #[must_use]
    pub fn available() -> Vec<Isa> {
        let mut v = vec![Isa::Scalar];
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("sse4.1") {
                v.push(Isa::Sse41);
            }
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("popcnt") {
                v.push(Isa::Avx2);
                if std::is_x86_feature_detected!("avx512f")
                    && std::is_x86_feature_detected!("avx512bw")
                    && std::is_x86_feature_detected!("avx512vl")
                {
                    v.push(Isa::Avx512);
                }
            }
        }
        v
    }

    /// `self` if this CPU supports it, else an error naming the levels it does support (the
    /// check behind the matchers' `with_isa`).
    pub(crate) fn checked(self) -> Result<Isa, crate::StereoError> {
        if Isa::available().contains(&self) {
            Ok(self)
        } else {
            Err(crate::error::invalid(
                "isa",
                format!("{self:?}"),
                format!("one of {:?}", Isa::available()),
            ))
        }
    }
}

/// The best level of this CPU, probed once.
#[must_use]
pub fn isa() -> Isa {
    static ISA: OnceLock<Isa> = OnceLock::new();
    *ISA.get_or_init(|| Isa::available().last().copied().unwrap_or(Isa::Scalar))
}

/// Instantiates an `#[inline(always)]` kernel body as `_scalar`, `_sse41`, `_avx2` and a
/// dispatcher taking an `Isa` first. The `_sse41` / `_avx2` functions are `unsafe` only because
/// of `#[target_feature]`: a caller must know the CPU has those features (the dispatcher checks
/// the `Isa` it is given, which comes from [`isa`]).
macro_rules! kernels {
    ($imp:ident => $scalar:ident, $sse:ident, $avx:ident, $disp:ident; ($($a:ident: $t:ty),* $(,)?) $(-> $r:ty)?) => {
        #[allow(clippy::too_many_arguments, dead_code)]
        pub(crate) fn $scalar($($a: $t),*) $(-> $r)? { $imp($($a),*) }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "sse4.1")]
        #[allow(clippy::too_many_arguments, dead_code)]
        pub(crate) unsafe fn $sse($($a: $t),*) $(-> $r)? { $imp($($a),*) }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,popcnt")]
        #[allow(clippy::too_many_arguments, dead_code)]
        pub(crate) unsafe fn $avx($($a: $t),*) $(-> $r)? { $imp($($a),*) }
        #[allow(clippy::too_many_arguments)]
        pub(crate) fn $disp(isa: $crate::cpu::Isa, $($a: $t),*) $(-> $r)? {
            #[cfg(target_arch = "x86_64")]
            match isa {
                $crate::cpu::Isa::Avx2 | $crate::cpu::Isa::Avx512 => {
                    // SAFETY: an `Isa::Avx2` or `Isa::Avx512` value is only handed out by
                    // `Isa::available`/`isa` after `is_x86_feature_detected!("avx2")` and
                    // `("popcnt")` returned true; the body is safe, bounds-checked Rust, so the
                    // CPU feature is the only requirement.
                    return unsafe { $avx($($a),*) };
                }
                $crate::cpu::Isa::Sse41 => {
                    // SAFETY: as above, `Isa::Sse41` is only produced after probing "sse4.1".
                    return unsafe { $sse($($a),*) };
                }
                $crate::cpu::Isa::Scalar => {}
            }
            #[cfg(not(target_arch = "x86_64"))]
            let _ = isa;
            $scalar($($a),*)
        }
    };
}
pub(crate) use kernels;
