//! Scalar-generic vectors and colours for the illumination model.
//!
//! The reference evaluates the model in `f64` and the rasterizer in `f32`; both call the same
//! code in [`crate::shading`], which is written once against [`Real`]. glam has separate
//! `Vec3`/`DVec3` types with no common trait, so the shading code uses the small [`V3`] and
//! [`Rgb`] types below and converts at the boundary.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

/// A floating-point scalar the illumination model can be evaluated in (`f32` or `f64`).
pub trait Real:
    Copy
    + Debug
    + PartialOrd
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
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// 2.
    const TWO: Self;
    /// 1/2.
    const HALF: Self;
    /// The most negative argument of `exp` whose result is still a normal number
    /// (ln of the smallest positive normal): below it `exp` returns a subnormal or 0, and
    /// the model returns 0 directly (subnormal arithmetic is slow and the limit is 0).
    const EXP_UNDERFLOW: Self;
    /// Converts from `f64` (rounding to nearest).
    fn from_f64(x: f64) -> Self;
    /// Converts to `f64` (exact).
    fn to_f64(self) -> f64;
    /// Square root.
    fn sqrt(self) -> Self;
    /// `self^e`.
    fn powf(self, e: Self) -> Self;
    /// `e^self`.
    fn exp(self) -> Self;
    /// `ln(1 + self)`, accurate for small `self`.
    fn ln_1p(self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// True unless NaN or ±∞.
    fn is_finite(self) -> bool;
    /// The larger of the two (IEEE maxNum: a NaN operand is ignored).
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        if self >= o || o.partial_cmp(&o).is_none() {
            self
        } else {
            o
        }
    }
    /// The smaller of the two (IEEE minNum: a NaN operand is ignored).
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        if self <= o || o.partial_cmp(&o).is_none() {
            self
        } else {
            o
        }
    }
    /// `self` clamped to `[lo, hi]`.
    #[inline(always)]
    fn clamp_to(self, lo: Self, hi: Self) -> Self {
        self.max(lo).min(hi)
    }
}

macro_rules! impl_real {
    ($t:ty, $underflow:expr) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const TWO: Self = 2.0;
            const HALF: Self = 0.5;
            const EXP_UNDERFLOW: Self = $underflow;
            #[inline(always)]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn powf(self, e: Self) -> Self {
                <$t>::powf(self, e)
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
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
        }
    };
}
// ln(f32::MIN_POSITIVE) = -87.336..., ln(f64::MIN_POSITIVE) = -708.396...
impl_real!(f32, -87.33);
impl_real!(f64, -708.39);

/// A 3-vector of a [`Real`] scalar: a point or direction in some named space.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct V3<T> {
    /// x component.
    pub x: T,
    /// y component.
    pub y: T,
    /// z component.
    pub z: T,
}

impl<T: Real> V3<T> {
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

impl<T: Real> Add for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl<T: Real> Sub for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl<T: Real> Mul<T> for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: T) -> Self {
        Self::new(self.x * s, self.y * s, self.z * s)
    }
}
impl<T: Real> Neg for V3<T> {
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

impl<T: Real> Rgb<T> {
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
    /// Channel-wise product (a coefficient times an intensity).
    #[inline(always)]
    pub fn hadamard(self, o: Self) -> Self {
        Self::new(self.r * o.r, self.g * o.g, self.b * o.b)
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

impl<T: Real> Add for Rgb<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self::new(self.r + o.r, self.g + o.g, self.b + o.b)
    }
}
impl<T: Real> AddAssign for Rgb<T> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<T: Real> Mul<T> for Rgb<T> {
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
