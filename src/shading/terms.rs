//! The individual factors of the illumination equation, one pure function each.
//!
//! All vectors are unit vectors in one common space (view space in the renderers) and point
//! *away* from the surface: `n` the normal, `l` towards the light, `v` towards the eye.

use crate::math::{Lane, Real, V3};

/// The Lambert factor `max(0, N·L)`, clamped to 1 (rounding can give `1 + ulp`).
#[inline(always)]
pub fn lambert<T: Lane>(n_dot_l: T) -> T {
    n_dot_l.clamp_to(T::ZERO, T::ONE)
}

/// The mirror direction `R = 2(L·N)N − L` (the seed's formula; note that glam's `reflect`
/// takes the *incident* vector and would give `−R`).
#[inline(always)]
pub fn mirror<T: Lane>(n: V3<T>, l: V3<T>, n_dot_l: T) -> V3<T> {
    n * (T::TWO * n_dot_l) - l
}

/// Phong's specular cosine, returned as `(cos α, δ)` with `cos α = R·V` and
/// `δ = 1 − cos α = |R − V|²/2`.
///
/// For unit `R` and `V` the two forms are equal, but `δ` computed from the difference is
/// well conditioned where `cos α ≈ 1`, which is exactly where a large exponent needs it
/// (`research/metrics-numerics.md` §4.4).
#[inline(always)]
pub fn phong_cos<T: Lane>(n: V3<T>, l: V3<T>, v: V3<T>, n_dot_l: T) -> (T, T) {
    let r = mirror(n, l, n_dot_l);
    (r.dot(v), (r - v).length_squared() * T::HALF)
}

/// Blinn's specular cosine `N·H` with `H = (L + V)/|L + V|`, returned as `(cos, δ)` like
/// [`phong_cos`], `δ = |N − H|²/2`.
///
/// When `|L + V|² < 10⁻¹²` (light exactly behind the viewer's direction, `L = −V`) the
/// halfway vector is undefined: the function returns `(0, 1)`, i.e. no highlight.
#[inline(always)]
pub fn blinn_cos<T: Lane>(n: V3<T>, l: V3<T>, v: V3<T>) -> (T, T) {
    let h = l + v;
    let h2 = h.length_squared();
    let defined = h2.ge(T::splat(T::Scalar::from_f64(1e-12)));
    let h = h * (T::ONE / h2.sqrt());
    let (cos, delta) = (n.dot(h), (n - h).length_squared() * T::HALF);
    (
        T::select(defined, cos, T::ZERO),
        T::select(defined, delta, T::ONE),
    )
}

/// The specular power `max(0, cos)^n`, evaluated as `exp(n · ln(1 − δ))`.
///
/// - `n = 0` gives 1 everywhere (the format's `0⁰ = 1`; the caller has already excluded
///   `N·L ≤ 0`);
/// - `cos ≤ 0` gives 0;
/// - `δ = 0` gives exactly 1 for every finite `n` (a perfect mirror direction);
/// - the result is in `[0, 1]` and never increases with `n`; it is 0 once it would
///   underflow below the smallest normal number.
///
/// The logarithm and the exponential are [`Lane::ln_1p_or_ln`] and [`Lane::exp_where`]:
/// libm's in `f64`, the vector forms of [`crate::math::fastmath`] in `f32`.
#[inline(always)]
pub fn specular_power<T: Lane>(cos: T, delta: T, n: T) -> T {
    let n_zero = n.equals(T::ZERO);
    let live = !n_zero & cos.gt(T::ZERO);
    // ln(1 − δ) via ln_1p where δ is small (the precise branch); plain ln(cos) elsewhere,
    // where cos is itself well conditioned
    let small = T::HALF.gt(delta);
    let ln_c = T::ln_1p_or_ln(live, small, -delta, cos.min(T::ONE));
    let e = n * ln_c;
    let underflow = T::splat(T::Scalar::EXP_UNDERFLOW).gt(e);
    let p = T::exp_where(live & !underflow, e).min(T::ONE);
    T::select(n_zero, T::ONE, p)
}

/// The empirical attenuation `f_att = min(1, 1/(c1 + c2·d + c3·d²))`.
///
/// Written without a division by a possibly zero denominator: where
/// `c1 + c2·d + c3·d² ≤ 1` the result is 1.
#[inline(always)]
pub fn attenuation<T: Lane>(c: [T; 3], d: T) -> T {
    let den = c[0] + c[1] * d + c[2] * d * d;
    T::select(den.le(T::ONE), T::ONE, T::ONE / den)
}

/// The spot factor: 0 outside the cone (`cos angle to axis < cos cutoff`), otherwise
/// `(cos angle to axis)^exponent` (`exponent = 0`: a hard-edged cone, factor 1).
///
/// `cos_to_axis = axis · (−L)`, with `axis` the way the light travels.
#[inline(always)]
pub fn spot_factor<T: Real>(cos_to_axis: T, cos_cutoff: T, exponent: T) -> T {
    if cos_to_axis < cos_cutoff {
        T::ZERO
    } else if exponent == T::ZERO {
        T::ONE
    } else {
        cos_to_axis.min(T::ONE).max(T::ZERO).powf(exponent)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirror_matches_the_reflection_law() {
        // L at 45° in the xz plane, N = +z: R must be L mirrored about N.
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let n = V3::new(0.0, 0.0, 1.0);
        let l = V3::new(s, 0.0, s);
        let r = mirror(n, l, n.dot(l));
        assert!((r.x + s).abs() < 1e-15 && r.y.abs() < 1e-15 && (r.z - s).abs() < 1e-15);
    }

    #[test]
    fn specular_power_agrees_with_powf_away_from_the_extremes() {
        for &c in &[0.1f64, 0.3, 0.5, 0.7, 0.9, 0.99, 0.999_9] {
            for &n in &[1.0f64, 2.0, 10.0, 32.0, 100.0, 500.0] {
                let want = c.powf(n);
                let got = specular_power(c, 1.0 - c, n);
                // relative 1e-12: ln_1p(−δ) with δ = 1 − c carries the rounding of 1 − c
                // (≤ 1 ulp of 1, i.e. 1.1e-16 absolute, relative ≤ 1.1e-16/δ), times n.
                let tol = 1e-12_f64.max(n * 1.2e-16 / (1.0 - c)) * want + 1e-300;
                assert!((got - want).abs() <= tol, "c={c} n={n}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn specular_power_edge_cases() {
        assert_eq!(specular_power(1.0f64, 0.0, 1e30), 1.0);
        assert_eq!(specular_power(-0.5f64, 1.5, 0.0), 1.0);
        assert_eq!(specular_power(-0.5f64, 1.5, 3.0), 0.0);
        assert_eq!(specular_power(0.5f32, 0.5, 1e9), 0.0);
    }

    #[test]
    fn attenuation_closed_form() {
        assert_eq!(attenuation([1.0, 0.0, 0.05], 2.0), 1.0 / 1.2);
        assert_eq!(attenuation([0.0, 0.0, 1.0], 0.0), 1.0);
        assert_eq!(attenuation([0.0, 0.0, 1.0], 0.5), 1.0);
    }
}
