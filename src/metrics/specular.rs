//! Highlight (specular) error: how much of each highlight a shading model keeps, where and
//! in what shape.
//!
//! On the luminance `S` of the specular term (the `specular` AOV, exact by the scene
//! equation's decomposition): the highlight regions are the 8-connected components of
//! `S_ref ≥ τ·max S_ref` (τ = 0.1) after a dilation by `0.05°·ppd` pixels (so a slightly
//! shifted test highlight still falls inside). Per region, and over the whole image:
//! - energy ratio `E = ΣS_test / ΣS_ref`, peak ratio `P = max S_test / max S_ref`;
//! - centroids `c = Σ p·S(p) / Σ S(p)`; the shift `|c_test − c_ref|` in pixels, degrees
//!   (÷ ppd) and relative to the reference highlight's size (÷ √λ₁);
//! - **missed**: `E < 0.1`; **spurious**: a component of `S_test ≥ τ·max S_ref` that
//!   touches no region;
//! - shape from the image moments of `w = max(S − τ·max_region S, 0)`:
//!   `Σ = [[μ20, μ11], [μ11, μ02]]/μ00`, `λ1,2 = (Σ11 + Σ22)/2 ± √(((Σ11 − Σ22)/2)² + Σ12²)`,
//!   aspect `√(λ1/λ2)`, orientation `θ = ½·atan2(2μ11, μ20 − μ02)` (degrees, x right, y
//!   down).

use super::filter::{LUMINANCE, components, dilate};
use crate::image::Image;

/// The threshold τ of a highlight, relative to the reference's largest specular luminance.
pub const THRESHOLD: f64 = 0.1;
/// A reference highlight is missed when the test keeps less than this share of its energy.
pub const MISSED_BELOW: f64 = 0.1;
/// The dilation of the highlight regions, degrees.
pub const DILATION_DEG: f64 = 0.05;

/// Shape of one highlight.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Shape {
    /// The energy-weighted centroid `Σ p·S(p) / Σ S(p)` over the region, `[x, y]` in pixels
    /// (pixel centres at +0.5): the test's and the reference's are `centroid_shift_px` apart.
    pub centroid: [f64; 2],
    /// `√(λ1/λ2)` (∞, serialized null, for a highlight one pixel thin).
    pub aspect: f64,
    /// Orientation of the long axis, degrees in (−90, 90], x right, y down.
    pub orientation_deg: f64,
    /// `√λ1`, the long semi-axis scale in pixels.
    pub size_px: f64,
}

/// One reference highlight and what the test made of it.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Highlight {
    /// Pixels in the (dilated) region.
    pub pixels: usize,
    /// Reference energy `ΣS_ref` over the region.
    pub reference_energy: f64,
    /// `ΣS_test / ΣS_ref` over the region.
    pub energy_ratio: f64,
    /// `max S_test / max S_ref` over the region.
    pub peak_ratio: f64,
    /// Reference shape.
    pub reference: Shape,
    /// Test shape (None when the test has no specular light in the region).
    pub test: Option<Shape>,
    /// `|c_test − c_ref|` in pixels.
    pub centroid_shift_px: Option<f64>,
    /// The shift in degrees.
    pub centroid_shift_deg: Option<f64>,
    /// The shift over the reference size `√λ1`.
    pub centroid_shift_relative: Option<f64>,
    /// Energy ratio below 0.1.
    pub missed: bool,
}

/// The specular comparison of a test image against the reference.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Specular {
    /// RMSE of the specular RGB images (all channels).
    pub rmse: f64,
    /// `ΣS_test / ΣS_ref` over the image (None when the reference has no specular light).
    pub energy_ratio: Option<f64>,
    /// `max S_test / max S_ref`.
    pub peak_ratio: Option<f64>,
    /// Reference highlights, largest energy first.
    pub highlights: Vec<Highlight>,
    /// Per pixel, the index into `highlights` of the region it lies in (`u32::MAX`: none);
    /// empty when there are no highlights. For the viewer's region map.
    #[serde(skip)]
    pub regions: Vec<u32>,
    /// How many of them the test missed.
    pub missed: usize,
    /// Test highlights outside every reference region.
    pub spurious: usize,
    /// Pixels per degree used for the degree figures.
    pub ppd: f64,
    /// Where the test's specular term came from.
    pub source: Source,
    /// True when the figures are estimates (`source` = `estimate`): label them so.
    pub estimated: bool,
    /// Why an estimate cannot be trusted, if it cannot (see [`Specular::unreliable_because`]):
    /// its figures are then reported and judge nothing (`verify` skips `missed`).
    pub unreliable: Option<String>,
}

impl Specular {
    /// Why the figures of an estimate from the beauty alone cannot be trusted: a negative
    /// energy, over the image or in a highlight, which no specular term has, means the
    /// test's other terms are not the reference's (an exposure, a light, a material) and the
    /// residual measures that, not the highlights. None for a measured specular term.
    pub fn unreliable_because(&self) -> Option<String> {
        if !self.estimated {
            return None;
        }
        if let Some(e) = self.energy_ratio.filter(|e| *e < 0.0) {
            return Some(format!(
                "the estimated specular energy is negative (ratio {e:.3}): the test's other \
                 terms differ from the reference's (an exposure, a light, a material)"
            ));
        }
        let neg = self
            .highlights
            .iter()
            .filter(|h| h.energy_ratio < 0.0)
            .count();
        (neg > 0).then(|| {
            format!(
                "{neg} of {} highlights have a negative estimated energy: the test's other \
                 terms differ from the reference's there",
                self.highlights.len()
            )
        })
    }
}

/// Where a comparison took the test's specular term from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Source {
    /// The test's specular AOV.
    TestAov,
    /// The test minus the same renderer's image with `model = "lambert"` (no specular term):
    /// exact for shading linear in the terms (see `metrics::outside`).
    TestMinusLambert,
    /// The test minus the reference's other terms: an estimate (see `metrics::outside`).
    Estimate,
}

fn lum(im: &Image) -> Vec<f64> {
    use rayon::prelude::*;
    im.pixels
        .par_iter()
        .map(|p| (0..3).map(|k| LUMINANCE[k] as f64 * p[k] as f64).sum())
        .collect()
}

/// Moments of `w = max(S − floor, 0)` over the pixels `members`.
fn shape(s: &[f64], w: usize, members: &[usize], floor: f64) -> Option<Shape> {
    let (mut m0, mut mx, mut my) = (0.0, 0.0, 0.0);
    for &i in members {
        let v = (s[i] - floor).max(0.0);
        m0 += v;
        mx += v * ((i % w) as f64 + 0.5);
        my += v * ((i / w) as f64 + 0.5);
    }
    if m0 <= 0.0 {
        return None;
    }
    let (cx, cy) = (mx / m0, my / m0);
    let (mut m20, mut m02, mut m11) = (0.0, 0.0, 0.0);
    for &i in members {
        let v = (s[i] - floor).max(0.0);
        let (dx, dy) = ((i % w) as f64 + 0.5 - cx, (i / w) as f64 + 0.5 - cy);
        m20 += v * dx * dx;
        m02 += v * dy * dy;
        m11 += v * dx * dy;
    }
    let (a, b, c) = (m20 / m0, m02 / m0, m11 / m0);
    let root = (((a - b) / 2.0).powi(2) + c * c).sqrt();
    let (l1, l2) = ((a + b) / 2.0 + root, (a + b) / 2.0 - root);
    Some(Shape {
        centroid: [cx, cy],
        aspect: if l2 > 0.0 {
            (l1 / l2).sqrt()
        } else {
            f64::INFINITY
        },
        orientation_deg: 0.5 * (2.0 * m11).atan2(m20 - m02).to_degrees(),
        size_px: l1.max(0.0).sqrt(),
    })
}

/// The energy-weighted centroid of `s` over `members`.
fn centroid(s: &[f64], w: usize, members: &[usize]) -> Option<[f64; 2]> {
    let (mut m0, mut mx, mut my) = (0.0, 0.0, 0.0);
    for &i in members {
        m0 += s[i];
        mx += s[i] * ((i % w) as f64 + 0.5);
        my += s[i] * ((i / w) as f64 + 0.5);
    }
    (m0 > 0.0).then(|| [mx / m0, my / m0])
}

/// The highlight of region `m` (its pixels' indices): energies, peaks, shapes and the
/// centroid shift of the test's specular luminance `st` against the reference's `sr`.
fn highlight(sr: &[f64], st: &[f64], w: usize, m: &[usize], ppd: f64) -> Highlight {
    let er: f64 = m.iter().map(|&i| sr[i]).sum();
    let et: f64 = m.iter().map(|&i| st[i]).sum();
    let pr = m.iter().map(|&i| sr[i]).fold(0.0, f64::max);
    let pt = m.iter().map(|&i| st[i]).fold(0.0, f64::max);
    let (ct, cr) = (centroid(st, w, m), centroid(sr, w, m));
    // the shapes report the energy-weighted centroids, whose distance is the shift
    // (their moments are taken about the centroid of their own weighting)
    let rs = shape(sr, w, m, THRESHOLD * pr).expect("a region holds a core pixel");
    let rs = Shape {
        centroid: cr.unwrap_or(rs.centroid),
        ..rs
    };
    let ts = shape(st, w, m, THRESHOLD * pt)
        .filter(|_| pt > 0.0)
        .map(|s| Shape {
            centroid: ct.unwrap_or(s.centroid),
            ..s
        });
    let shift = match (ct, cr) {
        (Some(a), Some(b)) => Some(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()),
        _ => None,
    };
    Highlight {
        pixels: m.len(),
        reference_energy: er,
        energy_ratio: et / er,
        peak_ratio: pt / pr,
        reference: rs,
        test: ts,
        centroid_shift_px: shift,
        centroid_shift_deg: shift.map(|s| s / ppd),
        centroid_shift_relative: shift.map(|s| s / rs.size_px.max(0.5)),
        missed: et < MISSED_BELOW * er,
    }
}

/// Compares the specular AOV of a test render with the reference's (same size).
pub fn specular(test: &Image, reference: &Image, ppd: f64) -> Specular {
    specular_above(test, reference, ppd, 0.0)
}

/// [`specular`] with a floor under the spurious-highlight threshold: a test highlight
/// outside the reference's counts only where `S_test ≥ max(τ·max S_ref, floor)` (for a
/// test specular term found from images, whose rounding and quantization must not count).
pub fn specular_above(test: &Image, reference: &Image, ppd: f64, floor: f64) -> Specular {
    let (w, h) = (reference.width as usize, reference.height as usize);
    use rayon::prelude::*;
    let (st, sr) = rayon::join(|| lum(test), || lum(reference));
    // squared error in fixed chunks, summed in chunk order: the same for any thread count
    let partial: Vec<f64> = test
        .pixels
        .par_chunks(4096)
        .zip(reference.pixels.par_chunks(4096))
        .map(|(t, r)| {
            let mut se = 0.0;
            for (t, r) in t.iter().zip(r) {
                for k in 0..3 {
                    se += ((t[k] - r[k]) as f64).powi(2);
                }
            }
            se
        })
        .collect();
    let se: f64 = partial.iter().sum();
    let rmse = (se / (3 * w * h).max(1) as f64).sqrt();
    let max_r = sr.iter().copied().fold(0.0, f64::max);
    let max_t = st.iter().copied().fold(0.0, f64::max);
    let (sum_r, sum_t): (f64, f64) = (sr.iter().sum(), st.iter().sum());
    if max_r <= 0.0 {
        // no reference highlight: every test highlight (relative to its own peak) is spurious
        let spurious = if max_t > floor {
            let m: Vec<bool> = st
                .iter()
                .map(|&v| v >= (THRESHOLD * max_t).max(floor))
                .collect();
            components(&m, w, h).1
        } else {
            0
        };
        return Specular {
            rmse,
            energy_ratio: None,
            peak_ratio: None,
            highlights: Vec::new(),
            regions: Vec::new(),
            missed: 0,
            spurious,
            ppd,
            source: Source::TestAov,
            estimated: false,
            unreliable: None,
        };
    }
    let core: Vec<bool> = sr.iter().map(|&v| v >= THRESHOLD * max_r).collect();
    let reach = (DILATION_DEG * ppd).ceil() as usize;
    let region = dilate(&core, w, h, reach);
    let (labels, n) = components(&region, w, h);
    let mut members = vec![Vec::new(); n];
    for (i, &l) in labels.iter().enumerate() {
        if l != u32::MAX {
            members[l as usize].push(i);
        }
    }
    let mut highlights: Vec<(usize, Highlight)> = members
        .iter()
        .enumerate()
        .map(|(label, m)| (label, highlight(&sr, &st, w, m, ppd)))
        .collect();
    highlights.sort_by(|a, b| b.1.reference_energy.total_cmp(&a.1.reference_energy));
    // each pixel's region as its highlight's place in the sorted list
    let mut rank = vec![u32::MAX; n];
    for (place, (label, _)) in highlights.iter().enumerate() {
        rank[*label] = place as u32;
    }
    let regions: Vec<u32> = labels
        .iter()
        .map(|&l| if l == u32::MAX { l } else { rank[l as usize] })
        .collect();
    let highlights: Vec<Highlight> = highlights.into_iter().map(|(_, h)| h).collect();
    let test_core: Vec<bool> = st
        .iter()
        .map(|&v| v >= (THRESHOLD * max_r).max(floor))
        .collect();
    let (tl, tn) = components(&test_core, w, h);
    let mut touches = vec![false; tn];
    for (i, &l) in tl.iter().enumerate() {
        if l != u32::MAX && region[i] {
            touches[l as usize] = true;
        }
    }
    Specular {
        rmse,
        energy_ratio: Some(sum_t / sum_r),
        peak_ratio: Some(max_t / max_r),
        missed: highlights.iter().filter(|h| h.missed).count(),
        spurious: touches.iter().filter(|&&t| !t).count(),
        highlights,
        regions,
        ppd,
        source: Source::TestAov,
        estimated: false,
        unreliable: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grey image with Gaussian blobs `(cx, cy, σx, σy, peak)`.
    fn blobs(w: u32, h: u32, list: &[(f64, f64, f64, f64, f64)]) -> Image {
        Image {
            width: w,
            height: h,
            pixels: (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
                    let v: f64 = list
                        .iter()
                        .map(|&(cx, cy, sx, sy, p)| {
                            p * (-0.5 * (((x - cx) / sx).powi(2) + ((y - cy) / sy).powi(2))).exp()
                        })
                        .sum();
                    [v as f32; 3]
                })
                .collect(),
        }
    }

    #[test]
    fn identical_highlights_match_exactly() {
        let r = blobs(64, 48, &[(20.0, 20.0, 3.0, 3.0, 1.0)]);
        let s = specular(&r, &r, 67.0);
        assert_eq!(s.rmse, 0.0);
        assert_eq!(s.highlights.len(), 1);
        let h = &s.highlights[0];
        assert!((h.energy_ratio - 1.0).abs() < 1e-12 && (h.peak_ratio - 1.0).abs() < 1e-12);
        assert_eq!(h.centroid_shift_px, Some(0.0));
        assert!((h.reference.aspect - 1.0).abs() < 1e-6, "{:?}", h.reference);
        assert!((h.reference.centroid[0] - 20.0).abs() < 1e-9);
        assert_eq!((s.missed, s.spurious), (0, 0));
    }

    #[test]
    fn shifted_missed_spurious_and_elliptical_highlights() {
        // reference: a round blob and an elongated one (σx = 2σy: aspect 2, orientation 0)
        let r = blobs(
            120,
            80,
            &[(30.0, 30.0, 3.0, 3.0, 1.0), (80.0, 50.0, 6.0, 3.0, 0.8)],
        );
        // test: the round one 2 px to the right and half as bright, the other gone, and a new
        // one far from both
        let t = blobs(
            120,
            80,
            &[(32.0, 30.0, 3.0, 3.0, 0.5), (100.0, 15.0, 2.0, 2.0, 1.0)],
        );
        let s = specular(&t, &r, 67.0);
        assert_eq!(s.highlights.len(), 2);
        // each pixel's region is its highlight's place in the list: the counts agree
        for (k, h) in s.highlights.iter().enumerate() {
            let n = s.regions.iter().filter(|&&l| l == k as u32).count();
            assert_eq!(n, h.pixels, "highlight {k}");
        }
        assert_eq!(
            s.regions.iter().filter(|&&l| l == u32::MAX).count(),
            120 * 80 - s.highlights.iter().map(|h| h.pixels).sum::<usize>()
        );
        let long = s
            .highlights
            .iter()
            .find(|h| h.reference.centroid[0] > 60.0)
            .unwrap();
        // the moments of a thresholded elliptical Gaussian keep its axis ratio
        assert!(
            (long.reference.aspect - 2.0).abs() < 0.02,
            "{:?}",
            long.reference
        );
        assert!(long.reference.orientation_deg.abs() < 0.5);
        assert!(long.missed);
        let round = s
            .highlights
            .iter()
            .find(|h| h.reference.centroid[0] < 60.0)
            .unwrap();
        assert!(!round.missed);
        // the region cuts the shifted blob's tail a little: the shift is 2 px within 0.2
        let shift = round.centroid_shift_px.unwrap();
        assert!((shift - 2.0).abs() < 0.2, "{shift}");
        assert!((round.centroid_shift_deg.unwrap() - shift / 67.0).abs() < 1e-12);
        // the centroids reported are the ones the shift is the distance of
        let (c, r) = (round.test.unwrap().centroid, round.reference.centroid);
        let between = ((c[0] - r[0]).powi(2) + (c[1] - r[1]).powi(2)).sqrt();
        assert!((between - shift).abs() < 1e-12, "{between} vs {shift}");
        // a measured specular term is never an unreliable estimate
        assert_eq!(s.unreliable_because(), None);
        let est = Specular {
            estimated: true,
            energy_ratio: Some(-0.2),
            ..s.clone()
        };
        assert!(est.unreliable_because().unwrap().contains("negative"));
        assert!(
            (round.peak_ratio - 0.5).abs() < 0.01,
            "{}",
            round.peak_ratio
        );
        assert_eq!((s.missed, s.spurious), (1, 1));
    }

    #[test]
    fn a_rotated_ellipse_reports_its_orientation() {
        // σ along (cos 30°, sin 30°) = 6, across = 2: built by rotating coordinates
        let (w, h) = (80u32, 80u32);
        let th = 30f64.to_radians();
        let r = Image {
            width: w,
            height: h,
            pixels: (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f64 + 0.5 - 40.0, (i / w) as f64 + 0.5 - 40.0);
                    let (u, v) = (x * th.cos() + y * th.sin(), -x * th.sin() + y * th.cos());
                    [(-0.5 * ((u / 6.0).powi(2) + (v / 2.0).powi(2))).exp() as f32; 3]
                })
                .collect(),
        };
        let s = specular(&r, &r, 67.0);
        let sh = s.highlights[0].reference;
        assert!((sh.orientation_deg - 30.0).abs() < 0.5, "{sh:?}");
        assert!((sh.aspect - 3.0).abs() < 0.05, "{sh:?}");
    }
}
