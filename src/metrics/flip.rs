//! NVIDIA's FLIP (Andersson et al. 2020, LDR-FLIP) through the `nv-flip` crate.
//!
//! FLIP takes 8-bit sRGB images. Both linear images go through the same display transform:
//! multiply by the display `scale`, clamp to [0, 1], encode with the sRGB OETF
//! (`12.92 v` below 0.0031308, `1.055 v^(1/2.4) − 0.055` above) and round to 8 bits. The
//! rounding sets a floor: one 8-bit step of difference scores about 0.01 at 67 ppd.

use super::Pooled;
use super::filter::{convolve_column_span, convolve_row_span, span_hull};
use crate::image::Image;

/// FLIP's default viewing condition: a 0.7 m wide 4K monitor seen from 0.7 m
/// (`ppd = 0.7 · 3840/0.7 · π/180 = 67.02`, rounded to 67 by nv-flip).
pub const DEFAULT_PPD: f64 = 67.0;

/// The FLIP error of a test image against a reference.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Flip {
    /// Pixels per degree of the viewing condition.
    pub ppd: f64,
    /// Pooled per-pixel FLIP values in [0, 1]: mean (FLIP's single number), median, p95,
    /// p99, max.
    pub pooled: Pooled,
    /// The per-pixel map (row-major), for heatmaps.
    #[serde(skip)]
    pub map: Vec<f32>,
}

/// The sRGB transfer function (OETF) of a value in [0, 1].
pub fn srgb_encode(v: f32) -> f32 {
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// The 8-bit sRGB image FLIP reads: `round(255 · OETF(clamp(scale · I, 0, 1)))`, RGB packed.
///
/// The byte of a value is found among 255 thresholds (the smallest f32 at which the formula
/// gives the next byte, found once by bisection of the formula itself), so every byte is the
/// formula's own, without a power per channel (a test sweeps the f32 values).
pub fn to_srgb8(im: &Image, scale: f32) -> Vec<u8> {
    use rayon::prelude::*;
    let mut out = vec![0u8; im.pixels.len() * 3];
    out.par_chunks_mut(3 * 4096)
        .zip(im.pixels.par_chunks(4096))
        .for_each(|(o, px)| {
            for (o, p) in o.chunks_mut(3).zip(px) {
                for k in 0..3 {
                    o[k] = srgb8(p[k] * scale);
                }
            }
        });
    out
}

/// [`to_srgb8`] of `pixels`, appended to `out` (one band of a PNG being written).
pub fn srgb8_into(pixels: &[[f32; 3]], scale: f32, out: &mut Vec<u8>) {
    out.extend(pixels.iter().flatten().map(|&v| srgb8(v * scale)));
}

/// `round(255 · OETF(clamp(v, 0, 1)))`, by the thresholds.
#[inline]
fn srgb8(v: f32) -> u8 {
    // a coarse table gives the byte at the start of each 1/4096 of [0, 1]; the few
    // thresholds inside a bucket (at most 2: the curve's steepest step is 3e-4 wide) are
    // stepped over
    const BUCKETS: usize = 4096;
    static START: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    let t = thresholds();
    let start = START.get_or_init(|| {
        (0..=BUCKETS)
            .map(|j| t.partition_point(|&x| x <= j as f32 / BUCKETS as f32) as u8)
            .collect()
    });
    let c = if v > 0.0 { v.min(1.0) } else { 0.0 };
    let mut b = start[(c * BUCKETS as f32) as usize] as usize;
    while b < 255 && t[b] <= c {
        b += 1;
    }
    b as u8
}

/// `round(255 · OETF(c))` for `c ∈ [0, 1]`, directly.
fn encode_byte(c: f32) -> u8 {
    (srgb_encode(c) * 255.0).round() as u8
}

/// `thresholds()[k]`: the smallest f32 `c` in [0, 1] with `encode_byte(c) > k`.
fn thresholds() -> &'static [f32; 255] {
    static T: std::sync::OnceLock<[f32; 255]> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let mut t = [0.0f32; 255];
        for (k, slot) in t.iter_mut().enumerate() {
            // bisection over the bit patterns of non-negative floats (ordered like the values)
            let (mut lo, mut hi) = (0u32, 1.0f32.to_bits());
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if encode_byte(f32::from_bits(mid)) as usize > k {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            *slot = f32::from_bits(lo);
        }
        t
    })
}

/// LDR-FLIP of `test` against `reference` (same size) after the display transform, at
/// `ppd` pixels per degree: refshade's implementation ([`ldr_flip`]), equal to NVIDIA's
/// through `nv-flip` ([`flip_nvidia`]) to within 1e-6 per pixel (a test; 3e-8 measured),
/// and faster (benches/metrics.rs runs both).
pub fn flip(test: &Image, reference: &Image, scale: f32, ppd: f64) -> Flip {
    let (w, h) = (reference.width as usize, reference.height as usize);
    let map = ldr_flip(
        &to_srgb8(test, scale),
        &to_srgb8(reference, scale),
        w,
        h,
        ppd as f32,
    );
    pooled(map, ppd)
}

/// [`flip`] through NVIDIA's C++ (the `nv-flip` crate), for checking [`ldr_flip`] and for the
/// side-by-side benchmark. nv-flip runs on one thread, so the image is cut into horizontal
/// strips (one per worker, overlapping by [`reach`]) run in parallel; FLIP has no global
/// step, so the values are those of one whole-image run, bit for bit (a test checks it).
pub fn flip_nvidia(test: &Image, reference: &Image, scale: f32, ppd: f64) -> Flip {
    let (w, h) = (reference.width as usize, reference.height as usize);
    let (r8, t8) = (to_srgb8(reference, scale), to_srgb8(test, scale));
    let strips = rayon::current_num_threads().clamp(1, (h / 64).max(1));
    pooled(flip_strips(&t8, &r8, w, h, ppd, strips), ppd)
}

fn pooled(map: Vec<f32>, ppd: f64) -> Flip {
    Flip {
        ppd,
        pooled: Pooled::from_fn(map.len(), |i| map[i] as f64),
        map,
    }
}

/// How far (pixels) one FLIP output pixel reaches into its inputs at `ppd`: the larger of
/// the colour pipeline's CSF radius `ceil(3·√(0.04/(2π²))·ppd)` and the feature filters'
/// `ceil(3·0.5·0.082·ppd)`, plus a safety pixel.
pub fn reach(ppd: f64) -> usize {
    let csf = (3.0 * (0.04 / (2.0 * std::f64::consts::PI.powi(2))).sqrt() * ppd).ceil();
    let feature = (3.0 * 0.5 * 0.082 * ppd).ceil();
    csf.max(feature) as usize + 1
}

/// nv-flip on packed sRGB8 images, in `strips` overlapping horizontal strips.
fn flip_strips(t8: &[u8], r8: &[u8], w: usize, h: usize, ppd: f64, strips: usize) -> Vec<f32> {
    use rayon::prelude::*;
    let margin = reach(ppd);
    let rows = h.div_ceil(strips.max(1));
    let parts: Vec<Vec<f32>> = (0..strips)
        .into_par_iter()
        .map(|s| {
            let (y0, y1) = (s * rows, ((s + 1) * rows).min(h));
            if y0 >= y1 {
                return Vec::new();
            }
            let (a, b) = (y0.saturating_sub(margin), (y1 + margin).min(h));
            let cut = |im: &[u8]| {
                nv_flip::FlipImageRgb8::with_data(
                    w as u32,
                    (b - a) as u32,
                    &im[a * w * 3..b * w * 3],
                )
            };
            let m = nv_flip::flip(cut(r8), cut(t8), ppd as f32).to_vec();
            m[(y0 - a) * w..(y1 - a) * w].to_vec()
        })
        .collect();
    parts.concat()
}

// FLIP's constants (Andersson et al. 2020), written with the digits of NVIDIA's reference
// code so that every f32 rounds the same.
const QC: f32 = 0.7;
const PC: f32 = 0.4;
const PT: f32 = 0.95;
const GW: f32 = 0.082;
const QF: f32 = 0.5;
// NVIDIA writes 3.14159265358979f, whose nearest f32 is this one
const PI: f32 = std::f32::consts::PI;
/// CSF Gaussians `a·√(π/b)·exp(−π²x²/b)`: (a1, b1) for Y, Cx, Cz and (a2, b2) for Cz.
const A1: [f32; 3] = [1.0, 1.0, 34.1];
const B1: [f32; 3] = [0.0047, 0.0053, 0.04];
const A2: f32 = 13.5;
const B2: f32 = 0.025;
/// The D65 white, and its inverse.
const WHITE: [f32; 3] = [0.950428545, 1.0, 1.088900371];
const INV_WHITE: [f32; 3] = [1.052156925, 1.0, 0.918357670];

fn linear_to_xyz(c: [f32; 3]) -> [f32; 3] {
    let m = [
        [
            10135552.0 / 24577794.0,
            8788810.0 / 24577794.0,
            4435075.0 / 24577794.0,
        ],
        [
            2613072.0 / 12288897.0,
            8788810.0 / 12288897.0,
            887015.0 / 12288897.0,
        ],
        [
            1425312.0 / 73733382.0,
            8788810.0 / 73733382.0,
            70074185.0 / 73733382.0f32,
        ],
    ];
    m.map(|r| r[0] * c[0] + r[1] * c[1] + r[2] * c[2])
}

fn xyz_to_linear(c: [f32; 3]) -> [f32; 3] {
    let m = [
        [3.241003275, -1.537398934, -0.498615861],
        [-0.969224334, 1.875930071, 0.041554224],
        [0.055639423, -0.204011202, 1.057148933f32],
    ];
    m.map(|r| r[0] * c[0] + r[1] * c[1] + r[2] * c[2])
}

fn xyz_to_lab(c: [f32; 3]) -> [f32; 3] {
    lab_from_f([0, 1, 2].map(|k| lab_f(c[k] * INV_WHITE[k])))
}

/// CIELAB's `f` of a white-relative tristimulus value: `v^(1/3)` above (6/29)³, linear below.
#[inline]
fn lab_f(v: f32) -> f32 {
    let d = 6.0f32 / 29.0;
    let (d3, factor, term) = (d * d * d, 1.0 / (3.0 * d * d), 4.0f32 / 29.0);
    if v > d3 {
        v.powf(1.0 / 3.0)
    } else {
        factor * v + term
    }
}

/// [`lab_f`] of every value of `v`, in place, with libm's `powf` values bit for bit (a test
/// tries every f32 from 2⁻¹⁰ to 4, and a sample below) at a fraction of its cost: blocks of
/// 32 in vector code ([`pow_third_block`]), the few values whose root lies too near a
/// rounding midpoint to be sure of libm's rounding (0.8%) redone by [`lab_f`].
fn lab_f_in_place(v: &mut [f32]) {
    const N: usize = 32;
    let d = 6.0f32 / 29.0;
    let (d3, factor, term) = (d * d * d, 1.0 / (3.0 * d * d), 4.0f32 / 29.0);
    let mut blocks = v.chunks_exact_mut(N);
    for b in &mut blocks {
        let input: [f32; N] = (&*b).try_into().expect("a full block");
        let (mut root, mut sure) = ([0.0f32; N], [false; N]);
        pow_third_block(&input, &mut root, &mut sure);
        for j in 0..N {
            // as lab_f: the root above (6/29)³, the line below (and for NaN)
            let above = input[j] > d3;
            b[j] = if above {
                root[j]
            } else {
                factor * input[j] + term
            };
            sure[j] |= !above;
        }
        if !sure.iter().all(|&s| s) {
            for j in (0..N).filter(|&j| !sure[j]) {
                b[j] = lab_f(input[j]);
            }
        }
    }
    for x in blocks.into_remainder() {
        *x = lab_f(*x);
    }
}

/// `powf(v, p)` for the f32 `p = 1/3` (0.333333343…, the exponent libm is called with), as
/// the f32 libm returns, for `v` in [(6/29)³, 2]; `sure[j]` is false where that cannot be
/// told from this computation (and outside the range), and the caller asks libm.
///
/// The root `c = v^(1/3)` comes from `z ≈ v^(−1/3)`: a first guess from the bits
/// (`0x54a00000 − bits/3`: the exponent divided by −3, the mantissa roughly so), three Newton
/// steps `z ← z·(4 − v·z³)/3` in f32 and one in f64, then `c = v·z²` (relative error below
/// 2·10⁻¹³ over the range: a test), all multiplies, no divisions. The exponent's excess
/// `ε = p − 1/3 ≈ 9.9·10⁻⁹` multiplies `c` by `v^ε = 1 + ε·ln v + O(10⁻¹⁵)`, `ln v` taken in
/// f32 to 10⁻³ (`ε·ln v` only needs 10⁻¹¹). `r` then holds `v^p` to about 3·10⁻¹³; it rounds
/// to `f`, and `f` is taken as libm's when `r` lies more than 1/256 ulp inside `f`'s
/// rounding interval (libm's own error, measured over the range, reaches 1/610 ulp: it
/// misrounds 0.064% of these inputs, every one within 1/610 ulp of a midpoint).
fn pow_third_block<const N: usize>(v: &[f32; N], out: &mut [f32; N], sure: &mut [bool; N]) {
    let mut c = [0.0f64; N];
    cube_root_block(v, &mut c);
    // ln v = e·ln 2 + ln(1 + u) with 1 + u = m in [√½, √2): five terms of the series
    // (|u| ≤ 0.415, so the rest is below 10⁻³)
    let mut ln = [0.0f32; N];
    for j in 0..N {
        let b = v[j].to_bits();
        let m = f32::from_bits((b & 0x007f_ffff) | 0x3f80_0000);
        let big = m > std::f32::consts::SQRT_2;
        let m = if big { 0.5 * m } else { m };
        let e = ((b >> 23) as i32 - 127) as f32 + if big { 1.0 } else { 0.0 };
        let u = m - 1.0;
        let p = [0.2f32, -0.25, 1.0 / 3.0, -0.5, 1.0]
            .iter()
            .fold(0.0f32, |p, &k| p * u + k);
        ln[j] = e * std::f32::consts::LN_2 + u * p;
    }
    const EPS: f64 = (1.0f32 / 3.0) as f64 - 1.0 / 3.0;
    const GUARD: f64 = 1.0 / 256.0;
    for j in 0..N {
        let r = c[j] + c[j] * (EPS * ln[j] as f64);
        let f = r as f32;
        // the spacing below f (the smaller one at a power of 2: the safe side)
        let below = (f - f32::from_bits(f.to_bits().wrapping_sub(1))) as f64;
        let inside = (r - f as f64).abs() <= (0.5 - GUARD) * below;
        sure[j] = inside && v[j] >= 0.008 && v[j] <= 2.0;
        out[j] = f;
    }
}

/// `c = v^(1/3)` in f64 for `v` in [(6/29)³, 2], as [`pow_third_block`] says.
fn cube_root_block<const N: usize>(v: &[f32; N], c: &mut [f64; N]) {
    // stage by stage over the whole block, so that the vectors of a stage are independent
    // (one value's steps are a chain of dependent operations)
    let mut z = [0.0f32; N];
    for j in 0..N {
        z[j] = f32::from_bits(0x54a0_0000_u32.wrapping_sub(v[j].to_bits() / 3));
    }
    for _ in 0..3 {
        for j in 0..N {
            z[j] = z[j] * (4.0 - v[j] * (z[j] * z[j] * z[j])) * (1.0 / 3.0);
        }
    }
    for j in 0..N {
        let (x, y) = (v[j] as f64, z[j] as f64);
        let y = y * (4.0 - x * (y * y * y)) * (1.0 / 3.0);
        c[j] = x * (y * y);
    }
}

/// L*a*b* from `f` of X/Xn, Y/Yn, Z/Zn.
#[inline]
fn lab_from_f([x, y, z]: [f32; 3]) -> [f32; 3] {
    [116.0 * y - 16.0, 500.0 * (x - y), 200.0 * (y - z)]
}

/// The white-relative XYZ (`X/Xn, Y/Yn, Z/Zn`) of filtered YCxCz, the display's gamut clamp
/// on the way (YCxCz → XYZ → linear RGB clamped to [0, 1] → XYZ).
#[inline]
fn relative_xyz(ycc: [f32; 3]) -> [f32; 3] {
    let rgb = xyz_to_linear(ycxcz_to_xyz(ycc)).map(|v| v.clamp(0.0, 1.0));
    let xyz = linear_to_xyz(rgb);
    [0, 1, 2].map(|k| xyz[k] * INV_WHITE[k])
}

/// Steps (3) and (5) for one row from its 16 vertical results `c` (per image the 4 colour
/// channels, then dx, dy, ddx, ddy; reference first): the same operations per pixel as
/// `hyab(hunt(lab(reference)), hunt(lab(test)))` then [`final_error`], run in passes over
/// the row so that the conversions between the powers are vector arithmetic.
fn final_row(c: &[Vec<f32>], cmax: f32, s: &mut RowScratch, out: &mut [f32]) {
    let n = out.len();
    // (each written in full below)
    for v in &mut s.v {
        v.resize(n, 0.0);
    }
    // the white-relative XYZ of both images
    for img in 0..2 {
        let (b, v) = (img * 8, &mut s.v[img * 3..img * 3 + 3]);
        for x in 0..n {
            let r = relative_xyz([c[b][x], c[b + 1][x], c[b + 2][x] + c[b + 3][x]]);
            for k in 0..3 {
                v[k][x] = r[k];
            }
        }
    }
    // the cube roots (libm's powf values, as NVIDIA's)
    for v in &mut s.v {
        lab_f_in_place(v);
    }
    // HyAB and the feature difference (vector code), then the two powers (libm calls)
    let v = &s.v;
    s.colour.resize(n, 0.0);
    s.feature.resize(n, 0.0);
    for x in 0..n {
        let lab = |i: usize| hunt(lab_from_f([v[i][x], v[i + 1][x], v[i + 2][x]]));
        s.colour[x] = hyab(lab(0), lab(3));
        s.feature[x] = feature_difference(
            [c[4][x], c[5][x], c[6][x], c[7][x]],
            [c[12][x], c[13][x], c[14][x], c[15][x]],
        );
    }
    for ((o, &d), &f) in out.iter_mut().zip(&s.colour).zip(&s.feature) {
        *o = final_error(d, f, cmax);
    }
}

/// Per-row buffers of [`final_row`].
#[derive(Default)]
struct RowScratch {
    /// X/Xn, Y/Yn, Z/Zn of the reference, then of the test (then `f` of them).
    v: [Vec<f32>; 6],
    /// HyAB distances.
    colour: Vec<f32>,
    /// Feature differences.
    feature: Vec<f32>,
}

fn xyz_to_ycxcz(c: [f32; 3]) -> [f32; 3] {
    let (x, y, z) = (
        c[0] * INV_WHITE[0],
        c[1] * INV_WHITE[1],
        c[2] * INV_WHITE[2],
    );
    [116.0 * y - 16.0, 500.0 * (x - y), 200.0 * (y - z)]
}

fn ycxcz_to_xyz(c: [f32; 3]) -> [f32; 3] {
    let y = (c[0] + 16.0) / 116.0;
    let (cx, cz) = (c[1] / 500.0, c[2] / 200.0);
    [(y + cx) * WHITE[0], y * WHITE[1], (y - cz) * WHITE[2]]
}

/// HyAB distance of Hunt-adjusted L*a*b* colours: `|ΔL| + √(Δa² + Δb²)`.
fn hyab(a: [f32; 3], b: [f32; 3]) -> f32 {
    (a[0] - b[0]).abs() + ((a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2])).sqrt()
}

/// L*a*b* with the Hunt adjustment `a ← 0.01·L·a`, `b ← 0.01·L·b`.
fn hunt(lab: [f32; 3]) -> [f32; 3] {
    [lab[0], 0.01 * lab[0] * lab[1], 0.01 * lab[0] * lab[2]]
}

/// LDR-FLIP per pixel of packed 8-bit sRGB images (`value/255` as sRGB), the steps of
/// Andersson et al. 2020: (1) sRGB → linear → XYZ → YCxCz; (2) the contrast sensitivity
/// filters per channel (separable Gaussians over `±ceil(3·√(b_max/2π²)·ppd)` pixels, the
/// two-Gaussian Cz filter split in two separable parts; borders replicated); (3) back to
/// linear RGB clamped to [0, 1], to L*a*b* with the Hunt adjustment, HyAB distance raised to
/// `q_c = 0.7` and remapped to [0, 1] (`p_c = 0.4`, `p_t = 0.95`); (4) the feature pipeline
/// on `(Y + 16)/116`: first- and second-derivative-of-Gaussian filters (σ = 0.5·0.082·ppd,
/// radius `ceil(3σ)`, positive and negative weights normalized to ±1), edge and point
/// magnitudes, `ΔE_f = (max(|Δedge|, |Δpoint|)/√2)^0.5`; (5) `FLIP = ΔE_c^(1 − ΔE_f)`.
/// Every sum runs in the order of NVIDIA's code, in f32.
pub fn ldr_flip(test8: &[u8], reference8: &[u8], w: usize, h: usize, ppd: f32) -> Vec<f32> {
    use rayon::prelude::*;
    let k = Kernels::new(ppd);
    // (1) sRGB8 → linear through a 256-entry table of the decoded values
    let lut: Vec<f32> = (0..256)
        .map(|i| {
            let v = i as f32 / 255.0;
            if v <= 0.04045 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            }
        })
        .collect();
    let cmax = hyab(
        hunt(xyz_to_lab(linear_to_xyz([0.0, 1.0, 0.0]))),
        hunt(xyz_to_lab(linear_to_xyz([0.0, 0.0, 1.0]))),
    )
    .powf(QC);
    let reach = k.colour_radius.max(k.feature_radius);
    let mut map = vec![0.0f32; w * h];
    // Bands of rows in parallel: each filters the rows it needs (its own plus `reach` above
    // and below) into scratch buffers it reuses, so no full-size intermediate image exists.
    // 96 rows: the overlap costs (96 + 2·reach)/96 of the row work, and 1080 rows still
    // split evenly over 2 or 4 workers (measured fastest of 64, 96, 128 at 1080p).
    const BAND: usize = 96;
    // Where the two images are the same bytes in every pixel a pixel's filters reach (a box
    // of ±reach), every filtered value is the same for both, so HyAB and the feature
    // difference are 0 and FLIP is exactly 0 (final_error's shortcut): only the columns of
    // each row within reach of a differing pixel are computed, `out_span[y]` (68% of the
    // frame on the default scene; a row that is the same in both is filtered once and
    // copied). Every value computed is the whole image's, bit for bit (the same taps).
    let differ: Vec<(usize, usize)> = (0..h)
        .into_par_iter()
        .map(|y| {
            let (t, r) = (
                &test8[y * w * 3..(y + 1) * w * 3],
                &reference8[y * w * 3..(y + 1) * w * 3],
            );
            let first = t.chunks(3).zip(r.chunks(3)).position(|(a, b)| a != b);
            let last = t.chunks(3).zip(r.chunks(3)).rposition(|(a, b)| a != b);
            match (first, last) {
                (Some(a), Some(b)) => (a, b + 1),
                _ => (0, 0),
            }
        })
        .collect();
    let same_row: Vec<bool> = differ.iter().map(|d| d.0 >= d.1).collect();
    let out_span = span_hull(&differ, reach, reach, w);
    // the columns of each row the row pass must give: those the column passes of the rows
    // within reach read
    let row_span = span_hull(&out_span, reach, 0, w);
    // the vertical passes of each row, per image: colour (4), then dx, dy, ddx, ddy of the
    // features — (output slot, row-filtered plane, kernel)
    let colour = k.colour();
    let passes: [(usize, usize, &[f32]); 8] = [
        (0, 0, colour[0]),
        (1, 1, colour[1]),
        (2, 2, colour[2]),
        (3, 3, colour[3]),
        (4, 4, &k.fg),
        (5, 6, &k.fdg),
        (6, 5, &k.fg),
        (7, 6, &k.fddg),
    ];
    let pool = super::filter::ScratchPool::<Scratch>::new();
    map.par_chunks_mut(BAND * w.max(1))
        .enumerate()
        .for_each(|(band, out)| {
            pool.with(|sc| {
                let y0 = band * BAND;
                let y1 = (y0 + BAND).min(h);
                if out_span[y0..y1].iter().all(|s| s.0 >= s.1) {
                    return; // the map is 0 already
                }
                let (a, b) = (y0.saturating_sub(reach), (y1 + reach).min(h));
                sc.reset((b - a) * w);
                for y in a..b {
                    let (x0, x1) = row_span[y];
                    if x0 >= x1 {
                        continue; // no column pass reads this row
                    }
                    let o = (y - a) * w;
                    let images: &[(usize, &[u8])] = if same_row[y] {
                        &[(0, reference8)]
                    } else {
                        &[(0, reference8), (1, test8)]
                    };
                    for &(img, im8) in images {
                        sc.ycc.clear();
                        for p in im8[y * w * 3..(y + 1) * w * 3].chunks(3) {
                            let c = xyz_to_ycxcz(linear_to_xyz([
                                lut[p[0] as usize],
                                lut[p[1] as usize],
                                lut[p[2] as usize],
                            ]));
                            sc.ycc.push(c);
                        }
                        let base = img * 7;
                        let ch = |c: usize| sc.ycc.iter().map(move |v| v[c]);
                        let yn: Vec<f32> =
                            ch(0).map(|v| v * (1.0 / 116.0) + 16.0 / 116.0).collect();
                        let (y_, cx, cz): (Vec<f32>, Vec<f32>, Vec<f32>) =
                            (ch(0).collect(), ch(1).collect(), ch(2).collect());
                        let filters: [(&[f32], &[f32]); 7] = [
                            (&y_, &k.gy),
                            (&cx, &k.gcx),
                            (&cz, &k.gz1),
                            (&cz, &k.gz2),
                            (&yn, &k.fdg),
                            (&yn, &k.fddg),
                            (&yn, &k.fg),
                        ];
                        for (i, (signal, kernel)) in filters.into_iter().enumerate() {
                            let out = &mut sc.rows[base + i][o + x0..o + x1];
                            convolve_row_span(&mut sc.pad, signal, kernel, x0, out);
                        }
                    }
                    if same_row[y] {
                        let (r, t) = sc.rows.split_at_mut(7);
                        for c in 0..7 {
                            t[c][o + x0..o + x1].copy_from_slice(&r[c][o + x0..o + x1]);
                        }
                    }
                }
                for y in y0..y1 {
                    let (x0, x1) = out_span[y];
                    if x0 >= x1 {
                        continue; // the map is 0 already
                    }
                    for img in 0..2 {
                        for &(slot, plane, kernel) in &passes {
                            let out = &mut sc.cols[img * 8 + slot];
                            out.resize(x1 - x0, 0.0);
                            let src = &sc.rows[img * 7 + plane];
                            convolve_column_span(src, w, a, h, y, x0, kernel, out);
                        }
                    }
                    let orow = &mut out[(y - y0) * w + x0..(y - y0) * w + x1];
                    final_row(&sc.cols, cmax, &mut sc.row, orow);
                }
            })
        });
    map
}

/// Step (4, end) before its power: `(1/√2)·max(|Δedge|, |Δpoint|)` from the reference's and
/// test's feature responses `[dx, dy, ddx, ddy]`, edge and point magnitudes `√(d² + d²)`.
fn feature_difference(fr: [f32; 4], ft: [f32; 4]) -> f32 {
    let mag = |a: f32, b: f32| (a * a + b * b).sqrt();
    let edge = (mag(fr[0], fr[1]) - mag(ft[0], ft[1])).abs();
    let point = (mag(fr[2], fr[3]) - mag(ft[2], ft[3])).abs();
    (1.0 / 2.0f32.sqrt()) * edge.max(point)
}

/// Steps (3, end) and (5): the remapped colour error and the final FLIP value of one pixel,
/// from the HyAB distance and the [`feature_difference`] `x`.
fn final_error(hyab: f32, x: f32, cmax: f32) -> f32 {
    if hyab == 0.0 && x < 1.0 {
        // ΔE_c = 0^0.7 = 0, and 0^(1 − ΔE_f) = 0 while ΔE_f < 1 (as powf gives; the powers
        // are skipped)
        return 0.0;
    }
    let pccmax = PC * cmax;
    let mut dc = hyab.powf(QC);
    dc = if dc < pccmax {
        dc * (PT / pccmax)
    } else {
        PT + ((dc - pccmax) / (cmax - pccmax)) * (1.0 - PT)
    };
    // ΔE_f = x^q_f with q_f = 1/2: sqrt is libm's powf(x, 0.5) bit for bit over all of
    // [0, 2] (a test tries every f32 there; x ≤ 0.87, as the normalized feature filters
    // bound each response by 1 − 16/116), and a fifth of powf's cost
    let df = if QF == 0.5 { x.sqrt() } else { x.powf(QF) };
    dc.powf(1.0 - df)
}

/// The filter kernels of one viewing condition.
struct Kernels {
    gy: Vec<f32>,
    gcx: Vec<f32>,
    gz1: Vec<f32>,
    gz2: Vec<f32>,
    fg: Vec<f32>,
    fdg: Vec<f32>,
    fddg: Vec<f32>,
    colour_radius: usize,
    feature_radius: usize,
}

impl Kernels {
    fn new(ppd: f32) -> Kernels {
        let b_max = B1.iter().fold(B2.max(1e-5), |m, &b| m.max(b));
        let radius = (3.0 * (b_max / (2.0 * PI * PI)).sqrt() * ppd).ceil() as i32;
        let dx = 1.0 / ppd;
        let (mut gy, mut gcx, mut gz1, mut gz2) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for i in -radius..=radius {
            let x2 = (i as f32 * dx) * (i as f32 * dx);
            let g = |a: f32, b: f32| a * (PI / b).sqrt() * (-PI * PI * x2 / b).exp();
            let gs = |a: f32, b: f32| (a * (PI / b).sqrt()).sqrt() * (-PI * PI * x2 / b).exp();
            gy.push(g(A1[0], B1[0]));
            gcx.push(g(A1[1], B1[1]));
            gz1.push(gs(A1[2], B1[2]));
            gz2.push(gs(A2, B2));
        }
        let scale = |v: &mut Vec<f32>, s: f32| v.iter_mut().for_each(|x| *x *= s);
        let (sy, scx) = (gy.iter().sum::<f32>(), gcx.iter().sum::<f32>());
        scale(&mut gy, 1.0 / sy);
        scale(&mut gcx, 1.0 / scx);
        let (s1, s2) = (gz1.iter().sum::<f32>(), gz2.iter().sum::<f32>());
        let sz = 1.0 / (s1 * s1 + s2 * s2).sqrt();
        scale(&mut gz1, sz);
        scale(&mut gz2, sz);
        let sd = 0.5 * GW * ppd;
        let fr = (3.0 * sd).ceil() as i32;
        let (mut fg, mut fdg, mut fddg) = (Vec::new(), Vec::new(), Vec::new());
        for i in -fr..=fr {
            let x = i as f32;
            let g = (-(x * x) / (2.0 * sd * sd)).exp();
            fg.push(g);
            fdg.push(-x * g);
            fddg.push((x * x / (sd * sd) - 1.0) * g);
        }
        let gsum: f32 = fg.iter().sum();
        let sums = |v: &[f32]| {
            v.iter().fold((0.0f32, 0.0f32), |(p, m), &x| {
                if x > 0.0 { (p + x, m) } else { (p, m - x) }
            })
        };
        let (dp, dm) = sums(&fdg);
        let (ddp, ddm) = sums(&fddg);
        fg.iter_mut().for_each(|x| *x /= gsum);
        fdg.iter_mut()
            .for_each(|x| *x /= if *x > 0.0 { dp } else { dm });
        fddg.iter_mut()
            .for_each(|x| *x /= if *x > 0.0 { ddp } else { ddm });
        Kernels {
            gy,
            gcx,
            gz1,
            gz2,
            fg,
            fdg,
            fddg,
            colour_radius: radius as usize,
            feature_radius: fr as usize,
        }
    }

    fn colour(&self) -> [&[f32]; 4] {
        [&self.gy, &self.gcx, &self.gz1, &self.gz2]
    }
}

/// Scratch buffers of one band, reused from band to band.
#[derive(Default)]
struct Scratch {
    /// 14 horizontally filtered planes of the band's rows: per image Y, Cx, Cz·g1, Cz·g2
    /// (colour) and dg, ddg, g of (Y + 16)/116 (features).
    rows: Vec<Vec<f32>>,
    /// 16 rows of vertical results: per image the 4 colour channels, then dx, dy, ddx, ddy.
    cols: Vec<Vec<f32>>,
    pad: Vec<f32>,
    ycc: Vec<[f32; 3]>,
    row: RowScratch,
}

impl Scratch {
    fn reset(&mut self, len: usize) {
        // every row is written before it is read (no zeroing needed)
        self.rows.resize(14, Vec::new());
        for r in &mut self.rows {
            r.resize(len, 0.0);
        }
        self.cols.resize(16, Vec::new());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn im(w: u32, h: u32, f: impl Fn(u32, u32) -> [f32; 3]) -> Image {
        Image {
            width: w,
            height: h,
            pixels: (0..w * h).map(|i| f(i % w, i / w)).collect(),
        }
    }

    #[test]
    fn strips_give_the_whole_image_values_bit_for_bit() {
        let a = im(90, 200, |x, y| {
            let v = ((x * 7 + y * 3) % 23) as f32 / 23.0;
            [v, 1.0 - v, (x as f32 / 90.0)]
        });
        let b = im(90, 200, |x, y| {
            let v = a.get(x, y);
            if (x / 9 + y / 11) % 3 == 0 {
                [v[0] * 0.8, v[1], v[2] * 1.1]
            } else {
                v
            }
        });
        let (a8, b8) = (to_srgb8(&a, 1.0), to_srgb8(&b, 1.0));
        let whole = flip_strips(&b8, &a8, 90, 200, DEFAULT_PPD, 1);
        for n in [2, 3, 7] {
            assert_eq!(
                flip_strips(&b8, &a8, 90, 200, DEFAULT_PPD, n),
                whole,
                "{n} strips"
            );
        }
        assert!(whole.iter().any(|&v| v > 0.05));
    }

    #[test]
    fn sqrt_is_the_feature_power_for_every_f32_it_can_take() {
        use rayon::prelude::*;
        assert_eq!(QF, 0.5);
        let differ = (0..=2.0f32.to_bits())
            .into_par_iter()
            .filter(|&b| {
                let x = f32::from_bits(b);
                x.powf(QF).to_bits() != x.sqrt().to_bits()
            })
            .count();
        assert_eq!(differ, 0);
    }

    #[test]
    fn the_vector_cube_roots_are_libms_on_every_f32_from_2e_10_to_4() {
        use rayon::prelude::*;
        // every f32 in [2⁻¹⁰, 4] (the root's range (6/29)³ to 2, the line below it and the
        // fallback above), a sample of every 61st bit pattern below, 0, −0, negatives and
        // the non-finite values; blocks of 4096 (full 32-blocks plus a remainder of 0)
        let (lo, hi) = ((2.0f32).powi(-10).to_bits(), 4.0f32.to_bits());
        let mut specials = vec![0.0f32, -0.0, -1.0, -1e-30, f32::INFINITY, f32::NAN];
        specials.extend((0..lo).step_by(61).map(f32::from_bits));
        let (wrong, redone) = (lo / 4096..=hi / 4096)
            .into_par_iter()
            .map(|blk| {
                let bits = (blk * 4096).max(lo)..=(blk * 4096 + 4095).min(hi);
                let input: Vec<f32> = bits.map(f32::from_bits).collect();
                let mut v = input.clone();
                lab_f_in_place(&mut v);
                let wrong = v
                    .iter()
                    .zip(&input)
                    .filter(|&(&f, &x)| f.to_bits() != lab_f(x).to_bits())
                    .count();
                let redone = input
                    .chunks_exact(32)
                    .map(|c| {
                        let (mut r, mut s) = ([0.0; 32], [false; 32]);
                        pow_third_block(c.try_into().unwrap(), &mut r, &mut s);
                        let d = 6.0f32 / 29.0;
                        (0..32)
                            .filter(|&j| !s[j] && c[j] > d * d * d && c[j] <= 2.0)
                            .count()
                    })
                    .sum::<usize>();
                (wrong, redone)
            })
            .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        assert_eq!(wrong, 0, "values unlike libm's");
        let mut v = specials.clone();
        lab_f_in_place(&mut v);
        for (f, x) in v.iter().zip(&specials) {
            assert_eq!(f.to_bits(), lab_f(*x).to_bits(), "at {x:e}");
        }
        // the redone share: 1/128 of the roots by the guard's width (0.78% measured)
        let d = 6.0f32 / 29.0;
        let roots = (2.0f32.to_bits() - (d * d * d).to_bits()) as f64;
        assert!(redone as f64 / roots < 0.01, "{redone} of {roots}");
    }

    #[test]
    fn the_first_cube_root_is_within_2e_13_of_the_true_one() {
        use rayon::prelude::*;
        // c = v·z² against f64's cbrt, every f32 of the range; libm's cbrt is within 1 ulp
        // (1.1·10⁻¹⁶), far below the bound
        let d = 6.0f32 / 29.0;
        let (lo, hi) = ((d * d * d).to_bits(), 2.0f32.to_bits());
        let worst = (lo / 4096..=hi / 4096)
            .into_par_iter()
            .map(|blk| {
                let mut m = 0.0f64;
                for b in (blk * 4096).max(lo)..=(blk * 4096 + 4095).min(hi) {
                    let v = f32::from_bits(b);
                    let mut c = [0.0; 1];
                    cube_root_block(&[v], &mut c);
                    m = m.max((c[0] / (v as f64).cbrt() - 1.0).abs());
                }
                m
            })
            .reduce(|| 0.0, f64::max);
        assert!(worst < 2e-13, "{worst:e}");
    }

    #[test]
    fn the_threshold_encoding_equals_the_formula() {
        // every 97th f32 in [0, 1], and the thresholds and their neighbours
        let mut vals: Vec<f32> = (0..1.0f32.to_bits())
            .step_by(97)
            .map(f32::from_bits)
            .collect();
        for &t in thresholds() {
            vals.extend([
                f32::from_bits(t.to_bits() - 1),
                t,
                f32::from_bits(t.to_bits() + 1),
            ]);
        }
        vals.push(1.0);
        let im = Image {
            width: vals.len() as u32,
            height: 1,
            pixels: vals.iter().map(|&v| [v; 3]).collect(),
        };
        let got = to_srgb8(&im, 1.0);
        for (i, &v) in vals.iter().enumerate() {
            assert_eq!(got[3 * i], encode_byte(v), "{v:e}");
        }
    }

    #[test]
    fn the_zero_colour_shortcut_is_what_the_powers_give() {
        // 0^0.7 = 0 and 0^(1 − d) = 0 for d < 1 in powf, as the shortcut returns
        assert_eq!(0.0f32.powf(QC), 0.0);
        for d in [0.0f32, 0.3, 0.999_999] {
            assert_eq!(0.0f32.powf(1.0 - d), 0.0);
        }
        let x = feature_difference([0.1, 0.2, 0.0, 0.0], [0.1, 0.2, 0.0, 0.0]);
        assert_eq!(x, 0.0);
        assert_eq!(final_error(0.0, x, 40.0), 0.0);
    }

    #[test]
    fn the_srgb_curve_is_continuous_and_hits_its_end_points() {
        assert_eq!(srgb_encode(0.0), 0.0);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-6);
        let a = 0.003_130_8f32;
        assert!((12.92 * a - (1.055 * a.powf(1.0 / 2.4) - 0.055)).abs() < 1e-6);
        // mid grey 0.18 encodes to 0.4614 (the usual sRGB value)
        assert!((srgb_encode(0.18) - 0.4614).abs() < 1e-4);
    }

    #[test]
    fn refshade_flip_equals_nvidia_flip() {
        // a gradient, a pattern and an edge-rich test image against a perturbed copy
        let a = im(150, 110, |x, y| {
            let v = ((x * 7 + y * 3) % 23) as f32 / 23.0;
            [v, (x as f32 / 150.0).powi(2), (y as f32 / 110.0)]
        });
        let b = im(150, 110, |x, y| {
            let v = a.get(x, y);
            if (x / 9 + y / 11) % 3 == 0 {
                [v[0] * 0.8, v[1] + 0.05, v[2] * 1.1]
            } else {
                v
            }
        });
        // and a copy that differs only in rows 50..60: the rows out of the filters' reach of
        // those are skipped (FLIP 0 without computing) and the equal rows filtered once, as
        // are the columns out of reach of x > 30
        let c = im(150, 110, |x, y| {
            let v = a.get(x, y);
            if (50..60).contains(&y) && x > 30 {
                [v[0] * 0.5, v[1], v[2] + 0.1]
            } else {
                v
            }
        });
        // and one that differs in two patches, one at the right border: only the columns
        // within reach of them are computed in each row
        let d = im(150, 110, |x, y| {
            let v = a.get(x, y);
            if ((40..50).contains(&y) && (60..80).contains(&x)) || (y > 90 && x > 140) {
                [v[0] + 0.2, v[1] * 0.7, v[2]]
            } else {
                v
            }
        });
        for (ppd, t) in [
            (DEFAULT_PPD, &b),
            (20.0, &b),
            (120.0, &b),
            (DEFAULT_PPD, &c),
            (20.0, &c),
            (DEFAULT_PPD, &d),
            (20.0, &d),
        ] {
            let ours = flip(t, &a, 1.0, ppd);
            let theirs = flip_nvidia(t, &a, 1.0, ppd);
            let worst = ours
                .map
                .iter()
                .zip(&theirs.map)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max);
            // the same f32 operations in the same order: measured worst 3e-8 (an ulp where
            // the two compilers' evaluation of a constant or a libm call rounds apart);
            // 1e-6 allows 30 ulp and is still 1/4000 of one 8-bit step
            assert!(worst < 1e-6, "ppd {ppd}: worst difference {worst}");
            assert!((ours.pooled.mean - theirs.pooled.mean).abs() < 1e-6);
            assert!(theirs.map.iter().any(|&v| v == 0.0) == ours.map.iter().any(|&v| v == 0.0));
        }
        // the skipped rows are exactly 0 in NVIDIA's too
        let theirs = flip_nvidia(&c, &a, 1.0, DEFAULT_PPD);
        assert!(theirs.map[..20 * 150].iter().all(|&v| v == 0.0));
        // as is every pixel with no differing pixel within reach (the skipped columns)
        let theirs = flip_nvidia(&d, &a, 1.0, DEFAULT_PPD);
        let r = reach(DEFAULT_PPD) as u32 - 1;
        let differs = |x: u32, y: u32| d.get(x, y) != a.get(x, y);
        let mut skipped = 0;
        for y in 0..110u32 {
            for x in 0..150u32 {
                let near = (y.saturating_sub(r)..(y + r + 1).min(110)).any(|yy| {
                    (x.saturating_sub(r)..(x + r + 1).min(150)).any(|xx| differs(xx, yy))
                });
                if !near {
                    assert_eq!(theirs.map[(y * 150 + x) as usize], 0.0, "({x}, {y})");
                    skipped += 1;
                }
            }
        }
        assert!(skipped > 150 * 110 / 2, "{skipped}");
    }

    #[test]
    fn identical_images_score_zero_and_black_against_white_scores_high() {
        let a = im(40, 30, |x, y| [x as f32 / 40.0, y as f32 / 30.0, 0.3]);
        let f = flip(&a, &a, 1.0, DEFAULT_PPD);
        assert_eq!(f.pooled.max, 0.0);
        let black = im(40, 30, |_, _| [0.0; 3]);
        let white = im(40, 30, |_, _| [1.0; 3]);
        let f = flip(&black, &white, 1.0, DEFAULT_PPD);
        // a uniform black/white pair: only the colour pipeline differs, ΔE_c close to 1
        assert!(f.pooled.mean > 0.8, "{:?}", f.pooled);
        // a small difference scores lower than a large one
        let grey = im(40, 30, |_, _| [0.5; 3]);
        let grey2 = im(40, 30, |_, _| [0.55; 3]);
        let small = flip(&grey2, &grey, 1.0, DEFAULT_PPD).pooled.mean;
        assert!(small > 0.0 && small < f.pooled.mean, "{small}");
    }
}
