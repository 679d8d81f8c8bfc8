//! The fast paths chosen at run time. Release builds target the architecture's baseline
//! (x86-64 without AVX), so that a binary or wheel made on one machine runs on any other of
//! its kind; the loops where wider vectors pay — the rasterizer's per-band visibility,
//! interpolation and per-fragment shading, and the BVH traversal (single rays, packets,
//! shadow rays) — are compiled a second time with AVX2, FMA and BMI enabled
//! ([`fast_path`]), and taken when the CPU has them. The traversal's 8-lane tests are
//! generic over their vector type: the `wide` crate's f32x8 in the baseline (whose
//! instructions `wide` fixes at compile time, SSE pairs here) and AVX intrinsics in the AVX2
//! copy (`src/raycast/accel/lanes.rs`).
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

/// Defines method `$name`, which runs `$here` (an `#[inline(always)]` method of the same
/// arguments) compiled a second time, as method `$avx2`, with AVX2, FMA and BMI enabled,
/// and takes that copy when [`wide`]. Everything `$here` inlines is compiled that way too;
/// what it calls out of line (and a closure's body, which is a function of its own) stays
/// baseline code — so the hot path is `#[inline(always)]` methods and trait methods all the
/// way down, no closures.
///
/// With `= $here::<Base, Wide>`, `$here` is generic over its vector type: the baseline
/// calls it with `Base`, the AVX2 copy with `Wide` (a type whose operations are AVX
/// intrinsics, usable only there).
///
/// ```ignore
/// impl Accel {
///     crate::simd::fast_path! {
///         /// Docs of the public method.
///         pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit>
///             = intersect_with::<f32x8, Avx>, intersect_avx2
///     }
/// }
/// ```
macro_rules! fast_path {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident(&self $(, $arg:ident : $ty:ty)* $(,)?) -> $ret:ty
            = $here:ident, $avx2:ident
    ) => {
        $crate::simd::fast_path! {
            $(#[$meta])*
            $vis fn $name(&self $(, $arg: $ty)*) -> $ret
                = [$here] [$here], $avx2
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident(&self $(, $arg:ident : $ty:ty)* $(,)?) -> $ret:ty
            = $here:ident::<$base:ty, $wide:ty>, $avx2:ident
    ) => {
        $crate::simd::fast_path! {
            $(#[$meta])*
            $vis fn $name(&self $(, $arg: $ty)*) -> $ret
                = [$here::<$base>] [$here::<$wide>], $avx2
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident(&self $(, $arg:ident : $ty:ty)*) -> $ret:ty
            = [$($base:tt)*] [$($wide:tt)*], $avx2:ident
    ) => {
        $(#[$meta])*
        $vis fn $name(&self $(, $arg: $ty)*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            if $crate::simd::wide() {
                // SAFETY: `wide()` checked that the CPU has every feature `$avx2` enables
                return unsafe { self.$avx2($($arg),*) };
            }
            self.$($base)*($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt,f16c")]
        fn $avx2(&self $(, $arg: $ty)*) -> $ret {
            self.$($wide)*($($arg),*)
        }
    };
}
pub(crate) use fast_path;

/// Asks the memory for the cache line of `x` ahead of its use (no effect where the CPU has
/// no such hint). For loops whose loads are cache misses at addresses known a few
/// iterations early.
#[inline(always)]
pub(crate) fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE is in every x86-64 CPU, and a prefetch reads nothing and cannot fault
    // (the address is a live reference's)
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
            (x as *const T).cast(),
        )
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// [`prefetch`] of every cache line `x` spans (a value larger than a line, or one that
/// straddles two).
#[inline(always)]
pub(crate) fn prefetch_all<T>(x: &T) {
    const LINE: usize = 64;
    let start = x as *const T as usize;
    let size = std::mem::size_of::<T>().max(1);
    let mut line = start & !(LINE - 1);
    while line < start + size {
        // (the first line's address is `x`'s own, the others lie inside it)
        let at = start.max(line) - start;
        // SAFETY: `at < size`: a byte of `x`
        prefetch(unsafe { &*(x as *const T).cast::<u8>().add(at) });
        line += LINE;
    }
}
