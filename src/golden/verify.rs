//! `verify`'s workflow as library functions: a folder of renders judged against a reference
//! folder, scene by scene, and the files that report it (JUnit, JSON, an HTML page,
//! thumbnails). The command line parses and prints; the Python package calls the same.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::renders::Pattern;
use super::tolerances::{Thresholds, Tolerances};
use super::{GoldenError, Manifest, Status, Verdict, gerr, shell_word, suite};
use crate::image::io;
use crate::metrics::named::Needs;
use crate::metrics::pair::{self, MeasureSettings, Pair, ReadSettings, TestReading};

/// What a verification reads and how it judges.
#[derive(Clone, Debug)]
pub struct Options {
    /// The renders folder.
    pub renders: PathBuf,
    /// The reference folder (its `manifest.json`).
    pub references: PathBuf,
    /// Where a scene's render is below `renders`.
    pub pattern: Pattern,
    /// The thresholds for every scene (the command line's).
    pub thresholds: Thresholds,
    /// A tolerance file over them (`[all]`, `[scenes.NAME]`).
    pub tolerances: Option<PathBuf>,
    /// The renderer's earlier renders, found by the same pattern.
    pub baseline: Option<PathBuf>,
    /// How every render is read.
    pub reading: TestReading,
    /// The measures' settings.
    pub measures: MeasureSettings,
    /// Make the thumbnails of each scene (for an output folder's page).
    pub thumbnails: bool,
    /// A folder below `renders` not to search (the output folder).
    pub skip: Option<PathBuf>,
}

impl Options {
    /// The defaults a command line without options has: `{name}.*`, no threshold (the
    /// default gate), no tolerance file or baseline, the reading and measure defaults.
    pub fn new(renders: impl Into<PathBuf>, references: impl Into<PathBuf>) -> Self {
        Options {
            renders: renders.into(),
            references: references.into(),
            pattern: Pattern::default(),
            thresholds: Thresholds::default(),
            tolerances: None,
            baseline: None,
            reading: TestReading::default(),
            measures: MeasureSettings::default(),
            thumbnails: false,
            skip: None,
        }
    }
}

/// Thresholds from the command line's words: `fail_above` and `warn_above` as
/// `METRIC=VALUE` (`min_psnr=DB` a warning level too), and a PSNR floor.
pub fn thresholds_from_specs(
    fail_above: &[String],
    min_psnr: Option<f64>,
    warn_above: &[String],
) -> Result<Thresholds, GoldenError> {
    let mut t = Thresholds::default();
    for f in fail_above {
        let l = crate::metrics::named::parse_limit(f, "--fail-above", Needs::RefAov)
            .map_err(GoldenError)?;
        t.set(&l.metric, l.value);
    }
    t.min_psnr = min_psnr;
    for f in warn_above {
        let (k, v) = f
            .split_once('=')
            .ok_or_else(|| gerr(format!("--warn-above {f:?}: expected METRIC=VALUE")))?;
        let v: f64 = v
            .trim()
            .parse()
            .map_err(|_| gerr(format!("--warn-above {f:?}: {v:?} is not a number")))?;
        t.warn.insert(k.trim().to_string(), v);
    }
    t.validate("the command line").map_err(GoldenError)?;
    Ok(t)
}

/// The renders below `dir` by scene name (the pattern's), and the files no scene claims;
/// `skip` (an output folder, if inside) is not searched.
pub fn renders_in(
    dir: &Path,
    pattern: &Pattern,
    names: &[&str],
    skip: Option<&Path>,
) -> Result<super::renders::Found, GoldenError> {
    if !dir.is_dir() {
        return Err(gerr(format!("{}: no such renders folder", dir.display())));
    }
    let mut files = suite::files_below(dir)?;
    if let Some(out) = skip
        && let Ok(rel) = suite::relative(out, dir)
        && !rel.starts_with("..")
    {
        files.retain(|f| !(f.starts_with(&format!("{rel}/")) || rel == "."));
    }
    super::renders::find(pattern, names, &files)
}

/// One scene's outcome: the verdict, its thumbnails' files (named below the output folder)
/// and the warnings of reading its render.
#[derive(Clone, Debug)]
pub struct SceneResult {
    /// The verdict.
    pub verdict: Verdict,
    /// `images/NAME-{test,reference,flip}.png` and their bytes, when asked for.
    pub thumbnails: Vec<(String, Vec<u8>)>,
    /// Warnings of reading the pair (an encoding that looks wrong, clipped pixels).
    pub warnings: Vec<String>,
    /// The scene's viewer page (with the thumbnails), its links to its neighbours not yet
    /// set ([`super::view::with_nav`]).
    pub page: Option<String>,
}

/// A verification whose inputs are checked: the suite finished and whole, the tolerance
/// file valid for it, every render found (or reported unmatched).
#[derive(Debug)]
pub struct Job {
    /// The options it was made with.
    pub options: Options,
    /// The reference folder's manifest.
    pub suite: Manifest,
    tolerances: Tolerances,
    renders: BTreeMap<String, String>,
    earlier: BTreeMap<String, String>,
    /// Files below the renders folder no scene claims, and why.
    pub unmatched: Vec<(String, String)>,
}

impl Job {
    /// Checks everything a run reads before any work: the reference folder (finished,
    /// merged, its files there), the tolerance file, the renders and baseline folders.
    pub fn new(options: Options) -> Result<Job, GoldenError> {
        options.measures.validate().map_err(|e| gerr(e.0))?;
        let suite = super::load_suite(&options.references)?;
        let tolerances = match &options.tolerances {
            None => Tolerances::default(),
            Some(p) => read_tolerances(p, &suite, &options.references)?,
        };
        for name in suite.scenes.keys() {
            let d = suite::resolve(&options.references, name);
            for f in std::iter::once("reference.exr".to_string())
                .chain(io::AOV_FILES.iter().map(|f| format!("aov/{f}")))
            {
                if !d.join(&f).is_file() {
                    return Err(gerr(format!(
                        "{}: the manifest lists scene {name}, but {} is missing: an incomplete reference folder",
                        options.references.display(),
                        d.join(f).display()
                    )));
                }
            }
        }
        let names: Vec<&str> = suite.scenes.keys().map(String::as_str).collect();
        let found = renders_in(
            &options.renders,
            &options.pattern,
            &names,
            options.skip.as_deref(),
        )?;
        let earlier = match &options.baseline {
            Some(b) => renders_in(b, &options.pattern, &names, None)?.by_scene,
            None => BTreeMap::new(),
        };
        Ok(Job {
            options,
            tolerances,
            renders: found.by_scene,
            earlier,
            unmatched: found.unmatched,
            suite,
        })
    }

    /// The unmatched renders as `file: why`.
    pub fn unmatched_lines(&self) -> Vec<String> {
        self.unmatched
            .iter()
            .map(|(f, why)| format!("{f}: {why}"))
            .collect()
    }

    /// Every scene judged, in name order, in parallel on the current rayon pool;
    /// `done` is called after each.
    pub fn run(&self, done: impl Fn() + Sync) -> Vec<SceneResult> {
        use rayon::prelude::*;
        let names: Vec<&String> = self.suite.scenes.keys().collect();
        names
            .par_iter()
            .map(|name| {
                let r = self.scene(name);
                done();
                r
            })
            .collect()
    }

    /// One scene judged: its render read as the options say, measured against its
    /// reference and AOVs, held to its thresholds (or the default gate) and the baseline.
    pub fn scene(&self, name: &str) -> SceneResult {
        let t0 = Instant::now();
        let o = &self.options;
        let limits = self.tolerances.for_scene(name, &o.thresholds);
        let render = self.renders.get(name);
        let mut v = Verdict::new(name, render.cloned(), &limits);
        let out = |v: Verdict, thumbnails, warnings: Vec<String>, pair: Option<&Pair>| {
            let page = o
                .thumbnails
                .then(|| crate::viewer::page::case_page(&self.case(&v, pair, &warnings)));
            SceneResult {
                verdict: Verdict {
                    seconds: t0.elapsed().as_secs_f64(),
                    ..v
                },
                thumbnails,
                warnings,
                page,
            }
        };
        let Some(file) = render else {
            v.status = Status::Missing;
            v.failures.push(format!(
                "no render: {} in {}",
                o.pattern.describe(name),
                o.renders.display()
            ));
            return out(v, Vec::new(), Vec::new(), None);
        };
        let ref_dir = suite::resolve(&o.references, name);
        let result = pair::read_pair(
            &suite::resolve(&o.renders, file),
            &ref_dir.join("reference.exr"),
            None,
            Some(&ref_dir.join("aov")),
            None,
            &ReadSettings::linear_reference(o.reading.clone()),
        )
        .and_then(|p| {
            let c = pair::measure(&p, &o.measures).map_err(|e| {
                pair::PairError(format!("{file} against {}: {e}", ref_dir.display()))
            })?;
            Ok((p, c))
        });
        let (p, c) = match result {
            Ok(x) => x,
            Err(e) => {
                v.status = Status::Error;
                v.failures.push(e.to_string());
                return out(v, Vec::new(), Vec::new(), None);
            }
        };
        v.judge(&c, &p.test, &p.reference.image, o.measures.exposure);
        self.baseline_check(&mut v, &p, file, self.earlier.get(name));
        let mut reading = pair::reading_json(&p);
        // the floor an 8-bit render's storage puts under the Mach figures (best effort: a
        // failure here only leaves it out)
        if let Ok(Some(f)) = pair::storage_floor(&p, &o.measures) {
            reading["storage_floor"] = serde_json::to_value(f).expect("serializable");
        }
        v.reading = Some(reading);
        let mut files = Vec::new();
        if o.thumbnails {
            let (names, thumbs) = thumbnails(name, &c, &p, o.measures.exposure);
            v.thumbnails = Some(names);
            files = thumbs;
        }
        v.comparison = Some(c);
        let warnings = p.warnings.clone();
        out(v, files, warnings, Some(&p))
    }

    /// The command that makes `file` (below the renders folder) the baseline's.
    fn accept_baseline_command(&self, base: &Path, file: &str) -> String {
        let to = suite::resolve(base, file);
        let cp = format!(
            "cp {} {}",
            shell_word(&suite::for_display(&suite::resolve(
                &self.options.renders,
                file
            ))),
            shell_word(&suite::for_display(&to))
        );
        match file.rsplit_once('/') {
            Some(_) => format!(
                "mkdir -p {} && {cp}",
                shell_word(&suite::for_display(to.parent().unwrap_or(base)))
            ),
            None => cp,
        }
    }

    /// Holds the scene's render to the baseline's, read as the render was.
    fn baseline_check(&self, v: &mut Verdict, p: &Pair, file: &str, earlier: Option<&String>) {
        let Some(base) = &self.options.baseline else {
            return;
        };
        let accept = self.accept_baseline_command(base, file);
        let Some(old_file) = earlier else {
            v.against_baseline(&p.test, None, accept);
            return;
        };
        let r = &self.options.reading;
        let opt = crate::image::input::ReadOptions {
            encoding: r.test_encoding,
            alpha: r.alpha,
            background: p.background.0,
            flip_y: r.flip_y,
        };
        match crate::image::input::read(&suite::resolve(base, old_file), &opt) {
            Ok(old) => v.against_baseline(&p.test, Some((old_file, &old.image)), accept),
            Err(e) => {
                v.failures.push(format!("the baseline: {e}"));
                v.status = Status::Error;
            }
        }
    }

    /// The report's files, named below the output folder: `junit.xml`, `verify.json`,
    /// `index.html` and every scene's thumbnails.
    pub fn outputs(&self, results: &[SceneResult]) -> Vec<(String, Vec<u8>)> {
        let o = &self.options;
        let verdicts: Vec<Verdict> = results.iter().map(|r| r.verdict.clone()).collect();
        let extra = self.unmatched_lines();
        let title = format!("refshade verify {}", o.references.display());
        let count = |s: Status| verdicts.iter().filter(|v| v.status == s).count();
        let unmatched: Vec<serde_json::Value> = self
            .unmatched
            .iter()
            .map(|(f, why)| serde_json::json!({ "file": f, "reason": why }))
            .collect();
        let json = serde_json::json!({
            "refshade_version": env!("CARGO_PKG_VERSION"),
            "renders": o.renders.display().to_string(),
            "references": o.references.display().to_string(),
            "ppd": o.measures.ppd,
            "exposure": o.measures.exposure,
            "summary": {
                "scenes": verdicts.len(),
                "pass": count(Status::Pass) + count(Status::Warn),
                "warn": count(Status::Warn),
                "fail": count(Status::Fail),
                "missing": count(Status::Missing),
                "error": count(Status::Error),
            },
            "render_pattern": o.pattern.to_string(),
            "unmatched": unmatched,
            "scenes": verdicts,
            "formulas": crate::metrics::FORMULAS.iter().copied().collect::<BTreeMap<_, _>>(),
        });
        let mut files = vec![
            (
                "junit.xml".to_string(),
                super::junit::xml(&title, &verdicts, &extra).into_bytes(),
            ),
            (
                "verify.json".to_string(),
                serde_json::to_vec_pretty(&json).expect("serializable"),
            ),
            (
                "index.html".to_string(),
                super::page::page(&title, &verdicts, &extra).into_bytes(),
            ),
        ];
        for r in results {
            files.extend(r.thumbnails.iter().cloned());
        }
        // the pages, linked in the index's order (failures first, then by name)
        let mut order: Vec<&Verdict> = verdicts.iter().collect();
        order.sort_by(|a, b| (a.status, &a.name).cmp(&(b.status, &b.name)));
        let order: Vec<&str> = order.iter().map(|v| v.name.as_str()).collect();
        for r in results {
            if let Some(page) = &r.page {
                let name = &r.verdict.name;
                files.push((
                    super::view::case_file(name),
                    super::view::with_nav(page, name, &order).into_bytes(),
                ));
            }
        }
        files
    }
}

/// A tolerance file, read and checked against the suite (every scene it names is one).
fn read_tolerances(p: &Path, suite: &Manifest, refs: &Path) -> Result<Tolerances, GoldenError> {
    // a regular file only: it is read to its end
    let (bytes, _) =
        crate::inputs::read(p).map_err(|e| gerr(format!("{}: cannot read: {e}", p.display())))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        gerr(format!(
            "{}: not UTF-8 text (byte {})",
            p.display(),
            e.utf8_error().valid_up_to()
        ))
    })?;
    let t = Tolerances::parse(&text, &p.display().to_string()).map_err(GoldenError)?;
    if let Some(n) = t.scenes.keys().find(|n| !suite.scenes.contains_key(*n)) {
        return Err(gerr(format!(
            "{}: [scenes.{n}]: the reference folder {} has no scene {n}",
            p.display(),
            refs.display()
        )));
    }
    Ok(t)
}

/// The thumbnails of a scene (the test and the reference as displayed, the FLIP map), at
/// most 256 pixels wide, in one folder (a name's `/` as `__`): their names and files.
fn thumbnails(
    name: &str,
    c: &crate::metrics::Comparison,
    p: &Pair,
    exposure: f32,
) -> ([String; 3], Vec<(String, Vec<u8>)>) {
    let [w, h] = c.size;
    let shown = |im: &crate::image::Image| crate::metrics::flip::to_srgb8(im, exposure);
    let flip = crate::image::heatmap::heatmap(
        &c.flip.map,
        w,
        h,
        crate::image::heatmap::Scale::Flip { max: 1.0 },
    );
    let flat = name.replace('/', "__");
    let names = ["test", "reference", "flip"].map(|k| format!("images/{flat}-{k}.png"));
    let heat: Vec<u8> = flip.pixels.iter().flatten().copied().collect();
    let files = vec![
        (names[0].clone(), thumbnail(w, h, shown(&p.test.image))),
        (names[1].clone(), thumbnail(w, h, shown(&p.reference.image))),
        (names[2].clone(), thumbnail(flip.width, flip.height, heat)),
    ];
    (names, files)
}

/// A downscaled thumbnail (at most 256 pixels wide) of an 8-bit picture, as PNG bytes.
fn thumbnail(width: u32, height: u32, rgb: Vec<u8>) -> Vec<u8> {
    let im = image::RgbImage::from_raw(width, height, rgb).expect("consistent buffer");
    let im = if width > 256 {
        let h = (height as u64 * 256 / width as u64).max(1) as u32;
        image::imageops::resize(&im, 256, h, image::imageops::FilterType::Triangle)
    } else {
        im
    };
    let px: Vec<[u8; 3]> = im.pixels().map(|p| p.0).collect();
    // the test and reference shown through sRGB's OETF, the FLIP map in its colour map
    io::encode_png(im.width(), im.height(), &px, io::PngEncoding::Srgb)
}

/// Writes [`Job::outputs`]' files below `out` all or none (the folders it made, `out`,
/// `out/images` and `out/cases`, removed again on failure; every file written to a
/// temporary and renamed).
pub fn write_outputs(out: &Path, files: &[(String, Vec<u8>)]) -> Result<(), GoldenError> {
    let mut created = Vec::new();
    for d in [out.to_path_buf(), out.join("images"), out.join("cases")] {
        if !d.is_dir() {
            std::fs::create_dir(&d)
                .map_err(|e| gerr(format!("{}: cannot create the folder: {e}", d.display())))?;
            created.push(d);
        }
    }
    let mut set = crate::image::io::OutputSet::default();
    let mut r = Ok(());
    for (name, bytes) in files {
        r = r.and_then(|_| set.add(&out.join(name), bytes.clone()));
    }
    if let Err(e) = r.and_then(|_| set.commit()) {
        for d in created.iter().rev() {
            let _ = std::fs::remove_dir(d);
        }
        return Err(gerr(e.to_string()));
    }
    Ok(())
}
