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
//! results are bit-identical whichever version runs (tests check it, on inputs where a fused
//! or reassociated version would differ).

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
    use std::ops::{Add, Mul};

    /// The floats of the inner loops, with their bits and a fused multiply-add.
    trait Float: Copy + Default + Mul<Output = Self> + Add<Output = Self> {
        fn bits(self) -> u64;
        fn fused(self, b: Self, c: Self) -> Self;
    }
    impl Float for f64 {
        fn bits(self) -> u64 {
            self.to_bits()
        }
        fn fused(self, b: f64, c: f64) -> f64 {
            self.mul_add(b, c)
        }
    }
    impl Float for f32 {
        fn bits(self) -> u64 {
            self.to_bits().into()
        }
        fn fused(self, b: f32, c: f32) -> f32 {
            self.mul_add(b, c)
        }
    }

    /// `out_i = a_i b_i + c_i`, and `Σ a_i b_i` in index order: products added, which FMA
    /// would fuse, and a long sum, which vector lanes would reassociate. Inlined into the
    /// AVX2 function as the hot blocks' bodies are.
    #[inline(always)]
    fn block<T: Float>(a: &[T], b: &[T], c: &[T], out: &mut [T]) -> T {
        let mut sum = T::default();
        for (((o, &a), &b), &c) in out.iter_mut().zip(a).zip(b).zip(c) {
            *o = a * b + c;
            sum = sum + a * b;
        }
        sum
    }

    /// `block` through [`isa_run`](crate::isa_run): its results as bits.
    fn run_block<T: Float>(a: &[T], b: &[T], c: &[T]) -> Vec<u64> {
        let mut out = vec![T::default(); a.len()];
        let sum = crate::isa_run!(block(a, b, c, &mut out));
        out.iter().chain([&sum]).map(|x| x.bits()).collect()
    }

    /// Checks that `a`, `b`, `c` would show a fused or reassociated version, then that
    /// the AVX2 version gives the baseline's bits on them.
    fn compare<T: Float>(a: &[T], b: &[T], c: &[T]) {
        let n = a.len();
        let product = |i: usize| a[i] * b[i];
        assert!(
            (0..n).any(|i| a[i].fused(b[i], c[i]).bits() != (product(i) + c[i]).bits()),
            "no product added that FMA would round differently"
        );
        let sequential = (0..n).fold(T::default(), |s, i| s + product(i));
        let fused = (0..n).fold(T::default(), |s, i| a[i].fused(b[i], s));
        let lanes = (0..8)
            .map(|lane| {
                (lane..n)
                    .step_by(8)
                    .fold(T::default(), |s, i| s + product(i))
            })
            .fold(T::default(), |s, x| s + x);
        assert!(
            fused.bits() != sequential.bits() && lanes.bits() != sequential.bits(),
            "a sum that fusing or eight lanes would not change"
        );
        let avx2 = run_block(a, b, c);
        force_baseline(true);
        assert!(!uses_avx2());
        let baseline = run_block(a, b, c);
        force_baseline(false);
        assert!(avx2 == baseline, "the AVX2 version changed the bits");
        assert_eq!(baseline[n], sequential.bits());
    }

    /// The promise of bit-identical versions, on inputs where breaking it would show. An
    /// x86-64 CPU without AVX2 fails the test: both runs would take the baseline code.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn the_avx2_version_neither_fuses_nor_reassociates() {
        assert!(
            uses_avx2(),
            "this CPU lacks AVX2 (or one of the features that go with it): \
             nothing to compare the baseline code with"
        );
        let mut rng = foam_core::Rng::seed_from_u64(23);
        let mut draw = |n| -> Vec<f64> { (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect() };
        let (a, b, c) = (draw(4096), draw(4096), draw(4096));
        compare(&a, &b, &c);
        let single = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<_>>();
        compare(&single(&a), &single(&b), &single(&c));
    }
}
