//! Images as other renderers write them, read into linear RGB for comparison.
//!
//! Formats, told by their first bytes (not the file name): OpenEXR (float or half: linear,
//! alpha premultiplied as the format specifies), PFM (float, linear, scanlines bottom row
//! first as the format specifies), Radiance HDR (RGBE, linear), and every format the
//! `image` crate reads — 8- and 16-bit PNG above all, grey or RGB, with or without alpha
//! (straight, as PNG specifies).
//!
//! Float formats are linear, as their specifications say. Integer values `v` (0..=2^b − 1)
//! are first normalized, `e = v / (2^b − 1)`, then decoded with the encoding asked for:
//! `linear`: `I = e`, the inverse of refshade's own PNGs (and of the peers'); `srgb`: the
//! IEC 61966-2-1 EOTF `I = e/12.92` for `e ≤ 0.04045`, else `((e + 0.055)/1.055)^2.4`.
//! Alpha `α` is composited in linear light over a background `B` (`I·α + B·(1 − α)` for
//! straight alpha, `I + B·(1 − α)` for premultiplied) or ignored. `--flip-y` reverses the
//! rows last.

use std::path::Path;

use super::Image;
use super::io::{FileError, ferr};

/// How stored values map to linear light.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// The values are linear light (refshade's PNGs, EXR, PFM, HDR).
    Linear,
    /// The values are sRGB-encoded (most renderers' 8-bit output).
    Srgb,
}

impl Encoding {
    /// The other one.
    pub fn other(self) -> Encoding {
        match self {
            Encoding::Linear => Encoding::Srgb,
            Encoding::Srgb => Encoding::Linear,
        }
    }

    /// The linear value of a stored (normalized) value `e`.
    pub fn decode(self, e: f32) -> f32 {
        match self {
            Encoding::Linear => e,
            Encoding::Srgb => srgb_decode(e),
        }
    }
}

/// The sRGB EOTF of a normalized value, extended to values above 1 and odd below 0.
pub fn srgb_decode(e: f32) -> f32 {
    let a = e.abs();
    let v = if a <= 0.04045 {
        a / 12.92
    } else {
        ((a + 0.055) / 1.055).powf(2.4)
    };
    v.copysign(e)
}

/// What to do with an alpha channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum AlphaMode {
    /// Composite over the background colour, in linear light.
    Over,
    /// Drop the alpha channel and use the colour as stored.
    Ignore,
}

/// How to read an image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReadOptions {
    /// The encoding of stored integer values (float formats are linear).
    pub encoding: Encoding,
    /// What to do with alpha.
    pub alpha: AlphaMode,
    /// The colour under a transparent pixel (linear RGB).
    pub background: [f32; 3],
    /// Reverse the rows after reading (an image stored bottom row first).
    pub flip_y: bool,
}

/// The file format, as its first bytes say.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// OpenEXR.
    Exr,
    /// Portable float map.
    Pfm,
    /// Radiance RGBE.
    Hdr,
    /// PNG.
    Png,
    /// Any other format the `image` crate reads (JPEG, TIFF, BMP, …).
    Other,
}

/// How an image was read (recorded in the JSON beside the figures).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct InputInfo {
    /// The format.
    pub format: Format,
    /// Bits per stored sample: 8 or 16 (integers), 16 or 32 (floats).
    pub bits: u8,
    /// Floating-point samples.
    pub float: bool,
    /// Stored channels: 1 (grey), 2 (grey + alpha), 3 or 4.
    pub channels: u8,
    /// The encoding the values were decoded with.
    pub encoding: Encoding,
    /// What was done with alpha (None: the file has none).
    pub alpha: Option<AlphaInfo>,
    /// Rows reversed by `--flip-y`.
    pub flipped: bool,
    /// Pixels with a channel at the largest integer value (clipped highlights: their
    /// energy above it is lost); 0 for floats.
    pub clipped_pixels: usize,
}

/// The alpha channel's treatment.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct AlphaInfo {
    /// Composited or ignored.
    pub mode: AlphaMode,
    /// Premultiplied (EXR) or straight (PNG and the rest).
    pub premultiplied: bool,
    /// The colour composited over (when `mode` is `over`).
    pub background: [f32; 3],
    /// Pixels with `α < 1`.
    pub transparent_pixels: usize,
}

/// An image read for comparison.
#[derive(Clone, Debug)]
pub struct Input {
    /// Linear RGB, row 0 at the top.
    pub image: Image,
    /// How it was read.
    pub info: InputInfo,
    /// The same file decoded with the other encoding (integer formats only), for
    /// [`encoding_fit`].
    pub other: Option<Image>,
}

/// Stored samples before decoding: normalized RGB(A) values, row 0 first as stored.
struct Raw {
    width: u32,
    height: u32,
    /// RGB, normalized (integers over `2^b − 1`).
    rgb: Vec<[f32; 3]>,
    alpha: Option<Vec<f32>>,
    format: Format,
    bits: u8,
    float: bool,
    channels: u8,
    premultiplied: bool,
}

/// Reads `path` as the options say. Unreadable files, unknown formats and non-finite
/// values are errors naming the file (and the pixel).
pub fn read(path: &Path, opt: &ReadOptions) -> Result<Input, FileError> {
    let bytes = std::fs::read(path).map_err(|e| ferr(path, format!("cannot read: {e}")))?;
    let raw = if bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        read_exr_raw(path)?
    } else if bytes.starts_with(b"PF") || bytes.starts_with(b"Pf") {
        read_pfm(&bytes).map_err(|m| ferr(path, format!("not a valid PFM file: {m}")))?
    } else {
        read_with_image_crate(path, &bytes)?
    };
    finish(raw, opt).map_err(|m| ferr(path, m))
}

/// Samples in memory, as an array library holds them: `height` rows of `width` pixels of
/// `channels` values (3: RGB; 4: RGB and straight alpha), row 0 first.
#[derive(Clone, Copy, Debug)]
pub enum Samples<'a> {
    /// 8-bit integers, over 255 (as a PNG's).
    U8(&'a [u8]),
    /// 16-bit integers, over 65535 (as a 16-bit PNG's).
    U16(&'a [u16]),
    /// Floats: linear light by definition (the encoding does not apply).
    F32(&'a [f32]),
}

/// An image held in memory (a NumPy array, say), read exactly as [`read`] reads a file of
/// the same samples: integers normalized and decoded by `opt.encoding`, floats linear, the
/// alpha of a 4th channel composited (straight, as in a PNG) or ignored, rows flipped.
/// Errors say what is wrong (a shape that does not hold the samples, a non-finite value).
pub fn from_samples(
    width: u32,
    height: u32,
    channels: u8,
    samples: Samples,
    opt: &ReadOptions,
) -> Result<Input, String> {
    if !(channels == 3 || channels == 4) {
        return Err(format!(
            "an image has 3 channels (RGB) or 4 (RGBA), not {channels}"
        ));
    }
    let n = width as usize * height as usize * channels as usize;
    let (values, bits, float): (Vec<f32>, u8, bool) = match samples {
        Samples::U8(v) if v.len() == n => (v.iter().map(|&x| x as f32 / 255.0).collect(), 8, false),
        Samples::U16(v) if v.len() == n => {
            (v.iter().map(|&x| x as f32 / 65535.0).collect(), 16, false)
        }
        Samples::F32(v) if v.len() == n => (v.to_vec(), 32, true),
        _ => {
            return Err(format!(
                "{width}x{height}x{channels} needs {n} samples; the array holds another number"
            ));
        }
    };
    let c = channels as usize;
    let rgb = values.chunks_exact(c).map(|p| [p[0], p[1], p[2]]).collect();
    let alpha = (c == 4).then(|| values.chunks_exact(c).map(|p| p[3]).collect());
    let raw = Raw {
        width,
        height,
        rgb,
        alpha,
        format: Format::Other,
        bits,
        float,
        channels,
        premultiplied: false,
    };
    finish(raw, opt)
}

/// The stored samples checked (every value finite), decoded by the encoding (integer
/// formats only), composited, flipped; and decoded the other way too, for
/// [`encoding_fit`].
fn finish(raw: Raw, opt: &ReadOptions) -> Result<Input, String> {
    if let Some(i) = raw
        .rgb
        .iter()
        .position(|p| p.iter().any(|v| !v.is_finite()))
        .or_else(|| raw.alpha.as_ref()?.iter().position(|v| !v.is_finite()))
    {
        let w = raw.width as usize;
        return Err(format!(
            "non-finite value (NaN or infinity) at pixel ({}, {}) (row 0 at the top, before --flip-y)",
            i % w,
            i / w
        ));
    }
    // float formats hold linear light by their specifications: the encoding is for the
    // integer ones (so one option serves a folder of EXRs and sRGB PNGs)
    let encoding = if raw.float {
        Encoding::Linear
    } else {
        opt.encoding
    };
    let decode = |enc: Encoding| decode(&raw, enc, opt);
    let (image, alpha) = decode(encoding);
    let other = (!raw.float).then(|| decode(encoding.other()).0);
    let top = if raw.float { 0.0 } else { 1.0 };
    let clipped_pixels = if raw.float {
        0
    } else {
        raw.rgb.iter().filter(|p| p.contains(&top)).count()
    };
    Ok(Input {
        image,
        info: InputInfo {
            format: raw.format,
            bits: raw.bits,
            float: raw.float,
            channels: raw.channels,
            encoding,
            alpha,
            flipped: opt.flip_y,
            clipped_pixels,
        },
        other,
    })
}

/// Decodes, composites and flips the stored samples.
fn decode(raw: &Raw, enc: Encoding, opt: &ReadOptions) -> (Image, Option<AlphaInfo>) {
    let (w, h) = (raw.width as usize, raw.height as usize);
    let mut pixels: Vec<[f32; 3]> = raw.rgb.iter().map(|p| p.map(|e| enc.decode(e))).collect();
    let alpha = raw.alpha.as_ref().map(|a| {
        if opt.alpha == AlphaMode::Over {
            for (p, &al) in pixels.iter_mut().zip(a) {
                for k in 0..3 {
                    let c = if raw.premultiplied { p[k] } else { p[k] * al };
                    p[k] = c + opt.background[k] * (1.0 - al);
                }
            }
        }
        AlphaInfo {
            mode: opt.alpha,
            premultiplied: raw.premultiplied,
            background: opt.background,
            transparent_pixels: a.iter().filter(|&&v| v < 1.0).count(),
        }
    });
    if opt.flip_y {
        pixels = (0..h)
            .rev()
            .flat_map(|y| pixels[y * w..(y + 1) * w].iter().copied())
            .collect();
    }
    (
        Image {
            width: raw.width,
            height: raw.height,
            pixels,
        },
        alpha,
    )
}

fn read_exr_raw(path: &Path) -> Result<Raw, FileError> {
    let d = super::io::read_exr(path)?;
    let (rgb, channels) = match d.rgb() {
        Some(im) => (im.pixels, 3),
        None => match d.float("Y") {
            Some(y) => (y.iter().map(|&v| [v; 3]).collect(), 1),
            None => return Err(ferr(path, "no R, G, B (or Y) float channels")),
        },
    };
    let alpha = d.float("A").map(|a| a.to_vec());
    Ok(Raw {
        width: d.width,
        height: d.height,
        rgb,
        channels: channels + alpha.is_some() as u8,
        alpha,
        format: Format::Exr,
        bits: 32,
        float: true,
        premultiplied: true,
    })
}

/// Parses a PFM file: `PF` (RGB) or `Pf` (grey), width and height, a scale whose sign gives
/// the byte order (negative: little-endian), then the rows bottom first.
fn read_pfm(bytes: &[u8]) -> Result<Raw, String> {
    // three whitespace-separated header tokens after the magic, then one whitespace byte
    let mut pos = 2;
    let mut token = || -> Result<String, String> {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        if start == pos {
            return Err("the header ends early".into());
        }
        Ok(String::from_utf8_lossy(&bytes[start..pos]).into_owned())
    };
    let grey = bytes[1] == b'f';
    let w: u32 = token()?.parse().map_err(|_| "bad width")?;
    let h: u32 = token()?.parse().map_err(|_| "bad height")?;
    let scale: f32 = token()?.parse().map_err(|_| "bad scale")?;
    if w == 0 || h == 0 || !scale.is_finite() || scale == 0.0 {
        return Err(format!("bad header: {w}x{h}, scale {scale}"));
    }
    let data = &bytes[(pos + 1).min(bytes.len())..];
    let per = if grey { 1 } else { 3 };
    let need = w as usize * h as usize * per * 4;
    if data.len() < need {
        return Err(format!(
            "{w}x{h} needs {need} bytes of samples, the file holds {}",
            data.len()
        ));
    }
    let value = |i: usize| {
        let b: [u8; 4] = data[4 * i..4 * i + 4].try_into().expect("4 bytes");
        if scale < 0.0 {
            f32::from_le_bytes(b)
        } else {
            f32::from_be_bytes(b)
        }
    };
    let (wu, hu) = (w as usize, h as usize);
    let mut rgb = Vec::with_capacity(wu * hu);
    for y in (0..hu).rev() {
        for x in 0..wu {
            let i = (y * wu + x) * per;
            rgb.push(if grey {
                [value(i); 3]
            } else {
                [value(i), value(i + 1), value(i + 2)]
            });
        }
    }
    Ok(Raw {
        width: w,
        height: h,
        rgb,
        alpha: None,
        format: Format::Pfm,
        bits: 32,
        float: true,
        channels: per as u8,
        premultiplied: false,
    })
}

fn read_with_image_crate(path: &Path, bytes: &[u8]) -> Result<Raw, FileError> {
    use image::DynamicImage as D;
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| ferr(path, format!("cannot read: {e}")))?;
    let format = match reader.format() {
        Some(image::ImageFormat::Png) => Format::Png,
        Some(image::ImageFormat::Hdr) => Format::Hdr,
        Some(_) => Format::Other,
        None => {
            return Err(ferr(
                path,
                "not an image format refshade reads (EXR, PFM, HDR, PNG, JPEG, TIFF, …)",
            ));
        }
    };
    // the image crate's limits (512 MiB a decode) bound what a header may claim; say what
    // it claimed when that is why
    let im = reader.decode().map_err(|e| match e {
        image::ImageError::Limits(_) => {
            let claim = image::ImageReader::new(std::io::Cursor::new(bytes))
                .with_guessed_format()
                .ok()
                .and_then(|r| r.into_dimensions().ok())
                .map_or(String::new(), |(w, h)| {
                    format!(": its header claims {w}x{h} pixels")
                });
            ferr(
                path,
                format!("cannot decode the image: larger than refshade reads (512 MiB){claim}"),
            )
        }
        e => ferr(path, format!("cannot decode the image: {e}")),
    })?;
    let (width, height) = (im.width(), im.height());
    let channels = im.color().channel_count();
    let has_alpha = im.color().has_alpha();
    let (bits, float) = match &im {
        D::ImageRgb32F(_) | D::ImageRgba32F(_) => (32, true),
        _ if im.color().bytes_per_pixel() / channels == 2 => (16, false),
        _ => (8, false),
    };
    let (rgb, alpha): (Vec<[f32; 3]>, Option<Vec<f32>>) = match bits {
        32 => {
            let f = im.to_rgba32f();
            split(f.pixels().map(|p| p.0), has_alpha)
        }
        16 => {
            let f = im.to_rgba16();
            split(
                f.pixels().map(|p| p.0.map(|v| v as f32 / 65535.0)),
                has_alpha,
            )
        }
        _ => {
            let f = im.to_rgba8();
            split(f.pixels().map(|p| p.0.map(|v| v as f32 / 255.0)), has_alpha)
        }
    };
    Ok(Raw {
        width,
        height,
        rgb,
        alpha,
        format,
        bits,
        float,
        channels,
        premultiplied: false,
    })
}

fn split(
    pixels: impl Iterator<Item = [f32; 4]>,
    has_alpha: bool,
) -> (Vec<[f32; 3]>, Option<Vec<f32>>) {
    let (rgb, a): (Vec<[f32; 3]>, Vec<f32>) = pixels.map(|p| ([p[0], p[1], p[2]], p[3])).unzip();
    (rgb, has_alpha.then_some(a))
}

/// `im` stored as `info` says its file was, and read back: the integer formats' encoding,
/// clamp to [0, 1] and rounding to `2^b − 1` levels; Radiance HDR's shared-exponent 8-bit
/// mantissas (RGBE, rounded to nearest). None for float formats (EXR, PFM), whose rounding
/// is far below every measure's. Comparing the reference so stored with itself gives the
/// floor the storage puts under a test image's figures.
pub fn stored_like(im: &Image, info: &InputInfo) -> Option<Image> {
    let enc = info.encoding;
    let pixels: Vec<[f32; 3]> = if !info.float {
        let levels = ((1u32 << info.bits) - 1) as f32;
        let encode = |v: f32| match enc {
            Encoding::Linear => v,
            Encoding::Srgb => crate::metrics::flip::srgb_encode(v),
        };
        im.pixels
            .iter()
            .map(|p| p.map(|v| enc.decode((encode(v.clamp(0.0, 1.0)) * levels).round() / levels)))
            .collect()
    } else if info.format == Format::Hdr {
        im.pixels
            .iter()
            .map(|p| {
                let m = p.iter().copied().fold(0.0f32, f32::max);
                if m < 1e-32 {
                    return [0.0; 3];
                }
                // the exponent e with m < 2^e, mantissas in 1/256 of 2^e
                let step = 2f32.powi(m.log2().floor() as i32 + 1) / 256.0;
                p.map(|v| (v.max(0.0) / step).round() * step)
            })
            .collect()
    } else {
        return None;
    };
    Some(Image {
        width: im.width,
        height: im.height,
        pixels,
    })
}

/// How well an image's two decodings fit a reference: the slope `b` of the least-squares
/// line `ln Y = a + b·ln Y_ref` over the pixels where both are well inside the encoding's
/// range, per decoding. A right decoding gives `b ≈ 1` whatever the exposure (`a`); an
/// sRGB image read as linear gives `b ≈ 1/2.2`, a linear one read as sRGB `b ≈ 2.2`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct EncodingFit {
    /// The encoding the image was read with.
    pub read_as: Encoding,
    /// `b` as read.
    pub slope: f64,
    /// `b` with the other encoding.
    pub slope_other: f64,
    /// Pixels the fit used.
    pub pixels: usize,
    /// The other encoding fits clearly better (`|ln b|` above ln 1.5 as read and under
    /// half that with the other).
    pub looks_wrong: bool,
}

/// The [`EncodingFit`] of an integer-format input against `reference` (None: a float image,
/// or fewer than 100 usable pixels). `mask` limits it to some pixels (the surfaces).
pub fn encoding_fit(
    input: &Input,
    reference: &Image,
    mask: Option<&[bool]>,
) -> Option<EncodingFit> {
    let other = input.other.as_ref()?;
    let lum = |p: &[f32; 3]| 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64;
    // both decodings exceed these bounds at the same pixels only roughly, so the pixels are
    // chosen once, from the reference and the image as read
    let keep: Vec<usize> = (0..reference.pixels.len())
        .filter(|&i| mask.is_none_or(|m| m[i]))
        .filter(|&i| {
            let (yr, yt, yo) = (
                lum(&reference.pixels[i]),
                lum(&input.image.pixels[i]),
                lum(&other.pixels[i]),
            );
            (0.005..0.9).contains(&yr) && yt > 0.002 && yo > 0.002 && yt < 0.98 && yo < 0.98
        })
        .collect();
    if keep.len() < 100 {
        return None;
    }
    let slope = |im: &Image| {
        let n = keep.len() as f64;
        let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
        for &i in &keep {
            let (x, y) = (lum(&reference.pixels[i]).ln(), lum(&im.pixels[i]).ln());
            sx += x;
            sy += y;
            sxx += x * x;
            sxy += x * y;
        }
        let var = sxx - sx * sx / n;
        if var <= 1e-9 * n {
            return f64::NAN;
        }
        (sxy - sx * sy / n) / var
    };
    let (b, b_other) = (slope(&input.image), slope(other));
    if !(b.is_finite() && b_other.is_finite() && b > 0.0 && b_other > 0.0) {
        return None;
    }
    let (e, e_other) = (b.ln().abs(), b_other.ln().abs());
    Some(EncodingFit {
        read_as: input.info.encoding,
        slope: b,
        slope_other: b_other,
        pixels: keep.len(),
        looks_wrong: e > 1.5f64.ln() && e_other < 0.5 * e,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An array in memory reads as the PNG file of the same samples reads: 8- and 16-bit,
    /// RGB and RGBA (straight alpha over a background), both encodings, flipped or not.
    #[test]
    fn samples_in_memory_read_as_the_same_png() {
        let dir = tempfile::tempdir().unwrap();
        let (w, h) = (5u32, 3u32);
        let v8: Vec<u8> = (0..w * h * 4).map(|i| (i * 37 % 256) as u8).collect();
        let v16: Vec<u16> = (0..w * h * 4).map(|i| (i * 4099 % 65536) as u16).collect();
        for channels in [3u8, 4] {
            let c = channels as usize;
            let take8: Vec<u8> = v8.chunks(4).flat_map(|p| p[..c].to_vec()).collect();
            let take16: Vec<u16> = v16.chunks(4).flat_map(|p| p[..c].to_vec()).collect();
            let p8 = dir.path().join(format!("a{c}.png"));
            let p16 = dir.path().join(format!("b{c}.png"));
            if c == 3 {
                image::RgbImage::from_raw(w, h, take8.clone())
                    .unwrap()
                    .save(&p8)
                    .unwrap();
                image::ImageBuffer::<image::Rgb<u16>, _>::from_raw(w, h, take16.clone())
                    .unwrap()
                    .save(&p16)
                    .unwrap();
            } else {
                image::RgbaImage::from_raw(w, h, take8.clone())
                    .unwrap()
                    .save(&p8)
                    .unwrap();
                image::ImageBuffer::<image::Rgba<u16>, _>::from_raw(w, h, take16.clone())
                    .unwrap()
                    .save(&p16)
                    .unwrap();
            }
            for encoding in [Encoding::Linear, Encoding::Srgb] {
                for flip_y in [false, true] {
                    let opt = ReadOptions {
                        encoding,
                        alpha: AlphaMode::Over,
                        background: [0.25, 0.5, 1.0],
                        flip_y,
                    };
                    let file = read(&p8, &opt).unwrap();
                    let mem = from_samples(w, h, channels, Samples::U8(&take8), &opt).unwrap();
                    assert_eq!(file.image.pixels, mem.image.pixels, "8-bit, {c} channels");
                    assert_eq!(file.info.alpha, mem.info.alpha);
                    let file = read(&p16, &opt).unwrap();
                    let mem = from_samples(w, h, channels, Samples::U16(&take16), &opt).unwrap();
                    assert_eq!(file.image.pixels, mem.image.pixels, "16-bit, {c} channels");
                }
            }
        }
        let opt = ReadOptions {
            encoding: Encoding::Srgb,
            alpha: AlphaMode::Ignore,
            background: [0.0; 3],
            flip_y: false,
        };
        // floats are linear whatever the encoding says; a NaN and a wrong length are refused
        let f = [0.5f32, 2.0, 0.0];
        let im = from_samples(1, 1, 3, Samples::F32(&f), &opt).unwrap();
        assert_eq!(im.image.pixels, vec![[0.5, 2.0, 0.0]]);
        let e = from_samples(1, 1, 3, Samples::F32(&[f32::NAN, 0.0, 0.0]), &opt).unwrap_err();
        assert!(
            e.contains("non-finite value") && e.contains("(0, 0)"),
            "{e}"
        );
        let e = from_samples(2, 1, 3, Samples::F32(&f), &opt).unwrap_err();
        assert!(e.contains("2x1x3 needs 6 samples"), "{e}");
        assert!(from_samples(1, 1, 2, Samples::F32(&f[..2]), &opt).is_err());
    }

    #[test]
    fn the_srgb_decoding_inverts_the_encoding_used_by_flip() {
        for i in 0..=1000 {
            let v = i as f32 / 1000.0;
            let e = crate::metrics::flip::srgb_encode(v);
            assert!((srgb_decode(e) - v).abs() < 2e-6, "{v}");
        }
        // the two pieces meet at the breakpoint, and 0.5 decodes to 0.2140 (the table value)
        assert!((srgb_decode(0.5) - 0.214_041_14).abs() < 1e-6);
        assert_eq!(srgb_decode(-0.5), -srgb_decode(0.5));
    }

    fn pfm(w: u32, h: u32, grey: bool, le: bool, values: &[f32]) -> Vec<u8> {
        let mut b = format!(
            "{}\n{w} {h}\n{}\n",
            if grey { "Pf" } else { "PF" },
            if le { "-1.0" } else { "1.0" }
        )
        .into_bytes();
        for v in values {
            b.extend(if le { v.to_le_bytes() } else { v.to_be_bytes() });
        }
        b
    }

    #[test]
    fn pfm_rows_are_bottom_first_in_either_byte_order() {
        // 2x2, stored bottom row (0.1, 0.2) then top row (0.3, 0.4)
        let v = [0.1, 0.1, 0.1, 0.2, 0.2, 0.2, 0.3, 0.3, 0.3, 0.4, 0.4, 0.4];
        for le in [true, false] {
            let r = read_pfm(&pfm(2, 2, false, le, &v)).unwrap();
            assert_eq!(r.rgb, vec![[0.3; 3], [0.4; 3], [0.1; 3], [0.2; 3]]);
        }
        let r = read_pfm(&pfm(2, 1, true, true, &[0.5, 2.0])).unwrap();
        assert_eq!(r.rgb, vec![[0.5; 3], [2.0; 3]]);
        assert!(read_pfm(&pfm(2, 2, false, true, &v[..9])).is_err());
        assert!(read_pfm(b"PF\n2").is_err());
    }

    #[test]
    fn alpha_is_composited_in_linear_light() {
        // one column, two rows
        let raw = Raw {
            width: 1,
            height: 2,
            rgb: vec![[0.5, 0.5, 0.5], [1.0, 0.0, 0.0]],
            alpha: Some(vec![0.5, 0.0]),
            format: Format::Png,
            bits: 8,
            float: false,
            channels: 4,
            premultiplied: false,
        };
        let opt = ReadOptions {
            encoding: Encoding::Srgb,
            alpha: AlphaMode::Over,
            background: [0.2, 0.4, 0.6],
            flip_y: true,
        };
        let (im, a) = decode(&raw, Encoding::Srgb, &opt);
        let c = srgb_decode(0.5) * 0.5;
        // flipped: the transparent pixel first; it shows the background exactly
        assert_eq!(im.pixels[0], [0.2, 0.4, 0.6]);
        assert_eq!(im.pixels[1], [c + 0.1, c + 0.2, c + 0.3]);
        assert_eq!(a.unwrap().transparent_pixels, 2);
        assert_eq!(im.height, 2);
        // premultiplied (EXR): the colour is already multiplied by alpha
        let raw = Raw {
            premultiplied: true,
            ..raw
        };
        let opt = ReadOptions {
            encoding: Encoding::Linear,
            flip_y: false,
            ..opt
        };
        let (im, _) = decode(&raw, Encoding::Linear, &opt);
        assert_eq!(im.pixels[0], [0.5 + 0.1, 0.5 + 0.2, 0.5 + 0.3]);
        let (im, _) = decode(
            &raw,
            Encoding::Linear,
            &ReadOptions {
                alpha: AlphaMode::Ignore,
                ..opt
            },
        );
        assert_eq!(im.pixels, raw.rgb);
    }
}
