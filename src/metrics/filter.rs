//! Planes of f32 samples and separable Gaussian filtering, shared by SSIM and the Mach band
//! measures.

use rayon::prelude::*;

use crate::image::Image;

/// A single-channel image, row-major, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Plane {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width·height` samples.
    pub data: Vec<f32>,
}

/// Rec. 709 luminance weights (the ones FLIP uses): `Y = 0.2126 R + 0.7152 G + 0.0722 B`.
pub const LUMINANCE: [f32; 3] = [0.2126, 0.7152, 0.0722];

impl Plane {
    /// The luminance `Y = 0.2126 R + 0.7152 G + 0.0722 B` of a linear RGB image.
    pub fn luminance(im: &Image) -> Plane {
        Plane {
            width: im.width as usize,
            height: im.height as usize,
            data: im
                .pixels
                .par_iter()
                .map(|p| LUMINANCE[0] * p[0] + LUMINANCE[1] * p[1] + LUMINANCE[2] * p[2])
                .collect(),
        }
    }

    /// `f` applied to every sample.
    pub fn map(&self, f: impl Fn(f32) -> f32 + Sync) -> Plane {
        Plane {
            width: self.width,
            height: self.height,
            data: self.data.par_iter().map(|&v| f(v)).collect(),
        }
    }

    /// The sample at column `x`, row `y`.
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }
}

/// The normalized Gaussian `g(i) ∝ exp(−i²/2σ²)` for `i ∈ [−radius, radius]`, summing to 1.
pub fn gaussian_kernel(sigma: f64, radius: usize) -> Vec<f32> {
    gaussian_kernel_f64(sigma, radius)
        .iter()
        .map(|&v| v as f32)
        .collect()
}

/// [`gaussian_kernel`] in f64.
pub fn gaussian_kernel_f64(sigma: f64, radius: usize) -> Vec<f64> {
    let r = radius as i64;
    let w: Vec<f64> = (-r..=r)
        .map(|i| (-((i * i) as f64) / (2.0 * sigma * sigma)).exp())
        .collect();
    let s: f64 = w.iter().sum();
    w.iter().map(|v| v / s).collect()
}

/// The radius that truncates a Gaussian at 3σ: `ceil(3σ)` (at least 1).
pub fn radius_3sigma(sigma: f64) -> usize {
    ((3.0 * sigma).ceil() as usize).max(1)
}

/// `kernel ∗ src` along rows and then columns (separable), the borders replicated (each
/// sample outside the image is the nearest edge sample). Sums in f32; rows run in parallel,
/// each row's arithmetic in a fixed order, so the result does not depend on the thread count.
pub fn blur(src: &Plane, kernel: &[f32]) -> Plane {
    blur_within(src, kernel, &vec![(0, src.width); src.height])
}

/// [`blur`] where only some samples are wanted: `spans[y] = (x0, x1)`, columns `x0..x1` of
/// row `y` (empty when `x0 ≥ x1`). Those are [`blur`]'s values bit for bit (the same taps
/// in the same order: a test), the rest are 0; the row pass runs only on the columns and
/// rows the wanted samples reach, the column pass only on the spans.
pub fn blur_within(src: &Plane, kernel: &[f32], spans: &[(usize, usize)]) -> Plane {
    Plane {
        width: src.width,
        height: src.height,
        data: blur_samples_within(&src.data, src.width, src.height, kernel, spans),
    }
}

/// [`blur`] on raw samples of any float type (SSIM needs f64: its variances are small
/// differences of large moments).
pub fn blur_samples<T: Sample>(src: &[T], w: usize, h: usize, kernel: &[T]) -> Vec<T> {
    blur_samples_within(src, w, h, kernel, &vec![(0, w); h])
}

/// [`blur_within`] on raw samples.
pub fn blur_samples_within<T: Sample>(
    src: &[T],
    w: usize,
    h: usize,
    kernel: &[T],
    spans: &[(usize, usize)],
) -> Vec<T> {
    assert_eq!(spans.len(), h, "one span per row");
    // the columns of row y the row pass must give: those of the rows whose column sums
    // reach row y (within the kernel's radius of it)
    let reached = span_hull(spans, kernel.len() / 2, 0, w);
    let mut across = vec![T::default(); w * h];
    across
        .par_chunks_mut(w.max(1))
        .enumerate()
        .for_each_init(Vec::new, |pad, (y, out)| {
            let (x0, x1) = reached[y];
            if x0 < x1 {
                convolve_row_span(pad, &src[y * w..(y + 1) * w], kernel, x0, &mut out[x0..x1]);
            }
        });
    let mut out = vec![T::default(); w * h];
    out.par_chunks_mut(w.max(1))
        .enumerate()
        .for_each(|(y, orow)| {
            let (x0, x1) = (spans[y].0, spans[y].1.min(w));
            if x0 < x1 {
                convolve_column_span(&across, w, 0, h, y, x0, kernel, &mut orow[x0..x1]);
            }
        });
    out
}

/// Per row `y`, the hull of the non-empty spans `(x0, x1)` of the rows within `grow` of `y`,
/// widened by `widen` on either side and clamped to `[0, w)`; `(0, 0)` where there are none.
pub fn span_hull(
    spans: &[(usize, usize)],
    grow: usize,
    widen: usize,
    w: usize,
) -> Vec<(usize, usize)> {
    let h = spans.len();
    (0..h)
        .map(|y| {
            let (a, b) = spans[y.saturating_sub(grow)..(y + grow + 1).min(h)]
                .iter()
                .filter(|s| s.0 < s.1)
                .fold((usize::MAX, 0), |(a, b), s| (a.min(s.0), b.max(s.1)));
            if a < b {
                (a.saturating_sub(widen), (b + widen).min(w))
            } else {
                (0, 0)
            }
        })
        .collect()
}

/// A float type the filters run on.
pub trait Sample:
    Copy + Default + Send + Sync + std::ops::Mul<Output = Self> + std::ops::AddAssign
{
}
impl Sample for f32 {}
impl Sample for f64 {}

/// Writes `kernel ∗ row` (borders replicated) to `out`. The row is padded with its edge
/// samples (in `pad`, reused), then every output is `Σ_k kernel[k]·pad[x + k]` summed from
/// 0 in tap order (vector code).
pub fn convolve_row<T: Sample>(pad: &mut Vec<T>, row: &[T], kernel: &[T], out: &mut [T]) {
    convolve_row_span(pad, row, kernel, 0, out)
}

/// [`convolve_row`]'s outputs at columns `x0..x0 + out.len()` only.
pub fn convolve_row_span<T: Sample>(
    pad: &mut Vec<T>,
    row: &[T],
    kernel: &[T],
    x0: usize,
    out: &mut [T],
) {
    let (w, r) = (row.len(), kernel.len() / 2);
    pad.clear();
    pad.extend(std::iter::repeat_n(row[0], r));
    pad.extend_from_slice(row);
    pad.extend(std::iter::repeat_n(row[w - 1], r));
    taps(out, kernel, |k| &pad[x0 + k..]);
}

/// Writes row `y` of `kernel ∗ src` down the columns to `out`, where `src` holds the image
/// rows from `first` on (every row the kernel reaches; borders replicated at the image's
/// rows 0 and `h − 1`), the taps summed in order.
pub fn convolve_column<T: Sample>(
    src: &[T],
    w: usize,
    first: usize,
    h: usize,
    y: usize,
    kernel: &[T],
    out: &mut [T],
) {
    convolve_column_span(src, w, first, h, y, 0, kernel, out)
}

/// [`convolve_column`]'s outputs at columns `x0..x0 + out.len()` only.
#[allow(clippy::too_many_arguments)]
pub fn convolve_column_span<T: Sample>(
    src: &[T],
    w: usize,
    first: usize,
    h: usize,
    y: usize,
    x0: usize,
    kernel: &[T],
    out: &mut [T],
) {
    let r = (kernel.len() / 2) as isize;
    taps(out, kernel, |k| {
        let yi = (y as isize + k as isize - r).clamp(0, h as isize - 1) as usize - first;
        &src[yi * w + x0..(yi + 1) * w]
    });
}

/// `out[j] = Σ_k kernel[k]·input(k)[j]`, summed from +0 in tap order. A strip of outputs
/// at a time stays in registers while every tap is added into it, so each multiply-add
/// loads one input (a pass per tap over the whole output would also load and store the
/// output every time); the operations and their order are those of the plain loop.
fn taps<'a, T: Sample + 'a>(out: &mut [T], kernel: &[T], input: impl Fn(usize) -> &'a [T]) {
    let x = out.len() - out.len() % STRIP;
    let mut strips = out.chunks_exact_mut(STRIP);
    for (s, o) in (&mut strips).enumerate() {
        let mut acc = [T::default(); STRIP];
        let x = s * STRIP;
        for (k, &kv) in kernel.iter().enumerate() {
            let p: &[T; STRIP] = input(k)[x..x + STRIP].try_into().expect("in the input");
            for j in 0..STRIP {
                acc[j] += kv * p[j];
            }
        }
        o.copy_from_slice(&acc);
    }
    let o = strips.into_remainder();
    o.fill(T::default());
    for (k, &kv) in kernel.iter().enumerate() {
        for (o, &p) in o.iter_mut().zip(&input(k)[x..]) {
            *o += kv * p;
        }
    }
}

/// Outputs the convolutions keep in registers at a time (64 f32: 8 AVX2 or 4 AVX-512
/// registers).
const STRIP: usize = 64;

/// Scratch buffers shared by the bands of one parallel loop: a band takes one (or makes a
/// new one) and gives it back, so at most one per worker is ever allocated. (rayon's
/// `for_each_init` makes one per split job: a dozen frame-band buffers per 1080p image,
/// each faulted in afresh.)
pub struct ScratchPool<T>(std::sync::Mutex<Vec<T>>);

impl<T: Default> ScratchPool<T> {
    /// An empty pool.
    pub fn new() -> Self {
        ScratchPool(std::sync::Mutex::new(Vec::new()))
    }

    /// Runs `f` with a scratch value from the pool, and puts it back.
    pub fn with<R>(&self, f: impl FnOnce(&mut T) -> R) -> R {
        let taken = self.0.lock().expect("no panics while held").pop();
        let mut scratch = taken.unwrap_or_default();
        let r = f(&mut scratch);
        self.0.lock().expect("no panics while held").push(scratch);
        r
    }
}

impl<T: Default> Default for ScratchPool<T> {
    fn default() -> Self {
        Self::new()
    }
}

/// The box dilation of `mask` by `reach` pixels (a pixel is set when any pixel within
/// `reach` in x and in y is), separably: along each row a running count of the set pixels in
/// the window, then down the columns the OR of `2·reach + 1` rows (bytes, vector code). Rows
/// run in parallel both times.
pub fn dilate(mask: &[bool], w: usize, h: usize, reach: usize) -> Vec<bool> {
    let mut across = vec![false; w * h];
    across
        .par_chunks_mut(w.max(1))
        .enumerate()
        .for_each(|(y, out)| {
            let row = &mask[y * w..(y + 1) * w];
            // set pixels in [x − reach, x + reach] ∩ [0, w), for x = 0 first
            let mut count: usize = row[..(reach + 1).min(w)].iter().map(|&m| m as usize).sum();
            for x in 0..w {
                out[x] = count > 0;
                if x + reach + 1 < w {
                    count += row[x + reach + 1] as usize;
                }
                if x >= reach {
                    count -= row[x - reach] as usize;
                }
            }
        });
    let mut out = vec![false; w * h];
    out.par_chunks_mut(w.max(1)).enumerate().for_each(|(y, o)| {
        for yy in y.saturating_sub(reach)..(y + reach + 1).min(h) {
            for (o, &m) in o.iter_mut().zip(&across[yy * w..(yy + 1) * w]) {
                *o |= m;
            }
        }
    });
    out
}

/// 8-connected components of `mask`: a label per pixel (`u32::MAX` outside) and the count.
/// Labels are numbered in row order of each component's first pixel.
pub fn components(mask: &[bool], w: usize, h: usize) -> (Vec<u32>, usize) {
    let mut label = vec![u32::MAX; w * h];
    let mut n = 0u32;
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !mask[start] || label[start] != u32::MAX {
            continue;
        }
        label[start] = n;
        stack.push(start);
        while let Some(i) = stack.pop() {
            let (x, y) = ((i % w) as isize, (i / w) as isize);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    if mask[j] && label[j] == u32::MAX {
                        label[j] = n;
                        stack.push(j);
                    }
                }
            }
        }
        n += 1;
    }
    (label, n as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dilation_and_components() {
        let (w, h) = (10, 6);
        let mut m = vec![false; w * h];
        m[2 * w + 2] = true;
        m[3 * w + 3] = true; // diagonal neighbour: same component
        m[2 * w + 8] = true;
        let (lab, n) = components(&m, w, h);
        assert_eq!(n, 2);
        assert_eq!(lab[2 * w + 2], lab[3 * w + 3]);
        let d = dilate(&m, w, h, 1);
        // two overlapping 3×3 squares (9 + 9 − 4) and one more (9)
        assert_eq!(d.iter().filter(|&&v| v).count(), 14 + 9);
        assert!(d[w + 1] && d[4 * w + 4] && !d[5 * w + 5] && d[w + 9]);
    }

    /// A `w`×`h` plane with sample `i` (row-major) `f(i)`.
    fn plane(w: usize, h: usize, f: impl Fn(usize) -> f32) -> Plane {
        Plane {
            width: w,
            height: h,
            data: (0..w * h).map(f).collect(),
        }
    }

    #[test]
    fn the_span_hull_is_the_brute_force_one() {
        let w = 50;
        let spans: Vec<(usize, usize)> = (0..23)
            .map(|y| match y % 5 {
                0 | 3 => (0, 0),
                1 => (y, y + 3),
                2 => (40, 50),
                _ => (7, 9),
            })
            .collect();
        for (grow, widen) in [(0, 0), (1, 0), (2, 4), (30, 1), (3, 60)] {
            let hull = span_hull(&spans, grow, widen, w);
            for y in 0..spans.len() {
                // every column within `widen` of a span of a row within `grow`
                let cols: Vec<usize> = (0..w)
                    .filter(|&x| {
                        (0..spans.len()).any(|yy| {
                            let (a, b) = spans[yy];
                            yy.abs_diff(y) <= grow && a < b && x + widen >= a && x < b + widen
                        })
                    })
                    .collect();
                let want = match (cols.first(), cols.last()) {
                    (Some(&a), Some(&b)) => (a, b + 1),
                    _ => (0, 0),
                };
                assert_eq!(hull[y], want, "grow {grow}, widen {widen}, row {y}");
            }
        }
    }

    #[test]
    fn blurring_within_spans_gives_the_whole_blur_there_bit_for_bit() {
        // spans of every kind (empty, one pixel, full rows, at either border, widths not a
        // multiple of the register strip), kernels narrower and wider than the image
        let (w, h) = (157, 41);
        let src = plane(w, h, |i| ((i * 7919) % 1013) as f32 / 1013.0 - 0.3);
        let spans: Vec<(usize, usize)> = (0..h)
            .map(|y| match y % 7 {
                0 => (0, 0),
                1 => (0, w),
                2 => (y, y + 1),
                3 => (w - 70, w),
                4 => (3, 3 + 64 + 5),
                5 => (20, 10),
                _ => (y * 2, w - y),
            })
            .collect();
        for radius in [1, 4, 13, 60] {
            let k = gaussian_kernel(radius as f64 / 3.0, radius);
            let whole = blur(&src, &k);
            let part = blur_within(&src, &k, &spans);
            for y in 0..h {
                let (x0, x1) = spans[y];
                for x in 0..w {
                    let (a, b) = (whole.at(x, y), part.at(x, y));
                    if (x0..x1).contains(&x) {
                        assert_eq!(a.to_bits(), b.to_bits(), "r {radius} at ({x}, {y})");
                    } else {
                        assert_eq!(b, 0.0, "r {radius}: outside the spans at ({x}, {y})");
                    }
                }
            }
        }
    }

    #[test]
    fn the_blur_is_the_rows_then_columns_sum_bit_for_bit_across_strips_and_borders() {
        // against Σ_i Σ_j k_i k_j src(clamp(x + j − r), clamp(y + i − r)) summed rows first,
        // in the same order: the same bits
        let (w, h) = (70, 9);
        let src = plane(w, h, |i| ((i * 31) % 17) as f32 * 0.25);
        let k = gaussian_kernel(1.7, 5);
        let b = blur(&src, &k);
        let r = 5isize;
        let at = |x: isize, y: isize| {
            src.at(
                x.clamp(0, w as isize - 1) as usize,
                y.clamp(0, h as isize - 1) as usize,
            )
        };
        for y in 0..h as isize {
            for x in 0..w as isize {
                let mut col = 0.0f32;
                for (i, &ki) in k.iter().enumerate() {
                    let mut row = 0.0f32;
                    for (j, &kj) in k.iter().enumerate() {
                        row += kj * at(x + j as isize - r, y + i as isize - r);
                    }
                    col += ki * row;
                }
                assert_eq!(
                    col.to_bits(),
                    b.at(x as usize, y as usize).to_bits(),
                    "({x}, {y})"
                );
            }
        }
    }

    #[test]
    fn dilation_equals_the_brute_force_box_test() {
        // scattered pixels, several reaches, including ones wider than the image
        let (w, h) = (37, 23);
        let m: Vec<bool> = (0..w * h).map(|i| (i * 7919 + i / 5) % 61 == 0).collect();
        for reach in [0, 1, 2, 5, 22, 40] {
            let d = dilate(&m, w, h, reach);
            for y in 0..h {
                for x in 0..w {
                    let near = (y.saturating_sub(reach)..(y + reach + 1).min(h)).any(|yy| {
                        (x.saturating_sub(reach)..(x + reach + 1).min(w)).any(|xx| m[yy * w + xx])
                    });
                    assert_eq!(d[y * w + x], near, "reach {reach} at ({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn a_blur_keeps_constants_and_linear_ramps_and_matches_the_2d_sum() {
        let k = gaussian_kernel(1.5, 5);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        let p = Plane {
            width: 40,
            height: 30,
            data: (0..1200)
                .map(|i| (i % 40) as f32 * 0.5 + (i / 40) as f32 * 0.25)
                .collect(),
        };
        let b = blur(&p, &k);
        // away from the borders a symmetric kernel reproduces a linear function (to f32 rounding)
        for y in 5..25 {
            for x in 5..35 {
                assert!((b.at(x, y) - p.at(x, y)).abs() < 1e-4);
            }
        }
        // the separable result equals the direct 2-D sum of the outer-product kernel
        let q = p.map(|v| (v * 0.37).sin());
        let bq = blur(&q, &k);
        for (x, y) in [(7, 9), (20, 15), (32, 22)] {
            let mut s = 0.0f64;
            for (j, kj) in k.iter().enumerate() {
                for (i, ki) in k.iter().enumerate() {
                    s += (*kj as f64) * (*ki as f64) * q.at(x + i - 5, y + j - 5) as f64;
                }
            }
            assert!((bq.at(x, y) as f64 - s).abs() < 1e-6, "{x},{y}");
        }
    }
}
