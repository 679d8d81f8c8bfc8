//! Error metrics between a test image and a reference, in linear RGB.
//!
//! This first part holds the pixel-wise measures; SSIM, FLIP, the Mach band and specular
//! measures build on it. Every statistic is computed in f64 over all channels of all pixels
//! unless it says per channel.

use crate::image::Image;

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
    /// `10·log10(1 / MSE)` of the tone-mapped images clamped to [0, 1] (peak 1); `+∞` for
    /// identical images (serialized as `null`).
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

/// Nearest-rank percentile `q` ∈ [0, 1] of sorted values.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

impl Pooled {
    /// The pooled statistics of `values` (any order).
    pub fn of(values: &mut [f64]) -> Pooled {
        values.sort_by(f64::total_cmp);
        let n = values.len().max(1) as f64;
        Pooled {
            mean: values.iter().sum::<f64>() / n,
            median: percentile(values, 0.5),
            p95: percentile(values, 0.95),
            p99: percentile(values, 0.99),
            max: values.last().copied().unwrap_or(0.0),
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
    for (which, im) in [("test", test), ("reference", reference)] {
        if let Some(i) = im
            .pixels
            .iter()
            .position(|p| !p.iter().all(|v| v.is_finite()))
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

/// The pixel-wise statistics of `test` against `reference` (same size, finite).
pub fn pixel_stats(test: &Image, reference: &Image) -> Result<PixelStats, CompareError> {
    check(test, reference)?;
    let n = test.pixels.len();
    let mut abs = Vec::with_capacity(n * 3);
    let (mut se, mut se_tone, mut rel) = (0.0f64, 0.0f64, 0.0f64);
    let mut se_rgb = [0.0f64; 3];
    let (mut max_abs, mut max_i) = (0.0f64, 0usize);
    let mut peak = 0.0f64;
    for (i, (t, r)) in test.pixels.iter().zip(&reference.pixels).enumerate() {
        for k in 0..3 {
            let (t, r) = (t[k] as f64, r[k] as f64);
            let d = t - r;
            se += d * d;
            se_rgb[k] += d * d;
            let dt = t.clamp(0.0, 1.0) - r.clamp(0.0, 1.0);
            se_tone += dt * dt;
            rel += d * d / ((r + 0.01) * (r + 0.01));
            peak = peak.max(r);
            if d.abs() > max_abs {
                (max_abs, max_i) = (d.abs(), i);
            }
            abs.push(d.abs());
        }
    }
    let count = (n * 3).max(1) as f64;
    let mse = se / count;
    let psnr = |peak2: f64, mse: f64| {
        if mse == 0.0 {
            f64::INFINITY
        } else {
            10.0 * (peak2 / mse).log10()
        }
    };
    let edges: Vec<f64> = std::iter::once(0.0)
        .chain((-7..=0).map(|e| 10f64.powi(e)))
        .chain(std::iter::once(f64::INFINITY))
        .collect();
    let bins = edges.len() - 1;
    let mut counts = vec![0u64; bins];
    for &a in &abs {
        let bin = edges.partition_point(|&e| e <= a) - 1;
        counts[bin.min(bins - 1)] += 1;
    }
    let w = test.width as usize;
    Ok(PixelStats {
        rmse: mse.sqrt(),
        mae: abs.iter().sum::<f64>() / count,
        max_abs,
        max_at: [(max_i % w.max(1)) as u32, (max_i / w.max(1)) as u32],
        psnr_db: psnr(1.0, se_tone / count),
        psnr_linear_db: psnr(peak * peak, mse),
        rel_mse: rel / count,
        rmse_rgb: se_rgb.map(|s| (s / n.max(1) as f64).sqrt()),
        abs_error: Pooled::of(&mut abs),
        histogram: Histogram { edges, counts },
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
    }
}
