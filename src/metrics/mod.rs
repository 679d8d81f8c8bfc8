//! Error metrics between a test image and a reference.
//!
//! [`compare`] runs all of them: the pixel-wise statistics here (linear RGB, f64 over all
//! channels of all pixels unless it says per channel), [`ssim`] and [`flip`] on the displayed
//! images, and, when the AOVs are given, the [`mach`] band and [`specular`] measures: from
//! the test's own AOVs, or, for an image of another renderer, from the reference's alone
//! ([`outside`]).

pub mod filter;
pub mod flip;
pub mod mach;
pub mod named;
pub mod outside;
pub mod pair;
pub mod specular;
pub mod ssim;

use crate::image::{Aovs, Image};

/// The pixel-wise error statistics of one comparison.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PixelStats {
    /// `sqrt(mean((t − r)²))` over all channels.
    pub rmse: f64,
    /// `mean(|t − r|)`.
    pub mae: f64,
    /// `max |t − r|`, and the pixel `[x, y]` where it occurs (first in row order).
    pub max_abs: f64,
    /// Where `max_abs` is.
    pub max_at: [u32; 2],
    /// `10·log10(1 / MSE)` of the displayed images `clamp(scale·I, 0, 1)` (peak 1); `+∞`
    /// for identical images (serialized as `null`).
    pub psnr_db: f64,
    /// `10·log10(peak² / MSE)` of the linear images with `peak` = the reference's largest
    /// channel value (labelled "linear").
    pub psnr_linear_db: f64,
    /// pbrt's relative MSE: `mean((t − r)² / (r + 0.01)²)`.
    pub rel_mse: f64,
    /// RMSE per channel (R, G, B).
    pub rmse_rgb: [f64; 3],
    /// Pooled |t − r| over all channels: mean, median, p95, p99, max.
    pub abs_error: Pooled,
    /// Histogram of |t − r| (all channels): `counts[i]` values in `[edges[i], edges[i+1])`,
    /// log-spaced from 1e-7 to 1 (a first bin for [0, 1e-7), the last open above 1).
    pub histogram: Histogram,
}

/// Pooled statistics of a sample.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Pooled {
    /// Mean.
    pub mean: f64,
    /// Median (the lower middle value).
    pub median: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

/// A histogram with explicit bin edges.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Histogram {
    /// `counts.len() + 1` edges, increasing (the last is +∞).
    pub edges: Vec<f64>,
    /// Values per bin.
    pub counts: Vec<u64>,
}

/// Why two images cannot be compared.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CompareError {
    /// Different sizes.
    #[error("the images differ in size: test {test:?}, reference {reference:?}")]
    Size {
        /// Test image size.
        test: [u32; 2],
        /// Reference size.
        reference: [u32; 2],
    },
    /// AOVs of another size than the images.
    #[error("the {which} AOVs are {aov:?}, the images {image:?}")]
    AovSize {
        /// "test" or "reference".
        which: &'static str,
        /// AOV size.
        aov: [u32; 2],
        /// Image size.
        image: [u32; 2],
    },
    /// A NaN or Inf in an input (no metric of it means anything).
    #[error("the {which} image has a non-finite value at pixel ({x}, {y})")]
    NonFinite {
        /// "test" or "reference".
        which: &'static str,
        /// Column.
        x: u32,
        /// Row.
        y: u32,
    },
}

/// The order key of an f64: unsigned integers that sort as `f64::total_cmp` does.
fn order_key(v: f64) -> u64 {
    let b = v.to_bits();
    if b >> 63 == 1 { !b } else { b | 1 << 63 }
}

/// Histogram buckets of [`Pooled::of`]: the top 16 bits of the order key (sign, exponent
/// and 4 mantissa bits: 16 buckets per octave).
const BUCKET_SHIFT: u32 = 48;

impl Pooled {
    /// The pooled statistics of `values` (any order). Percentiles are the nearest-rank
    /// values `sorted[ceil(q·n) − 1]`, found exactly by a radix selection: one parallel
    /// pass counts the values per bucket of their top 16 bits, a second gathers the few
    /// buckets holding the wanted ranks, and a selection within each finishes. The mean
    /// sums fixed chunks in order, so every figure is the same for any thread count.
    pub fn of(values: &[f64]) -> Pooled {
        Pooled::from_fn(values.len(), |i| values[i])
    }

    /// [`Pooled::of`] the `n` values `value(0)`, …, `value(n − 1)`, without storing them
    /// (each is computed two or three times; `value` must be cheap and pure).
    pub fn from_fn(n: usize, value: impl Fn(usize) -> f64 + Sync) -> Pooled {
        use rayon::prelude::*;
        if n == 0 {
            return Pooled {
                mean: 0.0,
                median: 0.0,
                p95: 0.0,
                p99: 0.0,
                max: 0.0,
            };
        }
        const CHUNK: usize = 1 << 15;
        let buckets = 1usize << (64 - BUCKET_SHIFT);
        let chunks = n.div_ceil(CHUNK);
        // one pass: each chunk's sum and max (combined in chunk order), and the bucket
        // counts (integers: any order gives the same)
        let (sums, counts) = (0..chunks)
            .into_par_iter()
            .fold(
                || (Vec::new(), vec![0u32; buckets]),
                |(mut sums, mut h): (Vec<(usize, f64, f64)>, Vec<u32>), c| {
                    let (mut s, mut m) = (0.0, f64::NEG_INFINITY);
                    for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                        let v = value(i);
                        s += v;
                        m = m.max(v);
                        h[(order_key(v) >> BUCKET_SHIFT) as usize] += 1;
                    }
                    sums.push((c, s, m));
                    (sums, h)
                },
            )
            .reduce(
                || (Vec::new(), vec![0u32; buckets]),
                |(mut sa, mut ha), (sb, hb)| {
                    sa.extend(sb);
                    for (x, y) in ha.iter_mut().zip(&hb) {
                        *x += y;
                    }
                    (sa, ha)
                },
            );
        let mut sums = sums;
        sums.sort_by_key(|s| s.0);
        let mean = sums.iter().map(|s| s.1).sum::<f64>() / n as f64;
        let max = sums.iter().map(|s| s.2).fold(f64::NEG_INFINITY, f64::max);
        let rank = |q: f64| ((q * n as f64).ceil() as usize).clamp(1, n) - 1;
        // the bucket holding rank k, and k's rank inside it
        let locate = |k: usize| {
            let mut below = 0usize;
            for (b, &c) in counts.iter().enumerate() {
                if below + c as usize > k {
                    return (b as u64, k - below);
                }
                below += c as usize;
            }
            unreachable!("k < n")
        };
        let wanted = [rank(0.5), rank(0.95), rank(0.99)].map(locate);
        // one more pass gathers the values of the (at most three) buckets wanted
        let targets = wanted.map(|w| w.0);
        let gathered: Vec<[Vec<f64>; 3]> = (0..chunks)
            .into_par_iter()
            .map(|c| {
                let mut g: [Vec<f64>; 3] = Default::default();
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    let v = value(i);
                    let b = order_key(v) >> BUCKET_SHIFT;
                    for (t, out) in targets.iter().zip(&mut g) {
                        if *t == b {
                            out.push(v);
                        }
                    }
                }
                g
            })
            .collect();
        let mut gathered: Vec<Vec<f64>> = (0..3)
            .map(|k| gathered.iter().flat_map(|g| g[k].iter().copied()).collect())
            .collect();
        let [median, p95, p99] = [0, 1, 2].map(|i| {
            let (_, k) = wanted[i];
            *gathered[i].select_nth_unstable_by(k, f64::total_cmp).1
        });
        Pooled {
            mean,
            median,
            p95,
            p99,
            max,
        }
    }
}

fn check(test: &Image, reference: &Image) -> Result<(), CompareError> {
    if (test.width, test.height) != (reference.width, reference.height) {
        return Err(CompareError::Size {
            test: [test.width, test.height],
            reference: [reference.width, reference.height],
        });
    }
    use rayon::prelude::*;
    for (which, im) in [("test", test), ("reference", reference)] {
        // the first such pixel in row order: the first chunk holding one, found in
        // parallel by a branch-free test of every exponent (vector code), then the pixel
        // inside it
        const CHUNK: usize = 4096;
        let bad = |v: &f32| v.to_bits() & 0x7fff_ffff >= 0x7f80_0000;
        if let Some(i) = im
            .pixels
            .par_chunks(CHUNK)
            .position_first(|c| c.as_flattened().iter().fold(false, |any, v| any | bad(v)))
            .and_then(|c| {
                let chunk = &im.pixels[c * CHUNK..];
                let within = chunk.iter().position(|p| p.iter().any(bad))?;
                Some(c * CHUNK + within)
            })
        {
            let w = im.width as usize;
            return Err(CompareError::NonFinite {
                which,
                x: (i % w) as u32,
                y: (i / w) as u32,
            });
        }
    }
    Ok(())
}

/// The pixel-wise statistics of `test` against `reference` (same size, finite), the
/// tone-mapped PSNR on `clamp(I, 0, 1)`.
pub fn pixel_stats(test: &Image, reference: &Image) -> Result<PixelStats, CompareError> {
    pixel_stats_displayed(test, reference, 1.0)
}

/// Partial sums of one band of pixels.
#[derive(Default)]
struct Sums {
    se: f64,
    se_tone: f64,
    rel: f64,
    abs: f64,
    se_rgb: [f64; 3],
    max_abs: f64,
    max_i: usize,
    peak: f64,
    counts: [u64; HISTOGRAM_BINS],
}

/// Log-spaced bins: [0, 1e-7), [1e-7, 1e-6), …, [0.1, 1), [1, ∞).
const HISTOGRAM_BINS: usize = 9;

/// [`pixel_stats`] with the tone-mapped PSNR on `clamp(scale·I, 0, 1)` (the display).
/// Bands of 4096 pixels are summed in parallel and combined in order: the same sums for
/// any thread count.
pub fn pixel_stats_displayed(
    test: &Image,
    reference: &Image,
    scale: f32,
) -> Result<PixelStats, CompareError> {
    check(test, reference)?;
    Ok(pixel_stats_checked(test, reference, scale))
}

/// [`pixel_stats_displayed`] of images [`check`]ed already.
fn pixel_stats_checked(test: &Image, reference: &Image, scale: f32) -> PixelStats {
    use rayon::prelude::*;
    let n = test.pixels.len();
    const BAND: usize = 4096;
    let scale = scale as f64;
    let edges: Vec<f64> = std::iter::once(0.0)
        .chain((-7..=0).map(|e| 10f64.powi(e)))
        .chain(std::iter::once(f64::INFINITY))
        .collect();
    let inner: [f64; HISTOGRAM_BINS - 1] = std::array::from_fn(|i| edges[i + 1]);
    let parts: Vec<Sums> = test
        .pixels
        .par_chunks(BAND)
        .enumerate()
        .map(|(band, tp)| {
            let mut s = Sums::default();
            let start = band * BAND;
            let pixels = tp.iter().zip(&reference.pixels[start..]);
            for (j, (t, r)) in pixels.enumerate() {
                for k in 0..3 {
                    let (t, r) = (t[k] as f64, r[k] as f64);
                    let d = t - r;
                    s.se += d * d;
                    s.se_rgb[k] += d * d;
                    let dt = (scale * t).clamp(0.0, 1.0) - (scale * r).clamp(0.0, 1.0);
                    s.se_tone += dt * dt;
                    s.rel += d * d / ((r + 0.01) * (r + 0.01));
                    s.peak = s.peak.max(r);
                    let a = d.abs();
                    if a > s.max_abs {
                        (s.max_abs, s.max_i) = (a, start + j);
                    }
                    s.abs += a;
                    // the number of inner edges at or below `a` (a branch-free count: a
                    // binary search mispredicts on every sample of a noisy error)
                    let bin = inner.iter().map(|&e| (e <= a) as usize).sum::<usize>();
                    s.counts[bin] += 1;
                }
            }
            s
        })
        .collect();
    let mut t = Sums::default();
    for p in &parts {
        t.se += p.se;
        t.se_tone += p.se_tone;
        t.rel += p.rel;
        t.abs += p.abs;
        for k in 0..3 {
            t.se_rgb[k] += p.se_rgb[k];
        }
        if p.max_abs > t.max_abs {
            (t.max_abs, t.max_i) = (p.max_abs, p.max_i);
        }
        t.peak = t.peak.max(p.peak);
        for (c, q) in t.counts.iter_mut().zip(&p.counts) {
            *c += q;
        }
    }
    let count = (n * 3).max(1) as f64;
    let mse = t.se / count;
    let psnr = |peak2: f64, mse: f64| {
        if mse == 0.0 {
            f64::INFINITY
        } else {
            10.0 * (peak2 / mse).log10()
        }
    };
    let w = test.width as usize;
    PixelStats {
        rmse: mse.sqrt(),
        mae: t.abs / count,
        max_abs: t.max_abs,
        max_at: [(t.max_i % w.max(1)) as u32, (t.max_i / w.max(1)) as u32],
        psnr_db: psnr(1.0, t.se_tone / count),
        psnr_linear_db: psnr(t.peak * t.peak, mse),
        rel_mse: t.rel / count,
        rmse_rgb: t.se_rgb.map(|s| (s / n.max(1) as f64).sqrt()),
        // |t − r| recomputed where needed rather than stored (n·3 f64s: 50 MB at 1080p)
        abs_error: Pooled::from_fn(n * 3, |i| {
            let (p, k) = (i / 3, i % 3);
            (test.pixels[p][k] as f64 - reference.pixels[p][k] as f64).abs()
        }),
        histogram: Histogram {
            edges,
            counts: t.counts.to_vec(),
        },
    }
}

/// What a comparison reads besides the two images.
#[derive(Clone, Copy, Debug)]
pub struct CompareInputs<'a> {
    /// The test's AOVs (with them the Mach measures use the test's own edges and the
    /// specular measures its own specular term).
    pub test_aovs: Option<&'a Aovs>,
    /// The reference's AOVs (its normals decide what is a crease; alone, without the test's,
    /// they give the Mach measures at the reference's edges and the specular measures of an
    /// estimated test specular term: see [`outside`]).
    pub reference_aovs: Option<&'a Aovs>,
    /// The test renderer's image of the same scene with `model = "lambert"` (no specular
    /// term): without the test's AOVs, the highlight measures then take `test − this`,
    /// exact for shading linear in the terms, instead of an estimate.
    pub test_lambert: Option<&'a Image>,
    /// The display transform before the display-referred metrics (PSNR, SSIM, FLIP, the
    /// perceptual Mach measure): multiply by this, then clamp to [0, 1].
    pub display_scale: f32,
    /// Pixels per degree of the viewing condition.
    pub ppd: f64,
    /// The kink excess (contrast per degree) above which an edge counts in the Mach
    /// measure's `fraction_above` ([`mach::DEFAULT_KINK_THRESHOLD`] by default).
    pub kink_threshold: f64,
}

/// Where the Mach measures found the mesh's interior edges.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case", tag = "from")]
pub enum EdgeSource {
    /// The test's own triangle ids, object ids and depth.
    TestAovs,
    /// The reference's (the test has no AOVs): pixels where the test's silhouette disagrees
    /// with the reference's are excluded ([`outside::reference_edges`]).
    ReferenceAovs {
        /// Pixels excluded.
        silhouette_mismatch_pixels: usize,
        /// The background colour the test's silhouette was judged against (None: the
        /// reference has no background pixel, and no pixel was excluded).
        background: Option<[f32; 3]>,
    },
}

/// The two Mach band measures.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Mach {
    /// Where the edges came from.
    pub edges: EdgeSource,
    /// Settings used.
    pub settings: mach::MachSettings,
    /// The kink measure.
    pub geometric: mach::Geometric,
    /// The band-pass measure.
    pub perceptual: mach::Perceptual,
}

/// Every figure of one comparison.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Comparison {
    /// Image size.
    pub size: [u32; 2],
    /// Display scale used.
    pub display_scale: f32,
    /// Pixel-wise statistics (linear).
    pub pixel: PixelStats,
    /// SSIM on displayed luminance.
    pub ssim: ssim::Ssim,
    /// FLIP on the displayed sRGB images.
    pub flip: flip::Flip,
    /// With the test's or the reference's AOVs.
    pub mach: Option<Mach>,
    /// With the reference's AOVs (an estimate without the test's: `specular.estimate`).
    pub specular: Option<specular::Specular>,
    /// The signed luminance difference `Y_test − Y_ref` per pixel (for heatmaps).
    #[serde(skip)]
    pub signed: Vec<f32>,
    /// `max_c |t_c − r_c|` per pixel.
    #[serde(skip)]
    pub absolute: Vec<f32>,
}

/// The formulas written beside the figures in every JSON output.
pub const FORMULAS: &[(&str, &str)] = &[
    (
        "rmse",
        "sqrt(mean over pixels and channels of (t - r)^2), linear",
    ),
    (
        "psnr_db",
        "10 log10(1 / MSE) of the displayed images clamped to [0,1]",
    ),
    ("psnr_linear_db", "10 log10(max(ref)^2 / MSE), linear"),
    (
        "rel_mse",
        "mean((t - r)^2 / (r + 0.01)^2), linear (pbrt-v4 MRSE)",
    ),
    ("ssim", ssim::SSIM_INPUT),
    (
        "flip",
        "LDR-FLIP (nv-flip) of the displayed images, sRGB-encoded to 8 bits",
    ),
    (
        "mach.geometric",
        "edge-length-weighted max(|kappa_test| - |kappa_ref|, 0), kappa = slope jump across the edge * ppd / Y, per degree",
    ),
    (
        "mach.perceptual",
        "max over DoG scales of |(G_s - G_1.6s) * (L*_test - L*_ref)| at interior edges, Delta L*",
    ),
    (
        "specular",
        "regions: components of S_ref >= 0.1 max S_ref dilated 0.05 deg; missed: energy ratio < 0.1",
    ),
    ("specular.estimate", outside::SPECULAR_ESTIMATE),
    ("specular.test-minus-lambert", outside::TEST_MINUS_LAMBERT),
    (
        "mach.edges.reference-aovs",
        "edges where the reference's triangle ids change; pixels where the test's silhouette disagrees (background within 2/255 of B on one side only) excluded",
    ),
];

/// The Mach measures at the test's edges (its AOVs) or the reference's (the reference's
/// AOVs alone, silhouette mismatches excluded); None without either.
fn mach_measures(
    test: &Image,
    yt: &filter::Plane,
    yr: &filter::Plane,
    inputs: &CompareInputs,
    outside_edges: Option<&outside::ReferenceEdges>,
) -> Option<Mach> {
    let edge_aovs = inputs.test_aovs.or(inputs.reference_aovs)?;
    let (ids, edges) = match (inputs.test_aovs, outside_edges) {
        (None, Some(e)) => (
            &e.triangle_id[..],
            EdgeSource::ReferenceAovs {
                silhouette_mismatch_pixels: e.mismatched,
                background: e.background,
            },
        ),
        _ => (&edge_aovs.triangle_id[..], EdgeSource::TestAovs),
    };
    let settings = mach::MachSettings {
        kink_threshold: inputs.kink_threshold,
        ..mach::MachSettings::new(inputs.ppd)
    };
    let crossings = mach::crossings(
        &mach::EdgeAovs {
            width: test.width as usize,
            height: test.height as usize,
            triangle_id: ids,
            object_id: &edge_aovs.object_id,
            depth: &edge_aovs.depth,
            normal: &inputs.reference_aovs.unwrap_or(edge_aovs).normal.pixels,
        },
        &settings,
    );
    let scale = inputs.display_scale;
    let (geometric, perceptual) = rayon::join(
        || mach::geometric(yt, yr, ids, &crossings, &settings),
        || mach::perceptual(yt, yr, scale, &crossings, &settings),
    );
    Some(Mach {
        edges,
        settings,
        geometric,
        perceptual,
    })
}

/// The specular measures: of the test's specular AOV, or, without it, of the test minus its
/// `lambert` image, or of the estimate [`outside::specular_estimate`] (labelled); None
/// without the reference's AOVs.
fn specular_measures(
    test: &Image,
    inputs: &CompareInputs,
    outside_edges: Option<&outside::ReferenceEdges>,
) -> Option<specular::Specular> {
    use specular::Source;
    let r = inputs.reference_aovs?;
    let floor = outside::spurious_floor(r);
    let of = |s: &Image, source: Source| {
        let mut m = specular::Specular {
            source,
            estimated: source == Source::Estimate,
            ..specular::specular_above(s, &r.specular, inputs.ppd, floor)
        };
        m.unreliable = m.unreliable_because();
        m
    };
    Some(match (inputs.test_aovs, inputs.test_lambert) {
        (Some(t), _) => specular::specular(&t.specular, &r.specular, inputs.ppd),
        (None, Some(l)) => of(&outside::minus(test, l), Source::TestMinusLambert),
        (None, None) => of(
            &outside::specular_estimate(test, r, outside_edges.map(|e| &e.excluded[..])),
            Source::Estimate,
        ),
    })
}

/// The images finite and of one size, and the AOVs of that size.
fn check_inputs(
    test: &Image,
    reference: &Image,
    inputs: &CompareInputs,
) -> Result<(), CompareError> {
    check(test, reference)?;
    let (w, h) = (test.width as usize, test.height as usize);
    for (which, a) in [
        ("test", inputs.test_aovs),
        ("reference", inputs.reference_aovs),
    ] {
        if let Some(a) = a {
            if (a.depth.len(), a.specular.width, a.specular.height)
                != (w * h, test.width, test.height)
            {
                return Err(CompareError::AovSize {
                    which,
                    aov: [a.specular.width, a.specular.height],
                    image: [test.width, test.height],
                });
            }
        }
    }
    Ok(())
}

/// The Mach measures alone of [`compare`] (None without AOVs): e.g. of the reference
/// stored as a test image is, the floor its storage puts under the figures.
pub fn mach_only(
    test: &Image,
    reference: &Image,
    inputs: &CompareInputs,
) -> Result<Option<Mach>, CompareError> {
    check_inputs(test, reference, inputs)?;
    let outside_edges = match (inputs.test_aovs, inputs.reference_aovs) {
        (None, Some(r)) => Some(outside::reference_edges(test, reference, r)),
        _ => None,
    };
    let (yt, yr) = rayon::join(
        || filter::Plane::luminance(test),
        || filter::Plane::luminance(reference),
    );
    Ok(mach_measures(
        test,
        &yt,
        &yr,
        inputs,
        outside_edges.as_ref(),
    ))
}

/// Compares `test` with `reference`: every metric the inputs allow.
pub fn compare(
    test: &Image,
    reference: &Image,
    inputs: &CompareInputs,
) -> Result<Comparison, CompareError> {
    check_inputs(test, reference, inputs)?;
    let scale = inputs.display_scale;
    // an image without AOVs: the reference's edges, with the test's own silhouette
    let outside_edges = match (inputs.test_aovs, inputs.reference_aovs) {
        (None, Some(r)) => Some(outside::reference_edges(test, reference, r)),
        _ => None,
    };
    let outside_edges = outside_edges.as_ref();
    let (yt, yr) = rayon::join(
        || filter::Plane::luminance(test),
        || filter::Plane::luminance(reference),
    );
    let (pixel, ((ssim, flip), (mach, specular))) = rayon::join(
        || pixel_stats_checked(test, reference, scale),
        || {
            rayon::join(
                || {
                    rayon::join(
                        || {
                            let shown = |p: &filter::Plane| p.map(|v| (v * scale).clamp(0.0, 1.0));
                            ssim::ssim(&shown(&yt), &shown(&yr))
                        },
                        || flip::flip(test, reference, scale, inputs.ppd),
                    )
                },
                || {
                    rayon::join(
                        || mach_measures(test, &yt, &yr, inputs, outside_edges),
                        || specular_measures(test, inputs, outside_edges),
                    )
                },
            )
        },
    );
    // (in parallel: after the join, a serial pass would leave a core idle)
    use rayon::prelude::*;
    let signed = yt
        .data
        .par_iter()
        .zip(&yr.data)
        .map(|(a, b)| a - b)
        .collect();
    let absolute = test
        .pixels
        .par_iter()
        .zip(&reference.pixels)
        .map(|(t, r)| (0..3).map(|k| (t[k] - r[k]).abs()).fold(0.0, f32::max))
        .collect();
    Ok(Comparison {
        size: [test.width, test.height],
        display_scale: scale,
        pixel,
        ssim,
        flip,
        mach,
        specular,
        signed,
        absolute,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn im(w: u32, h: u32, f: impl Fn(usize) -> [f32; 3]) -> Image {
        Image {
            width: w,
            height: h,
            pixels: (0..(w * h) as usize).map(f).collect(),
        }
    }

    #[test]
    fn identical_images_have_zero_error_and_infinite_psnr() {
        let a = im(7, 5, |i| [i as f32 * 0.01, 0.5, 1.5]);
        let s = pixel_stats(&a, &a).unwrap();
        assert_eq!((s.rmse, s.mae, s.max_abs, s.rel_mse), (0.0, 0.0, 0.0, 0.0));
        assert_eq!(s.psnr_db, f64::INFINITY);
        assert_eq!(s.psnr_linear_db, f64::INFINITY);
        assert_eq!(s.histogram.counts[0], 7 * 5 * 3);
    }

    #[test]
    fn a_constant_offset_is_rmse_and_mae() {
        // δ = 0.125 is exact in f32, so the closed forms hold to the last bit
        let a = im(8, 4, |i| [0.25 + (i % 3) as f32 * 0.125, 0.5, 0.25]);
        let b = im(8, 4, |i| a.pixels[i].map(|v| v + 0.125));
        let s = pixel_stats(&b, &a).unwrap();
        assert_eq!(s.rmse, 0.125);
        assert_eq!(s.mae, 0.125);
        assert_eq!(s.max_abs, 0.125);
        assert_eq!(s.rmse_rgb, [0.125; 3]);
        // every value ≤ 1 after the offset: PSNR = 10·log10(1/δ²) = 18.0618 dB
        assert!((s.psnr_db - 10.0 * (1.0 / 0.015625f64).log10()).abs() < 1e-12);
        assert_eq!(s.abs_error.median, 0.125);
        assert_eq!(s.abs_error.p99, 0.125);
    }

    #[test]
    fn percentiles_relmse_and_the_worst_pixel() {
        let r = im(10, 10, |_| [0.09, 0.09, 0.09]);
        let t = im(10, 10, |i| {
            if i == 37 {
                [0.19, 0.09, 0.09]
            } else {
                [0.09; 3]
            }
        });
        let s = pixel_stats(&t, &r).unwrap();
        assert_eq!(s.max_at, [7, 3]);
        assert!((s.max_abs - 0.1).abs() < 1e-7);
        // one of 300 values: (0.1/0.1)² / 300
        assert!((s.rel_mse - 1.0 / 300.0).abs() < 1e-6, "{}", s.rel_mse);
        assert_eq!(s.abs_error.p99, 0.0, "299 of 300 values are 0");
        assert!((s.abs_error.max - 0.1).abs() < 1e-7);
        assert_eq!(s.histogram.counts.iter().sum::<u64>(), 300);
    }

    #[test]
    fn the_histogram_counts_each_error_in_its_decade() {
        // errors just below, at and just above every decade edge, and 0 and 5: the bin of
        // |d| counted independently as the number of decades 10^e (e = −7..0) at or below it
        let mut errs = vec![0.0f32, 5.0];
        for e in -7..=0 {
            let v = 10f32.powi(e);
            errs.extend([v * 0.999, v, v * 1.001]);
        }
        let r = im(errs.len() as u32, 1, |_| [0.0; 3]);
        let t = im(errs.len() as u32, 1, |i| [errs[i], -errs[i], 0.0]);
        let s = pixel_stats(&t, &r).unwrap();
        let mut want = vec![0u64; HISTOGRAM_BINS];
        for (p, q) in t.pixels.iter().zip(&r.pixels) {
            for k in 0..3 {
                let a = (p[k] as f64 - q[k] as f64).abs();
                let decades = (-7..=0).filter(|&e| 10f64.powi(e) <= a).count();
                want[decades] += 1;
            }
        }
        assert_eq!(s.histogram.counts, want);
        assert!(want.iter().all(|&c| c >= 2), "every bin is tried: {want:?}");
    }

    #[test]
    fn pooled_percentiles_are_the_nearest_ranks_of_the_sorted_values() {
        // a shuffled 1..=1000: rank ceil(q·n) is the value itself
        let v: Vec<f64> = (1..=1000).map(|i| ((i * 617) % 1000 + 1) as f64).collect();
        let p = Pooled::of(&v);
        assert_eq!(
            (p.median, p.p95, p.p99, p.max),
            (500.0, 950.0, 990.0, 1000.0)
        );
        assert_eq!(p.mean, 500.5);
        let p = Pooled::of(&[3.0]);
        assert_eq!((p.median, p.p95, p.p99, p.max), (3.0, 3.0, 3.0, 3.0));
    }

    #[test]
    fn radix_selection_equals_sorting() {
        // spread over many octaves, with ties, zeros, negatives and a crowded bucket
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for n in [1usize, 2, 3, 7, 100, 4097, 100_000] {
            let v: Vec<f64> = (0..n)
                .map(|i| match next() % 5 {
                    0 => 0.0,
                    1 => 0.25,
                    2 => -((next() % 1000) as f64) * 1e-3,
                    3 => 0.25 + (next() % 64) as f64 * 1e-17,
                    _ => f64::from_bits(next() >> 2) * 1e-300 + (i as f64) * 1e-9,
                })
                .collect();
            let mut sorted = v.clone();
            sorted.sort_by(f64::total_cmp);
            let at = |q: f64| sorted[((q * n as f64).ceil() as usize).clamp(1, n) - 1];
            let p = Pooled::of(&v);
            assert_eq!(p.median.to_bits(), at(0.5).to_bits(), "n = {n}");
            assert_eq!(p.p95.to_bits(), at(0.95).to_bits(), "n = {n}");
            assert_eq!(p.p99.to_bits(), at(0.99).to_bits(), "n = {n}");
            assert_eq!(p.max, sorted[n - 1]);
        }
    }

    #[test]
    fn mismatched_or_non_finite_inputs_are_refused() {
        let a = im(4, 4, |_| [0.5; 3]);
        let b = im(4, 3, |_| [0.5; 3]);
        assert!(matches!(
            pixel_stats(&a, &b),
            Err(CompareError::Size { .. })
        ));
        let c = im(4, 4, |i| {
            if i == 6 {
                [f32::NAN, 0.0, 0.0]
            } else {
                [0.5; 3]
            }
        });
        assert_eq!(
            pixel_stats(&c, &a),
            Err(CompareError::NonFinite {
                which: "test",
                x: 2,
                y: 1
            })
        );
        // across the parallel search's chunks (4096 pixels): the first bad pixel in row
        // order, whichever chunk a worker reaches first, and every kind of non-finite value
        let (w, h) = (100u32, 130u32);
        for (bad, first) in [
            (vec![(9000, f32::INFINITY), (5000, f32::NAN)], 5000),
            (vec![(12999, f32::NEG_INFINITY)], 12999),
            (vec![(4095, -f32::NAN), (4096, f32::INFINITY)], 4095),
        ] {
            let t = im(w, h, |i| match bad.iter().find(|b| b.0 == i) {
                Some(&(_, v)) => [0.5, 0.5, v],
                None => [0.5; 3],
            });
            let r = im(w, h, |_| [0.5; 3]);
            assert_eq!(
                pixel_stats(&t, &r),
                Err(CompareError::NonFinite {
                    which: "test",
                    x: first % w,
                    y: first / w
                })
            );
            assert_eq!(
                pixel_stats(&r, &t).unwrap_err(),
                CompareError::NonFinite {
                    which: "reference",
                    x: first % w,
                    y: first / w
                }
            );
        }
        // the largest finite values pass
        let big = im(w, h, |_| [f32::MAX, -f32::MAX, 0.0]);
        assert!(pixel_stats(&big, &big).is_ok());
    }
}
