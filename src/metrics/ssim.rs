//! SSIM (Wang, Bovik, Sheikh & Simoncelli 2004, IEEE TIP 13(4)) on luminance.
//!
//! `SSIM(x, y) = (2 μx μy + C1)(2 σxy + C2) / ((μx² + μy² + C1)(σx² + σy² + C2))` with local
//! statistics under an 11×11 circular Gaussian window (σ = 1.5 px, normalized to sum 1),
//! `C1 = (0.01 L)²`, `C2 = (0.03 L)²`, `L = 1`; MSSIM is the mean of the map over the pixels
//! whose window lies inside the image (Wang's `ssim.m` and scikit-image with
//! `gaussian_weights=True, use_sample_covariance=False` crop the same border).

use super::filter::{Plane, gaussian_kernel_f64};

/// Window radius: 11×11.
const RADIUS: usize = 5;
/// Window σ in pixels.
const SIGMA: f64 = 1.5;
const K1: f64 = 0.01;
const K2: f64 = 0.03;

/// The result of an SSIM comparison.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Ssim {
    /// MSSIM: the mean of the SSIM map over the valid pixels (1 = identical).
    pub mssim: f64,
    /// The smallest value of the map there.
    pub min: f64,
    /// How many pixels were averaged: `(w − 10)(h − 10)`, or every pixel (borders replicated)
    /// when the image is narrower or lower than the 11-pixel window.
    pub pixels: u64,
    /// What was compared.
    pub input: &'static str,
}

/// The input description written beside every SSIM figure.
pub const SSIM_INPUT: &str = "luminance 0.2126R+0.7152G+0.0722B of the images clamped to [0,1], L=1, Gaussian 11x11 sigma 1.5";

/// SSIM of two planes of values in `[0, L = 1]` of the same size.
///
/// Computed in bands of rows, each filtering only the rows its windows reach into scratch
/// buffers it reuses (no full-size moment image: five f64 planes and their intermediates
/// were 160 MB at 1080p, most of the time spent faulting pages in). Every value is the
/// same sequence of operations as filtering the whole planes, and the rows' sums are added
/// in row order: the same figures for any thread count.
pub fn ssim(x: &Plane, y: &Plane) -> Ssim {
    use super::filter::{convolve_column, convolve_row};
    use rayon::prelude::*;
    assert_eq!((x.width, x.height), (y.width, y.height));
    // f64 moments: σ² = E[x²] − μ² in f32 is off by ~1e-8, 4e-5 of C2 in every flat pixel
    let (w, h) = (x.width, x.height);
    let k = gaussian_kernel_f64(SIGMA, RADIUS);
    let (c1, c2) = (K1 * K1, K2 * K2);
    let inside = w > 2 * RADIUS && h > 2 * RADIUS;
    let (x0, x1, y0, y1) = if inside {
        (RADIUS, w - RADIUS, RADIUS, h - RADIUS)
    } else {
        (0, w, 0, h)
    };
    const BAND: usize = 32;
    let bands = (y1 - y0).div_ceil(BAND);
    #[derive(Default)]
    struct Scratch {
        /// Row-filtered x, y, x², y², xy of the band's rows.
        planes: [Vec<f64>; 5],
        /// One row of each signal.
        signal: [Vec<f64>; 5],
        /// Column results of one output row.
        col: [Vec<f64>; 5],
        pad: Vec<f64>,
    }
    let pool = super::filter::ScratchPool::<Scratch>::new();
    let rows: Vec<Vec<(f64, f64)>> = (0..bands)
        .into_par_iter()
        .map(|b| {
            pool.with(|sc| {
                let (ya, yb) = (y0 + b * BAND, (y0 + (b + 1) * BAND).min(y1));
                // the rows the band's windows reach (borders replicated at rows 0 and h − 1)
                let (a, e) = (ya.saturating_sub(RADIUS), (yb + RADIUS).min(h));
                // every row is written before it is read (no zeroing needed)
                for p in &mut sc.planes {
                    p.resize((e - a) * w, 0.0);
                }
                for yy in a..e {
                    let (xr, yr) = (&x.data[yy * w..(yy + 1) * w], &y.data[yy * w..(yy + 1) * w]);
                    for s in &mut sc.signal {
                        s.clear();
                    }
                    for (&p, &q) in xr.iter().zip(yr) {
                        let (p, q) = (p as f64, q as f64);
                        for (s, v) in sc.signal.iter_mut().zip([p, q, p * p, q * q, p * q]) {
                            s.push(v);
                        }
                    }
                    let o = (yy - a) * w;
                    for (plane, signal) in sc.planes.iter_mut().zip(&sc.signal) {
                        convolve_row(&mut sc.pad, signal, &k, &mut plane[o..o + w]);
                    }
                }
                let mut out = Vec::with_capacity(yb - ya);
                for yy in ya..yb {
                    for (c, plane) in sc.col.iter_mut().zip(&sc.planes) {
                        c.resize(w, 0.0);
                        convolve_column(plane, w, a, h, yy, &k, c);
                    }
                    let [mx, my, mxx, myy, mxy] = &sc.col;
                    let (mut sum, mut min) = (0.0f64, f64::INFINITY);
                    for i in x0..x1 {
                        let (ux, uy) = (mx[i], my[i]);
                        let sxx = mxx[i] - ux * ux;
                        let syy = myy[i] - uy * uy;
                        let sxy = mxy[i] - ux * uy;
                        let s = (2.0 * ux * uy + c1) * (2.0 * sxy + c2)
                            / ((ux * ux + uy * uy + c1) * (sxx + syy + c2));
                        sum += s;
                        min = min.min(s);
                    }
                    out.push((sum, min));
                }
                out
            })
        })
        .collect();
    let rows: Vec<(f64, f64)> = rows.into_iter().flatten().collect();
    let sum: f64 = rows.iter().map(|r| r.0).sum();
    let min = rows.iter().map(|r| r.1).fold(f64::INFINITY, f64::min);
    let n = ((y1 - y0) * (x1 - x0)) as u64;
    Ssim {
        mssim: if n == 0 { 1.0 } else { sum / n as f64 },
        min: if n == 0 { 1.0 } else { min },
        pixels: n,
        input: SSIM_INPUT,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> Plane {
        Plane {
            width: w,
            height: h,
            data: (0..w * h).map(|i| f(i % w, i / w)).collect(),
        }
    }

    #[test]
    fn identical_planes_give_one() {
        let a = plane(32, 24, |x, y| ((x * 7 + y * 13) % 17) as f32 / 17.0);
        let s = ssim(&a, &a);
        assert!((s.mssim - 1.0).abs() < 1e-6, "{}", s.mssim);
        assert_eq!(s.pixels, 22 * 14);
    }

    #[test]
    fn constant_planes_follow_the_luminance_term_alone() {
        // σ = 0 everywhere: SSIM = (2ab + C1) / (a² + b² + C1) exactly
        let (a, b) = (0.3f32, 0.6f32);
        let s = ssim(&plane(20, 20, |_, _| a), &plane(20, 20, |_, _| b));
        let (a, b) = (a as f64, b as f64);
        let want = (2.0 * a * b + 1e-4) / (a * a + b * b + 1e-4);
        assert!((s.mssim - want).abs() < 1e-9, "{} vs {want}", s.mssim);
    }

    /// A pair computed independently with scikit-image 0.26 (`structural_similarity(x, y,
    /// gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=1)`,
    /// float64), on the images defined by the two closures below (see
    /// docs/tools/ssim_reference.py).
    #[test]
    fn matches_scikit_image() {
        let x = plane(48, 40, |x, y| {
            (0.5 + 0.4 * ((x as f32) * 0.31).sin() * ((y as f32) * 0.17).cos()).clamp(0.0, 1.0)
        });
        let y = plane(48, 40, |x, y| {
            let v = 0.5 + 0.4 * ((x as f32) * 0.31).sin() * ((y as f32) * 0.17).cos();
            (0.9 * v + 0.05 + 0.1 * (((x * 3 + y * 5) % 7) as f32 / 7.0 - 0.5)).clamp(0.0, 1.0)
        });
        let s = ssim(&x, &y);
        let skimage = SKIMAGE_VALUE;
        // f64 statistics as scikit-image; the inputs are the same f32 values (numpy's and
        // Rust's f32 sin may differ by an ulp: 6e-8 of a value, far below 1e-9 in the mean)
        assert!((s.mssim - skimage).abs() < 1e-9, "{} vs {skimage}", s.mssim);
    }

    const SKIMAGE_VALUE: f64 = 0.9369832600018714;

    #[test]
    fn bands_give_the_whole_plane_figures_bit_for_bit() {
        for (w, h) in [(97, 75), (40, 33), (8, 6), (200, 11)] {
            let a = plane(w, h, |x, y| ((x * 7 + y * 13) % 17) as f32 / 17.0);
            let b = plane(w, h, |x, y| {
                (((x * 5 + y * 3) % 11) as f32 / 11.0) * 0.8 + 0.1
            });
            let (s, t) = (ssim(&a, &b), ssim_whole(&a, &b));
            assert_eq!(s.mssim.to_bits(), t.mssim.to_bits(), "{w}×{h}");
            assert_eq!(s.min.to_bits(), t.min.to_bits(), "{w}×{h}");
            assert_eq!(s.pixels, t.pixels);
        }
    }
    /// The whole-plane computation the banded [`ssim`] must equal bit for bit.
    fn ssim_whole(x: &Plane, y: &Plane) -> Ssim {
        use crate::metrics::filter::blur_samples;
        assert_eq!((x.width, x.height), (y.width, y.height));
        // f64 moments: σ² = E[x²] − μ² in f32 is off by ~1e-8, 4e-5 of C2 in every flat pixel
        let (w, h) = (x.width, x.height);
        let k = gaussian_kernel_f64(SIGMA, RADIUS);
        let xs: Vec<f64> = x.data.iter().map(|&v| v as f64).collect();
        let ys: Vec<f64> = y.data.iter().map(|&v| v as f64).collect();
        let prod =
            |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(p, q)| p * q).collect() };
        let (mx, my) = rayon::join(
            || blur_samples(&xs, w, h, &k),
            || blur_samples(&ys, w, h, &k),
        );
        let mxx = blur_samples(&prod(&xs, &xs), w, h, &k);
        let myy = blur_samples(&prod(&ys, &ys), w, h, &k);
        let mxy = blur_samples(&prod(&xs, &ys), w, h, &k);
        let (c1, c2) = (K1 * K1, K2 * K2);
        let inside = w > 2 * RADIUS && h > 2 * RADIUS;
        let (x0, x1, y0, y1) = if inside {
            (RADIUS, w - RADIUS, RADIUS, h - RADIUS)
        } else {
            (0, w, 0, h)
        };
        // rows in parallel, each row's sum in order, the rows' sums added in order: the same
        // for any thread count
        use rayon::prelude::*;
        let rows: Vec<(f64, f64)> = (y0..y1)
            .into_par_iter()
            .map(|yy| {
                let (mut sum, mut min) = (0.0f64, f64::INFINITY);
                for xx in x0..x1 {
                    let i = yy * w + xx;
                    let (ux, uy) = (mx[i], my[i]);
                    let sxx = mxx[i] - ux * ux;
                    let syy = myy[i] - uy * uy;
                    let sxy = mxy[i] - ux * uy;
                    let s = (2.0 * ux * uy + c1) * (2.0 * sxy + c2)
                        / ((ux * ux + uy * uy + c1) * (sxx + syy + c2));
                    sum += s;
                    min = min.min(s);
                }
                (sum, min)
            })
            .collect();
        let sum: f64 = rows.iter().map(|r| r.0).sum();
        let min = rows.iter().map(|r| r.1).fold(f64::INFINITY, f64::min);
        let n = ((y1 - y0) * (x1 - x0)) as u64;
        Ssim {
            mssim: if n == 0 { 1.0 } else { sum / n as f64 },
            min: if n == 0 { 1.0 } else { min },
            pixels: n,
            input: SSIM_INPUT,
        }
    }
}
