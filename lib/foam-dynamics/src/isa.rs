//! Runtime choice of instruction set for the inner loops.
//!
//! The binaries are built for baseline x86-64 so that they run on any x86-64 machine.
//! The hot per-block loops (the solver's sweeps, the contact passes, the candidate
//! search, integration) run through
//! [`isa_run`](crate::isa_run), which calls them from a function compiled for AVX2 (the
//! x86-64-v3 level, less FMA) when the CPU has it. The loop bodies are inlined into that
//! function, so they get three-operand VEX encodings and wider registers, from one source.
//!
//! FMA is deliberately left out: Rust never contracts `a * b + c` on its own, and with no
//! fused operations both versions perform the same IEEE operations in the same order, so
//! results are bit-identical whichever version runs (a test checks it).

use std::sync::atomic::{AtomicBool, Ordering};

static BASELINE_ONLY: AtomicBool = AtomicBool::new(false);

/// Makes [`isa_run`](crate::isa_run) use the baseline x86-64 code even where AVX2 is available (for tests
/// and for benchmarks that measure the difference).
pub fn force_baseline(on: bool) {
    BASELINE_ONLY.store(on, Ordering::Relaxed);
}

/// Whether [`isa_run`](crate::isa_run) takes the AVX2 version on this machine now.
pub fn uses_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        !BASELINE_ONLY.load(Ordering::Relaxed)
            && std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("bmi1")
            && std::arch::is_x86_feature_detected!("bmi2")
            && std::arch::is_x86_feature_detected!("lzcnt")
            && std::arch::is_x86_feature_detected!("popcnt")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Evaluates a block's body, from code compiled for AVX2 where [`uses_avx2`]. Meant for
/// the body of one parallel block: the check costs a few loads, once a block.
///
/// A macro, not a function taking a closure: the body is expanded twice, once inside a
/// closure that only the AVX2 function calls, so that the compiler inlines it there (a
/// closure called from two places is too large to be inlined into either). What the body
/// calls is compiled for AVX2 only where it is inlined into it: a body that calls a
/// caller's closure (as `Csr::build_with` calls its `fill`) gains nothing unless that
/// closure is marked `#[inline(always)]`.
#[macro_export]
macro_rules! isa_run {
    ($body:expr) => {{
        #[cfg(target_arch = "x86_64")]
        {
            if $crate::isa::uses_avx2() {
                // Bound outside the `unsafe` block, which must not cover the body.
                let body = || $body;
                // SAFETY: `uses_avx2` checked every feature `avx2` is compiled for.
                unsafe { $crate::isa::avx2(body) }
            } else {
                $body
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            $body
        }
    }};
}

/// Calls `f` in a function compiled for AVX2 (see [`isa_run`](crate::isa_run)).
///
/// # Safety
/// The CPU has the features enabled here ([`uses_avx2`] checks them).
#[cfg(target_arch = "x86_64")]
#[doc(hidden)]
#[inline]
#[target_feature(enable = "avx,avx2,bmi1,bmi2,lzcnt,popcnt")]
pub unsafe fn avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_versions_compute_the_same() {
        let f = || (1..1000).map(|i| (i as f64).sqrt() / 3.0).sum::<f64>();
        let fast = isa_run!(f());
        force_baseline(true);
        assert!(!uses_avx2());
        let base = isa_run!(f());
        force_baseline(false);
        assert_eq!(fast.to_bits(), base.to_bits());
    }
}
