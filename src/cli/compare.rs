//! `refshade compare`: two images read as they come (any renderer's), every metric their
//! AOVs allow, thresholds, and the JSON and heatmap outputs. `verify` reuses the pieces.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;

use crate::image::input::{self, AlphaMode, Encoding, EncodingFit, Input, ReadOptions};
use crate::image::io::{self, OutputSet};
use crate::image::{Aovs, Image};
use crate::metrics::{self, Comparison, EdgeSource};

#[derive(Args, Debug)]
pub(super) struct CompareArgs {
    /// The image under test: EXR, PFM, Radiance HDR, 8- or 16-bit PNG (or any format the
    /// `image` crate reads), told by its content.
    test: PathBuf,
    /// The reference image (the same formats), the same size.
    reference: PathBuf,
    /// The test render's --aov folder (ids, depth, terms): the Mach measures at its own edges
    /// and, with --ref-aov, the highlight measures of its own specular term.
    #[arg(long)]
    test_aov: Option<PathBuf>,
    /// The reference render's --aov folder: its normals decide which edges are creases;
    /// without --test-aov (an image of another renderer) it alone gives the Mach measures at
    /// the reference's edges and the highlight measures of an estimated specular term.
    #[arg(long)]
    ref_aov: Option<PathBuf>,
    /// The test renderer's image of the same scene with render.model = "lambert" (no
    /// specular term), read as the test is: with --ref-aov and no --test-aov, the highlight
    /// measures then take test − this, exact, instead of an estimate.
    #[arg(long)]
    test_lambert: Option<PathBuf>,
    #[command(flatten)]
    reading: ReadArgs,
    #[command(flatten)]
    measures: MeasureArgs,
    /// Write every figure as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write the heatmaps (signed, absolute, FLIP; with AOVs the two Mach maps) side by
    /// side as one PNG, each with its colour bar and scale.
    #[arg(long)]
    heatmap: Option<PathBuf>,
    /// `METRIC=VALUE`: exit 1 when the metric exceeds the value (repeatable). Metrics: rmse,
    /// mae, max_abs, rel_mse, p95, p99, flip, flip_p99, ssim_loss (1 − MSSIM); with an AOV
    /// folder mach_kink, mach_band; with --ref-aov specular_rmse, missed.
    #[arg(long = "fail-above", value_name = "METRIC=VALUE")]
    fail_above: Vec<String>,
}

/// How the two images are read.
#[derive(Args, Clone, Debug)]
pub(super) struct ReadArgs {
    /// The test image's encoding, if it is 8- or 16-bit (EXR, PFM and HDR are linear by
    /// their specifications): linear (refshade's and the peers' PNGs) or srgb (most
    /// renderers' output). A warning says when the other one fits the reference clearly
    /// better.
    #[arg(long, value_enum, default_value = "linear")]
    pub test_encoding: Encoding,
    /// The reference image's encoding, if it is 8- or 16-bit.
    #[arg(long, value_enum, default_value = "linear")]
    pub ref_encoding: Encoding,
    /// An alpha channel is composited over the background in linear light (over; straight
    /// alpha for PNG, premultiplied for EXR) or dropped (ignore).
    #[arg(long, value_enum, default_value = "over")]
    pub alpha: AlphaMode,
    /// The background colour `R,G,B` (linear) under transparent pixels (default: the scene's,
    /// from --ref-aov; black without it).
    #[arg(long, value_parser = parse_rgb, value_name = "R,G,B")]
    pub background: Option<[f32; 3]>,
    /// The test image is stored bottom row first (OpenGL's glReadPixels order): reverse it.
    #[arg(long)]
    pub flip_y: bool,
}

/// The viewing condition and measure settings.
#[derive(Args, Clone, Debug)]
pub(super) struct MeasureArgs {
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

impl MeasureArgs {
    pub fn validate(&self) -> Result<()> {
        super::positive("--ppd", self.ppd)?;
        if !(self.kink_threshold >= 0.0 && self.kink_threshold.is_finite()) {
            bail!(
                "--kink-threshold {}: must be a number ≥ 0",
                self.kink_threshold
            );
        }
        if !(self.exposure > 0.0 && self.exposure.is_finite()) {
            bail!("--exposure {}: must be a positive number", self.exposure);
        }
        Ok(())
    }
}

fn parse_rgb(s: &str) -> Result<[f32; 3], String> {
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

use crate::metrics::named::{self, Needs};

/// One `METRIC=VALUE` threshold.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub(super) struct Limit {
    pub metric: String,
    pub value: f64,
}

/// Parses `METRIC=VALUE` (`what` names the flag or file in messages); `have` is what the
/// comparison will have.
pub(super) fn parse_limit(spec: &str, what: &str, have: Needs) -> Result<Limit> {
    let (name, value) = spec
        .split_once('=')
        .ok_or_else(|| anyhow!("{what} {spec}: expected METRIC=VALUE"))?;
    let value: f64 = value
        .trim()
        .parse()
        .map_err(|_| anyhow!("{what} {spec}: {value:?} is not a number"))?;
    limit(name.trim(), value, what, have)
}

/// A threshold on `name`, checked: a known metric, a number, available with `have`.
pub(super) fn limit(name: &str, value: f64, what: &str, have: Needs) -> Result<Limit> {
    let Some(needs) = named::needs(name) else {
        let names: Vec<&str> = named::METRICS.iter().map(|m| m.0).collect();
        bail!("{what}: unknown metric {name:?} ({})", names.join(", "));
    };
    if value.is_nan() {
        bail!("{what}: {name} = NaN is not a threshold");
    }
    if needs > have {
        bail!(
            "{what}: {name} needs {}",
            if needs == Needs::AnyAov {
                "--test-aov or --ref-aov"
            } else {
                "--ref-aov"
            }
        );
    }
    Ok(Limit {
        metric: name.to_string(),
        value,
    })
}

/// The value of a checked metric name.
pub(super) fn metric_value(c: &Comparison, name: &str) -> f64 {
    named::value(c, name).expect("names are checked when the limits are parsed")
}

/// The thresholds exceeded, as `metric = value > limit`.
pub(super) fn failures(c: &Comparison, limits: &[Limit]) -> Vec<String> {
    limits
        .iter()
        .filter(|l| metric_value(c, &l.metric) > l.value)
        .map(|l| {
            format!(
                "{} = {:.6e} > {:e}",
                l.metric,
                metric_value(c, &l.metric),
                l.value
            )
        })
        .collect()
}

/// Two images and their AOVs, read and checked against each other.
pub(super) struct Pair {
    pub test: Input,
    /// The test renderer's `lambert` image.
    pub test_lambert: Option<Input>,
    pub reference: Input,
    pub test_aovs: Option<Aovs>,
    pub ref_aovs: Option<Aovs>,
    /// The colour under transparent pixels, and where it came from.
    pub background: ([f32; 3], &'static str),
    /// Each integer-format image's encoding fit against the other.
    pub test_fit: Option<EncodingFit>,
    pub ref_fit: Option<EncodingFit>,
    /// Warnings for the user (an encoding that looks wrong, clipped pixels).
    pub warnings: Vec<String>,
}

/// The files a comparison reads (no output may overwrite them).
pub(super) fn inputs(test: &Path, reference: &Path, aovs: &[&Path]) -> Vec<PathBuf> {
    let mut v = vec![test.to_owned(), reference.to_owned()];
    for d in aovs {
        v.extend(io::AOV_FILES.iter().map(|f| d.join(f)));
    }
    v
}

/// Reads both images and the AOV folders, and checks that they belong together: one size,
/// and (for float images) AOVs whose terms sum to the image.
pub(super) fn read_pair(
    test: &Path,
    reference: &Path,
    test_aov: Option<&Path>,
    ref_aov: Option<&Path>,
    test_lambert: Option<&Path>,
    r: &ReadArgs,
) -> Result<Pair> {
    let read_aovs = |d: Option<&Path>| -> Result<Option<Aovs>> {
        d.map(|d| io::read_aovs(d).map_err(anyhow::Error::from))
            .transpose()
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
    let rf = input::read(reference, &opt(r.ref_encoding, false))?;
    let lambert = test_lambert
        .map(|p| input::read(p, &opt(r.test_encoding, r.flip_y)))
        .transpose()?;
    let size = |im: &Image| [im.width, im.height];
    if let (Some(l), Some(p)) = (&lambert, test_lambert) {
        if size(&l.image) != size(&t.image) {
            bail!(
                "{}: {}x{}, but the test image {} is {}x{}",
                p.display(),
                l.image.width,
                l.image.height,
                test.display(),
                t.image.width,
                t.image.height
            );
        }
    }
    if size(&t.image) != size(&rf.image) {
        bail!(
            "{}: {}x{}, but the reference {} is {}x{}",
            test.display(),
            t.image.width,
            t.image.height,
            reference.display(),
            rf.image.width,
            rf.image.height
        );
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
fn belongs(dir: &Path, a: &Aovs, im: &Input, image_path: &Path) -> Result<()> {
    let (w, h) = (a.specular.width, a.specular.height);
    if (w, h) != (im.image.width, im.image.height) {
        bail!(
            "{}: the AOVs are {w}x{h}, but {} is {}x{}",
            dir.display(),
            image_path.display(),
            im.image.width,
            im.image.height
        );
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
                bail!(
                    "{}: these AOVs do not belong to {}: at pixel ({}, {}) their terms sum to {sum} ({}), the image holds {} (an AOV folder of another scene, camera or render?)",
                    dir.display(),
                    image_path.display(),
                    i % w as usize,
                    i / w as usize,
                    ["R", "G", "B"][k],
                    p[k]
                );
            }
        }
    }
    Ok(())
}

/// The comparison of a pair.
pub(super) fn measure(pair: &Pair, m: &MeasureArgs) -> Result<Comparison, metrics::CompareError> {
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
pub(super) struct StorageFloor {
    pub stored_as: String,
    pub mach_kink: f64,
    pub mach_band: f64,
}

/// The [`StorageFloor`] of the pair's test image (None for float storage or no AOVs).
pub(super) fn storage_floor(pair: &Pair, m: &MeasureArgs) -> Result<Option<StorageFloor>> {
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
pub(super) fn reading_json(pair: &Pair) -> serde_json::Value {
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
pub(super) fn have(test_aov: bool, ref_aov: bool) -> Needs {
    match (test_aov, ref_aov) {
        (_, true) => Needs::RefAov,
        (true, false) => Needs::AnyAov,
        _ => Needs::Images,
    }
}

pub(super) fn compare(a: &CompareArgs) -> Result<ExitCode> {
    // thresholds first: a typo is an error before any work
    let have = have(a.test_aov.is_some(), a.ref_aov.is_some());
    let limits = a
        .fail_above
        .iter()
        .map(|f| parse_limit(f, "--fail-above", have))
        .collect::<Result<Vec<_>>>()?;
    a.measures.validate()?;
    if a.test_lambert.is_some() && (a.test_aov.is_some() || a.ref_aov.is_none()) {
        bail!(
            "--test-lambert is for an image without --test-aov, and needs --ref-aov (the highlight regions are the reference's)"
        );
    }
    let aov_dirs: Vec<&Path> = a
        .test_aov
        .iter()
        .chain(&a.ref_aov)
        .map(|p| p.as_path())
        .collect();
    let mut read = inputs(&a.test, &a.reference, &aov_dirs);
    read.extend(a.test_lambert.clone());
    let mut outputs = OutputSet::new(read);
    for p in a.json.iter().chain(&a.heatmap) {
        outputs.check(p)?;
    }
    let pair = read_pair(
        &a.test,
        &a.reference,
        a.test_aov.as_deref(),
        a.ref_aov.as_deref(),
        a.test_lambert.as_deref(),
        &a.reading,
    )?;
    for w in &pair.warnings {
        eprintln!("warning: {w}");
    }
    let c = measure(&pair, &a.measures)
        .with_context(|| format!("{} against {}", a.test.display(), a.reference.display()))?;
    let floor = storage_floor(&pair, &a.measures)?;
    print_comparison(&a.test, &a.reference, &c);
    if let (Some(f), Some(m)) = (&floor, &c.mach) {
        println!(
            "mach floor kink {:.4}  band {:.4}: the reference stored as {} measures this much; figures near it are the storage's",
            f.mach_kink, f.mach_band, f.stored_as
        );
        if m.geometric.excess.mean < 2.0 * f.mach_kink {
            eprintln!(
                "warning: {}: the Mach kink figure {:.4} is within 2x its storage floor {:.4} ({}): the quantization's noise, not the shading, sets it; the band figure ({:.4}, floor {:.4}) is robust to it, or store the image as 16-bit or float",
                a.test.display(),
                m.geometric.excess.mean,
                f.mach_kink,
                f.stored_as,
                m.perceptual.band.mean,
                f.mach_band
            );
        }
    }
    let failed = failures(&c, &limits);
    if let Some(p) = &a.heatmap {
        outputs.add(p, heatmap_png(&c))?;
    }
    if let Some(p) = &a.json {
        let j = serde_json::json!({
            "refshade_version": env!("CARGO_PKG_VERSION"),
            "test": a.test.display().to_string(),
            "reference": a.reference.display().to_string(),
            "test_aov": a.test_aov.as_ref().map(|d| d.display().to_string()),
            "ref_aov": a.ref_aov.as_ref().map(|d| d.display().to_string()),
            "reading": reading_json(&pair),
            "image_size": c.size,
            "ppd": a.measures.ppd,
            "comparison": c,
            "storage_floor": floor,
            "formulas": metrics::FORMULAS.iter().copied().collect::<std::collections::BTreeMap<_, _>>(),
            "limits": limits,
            "failed": failed,
        });
        outputs.add(p, serde_json::to_vec_pretty(&j).expect("serializable"))?;
    }
    let written: Vec<String> = outputs.paths().map(|p| p.display().to_string()).collect();
    outputs.commit()?;
    for f in &written {
        eprintln!("wrote {f}");
    }
    for f in &failed {
        eprintln!("fail: {f}");
    }
    Ok(if failed.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The heatmaps of a comparison side by side, as PNG bytes.
pub(super) fn heatmap_png(c: &Comparison) -> Vec<u8> {
    let maps = crate::report::heatmaps::heatmaps(c);
    let pics: Vec<_> = maps.into_iter().map(|m| m.picture).collect();
    let all = crate::image::heatmap::side_by_side(&pics);
    io::encode_png(all.width, all.height, &all.pixels)
}

fn print_comparison(test: &Path, reference: &Path, c: &Comparison) {
    let s = &c.pixel;
    println!("test      {}", test.display());
    println!("reference {}", reference.display());
    println!(
        "rmse      {:.6e}  (per channel {:.3e} {:.3e} {:.3e})",
        s.rmse, s.rmse_rgb[0], s.rmse_rgb[1], s.rmse_rgb[2]
    );
    println!("mae       {:.6e}", s.mae);
    println!(
        "max |t-r| {:.6e} at ({}, {})",
        s.max_abs, s.max_at[0], s.max_at[1]
    );
    println!(
        "psnr      {:.3} dB (displayed, clamped to [0, 1], peak 1)",
        s.psnr_db
    );
    println!(
        "psnr lin  {:.3} dB (linear, peak = reference max)",
        s.psnr_linear_db
    );
    println!(
        "relMSE    {:.6e}  = mean((t - r)^2 / (r + 0.01)^2)",
        s.rel_mse
    );
    println!(
        "|t-r|     mean {:.3e}  median {:.3e}  p95 {:.3e}  p99 {:.3e}  max {:.3e}",
        s.abs_error.mean, s.abs_error.median, s.abs_error.p95, s.abs_error.p99, s.abs_error.max
    );
    println!(
        "ssim      {:.6}  (min {:.4}; {})",
        c.ssim.mssim, c.ssim.min, c.ssim.input
    );
    let f = &c.flip.pooled;
    println!(
        "flip      mean {:.5}  median {:.5}  p95 {:.5}  p99 {:.5}  max {:.5}  ({} ppd)",
        f.mean, f.median, f.p95, f.p99, f.max, c.flip.ppd
    );
    if let Some(m) = &c.mach {
        if let EdgeSource::ReferenceAovs {
            silhouette_mismatch_pixels,
            ..
        } = m.edges
        {
            println!(
                "mach      edges from the reference's AOVs (the test has none); {silhouette_mismatch_pixels} pixels where the silhouettes disagree excluded"
            );
        }
        let g = &m.geometric;
        println!(
            "mach kink mean {:.4}  p95 {:.4}  /deg excess over the reference; {:.1}% of {:.2} deg of edge above {}/deg ({} crossings)",
            g.excess.mean,
            g.excess.p95,
            100.0 * g.fraction_above,
            g.edge_length_deg,
            m.settings.kink_threshold,
            g.crossings
        );
        println!(
            "mach band mean {:.4}  p95 {:.4}  delta L* (DoG sigma {:?} deg)",
            m.perceptual.band.mean, m.perceptual.band.p95, m.perceptual.sigmas_deg
        );
    }
    if let Some(sp) = &c.specular {
        let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
        let label = if sp.estimated {
            "specular~"
        } else {
            "specular "
        };
        println!(
            "{label} rmse {:.4e}  energy ratio {}  peak ratio {}  highlights {}  missed {}  spurious {}",
            sp.rmse,
            opt(sp.energy_ratio),
            opt(sp.peak_ratio),
            sp.highlights.len(),
            sp.missed,
            sp.spurious
        );
        match sp.source {
            metrics::specular::Source::Estimate => println!(
                "          ~ estimates: {}",
                metrics::outside::SPECULAR_ESTIMATE
            ),
            metrics::specular::Source::TestMinusLambert => {
                println!("          from {}", metrics::outside::TEST_MINUS_LAMBERT)
            }
            metrics::specular::Source::TestAov => {}
        }
    }
}
