//! NVIDIA's FLIP (Andersson et al. 2020, LDR-FLIP) through the `nv-flip` crate.
//!
//! FLIP takes 8-bit sRGB images. Both linear images go through the same display transform:
//! multiply by the display `scale`, clamp to [0, 1], encode with the sRGB OETF
//! (`12.92 v` below 0.0031308, `1.055 v^(1/2.4) − 0.055` above) and round to 8 bits. The
//! rounding sets a floor: one 8-bit step of difference scores about 0.01 at 67 ppd.

use super::Pooled;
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
pub fn to_srgb8(im: &Image, scale: f32) -> Vec<u8> {
    im.pixels
        .iter()
        .flat_map(|p| {
            p.map(|v| {
                let c = if v * scale > 0.0 {
                    (v * scale).min(1.0)
                } else {
                    0.0
                };
                (srgb_encode(c) * 255.0).round() as u8
            })
        })
        .collect()
}

/// How far (pixels) one FLIP output pixel reaches into its inputs at `ppd`: the larger of
/// the colour pipeline's CSF radius `ceil(3·√(0.04/(2π²))·ppd)` and the feature filters'
/// `ceil(3·0.5·0.082·ppd)`, plus a safety pixel. FLIP has no global step, so strips with
/// this much overlap give exactly the whole image's values.
pub fn reach(ppd: f64) -> usize {
    let csf = (3.0 * (0.04 / (2.0 * std::f64::consts::PI.powi(2))).sqrt() * ppd).ceil();
    let feature = (3.0 * 0.5 * 0.082 * ppd).ceil();
    csf.max(feature) as usize + 1
}

/// LDR-FLIP of `test` against `reference` (same size) after the display transform, at
/// `ppd` pixels per degree. nv-flip runs on one thread, so the image is cut into horizontal
/// strips (one per worker, overlapping by [`reach`]) that run in parallel; each keeps its
/// own rows. The values are those of one whole-image run, bit for bit (a test checks it).
pub fn flip(test: &Image, reference: &Image, scale: f32, ppd: f64) -> Flip {
    let (w, h) = (reference.width as usize, reference.height as usize);
    let (r8, t8) = (to_srgb8(reference, scale), to_srgb8(test, scale));
    let strips = rayon::current_num_threads().clamp(1, (h / 64).max(1));
    let map = flip_strips(&t8, &r8, w, h, ppd, strips);
    let mut values: Vec<f64> = map.iter().map(|&v| v as f64).collect();
    Flip {
        ppd,
        pooled: Pooled::of(&mut values),
        map,
    }
}

/// FLIP of packed sRGB8 images in `strips` overlapping horizontal strips.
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
    fn the_srgb_curve_is_continuous_and_hits_its_end_points() {
        assert_eq!(srgb_encode(0.0), 0.0);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-6);
        let a = 0.003_130_8f32;
        assert!((12.92 * a - (1.055 * a.powf(1.0 / 2.4) - 0.055)).abs() < 1e-6);
        // mid grey 0.18 encodes to 0.4614 (the usual sRGB value)
        assert!((srgb_encode(0.18) - 0.4614).abs() < 1e-4);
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
