//! `references`' work as library functions: one scene's reference rendered into the
//! folder (the EXR, the PNG, the AOVs, the record) with its manifest entry, and a planned
//! run over the suite that keeps the manifest true after every scene. The command line adds
//! the signals, the progress bar and the messages.

use std::path::Path;
use std::sync::Mutex;

use super::{Entry, GoldenError, MANIFEST, Manifest, gerr, suite};
use crate::image::io::{self, OutputSet};
use crate::raycast::{self, Precision, RayCastOptions, Space, Truth};
use crate::scene::Scene;

/// Renders the reference of the scene file `path` (the ray caster, the mesh's surface, in
/// view space, in f64) into `dir/name/`: `reference.exr`, `reference.png`, `aov/*.exr` and
/// `render.json` (`render --json`'s record without the run's threads and timings, so that
/// the folder depends on the suite alone); the manifest entry of what it wrote and read.
pub fn render_one(dir: &Path, name: &str, path: &Path) -> Result<Entry, GoldenError> {
    let e = |m: String| gerr(format!("{}: {m}", path.display()));
    let scene = Scene::open(path, &Default::default()).map_err(|x| gerr(x.to_string()))?;
    let opt = RayCastOptions {
        aovs: true,
        space: Space::View,
        progress: false,
        precision: Precision::F64,
    };
    let out = raycast::render_truth(&scene, &opt, Truth::Mesh).map_err(|x| e(x.to_string()))?;
    let (w, h) = (scene.render.width, scene.render.height);
    let mut files: Vec<(String, Vec<u8>)> = vec![
        (
            format!("{name}/reference.exr"),
            io::encode_rgb_exr(&out.image),
        ),
        (
            format!("{name}/reference.png"),
            io::encode_png(
                w,
                h,
                &out.image.to_8bit(scene.render.tone),
                io::PngEncoding::Linear,
            ),
        ),
    ];
    let aovs = out.aovs.as_ref().expect("AOVs were asked for");
    for (f, bytes) in io::encode_aovs(aovs) {
        files.push((format!("{name}/aov/{f}"), bytes));
    }
    let mut names: Vec<String> = files.iter().map(|f| f.0.clone()).collect();
    names.push(format!("{name}/render.json"));
    files.push((format!("{name}/render.json"), record(&scene, &out, &names)));
    let sub = suite::resolve(dir, name);
    std::fs::create_dir_all(sub.join("aov"))
        .map_err(|x| gerr(format!("cannot create {}: {x}", sub.join("aov").display())))?;
    let mut set = OutputSet::new(
        scene
            .inputs
            .files()
            .iter()
            .map(|f| f.path.clone())
            .collect(),
    );
    for (f, bytes) in files {
        set.add(&suite::resolve(dir, &f), bytes)
            .map_err(|x| gerr(x.to_string()))?;
    }
    set.commit().map_err(|x| gerr(x.to_string()))?;
    Ok(Entry {
        scene: suite::relative(path, dir)?,
        inputs: Entry::inputs_of(&scene, dir)?,
        image_sha256: out.image.checksum(),
        size: [w, h],
        files: names,
    })
}

/// The render's record, as `render --json` writes it, without `threads` and `timings`
/// (the run's, not the scene's).
fn record(scene: &Scene, out: &raycast::RenderOutput, outputs: &[String]) -> Vec<u8> {
    use crate::summary;
    let s = summary::RenderSummary {
        refshade_version: env!("CARGO_PKG_VERSION"),
        simd: crate::simd::path_name(),
        scene: summary::SceneInfo::of(scene),
        path: summary::Path::RayCast {
            space: Space::View,
            truth: Truth::Mesh,
        },
        render: scene.render,
        camera: scene.camera,
        precision: "f64",
        adapter: None,
        threads: 0,
        image_size: [scene.render.width, scene.render.height],
        objects: summary::objects(scene),
        lights: scene.lights.len(),
        light_samples: scene.lights.iter().map(|l| l.sample_count()).sum(),
        plan: out.plan.clone(),
        counts: summary::Counts::RayCast(out.counts),
        timings: summary::Timings::default(),
        image_sha256: out.image.checksum(),
        outputs: outputs.to_vec(),
        warnings: scene.warnings.clone(),
        // the run's, not the scene's: noted on stderr, kept out of the record
        cache: {
            crate::cache::take_events_noted();
            Vec::new()
        },
    };
    let mut v = serde_json::to_value(&s).expect("serializable");
    if let Some(o) = v.as_object_mut() {
        o.remove("threads");
        // the machine's path, not the suite's: the folder is the same on any CPU
        o.remove("simd");
        o.remove("timings");
    }
    serde_json::to_vec_pretty(&v).expect("serializable")
}

/// Writes a manifest (atomically) into `dir`, under its own name.
pub fn write_manifest(dir: &Path, m: &Manifest) -> Result<(), GoldenError> {
    let mut out = OutputSet::default();
    let r = out
        .add(
            &dir.join(m.file_name()),
            serde_json::to_vec_pretty(m).expect("serializable"),
        )
        .and_then(|_| out.commit());
    r.map_err(|e| gerr(e.to_string()))
}

/// Merges the shard manifests of `dir` into its `manifest.json` (written): the manifest
/// and how many shards it came from.
pub fn merge(dir: &Path) -> Result<(Manifest, usize), GoldenError> {
    let parts = super::shard_manifests(dir)?;
    let m = Manifest::merge(dir, &parts)?;
    write_manifest(dir, &m)?;
    debug_assert!(dir.join(MANIFEST).exists() || m.shard.is_some());
    Ok((m, parts.len()))
}

/// What a run did: the manifest as written at its end, and the scenes that failed.
pub struct RunResult {
    /// The manifest (`complete` only when every scene asked for is done).
    pub manifest: Manifest,
    /// The scenes that failed, with their errors.
    pub errors: Vec<(String, String)>,
    /// Whether `stopped` said stop before every scene was started.
    pub stopped: bool,
}

/// Runs a plan in `dir`: the manifest written before the first scene (`complete: false`),
/// after each scene (done, or under `failed` with its error) and at the end; scenes in
/// parallel on the current rayon pool, none started once `stopped()` says so; `done` is
/// called after each.
pub fn run(
    dir: &Path,
    plan: super::Plan,
    stopped: impl Fn() -> bool + Sync,
    done: impl Fn() + Sync,
) -> Result<RunResult, GoldenError> {
    use rayon::prelude::*;
    let super::Plan { manifest, todo, .. } = plan;
    let asked = manifest.asked().len();
    write_manifest(dir, &manifest)?;
    let manifest = Mutex::new(manifest);
    let errors: Vec<(String, String)> = todo
        .par_iter()
        .filter_map(|s| {
            if stopped() {
                return None;
            }
            let r = render_one(dir, &s.name, &s.path);
            let mut m = manifest.lock().expect("not poisoned");
            let err = match r {
                Ok(e) => {
                    m.failed.remove(&s.name);
                    m.scenes.insert(s.name.clone(), e);
                    None
                }
                Err(e) => {
                    m.failed.insert(s.name.clone(), e.to_string());
                    Some((s.name.clone(), e.to_string()))
                }
            };
            let written = write_manifest(dir, &m);
            drop(m);
            done();
            match written {
                Err(w) => Some((s.name.clone(), w.to_string())),
                Ok(()) => err,
            }
        })
        .collect();
    let mut m = manifest.into_inner().expect("not poisoned");
    let stopped = stopped();
    m.complete = errors.is_empty() && !stopped && m.scenes.len() == asked;
    write_manifest(dir, &m)?;
    Ok(RunResult {
        manifest: m,
        errors,
        stopped,
    })
}

/// What [`update`] is asked to do: `refshade references`' options.
#[derive(Clone, Debug, Default)]
pub struct Request {
    /// Scene files, or folders searched for `*.toml`.
    pub scenes: Vec<std::path::PathBuf>,
    /// The reference folder (created if missing; its parent must exist).
    pub output: std::path::PathBuf,
    /// Render every scene, even those up to date.
    pub force: bool,
    /// Only this shard of the suite.
    pub shard: Option<super::Shard>,
    /// Remove the references of scenes no longer in the suite (else they are kept and
    /// listed under `stale`).
    pub prune: bool,
}

/// What an [`update`] did, beyond its [`RunResult`].
pub struct Update {
    /// The run: the manifest as written, the failed scenes, whether it was stopped.
    pub run: RunResult,
    /// The scenes of the suite (all shards).
    pub suite_len: usize,
    /// The scenes kept from an earlier run (up to date).
    pub unchanged: usize,
    /// The scenes this run was asked for (its shard's).
    pub asked: usize,
    /// The scenes of earlier runs no longer in the suite: kept, or removed by `prune`.
    pub stale: Vec<String>,
    /// With `prune`: the files removed.
    pub pruned: Vec<String>,
}

/// `refshade references`' work: the suite named, the folder made, the plan ([`super::plan`]),
/// the stale scenes kept or pruned, and the [`run`] (on the current rayon pool); `planned`
/// is told how many scenes will be rendered, `done` is called after each.
pub fn update(
    r: &Request,
    stopped: impl Fn() -> bool + Sync,
    planned: impl FnOnce(usize),
    done: impl Fn() + Sync,
) -> Result<Update, GoldenError> {
    if r.scenes.is_empty() {
        return Err(gerr("no scenes: name scene files or folders of them"));
    }
    let suite = suite::scenes(&r.scenes)?;
    let dir = &r.output;
    if dir.exists() && !dir.is_dir() {
        return Err(gerr(format!(
            "{}: exists and is not a folder",
            dir.display()
        )));
    }
    if !dir.is_dir() {
        std::fs::create_dir_all(dir)
            .map_err(|e| gerr(format!("{}: cannot create the folder: {e}", dir.display())))?;
    }
    let mut plan = super::plan(dir, &r.scenes, &suite, r.shard, r.force)?;
    let stale: Vec<String> = plan.stale.keys().cloned().collect();
    let mut pruned = Vec::new();
    if r.prune {
        pruned = super::prune(dir, &plan.stale)?;
    } else {
        plan.manifest.stale = std::mem::take(&mut plan.stale);
    }
    let unchanged = plan.manifest.scenes.len();
    let asked = plan.manifest.asked().len();
    planned(plan.todo.len());
    let run = run(dir, plan, stopped, done)?;
    Ok(Update {
        run,
        suite_len: suite.len(),
        unchanged,
        asked,
        stale,
        pruned,
    })
}
