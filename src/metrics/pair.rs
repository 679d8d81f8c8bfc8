//! A test image and its reference read as they come (any renderer's files, with or without
//! AOV folders), checked against each other, and measured: what `compare` and `verify` do
//! to every pair, as one set of functions the command line and the Python package call.

use std::path::{Path, PathBuf};

use crate::image::input::{self, AlphaMode, Encoding, EncodingFit, Input, ReadOptions};
use crate::image::io;
use crate::image::{Aovs, Image};
use crate::metrics::{self, Comparison, named::Needs};

/// Why a pair cannot be read or measured: the message names the file.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct PairError(pub String);

fn perr(m: impl Into<String>) -> PairError {
    PairError(m.into())
}

impl From<io::FileError> for PairError {
    fn from(e: io::FileError) -> Self {
        PairError(e.to_string())
    }
}

impl From<metrics::CompareError> for PairError {
    fn from(e: metrics::CompareError) -> Self {
        PairError(e.to_string())
    }
}

/// How a test image (a render) is read.
#[derive(clap::Args, Clone, Debug)]
pub struct TestReading {
    /// The test image's encoding, if it is 8- or 16-bit (EXR, PFM and HDR are linear by
    /// their specifications): linear (refshade's and the peers' PNGs) or srgb (most
    /// renderers' output). A warning says when the other one fits the reference clearly
    /// better.
    #[arg(long, value_enum, default_value = "linear")]
    pub test_encoding: Encoding,
    /// An alpha channel is composited over the background in linear light (over; straight
    /// alpha for PNG, premultiplied for EXR) or dropped (ignore).
    #[arg(long, value_enum, default_value = "over")]
    pub alpha: AlphaMode,
    /// The background colour `R,G,B` (linear) under transparent pixels (default: the scene's,
    /// from the reference's AOVs; black without them).
    #[arg(long, value_parser = parse_rgb, value_name = "R,G,B")]
    pub background: Option<[f32; 3]>,
    /// The test image is stored bottom row first (OpenGL's glReadPixels order): reverse it.
    #[arg(long)]
    pub flip_y: bool,
}

/// How the two images are read: the test as [`TestReading`] says, the reference in its
/// encoding (`verify`'s references are EXR, linear by their specification, so it reads
/// them with [`TestReading`] alone).
#[derive(clap::Args, Clone, Debug)]
pub struct ReadSettings {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub test: TestReading,
    /// The reference image's encoding, if it is 8- or 16-bit.
    #[arg(long, value_enum, default_value = "linear")]
    pub ref_encoding: Encoding,
}

impl TestReading {
    /// The command-line words that read a test image this way (`compare`'s and `verify`'s
    /// flags; the defaults left out).
    pub fn words(&self) -> Vec<String> {
        use clap::ValueEnum;
        let name = |v: Option<clap::builder::PossibleValue>| {
            v.map_or_else(String::new, |p| p.get_name().to_string())
        };
        let mut w = Vec::new();
        if self.test_encoding != Encoding::Linear {
            w.extend([
                "--test-encoding".into(),
                name(self.test_encoding.to_possible_value()),
            ]);
        }
        if self.alpha != AlphaMode::Over {
            w.extend(["--alpha".into(), name(self.alpha.to_possible_value())]);
        }
        if let Some([r, g, b]) = self.background {
            w.extend(["--background".into(), format!("{r:?},{g:?},{b:?}")]);
        }
        if self.flip_y {
            w.push("--flip-y".into());
        }
        w
    }
}

impl MeasureSettings {
    /// The command-line words of these settings (the defaults left out).
    pub fn words(&self) -> Vec<String> {
        let mut w = Vec::new();
        if self.ppd != crate::metrics::flip::DEFAULT_PPD {
            w.extend(["--ppd".into(), format!("{:?}", self.ppd)]);
        }
        if self.exposure != 1.0 {
            w.extend(["--exposure".into(), format!("{:?}", self.exposure)]);
        }
        if self.kink_threshold != crate::metrics::mach::DEFAULT_KINK_THRESHOLD {
            w.extend([
                "--kink-threshold".into(),
                format!("{:?}", self.kink_threshold),
            ]);
        }
        w
    }
}

impl ReadSettings {
    /// A linear reference read beside a test read as `test` says (EXR references).
    pub fn linear_reference(test: TestReading) -> Self {
        ReadSettings {
            test,
            ref_encoding: Encoding::Linear,
        }
    }
}

/// The viewing condition and measure settings.
#[derive(clap::Args, Clone, Debug)]
pub struct MeasureSettings {
    /// Pixels per degree of the viewing condition (FLIP's default: a 0.7 m wide 4K monitor
    /// at 0.7 m). Figures per degree depend on it; to compare resolutions at one angular
    /// size, scale it with the width.
    #[arg(long, default_value_t = crate::metrics::flip::DEFAULT_PPD)]
    pub ppd: f64,
    /// Display scale before the display-referred metrics (PSNR, SSIM, FLIP, the band
    /// measure): I·exposure, clamped to [0, 1], as the scene's tone = "exposure".
    #[arg(long, default_value_t = 1.0)]
    pub exposure: f32,
    /// The Mach kink excess (contrast per degree) counted as "above" in the fraction of
    /// edge length.
    #[arg(long, default_value_t = crate::metrics::mach::DEFAULT_KINK_THRESHOLD)]
    pub kink_threshold: f64,
}

impl MeasureSettings {
    /// Checks the settings: a positive, finite ppd and exposure, a kink threshold ≥ 0.
    pub fn validate(&self) -> Result<(), PairError> {
        if !(self.ppd > 0.0 && self.ppd.is_finite()) {
            return Err(perr(format!(
                "--ppd {}: must be a positive number",
                self.ppd
            )));
        }
        if !(self.kink_threshold >= 0.0 && self.kink_threshold.is_finite()) {
            return Err(perr(format!(
                "--kink-threshold {}: must be a number ≥ 0",
                self.kink_threshold
            )));
        }
        if !(self.exposure > 0.0 && self.exposure.is_finite()) {
            return Err(perr(format!(
                "--exposure {}: must be a positive number",
                self.exposure
            )));
        }
        Ok(())
    }
}

/// `R,G,B`: three finite numbers ≥ 0.
pub fn parse_rgb(s: &str) -> Result<[f32; 3], String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("{s:?}: expected three numbers R,G,B"))?;
    match v[..] {
        [r, g, b] if v.iter().all(|x| x.is_finite() && *x >= 0.0) => Ok([r, g, b]),
        _ => Err(format!("{s:?}: expected three finite numbers ≥ 0, R,G,B")),
    }
}

impl Default for TestReading {
    /// The command line's defaults: a linear 8/16-bit file, alpha composited over the
    /// background, top row first.
    fn default() -> Self {
        TestReading {
            test_encoding: Encoding::Linear,
            alpha: AlphaMode::Over,
            background: None,
            flip_y: false,
        }
    }
}

impl Default for ReadSettings {
    /// [`TestReading`]'s defaults and a linear reference.
    fn default() -> Self {
        ReadSettings::linear_reference(TestReading::default())
    }
}

impl Default for MeasureSettings {
    /// The command line's defaults: FLIP's viewing condition, exposure 1.
    fn default() -> Self {
        MeasureSettings {
            ppd: metrics::flip::DEFAULT_PPD,
            exposure: 1.0,
            kink_threshold: metrics::mach::DEFAULT_KINK_THRESHOLD,
        }
    }
}

/// Two images and their AOVs, read and checked against each other.
pub struct Pair {
    /// The image under test, as read.
    pub test: Input,
    /// The test renderer's `lambert` image.
    pub test_lambert: Option<Input>,
    /// The reference image, as read.
    pub reference: Input,
    /// The test render's AOV folder, if given.
    pub test_aovs: Option<Aovs>,
    /// The reference's AOV folder, if given.
    pub ref_aovs: Option<Aovs>,
    /// The colour under transparent pixels, and where it came from.
    pub background: ([f32; 3], &'static str),
    /// Each integer-format image's encoding fit against the other.
    pub test_fit: Option<EncodingFit>,
    /// The reference's encoding fit against the test.
    pub ref_fit: Option<EncodingFit>,
    /// Warnings for the user (an encoding that looks wrong, clipped pixels).
    pub warnings: Vec<String>,
}

/// The files a comparison reads (no output may overwrite them).
pub fn inputs(test: &Path, reference: &Path, aovs: &[&Path]) -> Vec<PathBuf> {
    let mut v = vec![test.to_owned(), reference.to_owned()];
    for d in aovs {
        v.extend(io::AOV_FILES.iter().map(|f| d.join(f)));
    }
    v
}

/// Reads both images and the AOV folders, and checks that they belong together: one size,
/// and (for float images) AOVs whose terms sum to the image.
pub fn read_pair(
    test: &Path,
    reference: &Path,
    test_aov: Option<&Path>,
    ref_aov: Option<&Path>,
    test_lambert: Option<&Path>,
    settings: &ReadSettings,
) -> Result<Pair, PairError> {
    let r = &settings.test;
    let read_aovs = |d: Option<&Path>| -> Result<Option<Aovs>, PairError> {
        Ok(d.map(io::read_aovs).transpose()?)
    };
    let (test_aovs, ref_aovs) = (read_aovs(test_aov)?, read_aovs(ref_aov)?);
    let background = match (r.background, &ref_aovs) {
        (Some(b), _) => (b, "--background"),
        (None, Some(a)) => match metrics::outside::background_colour(a) {
            Some(b) => (b, "the reference's AOVs"),
            None => (
                [0.0; 3],
                "black (the reference's AOVs have no background pixel)",
            ),
        },
        (None, None) => ([0.0; 3], "black (no --background or --ref-aov)"),
    };
    let opt = |encoding, flip_y| ReadOptions {
        encoding,
        alpha: r.alpha,
        background: background.0,
        flip_y,
    };
    let t = input::read(test, &opt(r.test_encoding, r.flip_y))?;
    let rf = input::read(reference, &opt(settings.ref_encoding, false))?;
    let lambert = test_lambert
        .map(|p| input::read(p, &opt(r.test_encoding, r.flip_y)))
        .transpose()?;
    let size = |im: &Image| [im.width, im.height];
    if let (Some(l), Some(p)) = (&lambert, test_lambert) {
        if size(&l.image) != size(&t.image) {
            return Err(perr(format!(
                "{}: {}x{}, but the test image {} is {}x{}",
                p.display(),
                l.image.width,
                l.image.height,
                test.display(),
                t.image.width,
                t.image.height
            )));
        }
    }
    if size(&t.image) != size(&rf.image) {
        return Err(perr(format!(
            "{}: {}x{}, but the reference {} is {}x{}",
            test.display(),
            t.image.width,
            t.image.height,
            reference.display(),
            rf.image.width,
            rf.image.height
        )));
    }
    for (dir, aovs, im, image_path) in [
        (test_aov, &test_aovs, &t, test),
        (ref_aov, &ref_aovs, &rf, reference),
    ] {
        if let (Some(dir), Some(a)) = (dir, aovs) {
            belongs(dir, a, im, image_path)?;
        }
    }
    let mask: Option<Vec<bool>> = ref_aovs
        .as_ref()
        .map(|a| a.triangle_id.iter().map(|&i| i != u32::MAX).collect());
    let test_fit = input::encoding_fit(&t, &rf.image, mask.as_deref());
    let ref_fit = input::encoding_fit(&rf, &t.image, mask.as_deref());
    let mut warnings = Vec::new();
    for (fit, path, flag, input) in [
        (&test_fit, test, "--test-encoding", &t),
        (&ref_fit, reference, "--ref-encoding", &rf),
    ] {
        if let Some(f) = fit.as_ref().filter(|f| f.looks_wrong) {
            let other = serde_json::to_value(f.read_as.other()).expect("serializable");
            warnings.push(format!(
                "{} looks {} but is read as {}: ln Y against the other image's has slope {:.3} as read, {:.3} decoded as {} (1 when the encoding is right); pass {flag} {}",
                path.display(),
                if f.read_as == Encoding::Linear { "sRGB-encoded" } else { "linear" },
                encoding_name(f.read_as),
                f.slope,
                f.slope_other,
                other.as_str().unwrap_or("?"),
                other.as_str().unwrap_or("?"),
            ));
        }
        if input.info.clipped_pixels > 0 {
            warnings.push(format!(
                "{}: {} pixels have a channel at the largest {}-bit value (clipped): light above it is lost to every figure",
                path.display(),
                input.info.clipped_pixels,
                input.info.bits
            ));
        }
    }
    Ok(Pair {
        test: t,
        test_lambert: lambert,
        reference: rf,
        test_aovs,
        ref_aovs,
        background,
        test_fit,
        ref_fit,
        warnings,
    })
}

fn encoding_name(e: Encoding) -> &'static str {
    match e {
        Encoding::Linear => "linear",
        Encoding::Srgb => "srgb",
    }
}

/// Checks that an AOV folder belongs to an image: the same size, and for a float image
/// (not composited) terms that sum to it. The sum of the five f32 terms rounds each once
/// (≤ 2⁻²⁴ of their sum) and the beauty once more; 1e-5 of the terms' magnitude (at least
/// 1e-5) is 20× that rounding, and far below what another scene or camera differs by.
fn belongs(dir: &Path, a: &Aovs, im: &Input, image_path: &Path) -> Result<(), PairError> {
    let (w, h) = (a.specular.width, a.specular.height);
    if (w, h) != (im.image.width, im.image.height) {
        return Err(perr(format!(
            "{}: the AOVs are {w}x{h}, but {} is {}x{}",
            dir.display(),
            image_path.display(),
            im.image.width,
            im.image.height
        )));
    }
    let composited = im
        .info
        .alpha
        .as_ref()
        .is_some_and(|x| x.mode == AlphaMode::Over);
    if !im.info.float || composited || im.info.flipped {
        return Ok(());
    }
    let terms = [
        &a.emissive,
        &a.ambient,
        &a.diffuse,
        &a.specular,
        &a.background,
    ];
    for (i, p) in im.image.pixels.iter().enumerate() {
        for k in 0..3 {
            let sum: f32 = terms.iter().map(|t| t.pixels[i][k]).sum();
            let mag: f32 = terms.iter().map(|t| t.pixels[i][k].abs()).sum();
            if (sum - p[k]).abs() > 1e-5 * mag.max(1.0) {
                return Err(perr(format!(
                    "{}: these AOVs do not belong to {}: at pixel ({}, {}) their terms sum to {sum} ({}), the image holds {} (an AOV folder of another scene, camera or render?)",
                    dir.display(),
                    image_path.display(),
                    i % w as usize,
                    i / w as usize,
                    ["R", "G", "B"][k],
                    p[k]
                )));
            }
        }
    }
    Ok(())
}

/// The comparison of a pair.
pub fn measure(pair: &Pair, m: &MeasureSettings) -> Result<Comparison, metrics::CompareError> {
    metrics::compare(
        &pair.test.image,
        &pair.reference.image,
        &metrics::CompareInputs {
            test_aovs: pair.test_aovs.as_ref(),
            reference_aovs: pair.ref_aovs.as_ref(),
            test_lambert: pair.test_lambert.as_ref().map(|l| &l.image),
            display_scale: m.exposure,
            ppd: m.ppd,
            kink_threshold: m.kink_threshold,
        },
    )
}

/// The Mach figures of the reference stored as the test image is (its bits, encoding),
/// measured like the test: what the storage alone scores.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StorageFloor {
    /// The storage, in words (`8-bit linear`).
    pub stored_as: String,
    /// The mean Mach kink excess the storage alone scores (contrast per degree).
    pub mach_kink: f64,
    /// The mean Mach band response the storage alone scores (ΔL*).
    pub mach_band: f64,
}

/// The [`StorageFloor`] of the pair's test image (None for float storage or no AOVs).
pub fn storage_floor(pair: &Pair, m: &MeasureSettings) -> Result<Option<StorageFloor>, PairError> {
    let info = &pair.test.info;
    let Some(stored) = input::stored_like(&pair.reference.image, info) else {
        return Ok(None);
    };
    let mach = metrics::mach_only(
        &stored,
        &pair.reference.image,
        &metrics::CompareInputs {
            test_aovs: pair.test_aovs.as_ref(),
            reference_aovs: pair.ref_aovs.as_ref(),
            test_lambert: None,
            display_scale: m.exposure,
            ppd: m.ppd,
            kink_threshold: m.kink_threshold,
        },
    )?;
    Ok(mach.map(|mach| StorageFloor {
        stored_as: if info.float {
            "Radiance RGBE (8-bit shared-exponent mantissas)".to_string()
        } else {
            format!("{}-bit {}", info.bits, encoding_name(info.encoding))
        },
        mach_kink: mach.geometric.excess.mean,
        mach_band: mach.perceptual.band.mean,
    }))
}

/// How the inputs were read, for the JSON.
pub fn reading_json(pair: &Pair) -> serde_json::Value {
    serde_json::json!({
        "test": pair.test.info,
        "test_lambert": pair.test_lambert.as_ref().map(|l| &l.info),
        "reference": pair.reference.info,
        "background": { "colour": pair.background.0, "from": pair.background.1 },
        "encoding_fit": { "test": pair.test_fit, "reference": pair.ref_fit },
        "warnings": pair.warnings,
    })
}

/// What a comparison can measure with these folders.
pub fn have(test_aov: bool, ref_aov: bool) -> Needs {
    match (test_aov, ref_aov) {
        (_, true) => Needs::RefAov,
        (true, false) => Needs::AnyAov,
        _ => Needs::Images,
    }
}
