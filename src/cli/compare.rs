//! `refshade compare`: two images read as they come (any renderer's), every metric their
//! AOVs allow, thresholds, and the JSON and heatmap outputs. `verify` reuses the pieces.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;

use crate::image::io::{self, OutputSet};
use crate::metrics::named::{failures, parse_limit};
use crate::metrics::pair::{
    MeasureSettings as MeasureArgs, ReadSettings as ReadArgs, have, inputs, measure, read_pair,
    reading_json, storage_floor,
};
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
    /// Write test − reference, per pixel and channel, as a linear float RGB EXR (signed:
    /// negative where the test is darker), of the images as read (after --flip-y, --alpha,
    /// the encodings), as OpenImageIO's `idiff -o` does.
    #[arg(long)]
    diff: Option<PathBuf>,
    /// Write the offline viewer of this comparison: one self-contained HTML file (no
    /// server, works from file://) with the test, the reference and every map at full
    /// resolution, A/B flip, zoom with the pixels' float values, exposure, the largest
    /// errors and the figures against the --fail-above limits (docs/outside-renderers.md).
    #[arg(long)]
    html: Option<PathBuf>,
    /// `METRIC=VALUE`: exit 1 when the metric exceeds the value (repeatable). Metrics: rmse,
    /// mae, max_abs, rel_mse, p95, p99, flip, flip_p99, ssim_loss (1 − MSSIM); with an AOV
    /// folder mach_kink, mach_band; with --ref-aov specular_rmse, missed.
    #[arg(long = "fail-above", value_name = "METRIC=VALUE")]
    fail_above: Vec<String>,
}

pub(super) fn compare(a: &CompareArgs) -> Result<u8> {
    // thresholds first: a typo is an error before any work
    let have = have(a.test_aov.is_some(), a.ref_aov.is_some());
    let limits = a
        .fail_above
        .iter()
        .map(|f| parse_limit(f, "--fail-above", have))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| anyhow!(e))?;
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
    for p in a
        .json
        .iter()
        .chain(&a.heatmap)
        .chain(&a.diff)
        .chain(&a.html)
    {
        outputs.check(p)?;
    }
    if let Some(p) = &a.json {
        io::check_extension("--json", p, io::Written::Json)?;
    }
    if let Some(p) = &a.heatmap {
        io::check_extension("--heatmap", p, io::Written::Png)?;
    }
    if let Some(p) = &a.diff {
        io::check_extension("--diff", p, io::Written::Exr)?;
    }
    if let Some(p) = &a.html {
        io::check_extension("--html", p, io::Written::Html)?;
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
    if let Some(p) = &a.diff {
        outputs.add(p, io::encode_rgb_exr(&difference(&pair)))?;
    }
    if let Some(p) = &a.html {
        let case = viewer_case(a, &pair, &c, &limits, &failed);
        outputs.add(p, crate::viewer::page::case_page(&case).into_bytes())?;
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
    Ok(if failed.is_empty() { 0 } else { 1 })
}

/// The viewer's case of a comparison: every named figure (the --fail-above limits beside
/// theirs), PSNR, the warnings and failures, the command as it was run, the maps and the
/// mask of the pixels beyond the test's storage precision.
fn viewer_case(
    a: &CompareArgs,
    pair: &crate::metrics::pair::Pair,
    c: &Comparison,
    limits: &[crate::metrics::named::Limit],
    failed: &[String],
) -> crate::viewer::Case {
    use crate::viewer::{Bound, Case, Command, Figure, Images, Level, Nav, mask_layer};
    let mut figures: Vec<Figure> = Vec::new();
    for (name, _, _) in crate::metrics::named::METRICS {
        let Some(v) = crate::metrics::named::value(c, name) else {
            continue;
        };
        let needs = crate::metrics::named::needs(name).expect("a named figure");
        let have = match needs {
            crate::metrics::named::Needs::Images => true,
            crate::metrics::named::Needs::AnyAov => c.mach.is_some(),
            crate::metrics::named::Needs::RefAov => c.specular.is_some(),
        };
        if !have {
            continue;
        }
        figures.push(match limits.iter().find(|l| l.metric == name) {
            Some(l) => Figure::limited(name, v, l.value, Bound::AtMost, Level::Fail),
            None => Figure::plain(name, v),
        });
    }
    figures.push(Figure::plain("psnr_db", c.pixel.psnr_db));
    let mut notes: Vec<String> = failed.iter().map(|f| format!("fail: {f}")).collect();
    notes.extend(pair.warnings.iter().map(|w| format!("warning: {w}")));
    // the command as run, the program as `refshade` (the page may be read on another machine)
    let argv: Vec<String> = std::iter::once("refshade".to_string())
        .chain(
            std::env::args()
                .skip(1)
                .map(|w| crate::golden::shell_word(&w)),
        )
        .collect();
    let storage = crate::golden::gate::Storage::of(&pair.test.info);
    let mask =
        crate::golden::gate::default_gate_mask(&pair.test.image, &pair.reference.image, storage);
    let gate = mask_layer(
        "storage",
        "beyond storage precision",
        &format!(
            "pixels where a channel differs from the reference by more than {} storage holds (verify's default gate)",
            storage.describe()
        ),
        &mask,
        [255, 80, 60],
    );
    let name = a.test.file_name().map_or_else(
        || a.test.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    Case {
        status: Some(if failed.is_empty() {
            crate::golden::Status::Pass
        } else {
            crate::golden::Status::Fail
        }),
        title: format!("refshade compare {name}"),
        about: format!(
            "{} against {}, {}×{}",
            a.test.display(),
            a.reference.display(),
            c.size[0],
            c.size[1]
        ),
        name,
        figures,
        notes,
        commands: vec![Command {
            label: "reproduce".into(),
            text: argv.join(" "),
        }],
        images: Some(Images::new(
            &pair.test.image,
            &pair.reference.image,
            c,
            vec![gate],
        )),
        nav: Nav::default(),
    }
}

/// `test − reference` per pixel and channel (the signed difference `--diff` writes).
pub(super) fn difference(p: &crate::metrics::pair::Pair) -> crate::image::Image {
    let (t, r) = (&p.test.image, &p.reference.image);
    crate::image::Image {
        width: t.width,
        height: t.height,
        pixels: t
            .pixels
            .iter()
            .zip(&r.pixels)
            .map(|(a, b)| [a[0] - b[0], a[1] - b[1], a[2] - b[2]])
            .collect(),
    }
}

/// The heatmaps of a comparison side by side, as PNG bytes.
pub(super) fn heatmap_png(c: &Comparison) -> Vec<u8> {
    let all = crate::report::heatmaps::panels(c);
    io::encode_png(all.width, all.height, &all.pixels, io::PngEncoding::Srgb)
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
