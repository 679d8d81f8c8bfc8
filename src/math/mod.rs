//! Scalar-generic vectors and colours for the illumination model.
//!
//! The reference evaluates the model in `f64` and the rasterizer in `f32`; both call the same
//! code in [`crate::shading`], which is written once against [`Lane`]: one [`Real`] value, or
//! [`Lanes`] of them side by side ([`lanes`]). glam has separate
//! `Vec3`/`DVec3` types with no common trait, so the shading code uses the small [`V3`] and
//! [`Rgb`] types below and converts at the boundary.

use std::ops::{Add, AddAssign, Mul, Neg, Sub};

#[cfg(target_arch = "x86_64")]
pub mod avx;
pub mod fastmath;
pub mod lanes;

pub use lanes::{Lane, LaneBits, LaneMask, Lanes, Mask};

/// A floating-point scalar the illumination model can be evaluated in (`f32` or `f64`):
/// the one-lane case of [`Lane`], with what only a scalar has (conversions and libm).
pub trait Real: Lane<Scalar = Self, Mask = bool> + PartialOrd {
    /// The unsigned integer of the same width, for [`Mask`]s and bitwise selection.
    type Bits: LaneBits;
    /// The most negative argument of `exp` whose result is still a normal number
    /// (ln of the smallest positive normal): below it `exp` returns a subnormal or 0, and
    /// the model returns 0 directly (subnormal arithmetic is slow and the limit is 0).
    const EXP_UNDERFLOW: Self;
    /// Converts from `f64` (rounding to nearest).
    fn from_f64(x: f64) -> Self;
    /// Converts to `f64` (exact).
    fn to_f64(self) -> f64;
    /// The IEEE 754 bits.
    fn to_bits(self) -> Self::Bits;
    /// The value of IEEE 754 bits.
    fn from_bits(b: Self::Bits) -> Self;
    /// `self^e`.
    fn powf(self, e: Self) -> Self;
    /// The specular power's logarithm, lane by lane: `ln(1 + a)` where `small`, `ln b`
    /// elsewhere, in the `live` lanes (0 in the others). `f64`: libm's `log1p`/`log`, called
    /// in the live lanes only; `f32`: [`fastmath`]'s vector forms (within 1 ulp).
    fn ln_1p_or_ln_lanes<const N: usize>(
        live: [Self::Bits; N],
        small: [Self::Bits; N],
        a: [Self; N],
        b: [Self; N],
    ) -> [Self; N];
    /// `eˣ` lane by lane for `x ∈ [EXP_UNDERFLOW, 0]`, in the `live` lanes (0 in the
    /// others): libm's `exp` for `f64`, [`fastmath::exp_f32`] for `f32`.
    fn exp_where_lanes<const N: usize>(live: [Self::Bits; N], x: [Self; N]) -> [Self; N];
    /// `e^self`.
    fn exp(self) -> Self;
    /// `ln(1 + self)`, accurate for small `self`.
    fn ln_1p(self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
}

/// `impl Lane` for a scalar: the one-lane case, its mask a `bool`.
macro_rules! impl_lane {
    ($t:ty) => {
        impl Lane for $t {
            type Scalar = $t;
            type Mask = bool;
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const TWO: Self = 2.0;
            const HALF: Self = 0.5;
            #[inline(always)]
            fn splat(x: Self) -> Self {
                x
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                if self >= o || o.partial_cmp(&o).is_none() {
                    self
                } else {
                    o
                }
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                if self <= o || o.partial_cmp(&o).is_none() {
                    self
                } else {
                    o
                }
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline(always)]
            fn abs_lanes(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn gt(self, o: Self) -> bool {
                self > o
            }
            #[inline(always)]
            fn ge(self, o: Self) -> bool {
                self >= o
            }
            #[inline(always)]
            fn le(self, o: Self) -> bool {
                self <= o
            }
            #[inline(always)]
            fn equals(self, o: Self) -> bool {
                self == o
            }
            #[inline(always)]
            fn select(m: bool, a: Self, b: Self) -> Self {
                if m { a } else { b }
            }
            #[inline(always)]
            fn ln_1p_or_ln(live: bool, small: bool, a: Self, b: Self) -> Self {
                let bit = |m: bool| if m { !0 } else { 0 };
                <$t as Real>::ln_1p_or_ln_lanes([bit(live)], [bit(small)], [a], [b])[0]
            }
            #[inline(always)]
            fn exp_where(live: bool, x: Self) -> Self {
                <$t as Real>::exp_where_lanes([if live { !0 } else { 0 }], [x])[0]
            }
            #[inline(always)]
            fn map3_where(
                m: bool,
                a: Self,
                b: Self,
                c: Self,
                f: impl Fn(Self, Self, Self) -> Self,
            ) -> Self {
                if m { f(a, b, c) } else { 0.0 }
            }
        }
    };
}

/// `impl Real`: conversions, bits, libm, and the specular power's logarithm and exponential
/// (`$ln`, `$exp`, from [`fastmath`]).
macro_rules! impl_real {
    ($t:ty, $bits:ty, $underflow:expr, $ln:path, $exp:path) => {
        impl_lane!($t);
        impl Real for $t {
            type Bits = $bits;
            const EXP_UNDERFLOW: Self = $underflow;
            #[inline(always)]
            fn to_bits(self) -> $bits {
                <$t>::to_bits(self)
            }
            #[inline(always)]
            fn from_bits(b: $bits) -> Self {
                <$t>::from_bits(b)
            }
            #[inline(always)]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn powf(self, e: Self) -> Self {
                <$t>::powf(self, e)
            }
            #[inline(always)]
            fn ln_1p_or_ln_lanes<const N: usize>(
                live: [$bits; N],
                small: [$bits; N],
                a: [Self; N],
                b: [Self; N],
            ) -> [Self; N] {
                $ln(live, small, a, b)
            }
            #[inline(always)]
            fn exp_where_lanes<const N: usize>(live: [$bits; N], x: [Self; N]) -> [Self; N] {
                $exp(live, x)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline(always)]
            fn ln_1p(self) -> Self {
                <$t>::ln_1p(self)
            }
            #[inline(always)]
            fn ln(self) -> Self {
                <$t>::ln(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
        }
    };
}
// ln(f32::MIN_POSITIVE) = -87.336..., ln(f64::MIN_POSITIVE) = -708.396...
impl_real!(
    f32,
    u32,
    -87.33,
    fastmath::ln_1p_or_ln_f32,
    fastmath::exp_where_f32
);
impl_real!(
    f64,
    u64,
    -708.39,
    fastmath::ln_1p_or_ln_f64,
    fastmath::exp_where_f64
);

/// A 3-vector of a [`Lane`] (one [`Real`] scalar or several side by side): a point or
/// direction in some named space.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct V3<T> {
    /// x component.
    pub x: T,
    /// y component.
    pub y: T,
    /// z component.
    pub z: T,
}

impl<T: Lane> V3<T> {
    /// A vector from its components.
    #[inline(always)]
    pub fn new(x: T, y: T, z: T) -> Self {
        Self { x, y, z }
    }
    /// The zero vector.
    #[inline(always)]
    pub fn zero() -> Self {
        Self::new(T::ZERO, T::ZERO, T::ZERO)
    }
    /// Dot product `a·b`.
    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Cross product `a×b` (right-handed).
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        Self::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }
    /// Squared length `|a|²`.
    #[inline(always)]
    pub fn length_squared(self) -> T {
        self.dot(self)
    }
    /// Length `|a|`.
    #[inline(always)]
    pub fn length(self) -> T {
        self.length_squared().sqrt()
    }
    /// Lane by lane: `a` where `m`, `b` elsewhere.
    #[inline(always)]
    pub fn select(m: T::Mask, a: Self, b: Self) -> Self {
        Self::new(
            T::select(m, a.x, b.x),
            T::select(m, a.y, b.y),
            T::select(m, a.z, b.z),
        )
    }
    /// Lane by lane: `a/|a|`, or `fallback` where `|a|` is 0 or not finite (the same
    /// operations as [`V3::try_normalize`]).
    #[inline(always)]
    pub fn normalize_or(self, fallback: Self) -> Self {
        let l = self.length();
        let ok = l.gt(T::ZERO) & l.is_finite();
        Self::select(ok, self * (T::ONE / l), fallback)
    }
}

impl<T: Real> V3<T> {
    /// `a/|a|`, or `None` when `|a|` is 0 or not finite.
    #[inline(always)]
    pub fn try_normalize(self) -> Option<Self> {
        let l = self.length();
        if l > T::ZERO && l.is_finite() {
            Some(self * (T::ONE / l))
        } else {
            None
        }
    }
    /// True when every component is finite.
    #[inline(always)]
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
    /// Converts each component from `f64`.
    #[inline(always)]
    pub fn from_f64(v: glam::DVec3) -> Self {
        Self::new(T::from_f64(v.x), T::from_f64(v.y), T::from_f64(v.z))
    }
    /// Converts each component to `f64`.
    #[inline(always)]
    pub fn to_dvec3(self) -> glam::DVec3 {
        glam::DVec3::new(self.x.to_f64(), self.y.to_f64(), self.z.to_f64())
    }
}

impl<T: Lane> Add for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl<T: Lane> Sub for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl<T: Lane> Mul<T> for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: T) -> Self {
        Self::new(self.x * s, self.y * s, self.z * s)
    }
}
impl<T: Lane> Neg for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y, -self.z)
    }
}

/// A linear RGB triple (an intensity or a reflection coefficient, one value per channel).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Rgb<T> {
    /// Red.
    pub r: T,
    /// Green.
    pub g: T,
    /// Blue.
    pub b: T,
}

impl<T: Lane> Rgb<T> {
    /// A colour from its channels.
    #[inline(always)]
    pub fn new(r: T, g: T, b: T) -> Self {
        Self { r, g, b }
    }
    /// Black.
    #[inline(always)]
    pub fn zero() -> Self {
        Self::new(T::ZERO, T::ZERO, T::ZERO)
    }
    /// The same value in all three channels.
    #[inline(always)]
    pub fn splat(v: T) -> Self {
        Self::new(v, v, v)
    }
    /// Channel-wise product (a coefficient times an intensity).
    #[inline(always)]
    pub fn hadamard(self, o: Self) -> Self {
        Self::new(self.r * o.r, self.g * o.g, self.b * o.b)
    }
    /// Lane by lane: some channel is not exactly 0 (the negation of [`Rgb::is_zero`]).
    #[inline(always)]
    pub fn nonzero(self) -> T::Mask {
        !(self.r.equals(T::ZERO) & self.g.equals(T::ZERO) & self.b.equals(T::ZERO))
    }
    /// Lane by lane: `a` where `m`, `b` elsewhere.
    #[inline(always)]
    pub fn select(m: T::Mask, a: Self, b: Self) -> Self {
        Self::new(
            T::select(m, a.r, b.r),
            T::select(m, a.g, b.g),
            T::select(m, a.b, b.b),
        )
    }
}

impl<T: Real> Rgb<T> {
    /// From an `f64` array (rounding to `T`).
    #[inline(always)]
    pub fn from_array(a: [f64; 3]) -> Self {
        Self::new(T::from_f64(a[0]), T::from_f64(a[1]), T::from_f64(a[2]))
    }
    /// To an `f64` array (exact).
    #[inline(always)]
    pub fn to_f64_array(self) -> [f64; 3] {
        [self.r.to_f64(), self.g.to_f64(), self.b.to_f64()]
    }
    /// True when all channels are exactly 0.
    #[inline(always)]
    pub fn is_zero(self) -> bool {
        self.r == T::ZERO && self.g == T::ZERO && self.b == T::ZERO
    }
    /// The largest channel.
    #[inline(always)]
    pub fn max_channel(self) -> T {
        self.r.max(self.g).max(self.b)
    }
    /// True when every channel is finite.
    #[inline(always)]
    pub fn is_finite(self) -> bool {
        self.r.is_finite() && self.g.is_finite() && self.b.is_finite()
    }
}

impl<T: Lane> Add for Rgb<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self::new(self.r + o.r, self.g + o.g, self.b + o.b)
    }
}
impl<T: Lane> AddAssign for Rgb<T> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<T: Lane> Mul<T> for Rgb<T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: T) -> Self {
        Self::new(self.r * s, self.g * s, self.b * s)
    }
}

/// `DVec3 → V3<f64>` at the glam boundary.
pub trait AsV3 {
    /// The same vector as a [`V3`].
    fn v3(self) -> V3<f64>;
}

impl AsV3 for glam::DVec3 {
    #[inline(always)]
    fn v3(self) -> V3<f64> {
        V3::new(self.x, self.y, self.z)
    }
}
