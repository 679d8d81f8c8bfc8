//! Several values of one [`Real`] side by side, for the illumination model.
//!
//! [`crate::shading`] is written once against [`Lane`]: a scalar `f32` or `f64` is the
//! one-lane case (its mask a `bool`), and [`Lanes`] carries `N` of them, so that a renderer
//! can evaluate the model at `N` surface points in one call. Every operation of [`Lanes`] is
//! the scalar operation applied to each lane in turn — the same IEEE operations in the same
//! order, so lane `j` of a result has the bits the scalar model gives at point `j` — written
//! as plain loops over fixed-size arrays, which the compiler turns into vector instructions
//! (SSE in the baseline build, AVX in the copies of `crate::simd::fast_path`).
//!
//! Where the scalar model branches, the lane form computes both sides and keeps each lane's
//! own with [`Lane::select`] under a [`Lane::Mask`]; what a lane must not compute at all
//! (libm's `exp` and `ln`, a shadow ray) is asked lane by lane under the mask
//! ([`Lane::map3_where`]).

use std::fmt::Debug;
use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use super::{Real, Rgb, V3};

/// Which lanes a step applies to (`bool` for a scalar).
pub trait LaneMask:
    Copy + Debug + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self>
{
    /// No lane set.
    const NONE: Self;
    /// True when some lane is set.
    fn any(self) -> bool;
}

impl LaneMask for bool {
    const NONE: Self = false;
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
}

/// A value of the illumination model: one [`Real`] or [`Lanes`] of them.
pub trait Lane:
    Copy
    + Debug
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
{
    /// The scalar in each lane.
    type Scalar: Real;
    /// One flag per lane.
    type Mask: LaneMask;
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// 2.
    const TWO: Self;
    /// 1/2.
    const HALF: Self;
    /// `x` in every lane.
    fn splat(x: Self::Scalar) -> Self;
    /// Square root (correctly rounded, as IEEE 754 requires).
    fn sqrt(self) -> Self;
    /// The larger of the two (IEEE maxNum: a NaN operand is ignored).
    fn max(self, o: Self) -> Self;
    /// The smaller of the two (IEEE minNum: a NaN operand is ignored).
    fn min(self, o: Self) -> Self;
    /// `self` clamped to `[lo, hi]`.
    #[inline(always)]
    fn clamp_to(self, lo: Self, hi: Self) -> Self {
        self.max(lo).min(hi)
    }
    /// Lanes that are neither NaN nor ±∞.
    fn is_finite(self) -> Self::Mask;
    /// |self| (the sign bit cleared).
    fn abs_lanes(self) -> Self;
    /// Lanes with `self > o`.
    fn gt(self, o: Self) -> Self::Mask;
    /// Lanes with `self ≥ o`.
    fn ge(self, o: Self) -> Self::Mask;
    /// Lanes with `self ≤ o`.
    fn le(self, o: Self) -> Self::Mask;
    /// Lanes with `self = o`.
    fn equals(self, o: Self) -> Self::Mask;
    /// `a` where `m`, `b` elsewhere.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// The specular power's logarithm: [`Real::ln_1p_or_ln_lanes`] (`ln(1 + a)` where `small`,
    /// `ln b` elsewhere; 0 outside `live`).
    fn ln_1p_or_ln(live: Self::Mask, small: Self::Mask, a: Self, b: Self) -> Self;
    /// [`Real::exp_where_lanes`]: `eˣ` for `x ∈ [EXP_UNDERFLOW, 0]` in the `live` lanes, 0 elsewhere.
    fn exp_where(live: Self::Mask, x: Self) -> Self;
    /// `f(a, b, c)` lane by lane where `m`, 0 elsewhere (`f` is not called there): the
    /// model's scalar-only steps (libm's `exp`, `ln`, `powf`).
    fn map3_where(
        m: Self::Mask,
        a: Self,
        b: Self,
        c: Self,
        f: impl Fn(Self::Scalar, Self::Scalar, Self::Scalar) -> Self::Scalar,
    ) -> Self;
}

/// `N` values of `T`, operated on lane by lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lanes<T, const N: usize>(pub [T; N]);

/// `N` flags, one per lane of [`Lanes`], each all ones (set) or all zeros (clear) in an
/// integer of its lane's width (`B`: `u32` for `f32`, `u64` for `f64`), as vector compares
/// produce them: [`Lane::select`] is then a bitwise blend.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mask<B, const N: usize>(pub [B; N]);

/// The integer of a lane's width, for [`Mask`].
pub trait LaneBits:
    Copy
    + Debug
    + Eq
    + Send
    + Sync
    + 'static
    + BitAnd<Output = Self>
    + BitOr<Output = Self>
    + Not<Output = Self>
{
    /// All bits clear.
    const CLEAR: Self;
}
impl LaneBits for u32 {
    const CLEAR: Self = 0;
}
impl LaneBits for u64 {
    const CLEAR: Self = 0;
}

impl<B: LaneBits, const N: usize> Mask<B, N> {
    /// Lane `j` is set.
    #[inline(always)]
    pub fn get(self, j: usize) -> bool {
        self.0[j] != B::CLEAR
    }
}

impl<B: LaneBits, const N: usize> LaneMask for Mask<B, N> {
    const NONE: Self = Mask([B::CLEAR; N]);
    #[inline(always)]
    fn any(self) -> bool {
        let mut a = B::CLEAR;
        for j in 0..N {
            a = a | self.0[j];
        }
        a != B::CLEAR
    }
}

impl<B: LaneBits, const N: usize> BitAnd for Mask<B, N> {
    type Output = Self;
    #[inline(always)]
    fn bitand(mut self, o: Self) -> Self {
        for j in 0..N {
            self.0[j] = self.0[j] & o.0[j];
        }
        self
    }
}
impl<B: LaneBits, const N: usize> BitOr for Mask<B, N> {
    type Output = Self;
    #[inline(always)]
    fn bitor(mut self, o: Self) -> Self {
        for j in 0..N {
            self.0[j] = self.0[j] | o.0[j];
        }
        self
    }
}
impl<B: LaneBits, const N: usize> Not for Mask<B, N> {
    type Output = Self;
    #[inline(always)]
    fn not(mut self) -> Self {
        for j in 0..N {
            self.0[j] = !self.0[j];
        }
        self
    }
}

/// `impl $op for Lanes`: the scalar operator lane by lane (a loop, not a closure, so that
/// it is compiled inside the caller's vector copy).
macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<T: Real, const N: usize> $tr for Lanes<T, N> {
            type Output = Self;
            #[inline(always)]
            fn $f(mut self, o: Self) -> Self {
                for j in 0..N {
                    self.0[j] = self.0[j] $op o.0[j];
                }
                self
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl<T: Real, const N: usize> Neg for Lanes<T, N> {
    type Output = Self;
    #[inline(always)]
    fn neg(mut self) -> Self {
        for j in 0..N {
            self.0[j] = -self.0[j];
        }
        self
    }
}
impl<T: Real, const N: usize> AddAssign for Lanes<T, N> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

/// A lane-by-lane comparison.
macro_rules! lane_cmp {
    ($f:ident, $op:tt) => {
        #[inline(always)]
        fn $f(self, o: Self) -> Self::Mask {
            let mut m = [T::Bits::CLEAR; N];
            for j in 0..N {
                m[j] = if self.0[j] $op o.0[j] { !T::Bits::CLEAR } else { T::Bits::CLEAR };
            }
            Mask(m)
        }
    };
}

impl<T: Real, const N: usize> Lane for Lanes<T, N> {
    type Scalar = T;
    type Mask = Mask<T::Bits, N>;
    const ZERO: Self = Lanes([T::ZERO; N]);
    const ONE: Self = Lanes([T::ONE; N]);
    const TWO: Self = Lanes([T::TWO; N]);
    const HALF: Self = Lanes([T::HALF; N]);
    #[inline(always)]
    fn splat(x: T) -> Self {
        Lanes([x; N])
    }
    #[inline(always)]
    fn sqrt(mut self) -> Self {
        for j in 0..N {
            self.0[j] = self.0[j].sqrt();
        }
        self
    }
    #[inline(always)]
    fn max(mut self, o: Self) -> Self {
        for j in 0..N {
            self.0[j] = self.0[j].max(o.0[j]);
        }
        self
    }
    #[inline(always)]
    fn min(mut self, o: Self) -> Self {
        for j in 0..N {
            self.0[j] = self.0[j].min(o.0[j]);
        }
        self
    }
    #[inline(always)]
    fn abs_lanes(self) -> Self {
        Lanes(self.0.map(|x| Real::abs(x)))
    }
    #[inline(always)]
    fn is_finite(self) -> Self::Mask {
        let mut m = [T::Bits::CLEAR; N];
        for j in 0..N {
            m[j] = if self.0[j].is_finite() {
                !T::Bits::CLEAR
            } else {
                T::Bits::CLEAR
            };
        }
        Mask(m)
    }
    lane_cmp!(gt, >);
    lane_cmp!(ge, >=);
    lane_cmp!(le, <=);
    lane_cmp!(equals, ==);
    #[inline(always)]
    fn select(m: Self::Mask, a: Self, mut b: Self) -> Self {
        for j in 0..N {
            let (x, y) = (a.0[j].to_bits(), b.0[j].to_bits());
            b.0[j] = T::from_bits((x & m.0[j]) | (y & !m.0[j]));
        }
        b
    }
    #[inline(always)]
    fn ln_1p_or_ln(live: Self::Mask, small: Self::Mask, a: Self, b: Self) -> Self {
        Lanes(T::ln_1p_or_ln_lanes(live.0, small.0, a.0, b.0))
    }
    #[inline(always)]
    fn exp_where(live: Self::Mask, x: Self) -> Self {
        Lanes(T::exp_where_lanes(live.0, x.0))
    }
    #[inline(always)]
    fn map3_where(m: Self::Mask, a: Self, b: Self, c: Self, f: impl Fn(T, T, T) -> T) -> Self {
        let mut r = [T::ZERO; N];
        for j in 0..N {
            if m.get(j) {
                r[j] = f(a.0[j], b.0[j], c.0[j]);
            }
        }
        Lanes(r)
    }
}

impl<T: Real, const N: usize> Lanes<T, N> {
    /// Lane `j`.
    #[inline(always)]
    pub fn lane(self, j: usize) -> T {
        self.0[j]
    }
}

impl<T: Real, const N: usize> V3<Lanes<T, N>> {
    /// `v` in every lane.
    #[inline(always)]
    pub fn splat_lanes(v: V3<T>) -> Self {
        V3::new(Lanes::splat(v.x), Lanes::splat(v.y), Lanes::splat(v.z))
    }
    /// The `N` vectors `v[j]` as one vector of lanes.
    #[inline(always)]
    pub fn from_lanes(v: &[V3<T>; N]) -> Self {
        let mut r = Self::zero();
        for j in 0..N {
            r.x.0[j] = v[j].x;
            r.y.0[j] = v[j].y;
            r.z.0[j] = v[j].z;
        }
        r
    }
    /// Lane `j`.
    #[inline(always)]
    pub fn lane(self, j: usize) -> V3<T> {
        V3::new(self.x.0[j], self.y.0[j], self.z.0[j])
    }
}

impl<T: Real, const N: usize> Rgb<Lanes<T, N>> {
    /// `c` in every lane.
    #[inline(always)]
    pub fn splat_lanes(c: Rgb<T>) -> Self {
        Rgb::new(Lanes::splat(c.r), Lanes::splat(c.g), Lanes::splat(c.b))
    }
    /// The `N` colours `c[j]` as one colour of lanes.
    #[inline(always)]
    pub fn from_lanes(c: &[Rgb<T>; N]) -> Self {
        let mut r = Self::zero();
        for j in 0..N {
            r.r.0[j] = c[j].r;
            r.g.0[j] = c[j].g;
            r.b.0[j] = c[j].b;
        }
        r
    }
    /// Lane `j`.
    #[inline(always)]
    pub fn lane(self, j: usize) -> Rgb<T> {
        Rgb::new(self.r.0[j], self.g.0[j], self.b.0[j])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values where the scalar operations are delicate: signed zeros, NaN, infinities,
    /// subnormals, and ordinary numbers.
    const ODD: [f32; 8] = [0.0, -0.0, f32::NAN, f32::INFINITY, -1.5, 1e-40, 3.25, -7.0];

    #[test]
    fn every_lane_operation_has_the_bits_of_the_scalar_one() {
        let a = Lanes(ODD);
        let mut rot = ODD;
        rot.rotate_left(3);
        let b = Lanes(rot);
        let bits = |x: f32| x.to_bits();
        for j in 0..8 {
            let (x, y) = (ODD[j], rot[j]);
            assert_eq!(bits((a + b).lane(j)), bits(x + y));
            assert_eq!(bits((a - b).lane(j)), bits(x - y));
            assert_eq!(bits((a * b).lane(j)), bits(x * y));
            assert_eq!(bits((a / b).lane(j)), bits(x / y));
            assert_eq!(bits((-a).lane(j)), bits(-x));
            assert_eq!(bits(a.sqrt().lane(j)), bits(x.sqrt()));
            assert_eq!(bits(Lane::max(a, b).lane(j)), bits(Lane::max(x, y)));
            assert_eq!(bits(Lane::min(a, b).lane(j)), bits(Lane::min(x, y)));
            assert_eq!(a.gt(b).get(j), x > y);
            assert_eq!(a.ge(b).get(j), x >= y);
            assert_eq!(a.le(b).get(j), x <= y);
            assert_eq!(a.equals(b).get(j), x == y);
            assert_eq!(a.is_finite().get(j), x.is_finite());
            let m = a.gt(b);
            assert_eq!(
                bits(Lanes::select(m, a, b).lane(j)),
                bits(if x > y { x } else { y })
            );
            let f = |p: f32, q: f32, r: f32| p * q + r;
            let want = if x > y { f(x, y, 1.0) } else { 0.0 };
            let got = Lanes::map3_where(m, a, b, Lanes::ONE, f).lane(j);
            assert_eq!(bits(got), bits(want));
        }
        assert!(a.gt(b).any() && !Mask::<u32, 8>::NONE.any());
    }
}
