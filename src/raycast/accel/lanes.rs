//! The traversal's eight lanes, in two implementations of one trait: the `wide` crate's
//! f32x8 for the baseline build (two SSE registers on x86-64, NEON on aarch64), and [`Avx`],
//! one AVX register, for the copy of the traversal that [`crate::simd::fast_path`] compiles
//! with AVX2. Why two: `wide` chooses its instructions from the build's target features, so
//! a run-time AVX2 path cannot reach them; plain array loops left to the autovectorizer came
//! out half scalar (measured: no faster than SSE pairs).
//!
//! Both give the same bits, lane by lane: each operation is one IEEE operation per lane,
//! `fast_min`/`fast_max` are `minps`/`maxps` (`a < b ? a : b`, `a > b ? a : b`: the second
//! operand when either is NaN, or for ±0), `min`/`max` return the first operand when the
//! second is NaN, negation flips the sign bit, comparisons are IEEE's (ordered, except `ne`)
//! and give a bitmask, bit `i` for lane `i`. A test holds [`Avx`] to f32x8 on every pair of
//! special values.

use std::ops::{Add, Div, Mul, Neg, Sub};

use wide::f32x8;

/// Eight f32, aligned for one 256-bit load: how a node's bounds and a block's corners are
/// stored.
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(32))]
pub(crate) struct Row(pub [f32; 8]);

/// Eight lanes of f32 and the operations the traversal uses. Every method is
/// `#[inline(always)]`, so that it is compiled for the function it is inlined into.
pub(crate) trait Lanes8:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    fn load(row: &Row) -> Self;
    /// Eight values at any alignment.
    fn load_unaligned(x: &[f32; 8]) -> Self;
    fn splat(x: f32) -> Self;
    fn to_array(self) -> [f32; 8];
    /// `a < b ? a : b` per lane.
    fn fast_min(self, o: Self) -> Self;
    /// `a > b ? a : b` per lane.
    fn fast_max(self, o: Self) -> Self;
    /// [`Lanes8::fast_min`], except that a NaN `o` gives `self`.
    fn min(self, o: Self) -> Self;
    /// [`Lanes8::fast_max`], except that a NaN `o` gives `self`.
    fn max(self, o: Self) -> Self;
    fn lt(self, o: Self) -> u32;
    fn le(self, o: Self) -> u32;
    fn gt(self, o: Self) -> u32;
    fn eq(self, o: Self) -> u32;
    /// Unordered: a NaN lane is "not equal".
    fn ne(self, o: Self) -> u32;
    /// `-self` where `sign < 0`, `self` elsewhere.
    fn negate_where_negative(self, sign: Self) -> Self;
}

impl Lanes8 for f32x8 {
    #[inline(always)]
    fn load(row: &Row) -> Self {
        f32x8::new(row.0)
    }
    #[inline(always)]
    fn load_unaligned(x: &[f32; 8]) -> Self {
        f32x8::new(*x)
    }
    #[inline(always)]
    fn splat(x: f32) -> Self {
        f32x8::splat(x)
    }
    #[inline(always)]
    fn to_array(self) -> [f32; 8] {
        f32x8::to_array(self)
    }
    #[inline(always)]
    fn fast_min(self, o: Self) -> Self {
        f32x8::fast_min(self, o)
    }
    #[inline(always)]
    fn fast_max(self, o: Self) -> Self {
        f32x8::fast_max(self, o)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        f32x8::min(self, o)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        f32x8::max(self, o)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> u32 {
        self.simd_lt(o).to_bitmask()
    }
    #[inline(always)]
    fn le(self, o: Self) -> u32 {
        self.simd_le(o).to_bitmask()
    }
    #[inline(always)]
    fn gt(self, o: Self) -> u32 {
        self.simd_gt(o).to_bitmask()
    }
    #[inline(always)]
    fn eq(self, o: Self) -> u32 {
        self.simd_eq(o).to_bitmask()
    }
    #[inline(always)]
    fn ne(self, o: Self) -> u32 {
        self.simd_ne(o).to_bitmask()
    }
    #[inline(always)]
    fn negate_where_negative(self, sign: Self) -> Self {
        sign.simd_lt(f32x8::ZERO).bitselect(-self, self)
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx::Avx;

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::*;
    use core::arch::x86_64::*;

    /// One AVX register. Only ever instantiated inside functions compiled with AVX
    /// enabled (the `_avx2` copies of [`crate::simd::fast_path`], taken when the CPU has
    /// it): the intrinsics below are then inlined as single instructions.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Avx(__m256);

    // SAFETY (every `unsafe` below): `Avx` values exist only in code compiled with AVX
    // enabled and run on a CPU that `crate::simd::wide()` found to have it.
    impl Lanes8 for Avx {
        #[inline(always)]
        fn load(row: &Row) -> Self {
            unsafe { Avx(_mm256_load_ps(row.0.as_ptr())) }
        }
        #[inline(always)]
        fn load_unaligned(x: &[f32; 8]) -> Self {
            unsafe { Avx(_mm256_loadu_ps(x.as_ptr())) }
        }
        #[inline(always)]
        fn splat(x: f32) -> Self {
            unsafe { Avx(_mm256_set1_ps(x)) }
        }
        #[inline(always)]
        fn to_array(self) -> [f32; 8] {
            let mut out = Row([0.0; 8]);
            unsafe { _mm256_store_ps(out.0.as_mut_ptr(), self.0) };
            out.0
        }
        #[inline(always)]
        fn fast_min(self, o: Self) -> Self {
            unsafe { Avx(_mm256_min_ps(self.0, o.0)) }
        }
        #[inline(always)]
        fn fast_max(self, o: Self) -> Self {
            unsafe { Avx(_mm256_max_ps(self.0, o.0)) }
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            unsafe {
                let nan = _mm256_cmp_ps::<_CMP_UNORD_Q>(o.0, o.0);
                Avx(_mm256_blendv_ps(_mm256_min_ps(self.0, o.0), self.0, nan))
            }
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            unsafe {
                let nan = _mm256_cmp_ps::<_CMP_UNORD_Q>(o.0, o.0);
                Avx(_mm256_blendv_ps(_mm256_max_ps(self.0, o.0), self.0, nan))
            }
        }
        #[inline(always)]
        fn lt(self, o: Self) -> u32 {
            unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0)) as u32 }
        }
        #[inline(always)]
        fn le(self, o: Self) -> u32 {
            unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(self.0, o.0)) as u32 }
        }
        #[inline(always)]
        fn gt(self, o: Self) -> u32 {
            unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(self.0, o.0)) as u32 }
        }
        #[inline(always)]
        fn eq(self, o: Self) -> u32 {
            unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(self.0, o.0)) as u32 }
        }
        #[inline(always)]
        fn ne(self, o: Self) -> u32 {
            unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_NEQ_UQ>(self.0, o.0)) as u32 }
        }
        #[inline(always)]
        fn negate_where_negative(self, sign: Self) -> Self {
            unsafe {
                let flip = _mm256_cmp_ps::<_CMP_LT_OQ>(sign.0, _mm256_setzero_ps());
                Avx(_mm256_blendv_ps(self.0, (-self).0, flip))
            }
        }
    }

    macro_rules! binary {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx {
                type Output = Self;
                #[inline(always)]
                fn $f(self, o: Self) -> Self {
                    unsafe { Avx($intr(self.0, o.0)) }
                }
            }
        };
    }
    binary!(Add, add, _mm256_add_ps);
    binary!(Sub, sub, _mm256_sub_ps);
    binary!(Mul, mul, _mm256_mul_ps);
    binary!(Div, div, _mm256_div_ps);

    impl Neg for Avx {
        type Output = Self;
        #[inline(always)]
        fn neg(self) -> Self {
            unsafe { Avx(_mm256_xor_ps(self.0, _mm256_set1_ps(-0.0))) }
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        /// Values that exercise every case of the semantics: NaN in either operand, ±0, ±∞,
        /// a subnormal.
        const CASES: [f32; 8] = [
            f32::NAN,
            0.0,
            -0.0,
            1.0,
            -2.5,
            f32::INFINITY,
            f32::NEG_INFINITY,
            3.0e-39,
        ];

        fn bits(x: [f32; 8]) -> [u32; 8] {
            x.map(f32::to_bits)
        }

        #[target_feature(enable = "avx")]
        fn every_operation(i: usize) {
            let a = Row([CASES[i]; 8]);
            let b = Row(CASES);
            let (xa, xb) = (Avx::load(&a), Avx::load(&b));
            let (wa, wb) = (f32x8::load(&a), f32x8::load(&b));
            let same = |ours: Avx, theirs: f32x8, what: &str| {
                assert_eq!(
                    bits(ours.to_array()),
                    bits(theirs.to_array()),
                    "{what}, case {i}"
                );
            };
            same(xa.min(xb), wa.min(wb), "min");
            same(xa.max(xb), wa.max(wb), "max");
            same(xa.fast_min(xb), Lanes8::fast_min(wa, wb), "fast_min");
            same(xa.fast_max(xb), Lanes8::fast_max(wa, wb), "fast_max");
            same(xa + xb, wa + wb, "add");
            same(xa - xb, wa - wb, "sub");
            same(xa * xb, wa * wb, "mul");
            same(xa / xb, wa / wb, "div");
            same(-xa, -wa, "neg");
            same(
                xa.negate_where_negative(xb),
                wa.negate_where_negative(wb),
                "negate",
            );
            assert_eq!(xa.lt(xb), Lanes8::lt(wa, wb), "lt, case {i}");
            assert_eq!(xa.le(xb), Lanes8::le(wa, wb), "le, case {i}");
            assert_eq!(xa.gt(xb), Lanes8::gt(wa, wb), "gt, case {i}");
            assert_eq!(xa.eq(xb), Lanes8::eq(wa, wb), "eq, case {i}");
            assert_eq!(xa.ne(xb), Lanes8::ne(wa, wb), "ne, case {i}");
            assert_eq!(Avx::splat(CASES[i]).to_array().map(f32::to_bits), bits(a.0));
        }

        /// Every pair of special values, lane by lane, bit for bit (NaN payloads and zero
        /// signs included) against the baseline's f32x8.
        #[test]
        fn avx_lanes_are_bit_for_bit_the_baselines() {
            if !std::arch::is_x86_feature_detected!("avx") {
                eprintln!("no AVX on this CPU: nothing to compare");
                return;
            }
            for i in 0..CASES.len() {
                // SAFETY: the CPU has AVX (checked above)
                unsafe { every_operation(i) };
            }
        }
    }
}
