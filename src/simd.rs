//! The fast paths chosen at run time. Release builds target the architecture's baseline
//! (x86-64 without AVX), so that a binary or wheel made on one machine runs on any other of
//! its kind; the loops where wider vectors pay and the compiler can use them — the
//! rasterizer's per-band visibility, interpolation and per-fragment shading — are compiled a
//! second time with AVX2, FMA and BMI enabled, and taken when the CPU has them.
//!
//! Not yet the BVH traversal: its 8- and 16-wide tests are the `wide` crate's vectors, whose
//! instructions `wide` chooses at compile time from the target's features, so a clone
//! compiled with AVX2 enabled still runs them as SSE pairs (measured: the same time, ratio
//! 0.996). There a build for the building CPU (`RUSTFLAGS="-C target-cpu=native"`) is
//! faster; docs/robustness.md gives the figures.
//!
//! The bits do not change: Rust never contracts `a*b + c` into a fused multiply-add unless
//! told to (`mul_add`), so enabling FMA only changes which instructions carry out the same
//! IEEE operations. tests/portable.rs holds this build's two paths to each other, and a
//! build for the building machine's CPU (`-C target-cpu=native`) to them, on every scene.

use std::sync::atomic::{AtomicU8, Ordering};

/// 0: not yet asked, 1: baseline, 2: AVX2 + FMA + BMI.
static LEVEL: AtomicU8 = AtomicU8::new(0);

/// Whether the AVX2 path is taken: the CPU has AVX2, FMA, BMI1 and BMI2, and the
/// environment variable `REFSHADE_SIMD` is not `baseline` (which forces the other path, for
/// tests and for measuring what the wide path gives).
pub fn wide() -> bool {
    match LEVEL.load(Ordering::Relaxed) {
        0 => {
            let w = detect();
            LEVEL.store(if w { 2 } else { 1 }, Ordering::Relaxed);
            w
        }
        l => l == 2,
    }
}

fn detect() -> bool {
    if std::env::var_os("REFSHADE_SIMD").is_some_and(|v| v == "baseline") {
        return false;
    }
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("bmi1")
            && std::arch::is_x86_feature_detected!("bmi2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// A short name of the path taken (`"avx2"` or `"baseline"`), for records and benchmarks.
pub fn path_name() -> &'static str {
    if wide() { "avx2" } else { "baseline" }
}

/// Runs `f`, compiled with AVX2, FMA and BMI enabled when [`wide`] (everything `f` inlines
/// is compiled that way too: the hot functions it calls are `#[inline(always)]`).
#[inline(always)]
pub fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if wide() {
        // SAFETY: `wide()` checked that the CPU has every feature the function enables
        return unsafe { with_avx2(f) };
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt,f16c")]
unsafe fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}
