//! The Mach and highlight measures of an image without its own AOVs (another renderer's),
//! from the reference's AOVs alone.
//!
//! **Edges.** The test shows the same scene through the same camera, so the mesh's interior
//! edges are where the reference's triangle ids change. The test's own silhouette may still
//! differ (coverage rules, anti-aliasing, a clipped triangle): a pixel is a *silhouette
//! mismatch* when
//! - the reference sees background there but the test does not look like the background
//!   (`max_c |t_c − B_c| > τ_B`), or
//! - the reference sees a surface whose colour is not the background's, and the test looks
//!   like the background.
//!
//! Mismatched pixels count as background for the edge search and the one-sided fits (so no
//! crossing, and no fit window, uses them) and are reported. `B` is the scene's background
//! colour, the largest value of the reference's `background` AOV over the pixels it sees as
//! background (that AOV is `B ×` the share of samples that missed); `τ_B = 2/255 · max(1,
//! max_c B_c)`: an 8-bit encoding of `B`, linear or sRGB, decodes within 1.2/255 of it.
//!
//! **Highlights.** The specular term of the test is estimated as what is left of its beauty
//! after the reference's other terms: `Ŝ_test = T − (E + A + D + B)_ref`. The estimate is
//! exact when the test's emissive, ambient, diffuse and background equal the reference's
//! (Phong shading of a mesh, whose per-pixel diffuse is the reference's); otherwise it is
//! biased by `D_test − D_ref` (Gouraud's interpolated diffuse, a coarse tessellation), and an
//! 8-bit test image clipped at 1 loses the energy above it. It is not clamped at 0: an
//! unbiased estimate keeps the negative residuals that cancel the positive ones.
//!
//! **Exact highlights.** With a second image from the test renderer, the same scene with
//! `render.model = "lambert"` (`T_L`: emissive, ambient and diffuse only), `S_test = T − T_L`
//! exactly for every shading linear in the terms: flat and Phong shading evaluate the sum
//! per sample, and Gouraud interpolates the vertex sums with weights that do not depend on
//! the terms, `Σ wᵢ(Dᵢ + Sᵢ) − Σ wᵢDᵢ = Σ wᵢSᵢ`.
//!
//! A specular term found from images holds their rounding (an 8-bit image's quantization,
//! f32's): a test highlight outside the reference's counts as spurious only above
//! [`spurious_floor`].

use crate::image::{Aovs, Image};

/// The formula of the specular estimate, written beside the figures it gives.
pub const SPECULAR_ESTIMATE: &str = "S_test ~ test - (emissive + ambient + diffuse + background)_ref: exact when the test's non-specular terms equal the reference's, biased by D_test - D_ref otherwise";

/// The formula of the exact route, with the test renderer's `lambert` image.
pub const TEST_MINUS_LAMBERT: &str = "S_test = test - test_lambert (the same renderer, render.model = lambert): exact for shading linear in the terms (flat, Gouraud, Phong)";

/// The background test's tolerance over the largest background channel (at least 1).
pub const BACKGROUND_TOLERANCE: f32 = 2.0 / 255.0;

/// The reference's edges for a test image without AOVs.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceEdges {
    /// The reference's triangle ids, with `u32::MAX` at silhouette mismatches.
    pub triangle_id: Vec<u32>,
    /// Pixels where the test's silhouette disagrees with the reference's.
    pub mismatched: usize,
    /// Which pixels those are.
    pub excluded: Vec<bool>,
    /// The background colour `B` found in the reference's AOVs (None: no background pixel,
    /// so only the second kind of mismatch could be tested, and it was not).
    pub background: Option<[f32; 3]>,
}

/// The background colour of the scene from the reference's AOVs: the largest `background`
/// AOV value (per channel) over the pixels whose centre sees no surface.
pub fn background_colour(reference: &Aovs) -> Option<[f32; 3]> {
    let mut b: Option<[f32; 3]> = None;
    for (id, p) in reference
        .triangle_id
        .iter()
        .zip(&reference.background.pixels)
    {
        if *id == u32::MAX {
            let m = b.get_or_insert([0.0; 3]);
            for k in 0..3 {
                m[k] = m[k].max(p[k]);
            }
        }
    }
    b
}

/// The reference's triangle ids with the test's silhouette mismatches masked out (see the
/// module documentation). `test` and `reference` are the beauty images, all one size.
pub fn reference_edges(test: &Image, reference: &Image, aovs: &Aovs) -> ReferenceEdges {
    let mut ids = aovs.triangle_id.clone();
    let Some(bg) = background_colour(aovs) else {
        return ReferenceEdges {
            excluded: vec![false; ids.len()],
            triangle_id: ids,
            mismatched: 0,
            background: None,
        };
    };
    let tol = BACKGROUND_TOLERANCE * bg.iter().copied().fold(1.0, f32::max);
    let looks_bg = |p: &[f32; 3]| (0..3).all(|k| (p[k] - bg[k]).abs() <= tol);
    let mut mismatched = 0;
    let mut excluded = vec![false; ids.len()];
    for (i, id) in ids.iter_mut().enumerate() {
        let t = looks_bg(&test.pixels[i]);
        let bad = if *id == u32::MAX {
            !t
        } else {
            t && !looks_bg(&reference.pixels[i])
        };
        if bad {
            *id = u32::MAX;
            mismatched += 1;
            excluded[i] = true;
        }
    }
    ReferenceEdges {
        triangle_id: ids,
        mismatched,
        excluded,
        background: Some(bg),
    }
}

/// The floor under the spurious-highlight threshold for a specular term found from images:
/// `2/255 · max(1, max Y_ref)` (Y of the reference's terms summed), above an 8-bit image's
/// rounding (at most 1.2/255 after either decoding) and f32's, so that a scene without
/// highlights does not find the residual's noise "spurious".
pub fn spurious_floor(reference: &Aovs) -> f64 {
    let peak = (0..reference.specular.pixels.len())
        .map(|i| {
            let t = [
                &reference.emissive,
                &reference.ambient,
                &reference.diffuse,
                &reference.specular,
                &reference.background,
            ];
            (0..3)
                .map(|k| {
                    super::filter::LUMINANCE[k] as f64
                        * t.iter().map(|im| im.pixels[i][k] as f64).sum::<f64>()
                })
                .sum::<f64>()
        })
        .fold(0.0, f64::max);
    BACKGROUND_TOLERANCE as f64 * peak.max(1.0)
}

/// `a − b` per pixel and channel: the test's specular term from its image minus the same
/// renderer's `lambert` image (f32; the inputs' sizes are checked by the caller).
pub fn minus(a: &Image, b: &Image) -> Image {
    Image {
        width: a.width,
        height: a.height,
        pixels: a
            .pixels
            .iter()
            .zip(&b.pixels)
            .map(|(p, q)| std::array::from_fn(|k| p[k] - q[k]))
            .collect(),
    }
}

/// The estimate `Ŝ_test = T − (E + A + D + B)_ref` of the test's specular term, per pixel
/// and channel (linear RGB, f32); 0 at `excluded` pixels (silhouette mismatches, where the
/// residual is one surface's colour minus another's). At a pixel beside another triangle
/// (a 4-neighbour with another id), the test may have drawn that triangle there (coverage
/// ties broken the other way; on a faceted or creased surface its colour differs): the
/// residual is taken against the terms of the pixel or of such a neighbour `j`, whichever
/// reference colour `(E + A + D + B + S)_ref(j)` is nearest the test's in luminance.
pub fn specular_estimate(test: &Image, aovs: &Aovs, excluded: Option<&[bool]>) -> Image {
    use rayon::prelude::*;
    let (w, h) = (test.width as usize, test.height as usize);
    let rest = |i: usize| -> [f32; 3] {
        let t = [
            &aovs.emissive,
            &aovs.ambient,
            &aovs.diffuse,
            &aovs.background,
        ];
        std::array::from_fn(|k| t.iter().map(|im| im.pixels[i][k]).sum::<f32>())
    };
    // another triangle's surface could be in the test's pixel (coverage ties broken the
    // other way): a 4-neighbour of another triangle
    let apart = |i: usize, j: usize| {
        let (a, b) = (aovs.triangle_id[i], aovs.triangle_id[j]);
        a != b && a != u32::MAX && b != u32::MAX
    };
    let lum = |p: &[f32; 3]| {
        (0..3)
            .map(|k| super::filter::LUMINANCE[k] * p[k])
            .sum::<f32>()
    };
    let pixels = test
        .pixels
        .par_iter()
        .enumerate()
        .map(|(i, t)| {
            if excluded.is_some_and(|e| e[i]) {
                return [0.0; 3];
            }
            let (x, y) = (i % w, i / w);
            let residual = |j: usize| -> [f32; 3] {
                let r = rest(j);
                std::array::from_fn(|k| t[k] - r[k])
            };
            // the surface whose reference colour is nearest the test's: it drew that one
            let miss = |j: usize, r: &[f32; 3]| {
                let s = aovs.specular.pixels[j];
                lum(&std::array::from_fn(|k| r[k] - s[k])).abs()
            };
            let mut best = residual(i);
            let mut best_miss = miss(i, &best);
            let near = [
                (x > 0).then(|| i - 1),
                (x + 1 < w).then(|| i + 1),
                (y > 0).then(|| i - w),
                (y + 1 < h).then(|| i + w),
            ];
            for j in near.into_iter().flatten().filter(|&j| apart(i, j)) {
                let r = residual(j);
                let m = miss(j, &r);
                if m < best_miss {
                    (best, best_miss) = (r, m);
                }
            }
            best
        })
        .collect();
    Image {
        width: test.width,
        height: test.height,
        pixels,
    }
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

    /// A 4×1 strip: background, a lit surface, a black surface, background (B = 0.2 grey).
    fn strip() -> (Image, Aovs) {
        let mut a = Aovs::new(4, 1);
        a.triangle_id = vec![u32::MAX, 3, 4, u32::MAX];
        a.background = im(4, 1, |i| if i % 3 == 0 { [0.2; 3] } else { [0.0; 3] });
        a.diffuse = im(4, 1, |i| if i == 1 { [0.5, 0.4, 0.3] } else { [0.0; 3] });
        a.specular = im(4, 1, |i| if i == 1 { [0.25; 3] } else { [0.0; 3] });
        // the black surface at 2 is exactly the background's colour: ambiguous
        a.ambient = im(4, 1, |i| if i == 2 { [0.2; 3] } else { [0.0; 3] });
        let r = im(4, 1, |i| match i {
            1 => [0.75, 0.65, 0.55],
            _ => [0.2; 3],
        });
        (r, a)
    }

    #[test]
    fn the_background_colour_is_the_largest_missed_share() {
        let (_, mut a) = strip();
        assert_eq!(background_colour(&a), Some([0.2; 3]));
        // a half-covered background pixel holds B/2; the fully missed one B
        a.background.pixels[0] = [0.1; 3];
        assert_eq!(background_colour(&a), Some([0.2; 3]));
        a.triangle_id = vec![1; 4];
        assert_eq!(background_colour(&a), None);
    }

    #[test]
    fn silhouette_mismatches_are_masked_and_counted() {
        let (r, a) = strip();
        // the same silhouette: nothing masked, including the background-coloured surface
        let e = reference_edges(&r, &r, &a);
        assert_eq!(
            (e.mismatched, e.triangle_id.clone()),
            (0, a.triangle_id.clone())
        );
        // within the tolerance of B (an 8-bit rounding) is still background
        let t = im(4, 1, |i| match i {
            0 => [0.2 + 1.0 / 255.0, 0.2, 0.2 - 1.0 / 255.0],
            _ => r.pixels[i],
        });
        assert_eq!(reference_edges(&t, &r, &a).mismatched, 0);
        // the test draws over the reference's background at 3, and shows background where
        // the reference's lit surface is at 1: both masked; the ambiguous pixel 2 is kept
        let t = im(4, 1, |i| match i {
            1 => [0.2; 3],
            2 => [0.2; 3],
            3 => [0.6, 0.2, 0.2],
            _ => r.pixels[i],
        });
        let e = reference_edges(&t, &r, &a);
        assert_eq!(e.mismatched, 2);
        assert_eq!(e.excluded, vec![false, true, false, true]);
        assert_eq!(e.triangle_id, vec![u32::MAX, u32::MAX, 4, u32::MAX]);
        assert_eq!(e.background, Some([0.2; 3]));
    }

    #[test]
    fn the_estimate_is_the_specular_term_when_the_rest_agrees() {
        let (r, a) = strip();
        // the reference's own beauty gives back its specular AOV (sums exact in binary:
        // 0.75 − 0.5 = 0.25 and so on, to f32 rounding of the decimal inputs)
        let s = specular_estimate(&r, &a, None);
        for (got, want) in s.pixels.iter().zip(&a.specular.pixels) {
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() <= 1e-7, "{got:?} vs {want:?}");
            }
        }
        // a test whose diffuse is off by δ: the estimate is off by exactly δ (the bias)
        let t = im(4, 1, |i| {
            r.pixels[i].map(|v| if i == 1 { v + 0.125 } else { v })
        });
        let s = specular_estimate(&t, &a, None);
        assert!((s.pixels[1][0] - (0.25 + 0.125)).abs() <= 1e-7);
        // an excluded pixel holds no estimate
        let s = specular_estimate(&t, &a, Some(&[false, true, false, false]));
        assert_eq!(s.pixels[1], [0.0; 3]);
    }
}
