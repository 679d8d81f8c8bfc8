//! `refshade references` and `refshade verify`: the golden-image workflow (see
//! [`crate::golden`]) as commands, with their files, progress, interruption and exit codes.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use clap::Args;

use crate::golden::renders::Pattern;
use crate::golden::{self, Shard, Status, Verdict};
use crate::image::io::OutputSet;
use crate::metrics::pair::{MeasureSettings as MeasureArgs, TestReading as ReadArgs};

#[derive(Args, Debug)]
pub(super) struct ReferencesArgs {
    /// Scene files, or folders searched for *.toml (recursively). A scene's name is its
    /// path below the folder given, without the extension (`lights/spot`), or a file's
    /// stem: two with one name are an error.
    scenes: Vec<PathBuf>,
    #[command(flatten)]
    pub(super) cache: super::CacheArgs,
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

fn merge(dir: &Path) -> Result<u8> {
    let (m, parts) = golden::references::merge(dir)?;
    eprintln!(
        "wrote {} ({} scenes from {} shards)",
        dir.join(golden::MANIFEST).display(),
        m.scenes.len(),
        parts
    );
    Ok(0)
}

pub(super) fn references(a: &ReferencesArgs) -> Result<u8> {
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
    if !a.scenes.is_empty() {
        super::check_folder("--output", dir)?;
    }
    let (pool, _) = super::worker_pool(a.threads)?;
    let stop = super::signals::Stop::on_signals("the scenes under way");
    // the bar's length is known once the plan is
    let progress = crate::progress::Progress::new(0, "references", true);
    let request = golden::references::Request {
        scenes: a.scenes.clone(),
        output: dir.clone(),
        force: a.force,
        shard: a.shard,
        prune: a.prune,
    };
    let up = pool.install(|| {
        golden::references::update(
            &request,
            || stop.requested(),
            |n| progress.set_total(n as u64),
            || progress.inc(1),
        )
    })?;
    progress.finish();
    if !up.stale.is_empty() {
        if a.prune {
            eprintln!(
                "pruned {} scenes no longer in the suite ({} files removed): {}",
                up.stale.len(),
                up.pruned.len(),
                up.stale.join(", ")
            );
        } else {
            eprintln!(
                "warning: {} scenes of the manifest are no longer in the suite, kept with their \
                 files (--prune removes them): {}",
                up.stale.len(),
                up.stale.join(", ")
            );
        }
    }
    let golden::references::RunResult {
        manifest: m,
        errors,
        stopped,
    } = up.run;
    let rendered = m.scenes.len() - up.unchanged;
    eprintln!(
        "{}: {} scenes ({} rendered, {} unchanged){}",
        dir.join(m.file_name()).display(),
        m.scenes.len(),
        rendered,
        up.unchanged,
        a.shard
            .map(|s| format!(
                ", shard {}/{} of a suite of {} scenes",
                s.index, s.count, up.suite_len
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
            up.asked,
            m.rerun_command(dir)
        );
        return Ok(stop.exit_code());
    }
    Ok(0)
}

#[derive(Args, Debug)]
pub(super) struct VerifyArgs {
    /// The folder of renders: each scene's found by --render-pattern (NAME.exr, NAME.png or
    /// any format compare reads, extension in any case, by default).
    renders: PathBuf,
    /// The reference folder (`refshade references -o`): merged and finished.
    references: PathBuf,
    /// Write junit.xml, verify.json, index.html (with thumbnails) and each scene's viewer
    /// page (cases/NAME.html) here.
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
    /// The share a limit written by --write-tolerances or --accept lies above the figure.
    #[arg(long, default_value_t = 0.1)]
    margin: f64,
    /// Accept scene NAME as this run measures it (repeatable): its table `[scenes.NAME]` in
    /// the --tolerances file (made if missing; the rest kept, comments too) becomes limits
    /// --margin above its figures, and the run judges again with them. What a case's viewer
    /// page offers to copy.
    #[arg(long, value_name = "NAME", requires = "tolerances")]
    accept: Vec<String>,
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

pub(super) fn verify(a: &VerifyArgs) -> Result<u8> {
    if !(a.margin >= 0.0 && a.margin.is_finite()) {
        bail!(
            "--margin {}: a share >= 0 (0.1: limits 10% above the figures)",
            a.margin
        );
    }
    let options = golden::verify::Options {
        renders: a.renders.clone(),
        references: a.references.clone(),
        pattern: a.render_pattern.clone(),
        thresholds: golden::verify::thresholds_from_specs(
            &a.fail_above,
            a.min_psnr,
            &a.warn_above,
        )?,
        tolerances: a.tolerances.clone(),
        baseline: a.baseline.clone(),
        reading: a.reading.clone(),
        measures: a.measures.clone(),
        thumbnails: a.output.is_some(),
        skip: a.output.clone(),
    };
    // --accept on a tolerance file not there yet: this run judges without one, and makes it
    let mut first = options.clone();
    if !a.accept.is_empty() && a.tolerances.as_ref().is_some_and(|t| !t.exists()) {
        first.tolerances = None;
    }
    let mut job = golden::verify::Job::new(first)?;
    if let Some(p) = &a.write_tolerances {
        OutputSet::default().check(p)?;
    }
    if let Some(out) = &a.output {
        super::check_folder("--output", out)?;
    }
    for n in &a.accept {
        if !job.suite.scenes.contains_key(n) {
            bail!(
                "--accept {n}: the reference folder {} has no scene {n}",
                a.references.display()
            );
        }
    }
    let (pool, _) = super::worker_pool(a.threads)?;
    let progress = crate::progress::Progress::new(job.suite.scenes.len() as u64, "verify", true);
    let mut results = pool.install(|| job.run(|| progress.inc(1)));
    progress.finish();
    if let Some(t) = a.tolerances.as_ref().filter(|_| !a.accept.is_empty()) {
        accept(t, &a.accept, &results, a.margin)?;
        // judged again, every scene, with the file as it now is
        job = golden::verify::Job::new(options)?;
        results = pool.install(|| job.run(|| {}));
    }
    for r in &results {
        for w in &r.warnings {
            eprintln!("warning: {}: {w}", r.verdict.name);
        }
    }
    let verdicts: Vec<Verdict> = results.iter().map(|r| r.verdict.clone()).collect();
    // a failed scene's next step: the one comparison, with its maps and viewer page
    let next: std::collections::BTreeMap<String, String> = verdicts
        .iter()
        .filter(|v| v.status == Status::Fail)
        .filter_map(|v| {
            let file = v.render.as_ref()?;
            Some((v.name.clone(), job.reproduce_command(&v.name, file, v)))
        })
        .collect();
    print_verdicts(&verdicts, &job.unmatched_lines(), &next);
    if let Some(out) = &a.output {
        write_verify_outputs(out, &job.outputs(&results))?;
        let failed: Vec<&Verdict> = verdicts.iter().filter(|v| !v.status.passed()).collect();
        eprintln!(
            "wrote {} ({} viewer pages){}",
            out.join("cases").display(),
            results.len(),
            match failed.first() {
                Some(v) => format!(
                    "; the first failure: {}",
                    out.join(golden::view::case_file(&v.name)).display()
                ),
                None => String::new(),
            }
        );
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
    Ok(if bad == 0 { 0 } else { 1 })
}

/// Writes the tolerance file `t` with every scene of `names` accepted as `results` measured
/// it ([`golden::tolerances::accept`]), atomically, and says so.
fn accept(
    t: &Path,
    names: &[String],
    results: &[golden::verify::SceneResult],
    margin: f64,
) -> Result<()> {
    let label = t.display().to_string();
    let new = !t.exists();
    let mut text = if new {
        String::new()
    } else {
        let (bytes, _) =
            crate::inputs::read(t).map_err(|e| anyhow::anyhow!("{label}: cannot read: {e}"))?;
        String::from_utf8(bytes).map_err(|_| anyhow::anyhow!("{label}: not UTF-8 text"))?
    };
    for n in names {
        let r = results
            .iter()
            .find(|r| &r.verdict.name == n)
            .expect("a scene of the suite");
        text = golden::tolerances::accept(&text, &label, &r.verdict, margin)
            .map_err(|e| anyhow::anyhow!(e))?;
    }
    if new {
        text = format!("# refshade verify's tolerances, made by verify --accept{text}");
    }
    let mut set = OutputSet::default();
    set.add(t, text.into_bytes())?;
    set.commit()?;
    eprintln!(
        "accepted {} into {label} (limits {}% above this run's figures)",
        names.join(", "),
        margin * 100.0
    );
    Ok(())
}

fn print_verdicts(
    verdicts: &[Verdict],
    extra: &[String],
    next: &std::collections::BTreeMap<String, String>,
) {
    for v in verdicts {
        let status = format!("{:?}", v.status).to_uppercase();
        println!("{status:<8} {}", v.name);
        for f in v.failures.iter().chain(&v.warnings) {
            println!("         {f}");
        }
        for h in &v.hints {
            println!("         hint: {}", h.message);
        }
        if let Some(c) = next.get(&v.name) {
            println!("         see it: {c}");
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

/// Writes the report's files below `out` all or none, and says so.
fn write_verify_outputs(out: &Path, files: &[(String, Vec<u8>)]) -> Result<()> {
    golden::verify::write_outputs(out, files)?;
    for f in ["junit.xml", "verify.json", "index.html"] {
        eprintln!("wrote {}", out.join(f).display());
    }
    Ok(())
}
