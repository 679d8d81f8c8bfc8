//! `refshade references` and `refshade verify`: the golden-image workflow (see
//! [`crate::golden`]) as commands, with their files, progress, interruption and exit codes.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::sync::atomic::Ordering;
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;

use super::compare::{MeasureArgs, ReadArgs};
use crate::golden::tolerances::{self, Thresholds, Tolerances};
use crate::golden::{self, Entry, InputHash, Manifest, Shard, Status, Verdict};
use crate::image::io::{self, OutputSet};
use crate::metrics::named::{self, Needs};

#[derive(Args, Debug)]
pub(super) struct ReferencesArgs {
    /// Scene files, or folders searched for *.toml (recursively). A scene's name is its
    /// file's stem: two with one stem are an error.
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
    /// rendered).
    #[arg(long, conflicts_with_all = ["shard", "force"])]
    merge: bool,
    /// Worker threads (default: all cores). The images do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

/// The scene files named (folders searched for `*.toml`, sorted).
fn scene_files(args: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for a in args {
        if a.is_dir() {
            let mut stack = vec![a.clone()];
            let mut found = Vec::new();
            while let Some(d) = stack.pop() {
                let rd = std::fs::read_dir(&d)
                    .with_context(|| format!("{}: cannot read the folder", d.display()))?;
                for e in rd {
                    let p = e?.path();
                    if p.is_dir() {
                        stack.push(p);
                    } else if p.extension().is_some_and(|e| e == "toml") {
                        found.push(p);
                    }
                }
            }
            found.sort();
            out.extend(found);
        } else if a.is_file() {
            out.push(a.clone());
        } else {
            bail!("{}: no such scene file or folder", a.display());
        }
    }
    Ok(out)
}

/// The hashes of the files a scene reads besides itself.
fn input_hashes(scene: &crate::scene::Scene) -> Result<Vec<InputHash>> {
    super::inputs_of(scene)
        .into_iter()
        .filter(|p| Some(p) != scene.path.as_ref())
        .map(|p| {
            let sha256 =
                golden::file_sha256(&p).with_context(|| format!("{}: cannot read", p.display()))?;
            Ok(InputHash {
                path: p.display().to_string(),
                sha256,
            })
        })
        .collect()
}

/// Whether `entry` still describes `scene` (its file and inputs unchanged, its files there).
fn up_to_date(dir: &Path, entry: &Entry, scene: &Path) -> bool {
    let same = |p: &Path, h: &Option<String>| golden::file_sha256(p).ok().as_ref() == Some(h);
    same(scene, &Some(entry.scene_sha256.clone()))
        && entry
            .inputs
            .iter()
            .all(|i| same(Path::new(&i.path), &i.sha256))
        && entry.files.iter().all(|f| dir.join(f).is_file())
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
    let sub = dir.join(name);
    for d in [sub.clone(), sub.join("aov")] {
        if !d.is_dir() {
            std::fs::create_dir(&d).with_context(|| format!("cannot create {}", d.display()))?;
        }
    }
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
    files.push((
        format!("{name}/render.json"),
        serde_json::to_vec_pretty(&summary).expect("serializable"),
    ));
    let mut out = OutputSet::new(super::inputs_of(&scene));
    for (f, bytes) in files {
        out.add(&dir.join(f), bytes)?;
    }
    out.commit()?;
    Ok(Entry {
        scene: path.display().to_string(),
        scene_sha256: scene.content_hash.clone(),
        inputs: input_hashes(&scene)?,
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

pub(super) fn references(a: &ReferencesArgs) -> Result<ExitCode> {
    let dir = &a.output;
    if a.merge {
        if !a.scenes.is_empty() {
            bail!(
                "--merge combines the shard manifests of {}: it takes no scenes",
                dir.display()
            );
        }
        let parts = golden::shard_manifests(dir)?;
        let m = Manifest::merge(&parts)?;
        write_manifest(dir, &m)?;
        eprintln!(
            "wrote {} ({} scenes from {} shards)",
            dir.join(golden::MANIFEST).display(),
            m.scenes.len(),
            parts.len()
        );
        return Ok(ExitCode::SUCCESS);
    }
    if a.scenes.is_empty() {
        bail!("no scenes: name scene files or folders of them");
    }
    let all = golden::names(&scene_files(&a.scenes)?)?;
    let mine: Vec<(String, PathBuf)> = all
        .into_iter()
        .filter(|(n, _)| a.shard.is_none_or(|s| s.holds(n)))
        .collect();
    super::check_folder("--output", dir)?;
    if !dir.is_dir() {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    // what is on disk already: this run's manifest, or the merged suite's
    let mut known = Manifest::new(a.shard);
    for p in [dir.join(known.file_name()), dir.join(golden::MANIFEST)] {
        if let Ok(m) = golden::read_manifest(&p) {
            if (&m.refshade_version, &m.settings) == (&known.refshade_version, &known.settings) {
                known.scenes.extend(m.scenes);
            }
        }
    }
    let mut manifest = Manifest::new(a.shard);
    let mut todo = Vec::new();
    for (name, path) in &mine {
        match known.scenes.get(name) {
            Some(e) if !a.force && up_to_date(dir, e, path) => {
                manifest.scenes.insert(name.clone(), e.clone());
            }
            _ => todo.push((name.clone(), path.clone())),
        }
    }
    let skipped = manifest.scenes.len();
    write_manifest(dir, &manifest)?;
    let (pool, threads) = super::worker_pool(a.threads)?;
    let stop = super::stop_on_ctrl_c("the scenes under way");
    let progress = crate::progress::Progress::new(todo.len() as u64, "references", true);
    let manifest = Mutex::new(manifest);
    let errors: Vec<String> = pool.install(|| {
        use rayon::prelude::*;
        todo.par_iter()
            .filter_map(|(name, path)| {
                if stop.load(Ordering::SeqCst) {
                    return None;
                }
                let r = render_one(dir, name, path, threads).and_then(|e| {
                    let mut m = manifest.lock().expect("not poisoned");
                    m.scenes.insert(name.clone(), e);
                    write_manifest(dir, &m)
                });
                progress.inc(1);
                r.err().map(|e| format!("{name}: {e:#}"))
            })
            .collect()
    });
    progress.finish();
    let m = manifest.into_inner().expect("not poisoned");
    let rendered = m.scenes.len() - skipped;
    eprintln!(
        "{}: {} scenes ({} rendered, {} unchanged){}",
        dir.join(m.file_name()).display(),
        m.scenes.len(),
        rendered,
        skipped,
        a.shard
            .map(|s| format!(
                ", shard {}/{} of {} scenes named",
                s.index,
                s.count,
                a.scenes.len()
            ))
            .unwrap_or_default()
    );
    if !errors.is_empty() {
        bail!("{} scenes failed:\n  {}", errors.len(), errors.join("\n  "));
    }
    if stop.load(Ordering::SeqCst) {
        eprintln!(
            "interrupted: {} of {} scenes done",
            m.scenes.len(),
            mine.len()
        );
        return Ok(ExitCode::from(130));
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Args, Debug)]
pub(super) struct VerifyArgs {
    /// The folder of renders: NAME.exr, NAME.png (or .pfm, .hdr) for the reference
    /// folder's scene NAME.
    renders: PathBuf,
    /// The reference folder (`refshade references -o`).
    references: PathBuf,
    /// Write junit.xml, verify.json and index.html (with thumbnails) here.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// `METRIC=VALUE`: a scene fails when the figure exceeds it (repeatable): the metrics of
    /// `compare` (rmse, mae, max_abs, rel_mse, p95, p99, flip, flip_p99, ssim_loss,
    /// mach_kink, mach_band, specular_rmse, missed).
    #[arg(long = "fail-above", value_name = "METRIC=VALUE")]
    fail_above: Vec<String>,
    /// A TOML file of thresholds for all scenes ([all]) and per scene ([scenes.NAME]),
    /// including the golden-image pixel rule `pixels = { channel = …, count | fraction = … }`.
    #[arg(long)]
    tolerances: Option<PathBuf>,
    #[command(flatten)]
    reading: ReadArgs,
    #[command(flatten)]
    measures: MeasureArgs,
    /// Worker threads (default: all cores). The figures do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

/// The image extensions a render may have, in the order they are listed.
const RENDER_EXTENSIONS: [&str; 4] = ["exr", "png", "pfm", "hdr"];

/// The renders in `dir` by scene name; two files for one name are an error.
fn renders_in(dir: &Path) -> Result<std::collections::BTreeMap<String, String>> {
    let rd = std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot read the renders folder", dir.display()))?;
    let mut out = std::collections::BTreeMap::new();
    for e in rd {
        let p = e?.path();
        let ext = p
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        let (Some(ext), Some(stem), Some(file)) = (
            ext,
            p.file_stem().and_then(|s| s.to_str()),
            p.file_name().and_then(|s| s.to_str()),
        ) else {
            continue;
        };
        if !p.is_file() || !RENDER_EXTENSIONS.contains(&ext.as_str()) {
            continue;
        }
        if let Some(other) = out.insert(stem.to_string(), file.to_string()) {
            let mut two = [other, file.to_string()];
            two.sort();
            bail!(
                "{}: two renders for scene {stem}: {} and {}; keep one",
                dir.display(),
                two[0],
                two[1]
            );
        }
    }
    Ok(out)
}

/// The command line's and the file's thresholds, checked against the suite.
fn thresholds(a: &VerifyArgs, suite: &Manifest) -> Result<(Thresholds, Tolerances)> {
    let mut base = Thresholds::default();
    for f in &a.fail_above {
        let l = super::compare::parse_limit(f, "--fail-above", Needs::RefAov)?;
        base.set(&l.metric, l.value);
    }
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

/// One scene's verdict, and its thumbnails' files when `thumbs` (their names).
fn verify_one(
    a: &VerifyArgs,
    name: &str,
    render: Option<&String>,
    limits: &Thresholds,
    thumbs: bool,
) -> (Verdict, Vec<(String, Vec<u8>)>) {
    let t0 = Instant::now();
    let mut v = Verdict {
        name: name.to_string(),
        status: Status::Pass,
        render: render.cloned(),
        failures: Vec::new(),
        figures: Default::default(),
        pixels: None,
        thresholds: limits.clone(),
        reading: None,
        comparison: None,
        thumbnails: None,
        seconds: 0.0,
    };
    let Some(file) = render else {
        v.status = Status::Missing;
        v.failures.push(format!(
            "no render: {name}.exr or {name}.png (or .pfm, .hdr) in {}",
            a.renders.display()
        ));
        return (v, Vec::new());
    };
    let ref_dir = a.references.join(name);
    let result = super::compare::read_pair(
        &a.renders.join(file),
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
    for (n, _, _) in named::METRICS {
        v.figures
            .insert(n, named::value(&c, n).expect("a known name"));
    }
    for (n, limit) in limits.metrics() {
        let f = v.figures[n];
        if f > limit {
            v.failures.push(format!("{n} = {f:.6e} > {limit:e}"));
        }
    }
    if let Some(rule) = &limits.pixels {
        let p = tolerances::pixel_rule(
            rule,
            &pair.test.image,
            &pair.reference.image,
            a.measures.exposure,
        );
        if !p.pass {
            v.failures.push(format!(
                "{} pixels differ by more than {} ({:?}), {} allowed",
                p.above, rule.channel, rule.space, p.allowed
            ));
        }
        v.pixels = Some(p);
    }
    if !v.failures.is_empty() {
        v.status = Status::Fail;
    }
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
        let names = ["test", "reference", "flip"].map(|k| format!("images/{name}-{k}.png"));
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
        let d = a.references.join(name);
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
    let renders = renders_in(&a.renders)?;
    let extra: Vec<String> = renders
        .iter()
        .filter(|(n, _)| !suite.scenes.contains_key(*n))
        .map(|(_, f)| f.clone())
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
                let r = verify_one(a, name, renders.get(*name), &limits, a.output.is_some());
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
    let bad = verdicts.iter().filter(|v| v.status != Status::Pass).count();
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
        for f in &v.failures {
            println!("         {f}");
        }
    }
    for e in extra {
        println!("EXTRA    {e} (no reference scene: not verified)");
    }
    let pass = verdicts.iter().filter(|v| v.status == Status::Pass).count();
    println!("{pass} of {} scenes pass", verdicts.len());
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
            "pass": count(Status::Pass),
            "fail": count(Status::Fail),
            "missing": count(Status::Missing),
            "error": count(Status::Error),
        },
        "extra": extra,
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
