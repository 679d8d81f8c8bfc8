//! `refshade references` and `refshade verify`: the golden-image workflow (see
//! [`crate::golden`]) as commands, with their files, progress, interruption and exit codes.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;

use super::compare::{MeasureArgs, ReadArgs};
use crate::golden::renders::Pattern;
use crate::golden::tolerances::{Thresholds, Tolerances};
use crate::golden::{self, Entry, Manifest, Shard, Status, Verdict};
use crate::image::io::{self, OutputSet};
use crate::metrics::named::Needs;

#[derive(Args, Debug)]
pub(super) struct ReferencesArgs {
    /// Scene files, or folders searched for *.toml (recursively). A scene's name is its
    /// path below the folder given, without the extension (`lights/spot`), or a file's
    /// stem: two with one name are an error.
    scenes: Vec<PathBuf>,
    /// The reference folder (created if missing).
    #[arg(short, long)]
    output: PathBuf,
    /// Render every scene, even those whose inputs are unchanged since the manifest.
    #[arg(long)]
    force: bool,
    /// Render only shard K of N (a deterministic split by the scene's name), writing
    /// manifest.shard-K-of-N.json; combine the shards' folders with --merge.
    #[arg(long, value_name = "K/N")]
    shard: Option<Shard>,
    /// Combine the folder's shard manifests into manifest.json (no scenes: nothing is
    /// rendered). Refused, naming the scenes and the command to run again, when a shard is
    /// missing, failed or did not finish.
    #[arg(long, conflicts_with_all = ["shard", "force", "prune"])]
    merge: bool,
    /// Remove the references (and manifest entries) of scenes no longer in the suite;
    /// without it they are listed and kept.
    #[arg(long)]
    prune: bool,
    /// Worker threads (default: all cores). The images do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

/// Renders one scene's reference into `dir/name/`; its manifest entry.
fn render_one(dir: &Path, name: &str, path: &Path, threads: usize) -> Result<Entry> {
    let t_load = Instant::now();
    let scene = crate::scene::Scene::open(path, &Default::default())?;
    let load_s = t_load.elapsed().as_secs_f64();
    let opt = crate::raycast::RayCastOptions {
        aovs: true,
        space: crate::raycast::Space::View,
        progress: false,
        precision: crate::raycast::Precision::F64,
    };
    let frame = super::raycast_frame(&scene, &opt, crate::raycast::Truth::Mesh)?;
    let t_write = Instant::now();
    let sub = golden::suite::resolve(dir, name);
    std::fs::create_dir_all(sub.join("aov"))
        .with_context(|| format!("cannot create {}", sub.join("aov").display()))?;
    let (w, h) = (scene.render.width, scene.render.height);
    let mut files: Vec<(String, Vec<u8>)> = vec![
        (
            format!("{name}/reference.exr"),
            io::encode_rgb_exr(&frame.image),
        ),
        (
            format!("{name}/reference.png"),
            io::encode_png(w, h, &frame.image.to_8bit(scene.render.tone)),
        ),
    ];
    let aovs = frame.aovs.as_ref().expect("AOVs were asked for");
    for (f, bytes) in io::encode_aovs(aovs) {
        files.push((format!("{name}/aov/{f}"), bytes));
    }
    let mut names: Vec<String> = files.iter().map(|f| f.0.clone()).collect();
    names.push(format!("{name}/render.json"));
    let timings = crate::summary::Timings {
        load_s,
        build_s: frame.build_s,
        bvh_build_s: frame.bvh_build_s,
        render_s: frame.render_s,
        write_s: t_write.elapsed().as_secs_f64(),
        gpu: None,
    };
    let path_kind = crate::summary::Path::RayCast {
        space: crate::raycast::Space::View,
        truth: crate::raycast::Truth::Mesh,
    };
    let objects = crate::summary::objects(&scene);
    let summary = super::summary_of(
        &scene,
        objects,
        &frame,
        path_kind,
        threads,
        timings,
        names.clone(),
    );
    // the record without what belongs to the run, not the scene (threads, timings): a
    // reference folder is a function of its suite, bit-identical however it was split
    let mut record = serde_json::to_value(&summary).expect("serializable");
    if let Some(o) = record.as_object_mut() {
        o.remove("threads");
        o.remove("timings");
    }
    files.push((
        format!("{name}/render.json"),
        serde_json::to_vec_pretty(&record).expect("serializable"),
    ));
    let mut out = OutputSet::new(super::inputs_of(&scene));
    for (f, bytes) in files {
        out.add(&golden::suite::resolve(dir, &f), bytes)?;
    }
    out.commit()?;
    Ok(Entry {
        scene: golden::suite::relative(path, dir)?,
        inputs: Entry::inputs_of(&scene, dir)?,
        image_sha256: frame.image.checksum(),
        size: [w, h],
        files: names,
    })
}

fn write_manifest(dir: &Path, m: &Manifest) -> Result<()> {
    let mut out = OutputSet::default();
    out.add(
        &dir.join(m.file_name()),
        serde_json::to_vec_pretty(m).expect("serializable"),
    )?;
    out.commit()?;
    Ok(())
}

fn merge(dir: &Path) -> Result<ExitCode> {
    let parts = golden::shard_manifests(dir)?;
    let m = Manifest::merge(dir, &parts)?;
    write_manifest(dir, &m)?;
    eprintln!(
        "wrote {} ({} scenes from {} shards)",
        dir.join(golden::MANIFEST).display(),
        m.scenes.len(),
        parts.len()
    );
    Ok(ExitCode::SUCCESS)
}

/// Lists (and with `--prune` removes) the scenes of earlier runs no longer in the suite.
fn handle_stale(a: &ReferencesArgs, plan: &mut golden::Plan) -> Result<()> {
    if plan.stale.is_empty() {
        return Ok(());
    }
    let names: Vec<&str> = plan.stale.keys().map(String::as_str).collect();
    if a.prune {
        let removed = golden::prune(&a.output, &plan.stale)?;
        eprintln!(
            "pruned {} scenes no longer in the suite ({} files removed): {}",
            names.len(),
            removed.len(),
            names.join(", ")
        );
    } else {
        eprintln!(
            "warning: {} scenes of the manifest are no longer in the suite, kept with their \
             files (--prune removes them): {}",
            names.len(),
            names.join(", ")
        );
        plan.manifest.stale = std::mem::take(&mut plan.stale);
    }
    Ok(())
}

pub(super) fn references(a: &ReferencesArgs) -> Result<ExitCode> {
    let dir = &a.output;
    if a.merge {
        if !a.scenes.is_empty() {
            bail!(
                "--merge combines the shard manifests of {}: it takes no scenes",
                dir.display()
            );
        }
        return merge(dir);
    }
    if a.scenes.is_empty() {
        bail!("no scenes: name scene files or folders of them");
    }
    let suite = golden::suite::scenes(&a.scenes)?;
    super::check_folder("--output", dir)?;
    if !dir.is_dir() {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let mut plan = golden::plan(dir, &a.scenes, &suite, a.shard, a.force)?;
    handle_stale(a, &mut plan)?;
    let golden::Plan { manifest, todo, .. } = plan;
    let skipped = manifest.scenes.len();
    let asked = manifest.asked().len();
    // written before any work: a run killed from here on leaves `complete: false`
    write_manifest(dir, &manifest)?;
    let (pool, threads) = super::worker_pool(a.threads)?;
    let stop = super::signals::Stop::on_signals("the scenes under way");
    let progress = crate::progress::Progress::new(todo.len() as u64, "references", true);
    let manifest = Mutex::new(manifest);
    let errors: Vec<(String, String)> = pool.install(|| {
        use rayon::prelude::*;
        todo.par_iter()
            .filter_map(|s| {
                if stop.requested() {
                    return None;
                }
                let r = render_one(dir, &s.name, &s.path, threads);
                let mut m = manifest.lock().expect("not poisoned");
                let err = match r {
                    Ok(e) => {
                        m.failed.remove(&s.name);
                        m.scenes.insert(s.name.clone(), e);
                        None
                    }
                    Err(e) => {
                        m.failed.insert(s.name.clone(), format!("{e:#}"));
                        Some((s.name.clone(), format!("{e:#}")))
                    }
                };
                let written = write_manifest(dir, &m);
                drop(m);
                progress.inc(1);
                match written {
                    Err(w) => Some((s.name.clone(), format!("{w:#}"))),
                    Ok(()) => err,
                }
            })
            .collect()
    });
    progress.finish();
    let mut m = manifest.into_inner().expect("not poisoned");
    let stopped = stop.requested();
    m.complete = errors.is_empty() && !stopped && m.scenes.len() == asked;
    write_manifest(dir, &m)?;
    let rendered = m.scenes.len() - skipped;
    eprintln!(
        "{}: {} scenes ({} rendered, {} unchanged){}",
        dir.join(m.file_name()).display(),
        m.scenes.len(),
        rendered,
        skipped,
        a.shard
            .map(|s| format!(
                ", shard {}/{} of a suite of {} scenes",
                s.index,
                s.count,
                suite.len()
            ))
            .unwrap_or_default()
    );
    if !errors.is_empty() {
        let list: Vec<String> = errors.iter().map(|(n, e)| format!("{n}: {e}")).collect();
        bail!(
            "{} scenes failed (the manifest says so: not complete):\n  {}\nrun again: {}",
            errors.len(),
            list.join("\n  "),
            m.rerun_command(dir)
        );
    }
    if stopped {
        eprintln!(
            "interrupted: {} of {} scenes done; run again to finish: {}",
            m.scenes.len(),
            asked,
            m.rerun_command(dir)
        );
        return Ok(ExitCode::from(stop.exit_code()));
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Args, Debug)]
pub(super) struct VerifyArgs {
    /// The folder of renders: each scene's found by --render-pattern (NAME.exr, NAME.png or
    /// any format compare reads, extension in any case, by default).
    renders: PathBuf,
    /// The reference folder (`refshade references -o`): merged and finished.
    references: PathBuf,
    /// Write junit.xml, verify.json and index.html (with thumbnails) here.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Where a scene's render is below the renders folder: {name} (the scene's name,
    /// `lights/spot`) or {base} (`spot`), ending in an extension or `.*` (any format
    /// compare reads); e.g. `{name}/beauty.exr`, `{name}_0001.png`.
    #[arg(long, default_value_t = Pattern::default(), value_name = "PATTERN")]
    render_pattern: Pattern,
    /// `METRIC=VALUE`: a scene fails when the figure exceeds it (repeatable): the metrics of
    /// `compare` (rmse, mae, max_abs, rel_mse, p95, p99, flip, flip_p99, ssim_loss,
    /// mach_kink, mach_band, specular_rmse, missed). A scene with no fail threshold at all
    /// gets the default gate: every pixel within its storage's precision of the reference.
    #[arg(long = "fail-above", value_name = "METRIC=VALUE")]
    fail_above: Vec<String>,
    /// A scene fails when its PSNR (dB, of the displayed images) is below this.
    #[arg(long, value_name = "DB")]
    min_psnr: Option<f64>,
    /// `METRIC=VALUE`: a warning level (repeatable; `min_psnr=DB` too): reported in the
    /// output and JUnit, the scene still passes (exit 0).
    #[arg(long = "warn-above", value_name = "METRIC=VALUE")]
    warn_above: Vec<String>,
    /// A TOML file of thresholds for all scenes ([all]) and per scene ([scenes.NAME]),
    /// including the golden-image pixel rule `pixels = { channel = …, count | fraction = … }`,
    /// `min_psnr` and `warn = { … }`.
    #[arg(long)]
    tolerances: Option<PathBuf>,
    /// Write a tolerance file from this run's figures (every figure a limit --margin above
    /// it, per scene): what the next run is held to.
    #[arg(long, value_name = "FILE")]
    write_tolerances: Option<PathBuf>,
    /// The share a limit written by --write-tolerances lies above the figure.
    #[arg(long, default_value_t = 0.1, requires = "write_tolerances")]
    margin: f64,
    /// The renderer's own earlier renders (found by the same pattern): a render that changed
    /// beyond its storage precision fails, with the command that accepts it.
    #[arg(long, value_name = "DIR")]
    baseline: Option<PathBuf>,
    #[command(flatten)]
    reading: ReadArgs,
    #[command(flatten)]
    measures: MeasureArgs,
    /// Worker threads (default: all cores). The figures do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

/// The renders below `dir` by scene name (the pattern's), and the files no scene claims;
/// `skip` (verify's own output folder, if inside) is not searched.
fn renders_in(
    dir: &Path,
    pattern: &Pattern,
    names: &[&str],
    skip: Option<&Path>,
) -> Result<golden::renders::Found> {
    if !dir.is_dir() {
        bail!("{}: no such renders folder", dir.display());
    }
    let mut files = golden::suite::files_below(dir)?;
    if let Some(out) = skip
        && let Ok(rel) = golden::suite::relative(out, dir)
        && !rel.starts_with("..")
    {
        files.retain(|f| !(f.starts_with(&format!("{rel}/")) || rel == "."));
    }
    Ok(golden::renders::find(pattern, names, &files)?)
}

/// The command line's and the file's thresholds, checked against the suite.
fn thresholds(a: &VerifyArgs, suite: &Manifest) -> Result<(Thresholds, Tolerances)> {
    let mut base = Thresholds::default();
    for f in &a.fail_above {
        let l = super::compare::parse_limit(f, "--fail-above", Needs::RefAov)?;
        base.set(&l.metric, l.value);
    }
    base.min_psnr = a.min_psnr;
    for f in &a.warn_above {
        let (k, v) = f
            .split_once('=')
            .ok_or_else(|| anyhow!("--warn-above {f:?}: expected METRIC=VALUE"))?;
        let v: f64 = v
            .trim()
            .parse()
            .map_err(|_| anyhow!("--warn-above {f:?}: {v:?} is not a number"))?;
        base.warn.insert(k.trim().to_string(), v);
    }
    base.validate("the command line").map_err(|e| anyhow!(e))?;
    let tol = match &a.tolerances {
        None => Tolerances::default(),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("{}: cannot read", p.display()))?;
            let t = Tolerances::parse(&text, &p.display().to_string()).map_err(|e| anyhow!(e))?;
            if let Some(n) = t.scenes.keys().find(|n| !suite.scenes.contains_key(*n)) {
                bail!(
                    "{}: [scenes.{n}]: the reference folder {} has no scene {n}",
                    p.display(),
                    a.references.display()
                );
            }
            t
        }
    };
    Ok((base, tol))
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
    io::encode_png(im.width(), im.height(), &px)
}

/// The command that makes `file` (below the renders folder) the baseline's.
fn accept_command(a: &VerifyArgs, base: &Path, file: &str) -> String {
    use golden::{shell_word, suite};
    let to = suite::resolve(base, file);
    let cp = format!(
        "cp {} {}",
        shell_word(&suite::for_display(&suite::resolve(&a.renders, file))),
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

/// Holds the scene's render to the baseline's (`--baseline`), read as the render was.
fn baseline_check(
    a: &VerifyArgs,
    v: &mut Verdict,
    pair: &super::compare::Pair,
    file: &str,
    earlier: Option<&String>,
) {
    let Some(base) = &a.baseline else { return };
    let accept = accept_command(a, base, file);
    let Some(old_file) = earlier else {
        v.against_baseline(&pair.test, None, accept);
        return;
    };
    let opt = crate::image::input::ReadOptions {
        encoding: a.reading.test_encoding,
        alpha: a.reading.alpha,
        background: pair.background.0,
        flip_y: a.reading.flip_y,
    };
    match crate::image::input::read(&golden::suite::resolve(base, old_file), &opt) {
        Ok(old) => v.against_baseline(&pair.test, Some((old_file, &old.image)), accept),
        Err(e) => {
            v.failures.push(format!("the baseline: {e}"));
            v.status = Status::Error;
        }
    }
}

/// One scene's verdict, and its thumbnails' files when `thumbs` (their names).
fn verify_one(
    a: &VerifyArgs,
    name: &str,
    render: Option<&String>,
    earlier: Option<&String>,
    limits: &Thresholds,
    thumbs: bool,
) -> (Verdict, Vec<(String, Vec<u8>)>) {
    let t0 = Instant::now();
    let mut v = Verdict::new(name, render.cloned(), limits);
    let Some(file) = render else {
        v.status = Status::Missing;
        v.failures.push(format!(
            "no render: {} in {}",
            a.render_pattern.describe(name),
            a.renders.display()
        ));
        return (v, Vec::new());
    };
    let ref_dir = golden::suite::resolve(&a.references, name);
    let result = super::compare::read_pair(
        &golden::suite::resolve(&a.renders, file),
        &ref_dir.join("reference.exr"),
        None,
        Some(&ref_dir.join("aov")),
        None,
        &a.reading,
    )
    .and_then(|pair| {
        let c = super::compare::measure(&pair, &a.measures)
            .with_context(|| format!("{file} against {}", ref_dir.display()))?;
        Ok((pair, c))
    });
    let (pair, c) = match result {
        Ok(x) => x,
        Err(e) => {
            v.status = Status::Error;
            v.failures.push(format!("{e:#}"));
            v.seconds = t0.elapsed().as_secs_f64();
            return (v, Vec::new());
        }
    };
    v.judge(&c, &pair.test, &pair.reference.image, a.measures.exposure);
    baseline_check(a, &mut v, &pair, file, earlier);
    let mut reading = super::compare::reading_json(&pair);
    // the floor an 8-bit render's storage puts under the Mach figures (best effort: a
    // failure here only leaves it out)
    if let Ok(Some(f)) = super::compare::storage_floor(&pair, &a.measures) {
        reading["storage_floor"] = serde_json::to_value(f).expect("serializable");
    }
    for w in &pair.warnings {
        eprintln!("warning: {name}: {w}");
    }
    v.reading = Some(reading);
    let mut files = Vec::new();
    if thumbs {
        let [w, h] = c.size;
        let shown =
            |im: &crate::image::Image| crate::metrics::flip::to_srgb8(im, a.measures.exposure);
        let flip = crate::image::heatmap::heatmap(
            &c.flip.map,
            w,
            h,
            crate::image::heatmap::Scale::Flip { max: 1.0 },
        );
        // one folder of thumbnails: a name's `/` would need folders below it
        let flat = name.replace('/', "__");
        let names = ["test", "reference", "flip"].map(|k| format!("images/{flat}-{k}.png"));
        files.push((names[0].clone(), thumbnail(w, h, shown(&pair.test.image))));
        files.push((
            names[1].clone(),
            thumbnail(w, h, shown(&pair.reference.image)),
        ));
        let heat: Vec<u8> = flip.pixels.iter().flatten().copied().collect();
        files.push((names[2].clone(), thumbnail(flip.width, flip.height, heat)));
        v.thumbnails = Some(names);
    }
    v.comparison = Some(c);
    v.seconds = t0.elapsed().as_secs_f64();
    (v, files)
}

pub(super) fn verify(a: &VerifyArgs) -> Result<ExitCode> {
    a.measures.validate()?;
    let suite = golden::load_suite(&a.references)?;
    let (base, tol) = thresholds(a, &suite)?;
    for name in suite.scenes.keys() {
        let d = golden::suite::resolve(&a.references, name);
        for f in std::iter::once("reference.exr".to_string())
            .chain(io::AOV_FILES.iter().map(|f| format!("aov/{f}")))
        {
            if !d.join(&f).is_file() {
                bail!(
                    "{}: the manifest lists scene {name}, but {} is missing: an incomplete reference folder",
                    a.references.display(),
                    d.join(f).display()
                );
            }
        }
    }
    let names: Vec<&str> = suite.scenes.keys().map(String::as_str).collect();
    let found = renders_in(&a.renders, &a.render_pattern, &names, a.output.as_deref())?;
    let renders = &found.by_scene;
    let earlier = match &a.baseline {
        Some(b) => renders_in(b, &a.render_pattern, &names, None)?.by_scene,
        None => Default::default(),
    };
    if !(a.margin >= 0.0 && a.margin.is_finite()) {
        bail!(
            "--margin {}: a share >= 0 (0.1: limits 10% above the figures)",
            a.margin
        );
    }
    if let Some(p) = &a.write_tolerances {
        OutputSet::default().check(p)?;
    }
    let extra: Vec<String> = found
        .unmatched
        .iter()
        .map(|(f, why)| format!("{f}: {why}"))
        .collect();
    if let Some(out) = &a.output {
        super::check_folder("--output", out)?;
    }
    let (pool, _) = super::worker_pool(a.threads)?;
    let progress = crate::progress::Progress::new(suite.scenes.len() as u64, "verify", true);
    let results: Vec<(Verdict, Vec<(String, Vec<u8>)>)> = pool.install(|| {
        use rayon::prelude::*;
        let names: Vec<&String> = suite.scenes.keys().collect();
        names
            .par_iter()
            .map(|name| {
                let limits = tol.for_scene(name, &base);
                let r = verify_one(
                    a,
                    name,
                    renders.get(*name),
                    earlier.get(*name),
                    &limits,
                    a.output.is_some(),
                );
                progress.inc(1);
                r
            })
            .collect()
    });
    progress.finish();
    let verdicts: Vec<Verdict> = results.iter().map(|r| r.0.clone()).collect();
    print_verdicts(&verdicts, &extra);
    if let Some(out) = &a.output {
        write_verify_outputs(a, out, &results, &extra)?;
    }
    if let Some(p) = &a.write_tolerances {
        let source = format!("{} against {}", a.renders.display(), a.references.display());
        let mut set = OutputSet::default();
        set.add(
            p,
            golden::tolerances::ratchet(&verdicts, a.margin, &source).into_bytes(),
        )?;
        set.commit()?;
        eprintln!(
            "wrote {} (limits {}% above this run's figures)",
            p.display(),
            a.margin * 100.0
        );
    }
    let bad = verdicts.iter().filter(|v| !v.status.passed()).count();
    Ok(if bad == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn print_verdicts(verdicts: &[Verdict], extra: &[String]) {
    for v in verdicts {
        let status = format!("{:?}", v.status).to_uppercase();
        println!("{status:<8} {}", v.name);
        for f in v.failures.iter().chain(&v.warnings) {
            println!("         {f}");
        }
        for h in &v.hints {
            println!("         hint: {}", h.message);
        }
    }
    for e in extra {
        println!("UNMATCHED {e} (not verified)");
    }
    let pass = verdicts.iter().filter(|v| v.status.passed()).count();
    let warn = verdicts.iter().filter(|v| v.status == Status::Warn).count();
    println!(
        "{pass} of {} scenes pass{}",
        verdicts.len(),
        if warn > 0 {
            format!(" ({warn} with warnings)")
        } else {
            String::new()
        }
    );
}

/// The unmatched renders (`file: why`) as JSON objects.
fn found_unmatched(extra: &[String]) -> Vec<serde_json::Value> {
    extra
        .iter()
        .map(|e| {
            let (f, why) = e.split_once(": ").unwrap_or((e, ""));
            serde_json::json!({ "file": f, "reason": why })
        })
        .collect()
}

fn write_verify_outputs(
    a: &VerifyArgs,
    out: &Path,
    results: &[(Verdict, Vec<(String, Vec<u8>)>)],
    extra: &[String],
) -> Result<()> {
    let verdicts: Vec<Verdict> = results.iter().map(|r| r.0.clone()).collect();
    let mut created = Vec::new();
    for d in [out.to_path_buf(), out.join("images")] {
        if !d.is_dir() {
            std::fs::create_dir(&d).with_context(|| format!("cannot create {}", d.display()))?;
            created.push(d);
        }
    }
    let suite = format!("refshade verify {}", a.references.display());
    let count = |s: Status| verdicts.iter().filter(|v| v.status == s).count();
    let json = serde_json::json!({
        "refshade_version": env!("CARGO_PKG_VERSION"),
        "renders": a.renders.display().to_string(),
        "references": a.references.display().to_string(),
        "ppd": a.measures.ppd,
        "exposure": a.measures.exposure,
        "summary": {
            "scenes": verdicts.len(),
            "pass": count(Status::Pass) + count(Status::Warn),
            "warn": count(Status::Warn),
            "fail": count(Status::Fail),
            "missing": count(Status::Missing),
            "error": count(Status::Error),
        },
        "render_pattern": a.render_pattern.to_string(),
        "unmatched": found_unmatched(extra),
        "scenes": verdicts,
        "formulas": crate::metrics::FORMULAS.iter().copied().collect::<std::collections::BTreeMap<_, _>>(),
    });
    let mut set = OutputSet::default();
    let mut r = set.add(
        &out.join("junit.xml"),
        golden::junit::xml(&suite, &verdicts, extra).into_bytes(),
    );
    r = r.and_then(|_| {
        set.add(
            &out.join("verify.json"),
            serde_json::to_vec_pretty(&json).expect("serializable"),
        )
    });
    r = r.and_then(|_| {
        set.add(
            &out.join("index.html"),
            golden::page::page(&suite, &verdicts, extra).into_bytes(),
        )
    });
    for (name, bytes) in results.iter().flat_map(|r| &r.1) {
        r = r.and_then(|_| set.add(&out.join(name), bytes.clone()));
    }
    if let Err(e) = r.and_then(|_| set.commit()) {
        for d in created.iter().rev() {
            let _ = std::fs::remove_dir(d);
        }
        return Err(e.into());
    }
    eprintln!("wrote {}", out.join("junit.xml").display());
    eprintln!("wrote {}", out.join("verify.json").display());
    eprintln!("wrote {}", out.join("index.html").display());
    Ok(())
}
