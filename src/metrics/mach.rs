//! Mach band measures at the interior edges of a mesh (refshade's own definitions; see
//! docs/metrics.md for the derivations and the tests that calibrate them).
//!
//! **Edges.** A *crossing* is a pair of 4-neighbour pixels `p`, `q` whose test triangle ids
//! differ, on the same object, with continuous depth (`|z_p − z_q| ≤ τ_z·min z`: not a
//! silhouette) and continuous reference normal (angle below the crease angle: not a crease).
//! The crossings of one triangle pair lie on the projected shared edge, a straight segment;
//! a line fitted through their midpoints gives its screen normal `n̂`. Only crossings along
//! the axis `a` with the larger `|n̂_a|` are used, each standing for `1/(|n̂_a|·ppd)` degrees
//! of edge, so every figure is weighted by edge length in degrees.
//!
//! **Geometric (kink).** On each side of a crossing, a quadratic is fitted by least squares
//! to the luminance of the `k = max(3, round(window·ppd))` pixels of that side's triangle
//! along the axis (a side with fewer is not measured), and differentiated at the boundary: the one-sided slopes `g⁻`, `g⁺`. The
//! jump across the edge, along its normal, is `J = (g⁺ − g⁻)/|n̂_a|` (luminance per pixel;
//! exact for piecewise-quadratic profiles). As contrast per degree:
//! `κ = J·ppd / max(Ȳ, Y₀)` with `Ȳ` the reference luminance at the crossing and
//! `Y₀ = 10⁻³·mean(Y_ref)`. The measure is the excess over the reference at the same places,
//! `Δκ = |κ_test| − |κ_ref|`, clamped at 0: the reference is smooth across interior edges.
//!
//! **Perceptual (band-pass).** `D = L*(Y_test) − L*(Y_ref)` (CIE lightness of the luminance
//! clamped to [0, 1], 0–100) is filtered by differences of Gaussians
//! `R_j = (G_σj − G_1.6σj) ∗ D`, `σ_j = σ₀·2^j` degrees (`σ₀ = 0.041°`, FLIP's feature
//! scale; j = 0, 1, 2), the centre-surround model of lateral inhibition. The score of a
//! crossing is `max_j |R_j|` at the boundary (the mean of `R_j(p)` and `R_j(q)`), in ΔL*.
//! A kink gives a single-signed lobe centred on the edge; a plain step gives an odd response
//! that vanishes there, so steps (flat shading) score low, as Mach bands are not seen at steps.
//!
//! Both are resolution-independent: windows and scales are set in degrees through `ppd`, so
//! the same scene at twice the pixels, seen at the same angular size (twice the ppd), gives
//! the same figures.

use rayon::prelude::*;
use rustc_hash::FxHashMap;

use super::filter::{Plane, blur_within, dilate, gaussian_kernel, radius_3sigma};

/// The AOVs the measures need: the test's ids and depth, and a normal for the crease test
/// (the reference's when available: flat shading's own normals jump at every edge).
#[derive(Clone, Copy, Debug)]
pub struct EdgeAovs<'a> {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Test triangle ids (`u32::MAX` = background).
    pub triangle_id: &'a [u32],
    /// Test object ids.
    pub object_id: &'a [u32],
    /// Test depth.
    pub depth: &'a [f32],
    /// Shading normals for the crease test.
    pub normal: &'a [[f32; 3]],
}

/// The default kink threshold, contrast per degree: a slope change of one contrast unit per
/// degree, a convention (no psychophysical data fixes a visibility threshold for it).
pub const DEFAULT_KINK_THRESHOLD: f64 = 1.0;

/// Settings of the Mach measures.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MachSettings {
    /// Pixels per degree of the viewing condition.
    pub ppd: f64,
    /// Half-width of the one-sided fits, degrees (`k = max(3, round(window·ppd))` pixels).
    pub window_deg: f64,
    /// Normal angle (degrees) across a crossing above which the edge is a crease.
    pub crease_deg: f64,
    /// Relative depth jump above which the edge is a silhouette.
    pub depth_tolerance: f64,
    /// Kink excess (contrast per degree) counted in `fraction_above`.
    pub kink_threshold: f64,
    /// Finest DoG centre σ in degrees.
    pub sigma0_deg: f64,
    /// Number of DoG scales (σ₀·2^j, j < scales).
    pub scales: u32,
}

impl MachSettings {
    /// The defaults at `ppd` pixels per degree.
    pub fn new(ppd: f64) -> Self {
        MachSettings {
            ppd,
            window_deg: 0.045,
            crease_deg: 15.0,
            depth_tolerance: 0.05,
            kink_threshold: DEFAULT_KINK_THRESHOLD,
            sigma0_deg: 0.041,
            scales: 3,
        }
    }

    fn k(&self) -> usize {
        ((self.window_deg * self.ppd).round() as usize).max(3)
    }
}

/// One crossing: the pixel `p = (x, y)` and its neighbour `q` at `x + 1` (axis 0) or `y + 1`
/// (axis 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    /// Column of `p`.
    pub x: u32,
    /// Row of `p`.
    pub y: u32,
    /// 0: q is to the right; 1: q is below.
    pub axis: u8,
    /// `|n̂_axis|` of the pair's fitted edge.
    pub normal_component: f32,
    /// Edge length it stands for, degrees.
    pub length_deg: f32,
}

/// The eligible crossings of an image (see the module documentation), in row order.
pub fn crossings(a: &EdgeAovs, s: &MachSettings) -> Vec<Crossing> {
    let (w, h) = (a.width, a.height);
    let cos_crease = (s.crease_deg.to_radians().cos()) as f32;
    let eligible = |i: usize, j: usize| -> bool {
        let (ti, tj) = (a.triangle_id[i], a.triangle_id[j]);
        if ti == u32::MAX || tj == u32::MAX || ti == tj {
            return false;
        }
        if a.object_id[i] != a.object_id[j] {
            return false;
        }
        let (zi, zj) = (a.depth[i], a.depth[j]);
        if !((zi - zj).abs() <= s.depth_tolerance as f32 * zi.min(zj)) {
            return false;
        }
        let (ni, nj) = (a.normal[i], a.normal[j]);
        let d = ni[0] * nj[0] + ni[1] * nj[1] + ni[2] * nj[2];
        let l = ((ni[0] * ni[0] + ni[1] * ni[1] + ni[2] * ni[2])
            * (nj[0] * nj[0] + nj[1] * nj[1] + nj[2] * nj[2]))
            .sqrt();
        l > 0.0 && d >= cos_crease * l
    };
    // raw crossings, grouped by unordered triangle pair
    let mut raw: Vec<(u32, u32, u8)> = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if x + 1 < w && eligible(i, i + 1) {
                raw.push((x as u32, y as u32, 0));
            }
            if y + 1 < h && eligible(i, i + w) {
                raw.push((x as u32, y as u32, 1));
            }
        }
    }
    let pair = |c: &(u32, u32, u8)| {
        let i = c.1 as usize * w + c.0 as usize;
        let j = if c.2 == 0 { i + 1 } else { i + w };
        let (a1, b1) = (a.triangle_id[i], a.triangle_id[j]);
        (a1.min(b1), a1.max(b1))
    };
    let mut groups: FxHashMap<(u32, u32), Vec<usize>> = FxHashMap::default();
    for (k, c) in raw.iter().enumerate() {
        groups.entry(pair(c)).or_default().push(k);
    }
    let mut normal_of = vec![[0.0f64; 2]; raw.len()];
    for members in groups.values() {
        let n = edge_normal(members.iter().map(|&k| {
            let (x, y, ax) = raw[k];
            if ax == 0 {
                [x as f64 + 1.0, y as f64 + 0.5]
            } else {
                [x as f64 + 0.5, y as f64 + 1.0]
            }
        }));
        for &k in members {
            normal_of[k] = n.unwrap_or(if raw[k].2 == 0 {
                [1.0, 0.0]
            } else {
                [0.0, 1.0]
            });
        }
    }
    raw.iter()
        .zip(&normal_of)
        .filter_map(|(&(x, y, axis), n)| {
            let (own, other) = (n[axis as usize].abs(), n[1 - axis as usize].abs());
            // the dominant axis only; a tie (45°) keeps both halves at half weight
            if own < other {
                return None;
            }
            let share = if own == other { 0.5 } else { 1.0 };
            Some(Crossing {
                x,
                y,
                axis,
                normal_component: own as f32,
                length_deg: (share / (own * s.ppd)) as f32,
            })
        })
        .collect()
}

/// The unit normal of the line through `points` (principal axis of their scatter), or None
/// for fewer than two distinct points.
fn edge_normal(points: impl Iterator<Item = [f64; 2]>) -> Option<[f64; 2]> {
    let pts: Vec<[f64; 2]> = points.collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p[0]).sum::<f64>() / n,
        pts.iter().map(|p| p[1]).sum::<f64>() / n,
    );
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in &pts {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    if sxx + syy == 0.0 {
        return None;
    }
    // direction of the largest eigenvalue, then its perpendicular
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    Some([-theta.sin(), theta.cos()])
}

/// The one-sided slope (per pixel, towards +axis) at the boundary after pixel `p` of a
/// quadratic fitted to up to `k` samples of triangle `id` starting at `start` and stepping
/// by `step` (±1 along the axis); the first sample sits at `offset0` (±0.5) from the
/// boundary. None when the triangle has fewer than `k` pixels there.
fn side_slope(
    lum: &Plane,
    ids: &[u32],
    start: (isize, isize),
    step: (isize, isize),
    offset0: f64,
    k: usize,
) -> Option<f64> {
    let id = ids[start.1 as usize * lum.width + start.0 as usize];
    let mut s = [[0.0f64; 3]; 3];
    let mut b = [0.0f64; 3];
    let mut n = 0;
    let (mut x, mut y) = start;
    let dir = offset0.signum();
    for i in 0..k {
        if x < 0 || y < 0 || x >= lum.width as isize || y >= lum.height as isize {
            break;
        }
        let j = y as usize * lum.width + x as usize;
        if ids[j] != id {
            break;
        }
        let t = offset0 + dir * i as f64;
        let v = lum.data[j] as f64;
        let basis = [1.0, t, t * t];
        for r in 0..3 {
            for c in 0..3 {
                s[r][c] += basis[r] * basis[c];
            }
            b[r] += basis[r] * v;
        }
        n += 1;
        x += step.0;
        y += step.1;
    }
    // all k samples or none: the fit then spans the same angle at every resolution (with
    // "at least 3", finer images would measure closer to the vertices)
    if n < k.max(3) {
        return None;
    }
    solve3(s, b).map(|c| c[1])
}

/// Solves the 3×3 system `a·x = b` by Cramer's rule (the normal equations of a 3-parameter
/// fit, well conditioned for samples at unit spacing).
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if d.abs() < 1e-12 {
        return None;
    }
    let mut x = [0.0; 3];
    for (c, xc) in x.iter_mut().enumerate() {
        let mut m = a;
        for r in 0..3 {
            m[r][c] = b[r];
        }
        *xc = det(m) / d;
    }
    Some(x)
}

/// The slope jump `J = (g⁺ − g⁻)/|n̂_a|` of `lum` at crossing `c` (luminance per pixel along
/// the edge normal), or None when a side has fewer than `k` pixels.
pub fn kink(lum: &Plane, ids: &[u32], c: &Crossing, k: usize) -> Option<f64> {
    let (x, y) = (c.x as isize, c.y as isize);
    let (step, q) = if c.axis == 0 {
        ((1, 0), (x + 1, y))
    } else {
        ((0, 1), (x, y + 1))
    };
    let minus = side_slope(lum, ids, (x, y), (-step.0, -step.1), -0.5, k)?;
    let plus = side_slope(lum, ids, q, step, 0.5, k)?;
    Some((plus - minus) / c.normal_component as f64)
}

/// Length-weighted statistics of per-crossing values.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Weighted {
    /// Edge-length-weighted mean.
    pub mean: f64,
    /// Edge-length-weighted 95th percentile.
    pub p95: f64,
    /// Largest value.
    pub max: f64,
}

fn weighted(values: &[(f64, f64)]) -> Weighted {
    let total: f64 = values.iter().map(|v| v.1).sum();
    if values.is_empty() || total <= 0.0 {
        return Weighted {
            mean: 0.0,
            p95: 0.0,
            max: 0.0,
        };
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut acc = 0.0;
    let mut p95 = sorted.last().unwrap().0;
    for &(v, w) in &sorted {
        acc += w;
        if acc >= 0.95 * total {
            p95 = v;
            break;
        }
    }
    Weighted {
        mean: values.iter().map(|v| v.0 * v.1).sum::<f64>() / total,
        p95,
        max: sorted.last().unwrap().0,
    }
}

/// The geometric Mach measure.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Geometric {
    /// Statistics of `max(Δκ, 0)`, contrast per degree.
    pub excess: Weighted,
    /// Edge-length-weighted mean of `|κ_test|` alone.
    pub test_mean: f64,
    /// Edge-length-weighted mean of `|κ_ref|` alone.
    pub reference_mean: f64,
    /// Fraction of the edge length with `Δκ > kink_threshold`.
    pub fraction_above: f64,
    /// Measured edge length, degrees.
    pub edge_length_deg: f64,
    /// Crossings measured (both sides had `k` pixels).
    pub crossings: usize,
    /// Per-pixel `max(Δκ, 0)` at crossings, NaN elsewhere (for a heatmap).
    #[serde(skip)]
    pub map: Vec<f32>,
}

/// The geometric Mach measure of test luminance `yt` against reference luminance `yr` at
/// the `crossings` of the test's `ids`.
pub fn geometric(
    yt: &Plane,
    yr: &Plane,
    ids: &[u32],
    crossings: &[Crossing],
    s: &MachSettings,
) -> Geometric {
    let k = s.k();
    let covered: Vec<f64> = ids
        .iter()
        .zip(&yr.data)
        .filter(|(i, _)| **i != u32::MAX)
        .map(|(_, &v)| v as f64)
        .collect();
    let y0 = 1e-3 * covered.iter().sum::<f64>() / covered.len().max(1) as f64;
    let per: Vec<Option<(f64, f64, f64, f64)>> = crossings
        .par_iter()
        .map(|c| {
            let jt = kink(yt, ids, c, k)?;
            let jr = kink(yr, ids, c, k)?;
            let i = c.y as usize * yr.width + c.x as usize;
            let j = if c.axis == 0 { i + 1 } else { i + yr.width };
            let ybar = (0.5 * (yr.data[i] + yr.data[j]) as f64)
                .max(y0)
                .max(f64::MIN_POSITIVE);
            let kt = (jt * s.ppd / ybar).abs();
            let kr = (jr * s.ppd / ybar).abs();
            Some((kt - kr, kt, kr, c.length_deg as f64))
        })
        .collect();
    let mut map = vec![f32::NAN; yt.width * yt.height];
    let mut values = Vec::new();
    let (mut lt, mut lr, mut above, mut total) = (0.0, 0.0, 0.0, 0.0);
    for (c, v) in crossings.iter().zip(&per) {
        let Some((d, kt, kr, len)) = *v else { continue };
        let e = d.max(0.0);
        values.push((e, len));
        lt += kt * len;
        lr += kr * len;
        total += len;
        if d > s.kink_threshold {
            above += len;
        }
        let i = c.y as usize * yt.width + c.x as usize;
        let j = if c.axis == 0 { i + 1 } else { i + yt.width };
        for p in [i, j] {
            if map[p].is_nan() || map[p] < e as f32 {
                map[p] = e as f32;
            }
        }
    }
    Geometric {
        excess: weighted(&values),
        test_mean: if total > 0.0 { lt / total } else { 0.0 },
        reference_mean: if total > 0.0 { lr / total } else { 0.0 },
        fraction_above: if total > 0.0 { above / total } else { 0.0 },
        edge_length_deg: total,
        crossings: values.len(),
        map,
    }
}

/// CIE 1976 lightness `L* = 116 f(Y) − 16` of a luminance clamped to [0, 1] (white = 1),
/// `f(t) = t^(1/3)` above `(6/29)³`, `t/(3·(6/29)²) + 4/29` below.
pub fn lightness(y: f32) -> f32 {
    let t = y.clamp(0.0, 1.0);
    let d = 6.0f32 / 29.0;
    let f = if t > d * d * d {
        cube_root(t)
    } else {
        t / (3.0 * d * d) + 4.0 / 29.0
    };
    116.0 * f - 16.0
}

/// `t^(1/3)` for `t` in [(6/29)³, 1], rounded to f32 from f64: three Halley steps
/// `y ← y·(y³ + 2t)/(2y³ + t)` from a first guess that divides the exponent by 3 (within 7%;
/// the error cubes at each step). Plain arithmetic, which the compiler vectorizes where
/// libm's `cbrtf` is a call per sample; equal to the f64 cube root rounded to f32 on every
/// f32 of the range (a test tries them all), so at most half an ulp from the true root.
fn cube_root(t: f32) -> f32 {
    let x = t as f64;
    // bits/3 + (1023 − 341)·2^52: the exponent divided by 3, the mantissa roughly so
    let mut y = f64::from_bits(x.to_bits() / 3 + (682u64 << 52));
    for _ in 0..3 {
        let y3 = y * y * y;
        y = y * (y3 + 2.0 * x) / (2.0 * y3 + x);
    }
    y as f32
}

/// The perceptual (band-pass) Mach measure.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Perceptual {
    /// Statistics of the per-crossing band response `max_j |R_j|`, ΔL*.
    pub band: Weighted,
    /// The DoG centre σ of each scale, degrees.
    pub sigmas_deg: Vec<f64>,
    /// Crossings measured.
    pub crossings: usize,
    /// `max_j |R_j|` within `2·1.6·σ_max` of a crossing, NaN elsewhere.
    #[serde(skip)]
    pub map: Vec<f32>,
}

/// The perceptual Mach measure of test luminance `yt` against `yr` (linear, displayed with
/// `scale`) at `crossings`.
pub fn perceptual(
    yt: &Plane,
    yr: &Plane,
    display_scale: f32,
    crossings: &[Crossing],
    s: &MachSettings,
) -> Perceptual {
    let (w, h) = (yt.width, yt.height);
    let sigmas: Vec<f64> = (0..s.scales)
        .map(|j| s.sigma0_deg * 2f64.powi(j as i32))
        .collect();
    let sigma_max = sigmas.last().copied().unwrap_or(0.0) * s.ppd;
    // the map: the region within 2·1.6·σ_max of a crossing
    let reach = (2.0 * 1.6 * sigma_max).ceil() as usize;
    // Only the box around the crossings (plus the map's reach) needs responses, and only
    // that box plus the widest kernel's radius needs input: the filters run on that
    // window alone. Inside the box every output sums the same taps in the same order as
    // on the whole image (the window's cut edges are a kernel radius away, its other
    // edges are the image's), so the values are the whole-image ones, bit for bit.
    let kr = radius_3sigma(1.6 * sigma_max);
    let (mut bx0, mut by0, mut bx1, mut by1) = (usize::MAX, usize::MAX, 0, 0);
    for c in crossings {
        let (x, y) = (c.x as usize, c.y as usize);
        let (x2, y2) = if c.axis == 0 { (x + 1, y) } else { (x, y + 1) };
        (bx0, by0, bx1, by1) = (bx0.min(x), by0.min(y), bx1.max(x2), by1.max(y2));
    }
    let window = (!crossings.is_empty()).then(|| {
        let grow = reach + kr;
        (
            bx0.saturating_sub(grow),
            by0.saturating_sub(grow),
            (bx1 + grow + 1).min(w),
            (by1 + grow + 1).min(h),
        )
    });
    let (wx0, wy0, wx1, wy1) = window.unwrap_or((0, 0, 0, 0));
    let ww = wx1 - wx0;
    let d = Plane {
        width: ww,
        height: wy1 - wy0,
        data: {
            let mut data = vec![0.0f32; ww * (wy1 - wy0)];
            data.par_chunks_mut(ww.max(1))
                .enumerate()
                .for_each(|(row, out)| {
                    let i = (wy0 + row) * w + wx0;
                    let (t, r) = (&yt.data[i..i + ww], &yr.data[i..i + ww]);
                    for ((o, &t), &r) in out.iter_mut().zip(t).zip(r) {
                        *o = lightness(t * display_scale) - lightness(r * display_scale);
                    }
                });
            data
        },
    };
    // the pixels whose responses are read: the crossings' two sides, and the map's region
    let sides = |c: &Crossing| {
        let i = c.y as usize * w + c.x as usize;
        (i, if c.axis == 0 { i + 1 } else { i + w })
    };
    let mut near = vec![false; w * h];
    for c in crossings {
        let (i, j) = sides(c);
        near[i] = true;
        near[j] = true;
    }
    let region = dilate(&near, w, h, reach);
    // per window row, the span of columns holding region pixels (the region holds the
    // sides): the only responses computed (28% of the frame on the default scene, where the
    // window is most of it); each is the whole-window value bit for bit
    let spans: Vec<(usize, usize)> = (wy0..wy1)
        .into_par_iter()
        .map(|y| {
            let row = &region[y * w + wx0..y * w + wx1];
            match (row.iter().position(|&m| m), row.iter().rposition(|&m| m)) {
                (Some(a), Some(b)) => (a, b + 1),
                _ => (0, 0),
            }
        })
        .collect();
    let responses: Vec<Plane> = if d.data.is_empty() {
        Vec::new()
    } else {
        sigmas
            .par_iter()
            .map(|&sd| {
                let sp = sd * s.ppd;
                let c = blur_within(&d, &gaussian_kernel(sp, radius_3sigma(sp)), &spans);
                let k = gaussian_kernel(1.6 * sp, radius_3sigma(1.6 * sp));
                let su = blur_within(&d, &k, &spans);
                Plane {
                    width: d.width,
                    height: d.height,
                    data: c.data.iter().zip(&su.data).map(|(a, b)| a - b).collect(),
                }
            })
            .collect()
    };
    // image pixel i → window sample
    let at = |i: usize| (i / w - wy0) * ww + (i % w - wx0);
    let mut values = Vec::with_capacity(crossings.len());
    for c in crossings {
        let (i, j) = sides(c);
        let v = responses
            .iter()
            .map(|r| (0.5 * (r.data[at(i)] + r.data[at(j)])).abs() as f64)
            .fold(0.0, f64::max);
        values.push((v, c.length_deg as f64));
    }
    // row by row (the region lies inside the window: it is the crossings' box grown by
    // `reach`, the window that box grown by `reach + kr`)
    let mut map = vec![f32::NAN; w * h];
    map.par_chunks_mut(w.max(1))
        .enumerate()
        .filter(|(y, _)| (wy0..wy1).contains(y))
        .for_each(|(y, row)| {
            let (inside, base) = (&region[y * w..(y + 1) * w], (y - wy0) * ww);
            for (x, o) in row.iter_mut().enumerate() {
                if inside[x] {
                    let j = base + x - wx0;
                    *o = responses
                        .iter()
                        .map(|r| r.data[j].abs())
                        .fold(0.0, f32::max);
                }
            }
        });
    Perceptual {
        band: weighted(&values),
        sigmas_deg: sigmas,
        crossings: values.len(),
        map,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cube_root_is_the_f64_root_rounded_on_every_f32_of_its_range() {
        use rayon::prelude::*;
        let d = 6.0f32 / 29.0;
        let (lo, hi) = ((d * d * d).to_bits(), 1.0f32.to_bits());
        let differ = (lo..=hi)
            .into_par_iter()
            .filter(|&b| {
                let t = f32::from_bits(b);
                cube_root(t).to_bits() != ((t as f64).cbrt() as f32).to_bits()
            })
            .count();
        assert_eq!(differ, 0, "of {} values", hi - lo + 1);
        assert_eq!(cube_root(1.0), 1.0);
        assert_eq!(cube_root(0.125), 0.5);
    }

    /// A w×h image split at column `edge` into triangle 0 (left) and 1 (right), one object,
    /// depth 1, normals +z.
    struct Split {
        ids: Vec<u32>,
        obj: Vec<u32>,
        depth: Vec<f32>,
        normal: Vec<[f32; 3]>,
    }

    fn split(w: usize, h: usize, edge: usize) -> Split {
        Split {
            ids: (0..w * h).map(|i| (i % w >= edge) as u32).collect(),
            obj: vec![0; w * h],
            depth: vec![1.0; w * h],
            normal: vec![[0.0, 0.0, 1.0]; w * h],
        }
    }

    fn aovs(s: &Split, w: usize, h: usize) -> EdgeAovs<'_> {
        EdgeAovs {
            width: w,
            height: h,
            triangle_id: &s.ids,
            object_id: &s.obj,
            depth: &s.depth,
            normal: &s.normal,
        }
    }

    fn plane(w: usize, h: usize, f: impl Fn(f64) -> f64) -> Plane {
        // f of the pixel centre's x, relative to the boundary at x = 40
        Plane {
            width: w,
            height: h,
            data: (0..w * h)
                .map(|i| f((i % w) as f64 + 0.5 - 40.0) as f32)
                .collect(),
        }
    }

    #[test]
    fn a_kink_of_known_slope_change_is_measured_exactly() {
        let (w, h) = (80, 20);
        let sp = split(w, h, 40);
        let s = MachSettings::new(67.0);
        let c = crossings(&aovs(&sp, w, h), &s);
        assert_eq!(c.len(), h, "one crossing per row, all vertical edge");
        assert!(
            c.iter()
                .all(|c| c.axis == 0 && (c.normal_component - 1.0).abs() < 1e-6)
        );
        // slope 0.002 per px left, 0.006 right: J = 0.004 per px
        let kinked = plane(w, h, |x| 0.5 + if x < 0.0 { 0.002 * x } else { 0.006 * x });
        let smooth = plane(w, h, |x| 0.5 + 0.002 * x);
        for cr in &c {
            let j = kink(&kinked, &sp.ids, cr, 3).unwrap();
            assert!((j - 0.004).abs() < 1e-6, "{j}");
        }
        let g = geometric(&kinked, &smooth, &sp.ids, &c, &s);
        // κ = J·ppd/Ȳ, Ȳ = 0.5 at the edge: 0.004·67/0.5 = 0.536 per degree
        assert!((g.excess.mean - 0.536).abs() < 1e-3, "{:?}", g.excess);
        // lengths are stored in f32: 20 values of relative error 6e-8
        assert!((g.edge_length_deg - h as f64 / 67.0).abs() < 1e-7);
        // a straight ramp: only the f32 rounding of the samples (3e-8 at 0.5), amplified by
        // the extrapolating fit (×~5) and by ppd/Ȳ = 134: ~2e-5 per degree
        assert!(g.reference_mean < 1e-4, "{}", g.reference_mean);
        // against itself: nothing
        let z = geometric(&kinked, &kinked, &sp.ids, &c, &s);
        assert_eq!(z.excess.max, 0.0);
    }

    #[test]
    fn a_smooth_ramp_has_no_kink() {
        let (w, h) = (80, 10);
        let sp = split(w, h, 40);
        let s = MachSettings::new(67.0);
        let c = crossings(&aovs(&sp, w, h), &s);
        // C¹ smoothstep over 60 px centred on the boundary
        let smooth = plane(w, h, |x| {
            let t = ((x + 30.0) / 60.0).clamp(0.0, 1.0);
            0.2 + 0.6 * t * t * (3.0 - 2.0 * t)
        });
        let flat = plane(w, h, |_| 0.5);
        let g = geometric(&smooth, &flat, &sp.ids, &c, &s);
        // the quadratic fits leave the cubic term's error: |Y'''|·(fit span)² ≈ 7e-5·3²/6 per
        // px², times ppd/Ȳ: ≈ 1e-3 per degree, against 0.5 for a kink of the same ramp's slope
        assert!(g.excess.max < 5e-3, "{:?}", g.excess);
    }

    #[test]
    fn a_plain_step_scores_low_in_the_band_pass_and_a_kink_high() {
        let (w, h) = (80, 16);
        let sp = split(w, h, 40);
        let s = MachSettings::new(67.0);
        let c = crossings(&aovs(&sp, w, h), &s);
        let grey = plane(w, h, |_| 0.3);
        let step = plane(w, h, |x| if x < 0.0 { 0.25 } else { 0.35 });
        let kinked = plane(w, h, |x| 0.3 + if x < 0.0 { 0.0 } else { 0.004 * x });
        let ps = perceptual(&step, &grey, 1.0, &c, &s);
        let pk = perceptual(&kinked, &grey, 1.0, &c, &s);
        // the step's ΔL* is about 6.5; its band response at the edge cancels to rounding
        assert!(ps.band.mean < 1e-3, "{:?}", ps.band);
        assert!(pk.band.mean > 0.1, "{:?}", pk.band);
        assert_eq!(ps.crossings, h);
        // the map is defined near the edge and NaN far from it
        assert!(pk.map[8 * w + 40].is_finite());
    }

    #[test]
    fn the_band_filters_on_a_window_give_the_whole_image_values() {
        // a textured difference over a large image; one crossing near the middle, then the
        // same crossing with two more in opposite corners, which widen the window to the
        // whole image: the first crossing's map must not change by a bit
        let (w, h) = (400, 300);
        let s = MachSettings::new(67.0);
        let t = Plane {
            width: w,
            height: h,
            data: (0..w * h)
                .map(|i| {
                    0.3 + 0.2 * (((i % w) as f32 * 0.07).sin() * ((i / w) as f32 * 0.05).cos())
                })
                .collect(),
        };
        let r = plane(w, h, |_| 0.3);
        let c = |x, y| Crossing {
            x,
            y,
            axis: 0,
            normal_component: 1.0,
            length_deg: 0.01,
        };
        let one = perceptual(&t, &r, 1.0, &[c(200, 150)], &s);
        // crossings in two opposite corners: the window is the whole image
        let two = perceptual(&t, &r, 1.0, &[c(200, 150), c(2, 297), c(397, 1)], &s);
        let mut compared = 0;
        for i in 0..w * h {
            if one.map[i].is_finite() {
                assert_eq!(one.map[i].to_bits(), two.map[i].to_bits(), "pixel {i}");
                compared += 1;
            }
        }
        assert!(compared > 1000, "{compared}");
        assert!(two.band.max >= one.band.max);
        // no crossing: nothing is filtered, every map value NaN
        let none = perceptual(&t, &r, 1.0, &[], &s);
        assert!(none.map.iter().all(|v| v.is_nan()));
        assert_eq!(none.crossings, 0);
    }

    #[test]
    fn slanted_edges_get_their_normal_and_length() {
        // boundary x = 0.5·y + 20: normal ∝ (1, −0.5)
        let (w, h) = (60, 40);
        let ids: Vec<u32> = (0..w * h)
            .map(|i| ((i % w) as f64 + 0.5 > 0.5 * ((i / w) as f64 + 0.5) + 20.0) as u32)
            .collect();
        let sp = Split {
            ids,
            obj: vec![0; w * h],
            depth: vec![1.0; w * h],
            normal: vec![[0.0, 0.0, 1.0]; w * h],
        };
        let s = MachSettings::new(10.0);
        let c = crossings(&aovs(&sp, w, h), &s);
        let nx = 1.0 / (1.25f64).sqrt();
        assert!(c.iter().all(|c| c.axis == 0));
        for cr in &c {
            assert!((cr.normal_component as f64 - nx).abs() < 0.02, "{cr:?}");
        }
        let length: f64 = c.iter().map(|c| c.length_deg as f64).sum();
        // true length: 40 rows · √1.25 px, in degrees at 10 ppd
        let want = 40.0 * 1.25f64.sqrt() / 10.0;
        assert!((length - want).abs() < 0.03 * want, "{length} vs {want}");
    }

    #[test]
    fn silhouettes_and_creases_are_not_edges() {
        let (w, h) = (20, 4);
        let mut sp = split(w, h, 10);
        for y in 0..h {
            sp.depth[y * w + 12] = 2.0; // keeps 10|11, 12 is behind
            sp.normal[y * w + 15] = [1.0, 0.0, 0.0];
        }
        // make 12 and 15 their own triangles so they form crossings if eligible
        for y in 0..h {
            sp.ids[y * w + 12] = 2;
            sp.ids[y * w + 15] = 3;
        }
        let s = MachSettings::new(67.0);
        let c = crossings(&aovs(&sp, w, h), &s);
        assert!(c.iter().all(|c| c.x == 9), "{c:?}");
    }
}
