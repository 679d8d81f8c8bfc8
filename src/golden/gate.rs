//! `verify`'s default gate, and the hints for the common mistakes.
//!
//! **The default gate** applies to every scene for which no fail threshold is set (none on
//! the command line, in `[all]` or in `[scenes.NAME]`): a render passes when *every* pixel
//! equals the reference to the precision of the render's own storage, channel by channel,
//! `|t − r| ≤ tol(r)`:
//!
//! | storage | `tol(r)` | why |
//! |---|---|---|
//! | EXR, PFM, float TIFF (f32 or f16) | `2⁻¹¹·|r| + 2⁻²⁴` | a half's rounding (f32's, and single-precision evaluation of the equation, lie inside it) |
//! | Radiance HDR (RGBE) | `2⁻⁸·max_c r_c` | one unit of the shared 8-bit mantissa |
//! | `b`-bit integer, linear | `0.5 / (2ᵇ − 1)` | half a code |
//! | `b`-bit integer, sRGB | `max(EOTF(E(r) + h) − r, r − EOTF(E(r) − h))`, `h = 0.5 / (2ᵇ − 1)` | half a code, decoded |
//!
//! (integers: plus `10⁻⁶` for the f32 arithmetic of the decode; a channel at the top code
//! passes where `r` is at or above what that code holds, as a clipped value must.)
//! So an identical render, refshade's own EXR and PNG of the scene, and its f32 and world-
//! space renders pass, while a flipped, shifted, 5% darker or mis-decoded render fails: a
//! gate that judges a render nobody set thresholds for by "is it the reference?" rather
//! than passing it.
//!
//! **Hints.** For a render that fails, [`hints`] tries what the common mistakes would undo
//! — the rows reversed, a shift of up to 2 pixels, the other transfer function, a constant
//! scale — and names each that brings the RMSE below half of what it was.

use crate::image::Image;
use crate::image::input::{Encoding, Format, InputInfo};

/// How a render is stored, for its precision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Storage {
    /// f32 or f16 samples.
    Float,
    /// RGBE: an 8-bit mantissa per channel over a shared exponent.
    Rgbe,
    /// `bits`-bit integers in `encoding`.
    Integer {
        /// Bits per sample.
        bits: u8,
        /// The transfer function they were decoded with.
        encoding: Encoding,
    },
}

impl Storage {
    /// The storage of an image read as `info` says.
    pub fn of(info: &InputInfo) -> Storage {
        match (info.format, info.float) {
            (Format::Hdr, _) => Storage::Rgbe,
            (_, true) => Storage::Float,
            (_, false) => Storage::Integer {
                bits: info.bits,
                encoding: info.encoding,
            },
        }
    }

    /// `tol(r)` for one channel `r` of a pixel whose largest channel is `max`.
    pub fn tolerance(self, r: f32, max: f32) -> f32 {
        match self {
            Storage::Float => r.abs() * 2f32.powi(-11) + 2f32.powi(-24),
            Storage::Rgbe => max * 2f32.powi(-8),
            Storage::Integer { bits, encoding } => {
                let top = ((1u32 << bits) - 1) as f32;
                let h = 0.5 / top;
                let step = match encoding {
                    Encoding::Linear => h,
                    Encoding::Srgb => {
                        let e = crate::metrics::flip::srgb_encode(r.clamp(0.0, 1.0));
                        let dec = crate::image::input::srgb_decode;
                        let up = dec((e + h).min(1.0)) - r;
                        let down = r - dec((e - h).max(0.0));
                        up.max(down).max(0.0)
                    }
                };
                step + 1e-6
            }
        }
    }

    /// The largest value a channel can hold (integers: the top code, 1), if any.
    fn top(self) -> Option<f32> {
        matches!(self, Storage::Integer { .. }).then_some(1.0)
    }

    /// Words for messages and JSON.
    pub fn describe(self) -> String {
        match self {
            Storage::Float => "float (f32/f16)".into(),
            Storage::Rgbe => "RGBE".into(),
            Storage::Integer { bits, encoding } => format!(
                "{bits}-bit {}",
                match encoding {
                    Encoding::Linear => "linear",
                    Encoding::Srgb => "sRGB",
                }
            ),
        }
    }
}

/// What the default gate found.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DefaultGate {
    /// The storage whose precision was allowed.
    pub storage: String,
    /// Pixels with a channel outside its tolerance.
    pub above: u64,
    /// Pixels in the image.
    pub total: u64,
    /// The worst pixel `[x, y]` (largest |t − r| / tol) and its ratio, if any is above.
    pub worst: Option<([u32; 2], f64)>,
}

impl DefaultGate {
    /// Whether it passes: no pixel above.
    pub fn pass(&self) -> bool {
        self.above == 0
    }
}

/// How far pixel `t` is beyond the default gate's tolerance of reference pixel `r`: the
/// largest `|t_c − r_c| / tol_c` over the channels that exceed it (None: within storage
/// precision, or clipped at the top of the storage where the reference reaches it too).
fn beyond(t: &[f32; 3], r: &[f32; 3], storage: Storage) -> Option<f64> {
    let max = r[0].max(r[1]).max(r[2]);
    let mut ratio = None;
    for c in 0..3 {
        let tol = storage.tolerance(r[c], max);
        let clipped = storage
            .top()
            .is_some_and(|top| t[c] >= top && r[c] + tol >= top);
        let d = (t[c] - r[c]).abs();
        if d > tol && !clipped {
            let q = d as f64 / tol.max(f32::MIN_POSITIVE) as f64;
            ratio = Some(ratio.map_or(q, |p: f64| p.max(q)));
        }
    }
    ratio
}

/// The default gate on `test` (stored as `storage`) against `reference` (same size).
pub fn default_gate(test: &Image, reference: &Image, storage: Storage) -> DefaultGate {
    let w = test.width as usize;
    let mut above = 0u64;
    let mut worst: Option<(usize, f64)> = None;
    for (i, (t, r)) in test.pixels.iter().zip(&reference.pixels).enumerate() {
        if let Some(ratio) = beyond(t, r, storage) {
            above += 1;
            if worst.is_none_or(|(_, q)| ratio > q) {
                worst = Some((i, ratio));
            }
        }
    }
    DefaultGate {
        storage: storage.describe(),
        above,
        total: test.pixels.len() as u64,
        worst: worst.map(|(i, q)| ([(i % w) as u32, (i / w) as u32], q)),
    }
}

/// The pixels [`default_gate`] counts, as a mask (row-major, true = beyond storage
/// precision): the same predicate, for the viewer's map.
pub fn default_gate_mask(test: &Image, reference: &Image, storage: Storage) -> Vec<bool> {
    test.pixels
        .iter()
        .zip(&reference.pixels)
        .map(|(t, r)| beyond(t, r, storage).is_some())
        .collect()
}

/// RMSE of `test` shifted by `(dx, dy)` (test pixel `(x + dx, y + dy)` against reference
/// `(x, y)`) over the pixels at least `margin` from every edge, so that every shift is
/// measured on the same reference pixels.
fn shifted_rmse(test: &Image, reference: &Image, dx: i32, dy: i32, margin: i32) -> f64 {
    let (w, h) = (reference.width as i32, reference.height as i32);
    let (mut se, mut n) = (0.0f64, 0u64);
    for y in margin..h - margin {
        for x in margin..w - margin {
            let t = test.pixels[((y + dy) * w + x + dx) as usize];
            let r = reference.pixels[(y * w + x) as usize];
            for c in 0..3 {
                let d = (t[c] - r[c]) as f64;
                se += d * d;
            }
            n += 3;
        }
    }
    if n == 0 { 0.0 } else { (se / n as f64).sqrt() }
}

fn rmse(a: &Image, b: &Image) -> f64 {
    let mut se = 0.0f64;
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        for c in 0..3 {
            let d = (p[c] - q[c]) as f64;
            se += d * d;
        }
    }
    (se / (3 * a.pixels.len().max(1)) as f64).sqrt()
}

fn flipped(im: &Image) -> Image {
    let w = im.width as usize;
    Image {
        width: im.width,
        height: im.height,
        pixels: im.pixels.chunks(w).rev().flatten().copied().collect(),
    }
}

/// A hint: what the mistake looks like, and the option that undoes it.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Hint {
    /// What was tried: `flip_y`, `shift`, `encoding`, `scale`.
    pub kind: &'static str,
    /// The sentence for the user.
    pub message: String,
    /// RMSE with the mistake undone, against `rmse` as read.
    pub rmse: f64,
    /// RMSE as read.
    pub rmse_as_read: f64,
}

/// A fix counts when it at least halves the RMSE.
const BETTER: f64 = 0.5;

/// Hints for a failing render `test` against `reference`; `other` is the test decoded with
/// the other transfer function (integer formats), `encoding` the one used.
pub fn hints(
    test: &Image,
    reference: &Image,
    other: Option<&Image>,
    encoding: Encoding,
    flipped_already: bool,
) -> Vec<Hint> {
    let base = rmse(test, reference);
    let mut out = Vec::new();
    if base == 0.0 {
        return out;
    }
    let mut hint = |kind, rmse: f64, message: String| {
        if rmse < BETTER * base {
            out.push(Hint {
                kind,
                message,
                rmse,
                rmse_as_read: base,
            });
        }
    };
    let f = rmse(&flipped(test), reference);
    hint(
        "flip_y",
        f,
        if flipped_already {
            "looks vertically flipped: drop --flip-y".into()
        } else {
            "looks vertically flipped (bottom row first): try --flip-y".into()
        },
    );
    let m = 2;
    if reference.width as i32 > 2 * m && reference.height as i32 > 2 * m {
        let here = shifted_rmse(test, reference, 0, 0, m);
        let mut best = (0, 0, here);
        for dy in -m..=m {
            for dx in -m..=m {
                let e = shifted_rmse(test, reference, dx, dy, m);
                if e < best.2 {
                    best = (dx, dy, e);
                }
            }
        }
        if (best.0, best.1) != (0, 0) && best.2 < BETTER * here {
            out.push(Hint {
                kind: "shift",
                message: format!(
                    "best match at ({:+}, {:+}) px: the render's content lies that far from \
                     the reference's (a pixel-centre offset in the camera, or a crop)",
                    best.0, best.1
                ),
                rmse: best.2,
                rmse_as_read: here,
            });
        }
    }
    if let Some(o) = other {
        let (name, flag) = match encoding {
            Encoding::Linear => ("sRGB", "srgb"),
            Encoding::Srgb => ("linear", "linear"),
        };
        let e = rmse(o, reference);
        let mut hint = |kind, rmse: f64, message: String| {
            if rmse < BETTER * base {
                out.push(Hint {
                    kind,
                    message,
                    rmse,
                    rmse_as_read: base,
                });
            }
        };
        hint(
            "encoding",
            e,
            format!("looks {name}-encoded: try --test-encoding {flag}"),
        );
    }
    // a constant scale k (least squares: k = Σ t·r / Σ t²) that the exposure or a light's
    // intensity would explain
    let (mut tr, mut tt) = (0.0f64, 0.0f64);
    for (t, r) in test.pixels.iter().zip(&reference.pixels) {
        for c in 0..3 {
            tr += t[c] as f64 * r[c] as f64;
            tt += t[c] as f64 * t[c] as f64;
        }
    }
    if tt > 0.0 {
        let k = tr / tt;
        if (k - 1.0).abs() > 1e-3 {
            let scaled = Image {
                width: test.width,
                height: test.height,
                pixels: test
                    .pixels
                    .iter()
                    .map(|p| p.map(|v| (v as f64 * k) as f32))
                    .collect(),
            };
            let e = rmse(&scaled, reference);
            if e < BETTER * base {
                let pct = (1.0 / k - 1.0) * 100.0;
                out.push(Hint {
                    kind: "scale",
                    message: format!(
                        "looks {:.1}% {} than the reference throughout (times {:.4}): an \
                         exposure, a light's intensity or a material's scale",
                        pct.abs(),
                        if pct < 0.0 { "darker" } else { "brighter" },
                        1.0 / k
                    ),
                    rmse: e,
                    rmse_as_read: base,
                });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth, lit-looking image with an edge: a disc with a gradient on a dark ground.
    fn picture(w: u32, h: u32) -> Image {
        let pixels = (0..h)
            .flat_map(|y| {
                (0..w).map(move |x| {
                    let (u, v) = (x as f32 / w as f32 - 0.5, y as f32 / h as f32 - 0.4);
                    if u * u + v * v < 0.09 {
                        let s = 0.2 + 0.7 * (1.0 - (u + 0.3).abs()) * (1.0 - v.abs());
                        [s, s * 0.8, s * 0.6]
                    } else {
                        [0.02, 0.02, 0.05]
                    }
                })
            })
            .collect();
        Image {
            width: w,
            height: h,
            pixels,
        }
    }

    fn quantized(im: &Image, enc: Encoding) -> Image {
        let q = |v: f32| {
            let e = match enc {
                Encoding::Linear => v,
                Encoding::Srgb => crate::metrics::flip::srgb_encode(v),
            };
            enc.decode((e.clamp(0.0, 1.0) * 255.0).round() / 255.0)
        };
        Image {
            pixels: im.pixels.iter().map(|p| p.map(q)).collect(),
            ..im.clone()
        }
    }

    #[test]
    fn the_gate_passes_storage_rounding_and_fails_the_four_mistakes() {
        let r = picture(96, 72);
        let f32s = Storage::Float;
        let lin8 = Storage::Integer {
            bits: 8,
            encoding: Encoding::Linear,
        };
        let srgb8 = Storage::Integer {
            bits: 8,
            encoding: Encoding::Srgb,
        };
        assert!(default_gate(&r, &r, f32s).pass());
        // 8-bit storage of the reference itself, in either transfer function
        assert!(default_gate(&quantized(&r, Encoding::Linear), &r, lin8).pass());
        assert!(default_gate(&quantized(&r, Encoding::Srgb), &r, srgb8).pass());
        // halves (f16's 11 significant bits: spacing 2^(e-10) in [2^e, 2^(e+1)))
        let to_half = |v: f32| {
            let q = 2f32.powi(v.log2().floor() as i32 - 10);
            (v / q).round() * q
        };
        let half = Image {
            pixels: r.pixels.iter().map(|p| p.map(to_half)).collect(),
            ..r.clone()
        };
        assert!(default_gate(&half, &r, f32s).pass());
        assert!(default_gate_mask(&half, &r, f32s).iter().all(|m| !m));
        // the four mistakes
        let dark = Image {
            pixels: r.pixels.iter().map(|p| p.map(|v| v * 0.95)).collect(),
            ..r.clone()
        };
        let shifted = Image {
            pixels: (0..72usize)
                .flat_map(|y| (0..96usize).map(move |x| (x, y)))
                .map(|(x, y)| r.pixels[y * 96 + x.saturating_sub(1)])
                .collect(),
            ..r.clone()
        };
        let srgb_as_linear = Image {
            pixels: quantized(&r, Encoding::Srgb)
                .pixels
                .iter()
                .map(|p| p.map(crate::metrics::flip::srgb_encode))
                .collect(),
            ..r.clone()
        };
        for (what, im, s) in [
            ("flipped", flipped(&r), f32s),
            ("shifted", shifted.clone(), f32s),
            ("darker", dark.clone(), f32s),
            ("sRGB read as linear", srgb_as_linear.clone(), lin8),
        ] {
            let g = default_gate(&im, &r, s);
            assert!(!g.pass(), "{what}: {g:?}");
            // the viewer's mask marks the pixels counted
            let mask = default_gate_mask(&im, &r, s);
            assert_eq!(
                mask.iter().filter(|m| **m).count() as u64,
                g.above,
                "{what}"
            );
        }
        // and each gets its hint
        let kinds = |im: &Image, other: Option<&Image>| -> Vec<&'static str> {
            hints(im, &r, other, Encoding::Linear, false)
                .iter()
                .map(|h| h.kind)
                .collect()
        };
        assert!(kinds(&flipped(&r), None).contains(&"flip_y"));
        let h = hints(&shifted, &r, None, Encoding::Linear, false);
        let s = h.iter().find(|h| h.kind == "shift").expect("a shift hint");
        assert!(s.message.contains("(+1, +0)"), "{}", s.message);
        assert!(kinds(&dark, None).contains(&"scale"));
        let decoded_right = quantized(&r, Encoding::Srgb);
        assert!(kinds(&srgb_as_linear, Some(&decoded_right)).contains(&"encoding"));
        // an identical render gets none
        assert!(hints(&r, &r, None, Encoding::Linear, false).is_empty());
    }

    #[test]
    fn srgb_tolerance_is_half_a_code_decoded() {
        let s = Storage::Integer {
            bits: 8,
            encoding: Encoding::Srgb,
        };
        // near white a code is ~0.0089 linear wide: half of it ~0.0045
        let t = s.tolerance(0.99, 0.99);
        assert!((0.004..0.0047).contains(&t), "{t}");
        // near black the sRGB curve is linear with slope 1/12.92
        let t = s.tolerance(0.001, 0.001);
        assert!((t - (0.5 / 255.0 / 12.92 + 1e-6)).abs() < 1e-7, "{t}");
    }
}
