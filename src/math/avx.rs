//! Four f64 lanes in one AVX register, for the copies `crate::simd::fast_path` compiles with
//! AVX2: [`Lane`] with the bits of [`super::Lanes`]`<f64, 4>` lane by lane.
//!
//! Why a type of its own: [`super::Lanes`] are arrays, which the compiler may keep in
//! memory inside a large function (the reference's refinement and shading of a packet),
//! assembling and taking apart every vector through the stack; a `__m256d` lives in a
//! register. Each operation is one AVX instruction per IEEE operation (`vaddpd`, `vdivpd`,
//! `vsqrtpd`, ordered compares, `vblendvpd` on all-ones masks), so the bits are the arrays'.
//! libm's `log1p`/`exp`/`log` and the model's other scalar-only steps go lane by lane
//! through arrays, as for [`super::Lanes`]. Every method is `#[inline(always)]` and must be
//! called from code compiled with AVX (not from a closure, which is compiled on its own),
//! else each intrinsic becomes a call.

use std::arch::x86_64::*;
use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use super::{Lane, LaneMask, Real};

/// Four f64 in one `__m256d`.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct D4(pub __m256d);

/// Four all-ones / all-zeros 64-bit lanes.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct D4Mask(pub __m256d);

/// `x` as a constant register value.
const fn konst(x: [f64; 4]) -> __m256d {
    // SAFETY: `__m256d` is four f64, any bits.
    unsafe { std::mem::transmute(x) }
}

// SAFETY (every `unsafe` below): `D4` values exist only in code compiled with AVX enabled
// and run on a CPU that `crate::simd::wide()` found to have it.
impl D4 {
    /// Lane `j` from `a[j]`.
    #[inline(always)]
    pub fn from_array(a: [f64; 4]) -> Self {
        unsafe { D4(_mm256_loadu_pd(a.as_ptr())) }
    }
    /// The lanes.
    #[inline(always)]
    pub fn to_array(self) -> [f64; 4] {
        let mut a = [0.0; 4];
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
        a
    }
    /// |x| lane by lane (the sign bit cleared).
    #[inline(always)]
    pub fn abs(self) -> Self {
        unsafe { D4(_mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0)) }
    }
}

impl D4Mask {
    /// Bit `j` set where lane `j` is.
    #[inline(always)]
    pub fn bits(self) -> u32 {
        unsafe { _mm256_movemask_pd(self.0) as u32 }
    }
    /// The lanes as [`super::Mask`]'s integers (all ones where set).
    #[inline(always)]
    pub fn to_u64s(self) -> [u64; 4] {
        let b = self.bits();
        std::array::from_fn(|j| if b >> j & 1 != 0 { !0 } else { 0 })
    }
    /// Lane `j` set where `b[j]`.
    #[inline(always)]
    pub fn from_bools(b: [bool; 4]) -> Self {
        let f = |x: bool| if x { f64::from_bits(!0) } else { 0.0 };
        D4Mask(D4::from_array(b.map(f)).0)
    }
}

impl LaneMask for D4Mask {
    const NONE: Self = D4Mask(konst([0.0; 4]));
    #[inline(always)]
    fn any(self) -> bool {
        self.bits() != 0
    }
}

impl BitAnd for D4Mask {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, o: Self) -> Self {
        unsafe { D4Mask(_mm256_and_pd(self.0, o.0)) }
    }
}
impl BitOr for D4Mask {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, o: Self) -> Self {
        unsafe { D4Mask(_mm256_or_pd(self.0, o.0)) }
    }
}
impl Not for D4Mask {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        unsafe {
            D4Mask(_mm256_xor_pd(
                self.0,
                _mm256_castsi256_pd(_mm256_set1_epi64x(-1)),
            ))
        }
    }
}

macro_rules! binary {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for D4 {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                unsafe { D4($intr(self.0, o.0)) }
            }
        }
    };
}
binary!(Add, add, _mm256_add_pd);
binary!(Sub, sub, _mm256_sub_pd);
binary!(Mul, mul, _mm256_mul_pd);
binary!(Div, div, _mm256_div_pd);

impl Neg for D4 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        unsafe { D4(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0))) }
    }
}
impl AddAssign for D4 {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

// SAFETY: plain data.
unsafe impl Send for D4 {}
unsafe impl Sync for D4 {}

impl Lane for D4 {
    type Scalar = f64;
    type Mask = D4Mask;
    const ZERO: Self = D4(konst([0.0; 4]));
    const ONE: Self = D4(konst([1.0; 4]));
    const TWO: Self = D4(konst([2.0; 4]));
    const HALF: Self = D4(konst([0.5; 4]));
    #[inline(always)]
    fn splat(x: f64) -> Self {
        unsafe { D4(_mm256_set1_pd(x)) }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        unsafe { D4(_mm256_sqrt_pd(self.0)) }
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        // `self ≥ o or o is NaN ? self : o`, as the scalar
        unsafe {
            let keep = _mm256_or_pd(
                _mm256_cmp_pd::<_CMP_GE_OQ>(self.0, o.0),
                _mm256_cmp_pd::<_CMP_UNORD_Q>(o.0, o.0),
            );
            D4(_mm256_blendv_pd(o.0, self.0, keep))
        }
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        unsafe {
            let keep = _mm256_or_pd(
                _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0),
                _mm256_cmp_pd::<_CMP_UNORD_Q>(o.0, o.0),
            );
            D4(_mm256_blendv_pd(o.0, self.0, keep))
        }
    }
    #[inline(always)]
    fn abs_lanes(self) -> Self {
        self.abs()
    }
    #[inline(always)]
    fn is_finite(self) -> D4Mask {
        unsafe {
            D4Mask(_mm256_cmp_pd::<_CMP_LT_OQ>(
                self.abs().0,
                _mm256_set1_pd(f64::INFINITY),
            ))
        }
    }
    #[inline(always)]
    fn gt(self, o: Self) -> D4Mask {
        unsafe { D4Mask(_mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn ge(self, o: Self) -> D4Mask {
        unsafe { D4Mask(_mm256_cmp_pd::<_CMP_GE_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn le(self, o: Self) -> D4Mask {
        unsafe { D4Mask(_mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn equals(self, o: Self) -> D4Mask {
        unsafe { D4Mask(_mm256_cmp_pd::<_CMP_EQ_OQ>(self.0, o.0)) }
    }
    #[inline(always)]
    fn select(m: D4Mask, a: Self, b: Self) -> Self {
        unsafe { D4(_mm256_blendv_pd(b.0, a.0, m.0)) }
    }
    #[inline(always)]
    fn ln_1p_or_ln(live: D4Mask, small: D4Mask, a: Self, b: Self) -> Self {
        D4::from_array(f64::ln_1p_or_ln_lanes(
            live.to_u64s(),
            small.to_u64s(),
            a.to_array(),
            b.to_array(),
        ))
    }
    #[inline(always)]
    fn exp_where(live: D4Mask, x: Self) -> Self {
        D4::from_array(f64::exp_where_lanes(live.to_u64s(), x.to_array()))
    }
    #[inline(always)]
    fn map3_where(m: D4Mask, a: Self, b: Self, c: Self, f: impl Fn(f64, f64, f64) -> f64) -> Self {
        let (bits, a, b, c) = (m.bits(), a.to_array(), b.to_array(), c.to_array());
        D4::from_array(std::array::from_fn(|j| {
            if bits >> j & 1 != 0 {
                f(a[j], b[j], c[j])
            } else {
                0.0
            }
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{LaneBits, Lanes, Mask};

    type A = Lanes<f64, 4>;

    /// The values where IEEE operations differ: signed zeros, subnormals, the extremes,
    /// infinities, NaN, and ordinary numbers.
    const SPECIAL: [f64; 16] = [
        0.0,
        -0.0,
        1.0,
        -1.5,
        0.5,
        3.0,
        1e300,
        -1e-300,
        f64::MIN_POSITIVE,
        5e-324,
        -5e-324,
        f64::MAX,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        -f64::NAN,
    ];

    fn quads() -> Vec<[f64; 4]> {
        // every value in every lane, beside every other
        let mut q = Vec::new();
        for i in 0..SPECIAL.len() {
            for k in 0..SPECIAL.len() {
                q.push([0, 1, 2, 3].map(|j| SPECIAL[(i + j * k) % SPECIAL.len()]));
            }
        }
        q
    }

    fn same(x: D4, y: A, what: &str) {
        let (a, b) = (x.to_array().map(f64::to_bits), y.0.map(f64::to_bits));
        assert_eq!(a, b, "{what}");
    }

    fn same_mask(x: D4Mask, y: Mask<u64, 4>, what: &str) {
        assert_eq!(x.to_u64s(), y.0, "{what}");
        assert_eq!(x.any(), y.any(), "{what} any");
    }

    /// Every operation of [`D4`] gives the bits of [`Lanes`]`<f64, 4>` on every pair of
    /// special values (skipped on a CPU without AVX).
    #[test]
    fn avx_lanes_have_the_bits_of_array_lanes() {
        if !std::arch::is_x86_feature_detected!("avx") {
            eprintln!("no AVX: skipped");
            return;
        }
        let quads = quads();
        for a in &quads {
            let (x, xa) = (D4::from_array(*a), Lanes(*a));
            same(-x, -xa, "neg");
            same(x.sqrt(), xa.sqrt(), "sqrt");
            same(x.abs_lanes(), xa.abs_lanes(), "abs");
            same_mask(x.is_finite(), xa.is_finite(), "is_finite");
            for b in quads.iter().step_by(7) {
                let (y, ya) = (D4::from_array(*b), Lanes(*b));
                let w = format!("{a:?} {b:?}");
                same(x + y, xa + ya, &w);
                same(x - y, xa - ya, &w);
                same(x * y, xa * ya, &w);
                same(x / y, xa / ya, &w);
                let mut s = x;
                s += y;
                same(s, xa + ya, &w);
                same(x.max(y), xa.max(ya), &format!("max {w}"));
                same(x.min(y), xa.min(ya), &format!("min {w}"));
                let masks = [
                    (x.gt(y), xa.gt(ya)),
                    (x.ge(y), xa.ge(ya)),
                    (x.le(y), xa.le(ya)),
                    (x.equals(y), xa.equals(ya)),
                ];
                for (m, ma) in masks {
                    same_mask(m, ma, &format!("compare {w}"));
                    same_mask(!m, !ma, &format!("not {w}"));
                    same(
                        D4::select(m, x, y),
                        A::select(ma, xa, ya),
                        &format!("select {w}"),
                    );
                    let (n, na) = (x.is_finite(), xa.is_finite());
                    same_mask(m & n, ma & na, &format!("and {w}"));
                    same_mask(m | n, ma | na, &format!("or {w}"));
                }
            }
        }
        same_mask(D4Mask::NONE, Mask([u64::CLEAR; 4]), "none");
        for (c, ca) in [
            (D4::ZERO, A::ZERO),
            (D4::ONE, A::ONE),
            (D4::TWO, A::TWO),
            (D4::HALF, A::HALF),
        ] {
            same(c, ca, "constant");
        }
        // the scalar-only steps, on their domains and outside the live lanes
        let live = D4::from_array([1.0, -1.0, 2.0, 0.0]).gt(D4::ZERO);
        let live_a = Lanes([1.0, -1.0, 2.0, 0.0]).gt(A::ZERO);
        let small = D4::from_array([1.0, 1.0, 0.0, 0.0]).gt(D4::ZERO);
        let small_a = Lanes([1.0, 1.0, 0.0, 0.0]).gt(A::ZERO);
        let (u, v) = ([-0.25, -1e-9, 0.7, 2.0], [0.3, 0.9, 1e-300, 1.0]);
        same(
            D4::ln_1p_or_ln(live, small, D4::from_array(u), D4::from_array(v)),
            A::ln_1p_or_ln(live_a, small_a, Lanes(u), Lanes(v)),
            "ln_1p_or_ln",
        );
        let e = [-700.0, -1e-12, -0.0, -3.5];
        same(
            D4::exp_where(live, D4::from_array(e)),
            A::exp_where(live_a, Lanes(e)),
            "exp",
        );
        let f = |a: f64, b: f64, c: f64| a * b + c;
        let (p, q, r) = ([1.0, 2.0, 3.0, 4.0], [0.5; 4], [-1.0; 4]);
        same(
            D4::map3_where(
                live,
                D4::from_array(p),
                D4::from_array(q),
                D4::from_array(r),
                f,
            ),
            A::map3_where(live_a, Lanes(p), Lanes(q), Lanes(r), f),
            "map3_where",
        );
        let b = [true, false, false, true];
        assert_eq!(D4Mask::from_bools(b).bits(), 0b1001);
    }
}
