//! `ln`, `ln(1 + u)` and `eˣ` in `f32` for the specular power, written as straight-line
//! IEEE arithmetic on arrays of lanes, so that the compiler keeps them in vector registers
//! (libm's `logf`, `log1pf` and `expf` are one call per value, and were a quarter of the
//! rasterizer's Phong frame).
//!
//! The algorithms are the classic reductions: `ln x = k·ln 2 + ln m` with `m ∈ [√½, √2)` and
//! `ln m = 2 atanh(f/(2 + f))`, `f = m − 1`, by the minimax polynomial of fdlibm's `logf`;
//! `ln(1 + u) = ln w + (u − (w − 1))/w` with `w = 1 + u` rounded (the quotient restores what
//! the rounding of `w` lost); `eˣ = 2ⁿ·e^r`, `n = round(x/ln 2)`, `r = x − n·ln 2` in two
//! parts, by Cephes' `expf` polynomial. Each is within 1 ulp of the exact value over the
//! inputs the model gives them (unit tests against `f64` libm, every 97th `f32` of the
//! range), against libm's 0.5–1 ulp.
//!
//! No fused multiply-add is ever formed (Rust does not contract `a*b + c`), so the bits are
//! the same on every CPU and in both of `crate::simd`'s paths.

/// [`crate::math::Real::ln_1p_or_ln_lanes`] for `f32`: both sides computed in every lane, then
/// each lane's taken (`live` lanes; 0 elsewhere).
#[inline(always)]
pub fn ln_1p_or_ln_f32<const N: usize>(
    live: [u32; N],
    small: [u32; N],
    a: [f32; N],
    b: [f32; N],
) -> [f32; N] {
    let (l1p, l) = (ln_1p_f32(a), ln_f32(b));
    let mut r = [0.0f32; N];
    for j in 0..N {
        let v = (l1p[j].to_bits() & small[j]) | (l[j].to_bits() & !small[j]);
        r[j] = f32::from_bits(v & live[j]);
    }
    r
}

/// [`crate::math::Real::exp_where_lanes`] for `f32`: computed in every lane, kept in the `live`.
#[inline(always)]
pub fn exp_where_f32<const N: usize>(live: [u32; N], x: [f32; N]) -> [f32; N] {
    let e = exp_f32(x);
    let mut r = [0.0f32; N];
    for j in 0..N {
        r[j] = f32::from_bits(e[j].to_bits() & live[j]);
    }
    r
}

/// [`crate::math::Real::ln_1p_or_ln_lanes`] for `f64`: libm's `log1p` or `log`, called for the
/// `live` lanes only (the reference's bits are libm's).
#[inline(always)]
pub fn ln_1p_or_ln_f64<const N: usize>(
    live: [u64; N],
    small: [u64; N],
    a: [f64; N],
    b: [f64; N],
) -> [f64; N] {
    let mut r = [0.0f64; N];
    for j in 0..N {
        if live[j] != 0 {
            r[j] = if small[j] != 0 {
                a[j].ln_1p()
            } else {
                b[j].ln()
            };
        }
    }
    r
}

/// [`crate::math::Real::exp_where_lanes`] for `f64`: libm's `exp`, for the `live` lanes only.
#[inline(always)]
pub fn exp_where_f64<const N: usize>(live: [u64; N], x: [f64; N]) -> [f64; N] {
    let mut r = [0.0f64; N];
    for j in 0..N {
        if live[j] != 0 {
            r[j] = x[j].exp();
        }
    }
    r
}

/// `ln 2`, high part (its last 12 bits zero, so `k·LN2_HI` is exact for `|k| < 2¹²`).
const LN2_HI: f32 = f32::from_bits(0x3f31_7180);
/// `ln 2 − LN2_HI`.
const LN2_LO: f32 = f32::from_bits(0x3717_f7d1);
/// fdlibm `logf`'s coefficients of `R(z) ≈ 2 atanh(s)/s − 2 − … ` in `z = s²`.
const LG1: f32 = f32::from_bits(0x3f2a_aaaa);
const LG2: f32 = f32::from_bits(0x3ecc_ce13);
const LG3: f32 = f32::from_bits(0x3e91_e9ee);
const LG4: f32 = f32::from_bits(0x3e78_9e26);

/// `ln x` lane by lane, for finite `x > 0` (subnormals included). Lanes with `x ≤ 0`, NaN
/// or ∞ give an unspecified finite or NaN value: the caller masks them.
#[inline(always)]
pub fn ln_f32<const N: usize>(x: [f32; N]) -> [f32; N] {
    let mut r = [0.0f32; N];
    for j in 0..N {
        let (f, k) = reduce(x[j]);
        r[j] = ln_reduced(f, k as f32);
    }
    r
}

/// `ln(1 + u)` lane by lane, for `u ∈ (−1, ∞)` finite; accurate for small `u` (within
/// 1 ulp on `(−1, 0]`, where the model's `u = −δ` lies; 1.5 above 0).
#[inline(always)]
pub fn ln_1p_f32<const N: usize>(u: [f32; N]) -> [f32; N] {
    let mut r = [0.0f32; N];
    for j in 0..N {
        let w = 1.0 + u[j];
        let (f, k) = reduce(w);
        // 1 + u = w + c exactly, c the rounding error of w (exact: u and w − 1 are within a
        // factor 2 of each other where c ≠ 0, Sterbenz); so 1 + u = 2ᵏ(1 + f + c·2⁻ᵏ)
        let c = u[j] - (w - 1.0);
        let two_minus_k = f32::from_bits(((127 - k) as u32) << 23);
        r[j] = ln_reduced(f + c * two_minus_k, k as f32);
    }
    r
}

/// `x = 2ᵏ(1 + f)` with `1 + f ∈ [√½, √2)` (`f` exact), for finite `x > 0`.
#[inline(always)]
fn reduce(x: f32) -> (f32, i32) {
    // a subnormal is scaled into the normal range first (2²⁵, exact)
    let sub = x < f32::MIN_POSITIVE;
    let xs = if sub { x * 33_554_432.0 } else { x };
    let bits = xs.to_bits();
    // the mantissa's bits with the exponent of 1, or of ½ above √2
    let above = (bits & 0x007f_ffff) > 0x0035_04f3;
    let k = ((bits >> 23) as i32 - 127) + i32::from(above) - if sub { 25 } else { 0 };
    let m_bits = (bits & 0x007f_ffff) | if above { 0x3f00_0000 } else { 0x3f80_0000 };
    (f32::from_bits(m_bits) - 1.0, k)
}

/// `ln(1 + f) + k·ln 2` for `1 + f ∈ [√½, √2)` (fdlibm's `logf` after its reduction).
#[inline(always)]
fn ln_reduced(f: f32, k: f32) -> f32 {
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * LG4);
    let t2 = z * (LG1 + w * LG3);
    let big_r = t2 + t1;
    let hfsq = 0.5 * f * f;
    s * (hfsq + big_r) + k * LN2_LO - hfsq + f + k * LN2_HI
}

/// Cephes `expf`: `ln 2` split for the reduction, and the polynomial of `e^r` on
/// `|r| ≤ ln 2/2`.
const C1: f32 = 0.693_359_4;
const C2: f32 = -2.121_944_4e-4;
const P: [f32; 6] = [
    1.987_569_1e-4,
    1.398_199_9e-3,
    8.333_452e-3,
    4.166_579_6e-2,
    1.666_666_5e-1,
    5.000_000_1e-1,
];

/// `eˣ` lane by lane, for `x ∈ [−87.33, 0]` (the specular power's range: `n·ln cos`,
/// above `f32`'s underflow bound); lanes outside it give an unspecified value.
#[inline(always)]
pub fn exp_f32<const N: usize>(x: [f32; N]) -> [f32; N] {
    // round to nearest by adding and subtracting 1.5·2²³ (exact for |t| < 2²²)
    const SHIFT: f32 = 12_582_912.0;
    let mut r = [0.0f32; N];
    for j in 0..N {
        let x = x[j].clamp(-87.33, 0.0);
        let t = x * std::f32::consts::LOG2_E + SHIFT;
        let n = t - SHIFT;
        // n as an integer from t's bits (t = 1.5·2²³ + n exactly: its ulp is 1), not by a
        // float-to-int cast, which Rust saturates lane by lane
        let ni = t.to_bits().wrapping_sub(SHIFT.to_bits()) as i32;
        let g = x - n * C1 - n * C2;
        let z = g * g;
        let mut p = P[0];
        for c in &P[1..] {
            p = p * g + *c;
        }
        let e = p * z + g + 1.0;
        // 2ⁿ for n ∈ [−126, 0]: a normal number's bits
        let scale = f32::from_bits(((ni + 127) as u32) << 23);
        r[j] = e * scale;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The distance in ulps (of the exact value, in f32) between `got` and `want`.
    fn ulps(got: f32, want: f64) -> f64 {
        let w = want as f32;
        let ulp = (f32::from_bits(w.abs().to_bits() + 1) - w.abs()) as f64;
        (got as f64 - want).abs() / ulp
    }

    /// Sample points: every 97th f32 in the range (so each binade is sampled densely).
    fn samples(lo: f32, hi: f32) -> impl Iterator<Item = f32> {
        let (a, b) = (
            lo.to_bits().min(hi.to_bits()),
            lo.to_bits().max(hi.to_bits()),
        );
        let sign = if lo < 0.0 || hi < 0.0 { 0x8000_0000 } else { 0 };
        (a..=b).step_by(97).map(move |i| f32::from_bits(i | sign))
    }

    #[test]
    fn ln_is_within_one_ulp_of_the_exact_value() {
        let mut worst = 0.0f64;
        // the specular power asks for ln(cos), cos in (0, 1]; the whole positive range too
        for x in samples(f32::from_bits(1), f32::MAX) {
            let e = ulps(ln_f32([x])[0], (x as f64).ln());
            assert!(
                e <= 1.0,
                "ln({x:e}) = {} is {e} ulp from {}",
                ln_f32([x])[0],
                (x as f64).ln()
            );
            worst = worst.max(e);
        }
        assert_eq!(ln_f32([1.0])[0], 0.0);
        eprintln!("ln: worst {worst:.3} ulp");
    }

    #[test]
    fn ln_1p_is_within_one_ulp_of_the_exact_value_where_the_model_asks() {
        // −δ with δ ∈ [0, ½) (the specular power's branch), and the rest of (−1, 0)
        let mut worst = 0.0f64;
        for u in samples(-0.5, -f32::from_bits(1)).chain(samples(-0.999_999_9, -0.5)) {
            let want = (u as f64).ln_1p();
            let e = ulps(ln_1p_f32([u])[0], want);
            assert!(
                e <= 1.0,
                "ln_1p({u:e}) = {} is {e} ulp from {want}",
                ln_1p_f32([u])[0]
            );
            worst = worst.max(e);
        }
        // positive u, which the model never gives: the rounding of f + c·2⁻ᵏ (≤ ½ ulp of
        // the result, as ln(1 + f) ≈ f there) adds to ln_reduced's 1 ulp
        for u in samples(f32::from_bits(1), 1e6) {
            let want = (u as f64).ln_1p();
            let e = ulps(ln_1p_f32([u])[0], want);
            assert!(
                e <= 1.5,
                "ln_1p({u:e}) = {} is {e} ulp from {want}",
                ln_1p_f32([u])[0]
            );
        }
        assert_eq!(ln_1p_f32([0.0])[0], 0.0);
        assert_eq!(ln_1p_f32([-1e-30])[0], -1e-30);
        eprintln!("ln_1p on (-1, 0): worst {worst:.3} ulp");
    }

    #[test]
    fn exp_is_within_one_ulp_of_the_exact_value() {
        let mut worst = 0.0f64;
        for x in samples(-87.33, -f32::from_bits(1)) {
            let want = (x as f64).exp();
            let e = ulps(exp_f32([x])[0], want);
            assert!(
                e <= 1.0,
                "exp({x:e}) = {} is {e} ulp from {want}",
                exp_f32([x])[0]
            );
            worst = worst.max(e);
        }
        assert_eq!(exp_f32([0.0])[0], 1.0);
        eprintln!("exp: worst {worst:.3} ulp");
    }

    #[test]
    fn lanes_give_the_bits_of_one_value_at_a_time() {
        let x: [f32; 8] = [1e-40, 0.3, 0.5, 0.70710677, 0.9999, 1.0, 3.0, 1e30];
        let u = x.map(|v| -v.min(0.999) * 0.5);
        let e = x.map(|v| -v.min(80.0));
        for j in 0..8 {
            assert_eq!(ln_f32(x)[j].to_bits(), ln_f32([x[j]])[0].to_bits());
            assert_eq!(ln_1p_f32(u)[j].to_bits(), ln_1p_f32([u[j]])[0].to_bits());
            assert_eq!(exp_f32(e)[j].to_bits(), exp_f32([e[j]])[0].to_bits());
        }
    }
}
