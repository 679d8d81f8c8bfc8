//! The golden-image workflow for other renderers' CI: a reference folder with a manifest
//! (`refshade references`), split into shards for batch systems, and the verdicts of a
//! folder of renders against it (`refshade verify`): tolerances, JUnit XML, a page.
//!
//! **Reference folder.** `DIR/NAME/{reference.exr, reference.png, aov/, render.json}` per
//! scene (`NAME` from the suite's layout: [`suite`]), and `DIR/manifest.json`: the refshade
//! version, the settings, the suite's scene names, and per scene every file its render read
//! with its SHA-256 (as the loaders recorded them: [`crate::inputs`]), the image's checksum
//! and the files written; paths relative to `DIR`. A run writes `complete: false` first and
//! `true` only when every scene it was asked for is done, so a run that failed, was
//! interrupted or killed is never taken for a finished one.
//!
//! **Shards.** `--shard K/N` renders the scenes whose name hashes to `K`:
//! `K = 1 + (first 8 bytes of SHA-256(NAME), big-endian) mod N`. The hash of the name, not
//! its position in a list, so a scene stays on its shard when others are added or removed
//! (its cached reference stays valid). A shard writes `manifest.shard-K-of-N.json`; copying
//! the shards' folders into one and running `refshade references --merge -o DIR` combines
//! them into `manifest.json`, refusing a missing or unfinished shard (with the command that
//! renders it again), a scene in two, mixed versions or suites.

pub mod gate;
pub mod junit;
pub mod page;
pub mod references;
pub mod renders;
pub mod suite;
pub mod tolerances;
pub mod verify;
pub mod view;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How one scene of a suite fared.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// No render for the scene (a failure).
    Missing,
    /// The render could not be read or compared (a failure, reported as a JUnit error).
    Error,
    /// A threshold exceeded.
    Fail,
    /// Every fail threshold met, a warning level passed (a pass: exit 0).
    Warn,
    /// Every threshold met.
    Pass,
}

impl Status {
    /// Whether the scene counts as passed (exit 0): pass or warn.
    pub fn passed(self) -> bool {
        matches!(self, Status::Pass | Status::Warn)
    }
}

/// The verdict on one scene.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Verdict {
    /// The scene's name.
    pub name: String,
    /// Pass, fail, missing or error.
    pub status: Status,
    /// The render file, relative to the renders folder.
    pub render: Option<String>,
    /// The thresholds exceeded, as `metric = value > limit`, or what went wrong.
    pub failures: Vec<String>,
    /// Every named figure of the comparison.
    pub figures: BTreeMap<&'static str, f64>,
    /// The golden-image pixel rule's count, when one applies.
    pub pixels: Option<tolerances::PixelVerdict>,
    /// The default gate's count, when it applied (no fail threshold set for the scene).
    pub default_gate: Option<gate::DefaultGate>,
    /// Figures past their warning level.
    pub warnings: Vec<String>,
    /// For a failing render: the common mistakes it looks like.
    pub hints: Vec<gate::Hint>,
    /// The render against the renderer's own earlier one (`--baseline`).
    pub baseline: Option<Baseline>,
    /// The thresholds applied.
    pub thresholds: tolerances::Thresholds,
    /// How the render was read (format, encoding, alpha, warnings).
    pub reading: Option<serde_json::Value>,
    /// Every figure of `compare`.
    pub comparison: Option<crate::metrics::Comparison>,
    /// Thumbnails (test, reference, heatmap), relative to the output folder.
    pub thumbnails: Option<[String; 3]>,
    /// Seconds spent (reading and comparing).
    #[serde(skip)]
    pub seconds: f64,
}

/// The manifest's file name.
pub const MANIFEST: &str = "manifest.json";

/// A manifest, or a combination that cannot be made.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct GoldenError(pub String);

fn gerr(m: impl Into<String>) -> GoldenError {
    GoldenError(m.into())
}

/// One shard of a suite: `index` in `1..=count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    /// Which one, from 1.
    pub index: u32,
    /// How many.
    pub count: u32,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("{s:?}: expected K/N with 1 <= K <= N, e.g. 2/4");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (u32, u32) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// The shard (`1..=count`) scene `name` belongs to.
    pub fn of(name: &str, count: u32) -> u32 {
        use sha2::{Digest, Sha256};
        let h = Sha256::digest(name.as_bytes());
        let v = u64::from_be_bytes(h[..8].try_into().expect("8 bytes"));
        (v % count as u64) as u32 + 1
    }

    /// Whether scene `name` is this shard's.
    pub fn holds(&self, name: &str) -> bool {
        Shard::of(name, self.count) == self.index
    }

    /// The manifest file this shard writes.
    pub fn file_name(&self) -> String {
        format!("manifest.shard-{}-of-{}.json", self.index, self.count)
    }
}

/// What the references were made with (a change means every scene is rendered again).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Settings {
    /// The renderer: the ray-cast reference.
    pub renderer: String,
    /// The surface shaded: the triangles.
    pub truth: String,
    /// The space evaluated in.
    pub space: String,
    /// The illumination model's precision.
    pub precision: String,
}

impl Settings {
    /// The settings as the manifest writes them (`renderer = raycast, truth = mesh, …`).
    pub fn words(&self) -> String {
        format!(
            "renderer = {}, truth = {}, space = {}, precision = {}",
            self.renderer, self.truth, self.space, self.precision
        )
    }

    /// The reference's settings.
    pub fn reference() -> Self {
        Settings {
            renderer: "ray-cast".into(),
            truth: "mesh".into(),
            space: "view".into(),
            precision: "f64".into(),
        }
    }
}

/// One file a scene's render reads, and its hash.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct InputHash {
    /// The path, relative to the manifest's folder, `/` between folders.
    pub path: String,
    /// SHA-256 of the bytes the loader read.
    pub sha256: String,
}

/// One scene of a reference folder.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Entry {
    /// The scene file, relative to the manifest's folder.
    pub scene: String,
    /// Every file its render read, as the loaders recorded them ([`crate::inputs`]): the
    /// scene file first, then meshes, `mtllib` targets, glTF buffers.
    pub inputs: Vec<InputHash>,
    /// The image's checksum (SHA-256 of its floats: equal means bit-identical).
    pub image_sha256: String,
    /// Width and height.
    pub size: [u32; 2],
    /// The files written, relative to the folder.
    pub files: Vec<String>,
}

impl Entry {
    /// The entry's inputs from a load's record, stored relative to `dir` (the manifest's
    /// folder).
    pub fn inputs_of(
        scene: &crate::scene::Scene,
        dir: &Path,
    ) -> Result<Vec<InputHash>, GoldenError> {
        scene
            .inputs
            .files()
            .iter()
            .map(|f| {
                Ok(InputHash {
                    path: suite::relative(&f.path, dir)?,
                    sha256: f.sha256.clone(),
                })
            })
            .collect()
    }

    /// Whether the entry still describes the scene at `scene` for the folder `dir`: the same
    /// scene file (as a path from `dir`), every input it read unchanged, every file it wrote
    /// there.
    pub fn up_to_date(&self, dir: &Path, scene: &Path) -> bool {
        let same_file = suite::relative(scene, dir).is_ok_and(|r| r == self.scene);
        same_file
            && !self.inputs.is_empty()
            && self.inputs.iter().all(|i| {
                crate::inputs::file_sha256(&suite::resolve(dir, &i.path))
                    .is_ok_and(|h| h.as_deref() == Some(i.sha256.as_str()))
            })
            && self.files.iter().all(|f| suite::resolve(dir, f).is_file())
    }
}

/// A reference folder's manifest (or one shard's).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Manifest {
    /// The refshade version that rendered the references.
    pub refshade_version: String,
    /// The settings.
    pub settings: Settings,
    /// The shard this file covers (None: the whole suite).
    pub shard: Option<Shard>,
    /// The scene files and folders the run was given, relative to the manifest's folder
    /// (to print the command that runs it again).
    #[serde(default)]
    pub arguments: Vec<String>,
    /// The name of every scene of the suite (a shard's manifest too: so that a merge sees
    /// the shards were cut from one suite).
    #[serde(default)]
    pub suite: Vec<String>,
    /// Whether the run ended with every scene it was asked for rendered. False while it
    /// runs, and after a failure, an interruption or a kill.
    #[serde(default)]
    pub complete: bool,
    /// The scenes that failed, and why.
    #[serde(default)]
    pub failed: BTreeMap<String, String>,
    /// The scenes done, by name.
    pub scenes: BTreeMap<String, Entry>,
    /// Scenes of an earlier run no longer in the suite, kept (with their files) until
    /// `--prune`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub stale: BTreeMap<String, Entry>,
}

impl Manifest {
    /// An empty manifest of this refshade, not complete.
    pub fn new(shard: Option<Shard>) -> Self {
        Manifest {
            refshade_version: env!("CARGO_PKG_VERSION").to_string(),
            settings: Settings::reference(),
            shard,
            arguments: Vec::new(),
            suite: Vec::new(),
            complete: false,
            failed: BTreeMap::new(),
            scenes: BTreeMap::new(),
            stale: BTreeMap::new(),
        }
    }

    /// The file name it is written to.
    pub fn file_name(&self) -> String {
        self.shard.map_or(MANIFEST.to_string(), |s| s.file_name())
    }

    /// The scenes of the suite this manifest is to cover (its shard's, or all).
    pub fn asked(&self) -> Vec<&str> {
        self.suite
            .iter()
            .filter(|n| self.shard.is_none_or(|s| s.holds(n)))
            .map(String::as_str)
            .collect()
    }

    /// What keeps it from being a finished run: each scene asked for and not done, with
    /// why (its error, or "not finished"); and a run that never ended. Empty: finished.
    pub fn unfinished(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .asked()
            .into_iter()
            .filter(|n| !self.scenes.contains_key(*n))
            .map(|n| match self.failed.get(n) {
                Some(e) => format!("{n} (failed: {e})"),
                None => format!("{n} (not finished)"),
            })
            .collect();
        if out.is_empty() && !self.complete {
            out.push("the run did not end (killed or interrupted before it wrote its end)".into());
        }
        out
    }

    /// The command that runs this manifest's part again, for a manifest in `dir`.
    pub fn rerun_command(&self, dir: &Path) -> String {
        rerun_command(&self.arguments, dir, self.shard)
    }

    /// Combines the shard manifests of the folder `dir` into the suite's: one version and
    /// settings, one suite, every shard `1..=N` once and finished, no scene in two. A
    /// refusal names the shards and scenes, and the command that renders each again.
    pub fn merge(dir: &Path, parts: &[(PathBuf, Manifest)]) -> Result<Manifest, GoldenError> {
        let Some((first_path, first)) = parts.first() else {
            return Err(gerr(format!(
                "{}: no shard manifests (manifest.shard-K-of-N.json) to merge",
                dir.display()
            )));
        };
        let count = first
            .shard
            .ok_or_else(|| gerr(format!("{}: not a shard manifest", first_path.display())))?
            .count;
        let mut seen = vec![None; count as usize];
        let mut out = Manifest::new(None);
        out.refshade_version = first.refshade_version.clone();
        out.settings = first.settings.clone();
        out.arguments = first.arguments.clone();
        out.suite = first.suite.clone();
        let mut unfinished = Vec::new();
        for (path, m) in parts {
            let s = m
                .shard
                .ok_or_else(|| gerr(format!("{}: not a shard manifest", path.display())))?;
            if s.count != count {
                return Err(gerr(format!(
                    "{}: shard {}/{}, but {} is one of {count}",
                    path.display(),
                    s.index,
                    s.count,
                    first_path.display()
                )));
            }
            if (&m.refshade_version, &m.settings) != (&first.refshade_version, &first.settings) {
                return Err(gerr(format!(
                    "{}: refshade {} with settings {}, but {} is refshade {} with {}: render \
                     every shard with one version",
                    path.display(),
                    m.refshade_version,
                    m.settings.words(),
                    first_path.display(),
                    first.refshade_version,
                    first.settings.words()
                )));
            }
            if m.suite != first.suite {
                return Err(gerr(format!(
                    "{}: cut from a suite of {} scenes, but {} from one of {}: render every \
                     shard from the same scenes",
                    path.display(),
                    m.suite.len(),
                    first_path.display(),
                    first.suite.len()
                )));
            }
            if let Some(other) = seen[s.index as usize - 1].replace(path) {
                return Err(gerr(format!(
                    "shard {}/{count} twice: {} and {}",
                    s.index,
                    other.display(),
                    path.display()
                )));
            }
            for (name, e) in &m.scenes {
                if !s.holds(name) {
                    return Err(gerr(format!(
                        "{}: scene {name} belongs to shard {}/{count}, not {}",
                        path.display(),
                        Shard::of(name, count),
                        s.index
                    )));
                }
                out.scenes.insert(name.clone(), e.clone());
            }
            out.stale.extend(m.stale.clone());
            let why = m.unfinished();
            if !why.is_empty() {
                unfinished.push(format!(
                    "shard {}/{count} is not finished: {}\n    run it again: {}",
                    s.index,
                    why.join(", "),
                    m.rerun_command(dir)
                ));
            }
        }
        for k in 1..=count {
            if seen[k as usize - 1].is_none() {
                let s = Shard { index: k, count };
                let names: Vec<&str> = first
                    .suite
                    .iter()
                    .filter(|n| s.holds(n))
                    .map(String::as_str)
                    .collect();
                unfinished.push(format!(
                    "shard {k}/{count} is missing ({} not there; its {} scenes: {})\n    run it: {}",
                    s.file_name(),
                    names.len(),
                    names.join(", "),
                    rerun_command(&first.arguments, dir, Some(s))
                ));
            }
        }
        if !unfinished.is_empty() {
            return Err(gerr(format!(
                "{}: cannot merge, {} of {count} shards not finished:\n  {}",
                dir.display(),
                unfinished.len(),
                unfinished.join("\n  ")
            )));
        }
        out.complete = true;
        Ok(out)
    }
}

/// `refshade references ARGS -o DIR [--shard K/N]`, the arguments (stored relative to
/// `dir`) as the working directory sees them.
fn rerun_command(arguments: &[String], dir: &Path, shard: Option<Shard>) -> String {
    let mut c = vec!["refshade".to_string(), "references".into()];
    c.extend(
        arguments
            .iter()
            .map(|a| shell_word(&suite::for_display(&suite::resolve(dir, a)))),
    );
    c.push("-o".into());
    c.push(shell_word(&suite::for_display(dir)));
    if let Some(s) = shard {
        c.push("--shard".into());
        c.push(format!("{}/{}", s.index, s.count));
    }
    c.join(" ")
}

/// A word quoted for a POSIX shell where it needs it.
pub fn shell_word(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:+,@%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// Reads one manifest file.
pub fn read_manifest(path: &Path) -> Result<Manifest, GoldenError> {
    // a regular file only: a manifest is read to its end
    let (bytes, _) = crate::inputs::read(path)
        .map_err(|e| gerr(format!("{}: cannot read: {e}", path.display())))?;
    serde_json::from_slice(&bytes)
        .map_err(|e| gerr(format!("{}: not a refshade manifest: {e}", path.display())))
}

/// The shard manifests in `dir`, by file name order.
pub fn shard_manifests(dir: &Path) -> Result<Vec<(PathBuf, Manifest)>, GoldenError> {
    let rd = std::fs::read_dir(dir)
        .map_err(|e| gerr(format!("{}: cannot read the folder: {e}", dir.display())))?;
    let mut paths: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("manifest.shard-") && n.ends_with(".json"))
        })
        .collect();
    paths.sort();
    paths
        .into_iter()
        .map(|p| read_manifest(&p).map(|m| (p, m)))
        .collect()
}

/// The suite manifest of a reference folder that `verify` may judge against: its
/// `manifest.json`, finished, and no shard manifest beside it with work it lacks (a shard
/// rendered again after the merge). Refused: a folder of shards not merged, a run that did
/// not finish.
pub fn load_suite(dir: &Path) -> Result<Manifest, GoldenError> {
    let main = dir.join(MANIFEST);
    let shards = shard_manifests(dir)?;
    if !main.exists() {
        return Err(gerr(if shards.is_empty() {
            format!(
                "{}: no {MANIFEST}: not a reference folder of `refshade references`",
                dir.display()
            )
        } else {
            format!(
                "{}: {} shard manifests but no {MANIFEST}: merge them first (refshade \
                 references --merge -o {})",
                dir.display(),
                shards.len(),
                shell_word(&suite::for_display(dir))
            )
        }));
    }
    let m = read_manifest(&main)?;
    let why = m.unfinished();
    if !why.is_empty() {
        return Err(gerr(format!(
            "{}: an incomplete reference folder: {}\n  finish it: {}",
            main.display(),
            why.join(", "),
            if m.shard.is_some() || m.arguments.is_empty() {
                format!("refshade references --merge -o {}", suite::for_display(dir))
            } else {
                m.rerun_command(dir)
            }
        )));
    }
    for (p, s) in &shards {
        let newer = s
            .scenes
            .iter()
            .find(|(n, e)| m.scenes.get(*n) != Some(e))
            .map(|(n, _)| n.clone())
            .or_else(|| (!s.unfinished().is_empty()).then(|| "(unfinished)".to_string()));
        if let Some(n) = newer {
            return Err(gerr(format!(
                "{}: differs from {MANIFEST} (scene {n}): a shard rendered after the merge; \
                 merge again (refshade references --merge -o {})",
                p.display(),
                suite::for_display(dir)
            )));
        }
    }
    Ok(m)
}

impl Verdict {
    /// A verdict on scene `name` not yet judged (a pass until something fails).
    pub fn new(name: &str, render: Option<String>, thresholds: &tolerances::Thresholds) -> Self {
        Verdict {
            name: name.to_string(),
            status: Status::Pass,
            render,
            failures: Vec::new(),
            figures: Default::default(),
            pixels: None,
            default_gate: None,
            warnings: Vec::new(),
            hints: Vec::new(),
            baseline: None,
            thresholds: thresholds.clone(),
            reading: None,
            comparison: None,
            thumbnails: None,
            seconds: 0.0,
        }
    }

    /// Judges comparison `c` of `test` against `reference` by the verdict's thresholds: each
    /// figure past its limit, the PSNR floor, the pixel rule, or — no fail threshold set —
    /// the default gate ([`gate`]); the warning levels; a failure's hints. `exposure` is the
    /// display scale of the `srgb8` pixel rule.
    pub fn judge(
        &mut self,
        c: &crate::metrics::Comparison,
        test: &crate::image::input::Input,
        reference: &crate::image::Image,
        exposure: f32,
    ) {
        let limits = self.thresholds.clone();
        for (n, _, _) in crate::metrics::named::METRICS {
            self.figures
                .insert(n, crate::metrics::named::value(c, n).expect("a known name"));
        }
        let unreliable = c.specular.as_ref().and_then(|s| s.unreliable.clone());
        for (n, limit) in limits.metrics() {
            let f = self.figures[n];
            if n == "missed"
                && let Some(why) = &unreliable
            {
                // an estimate that cannot be trusted judges nothing by itself
                self.warnings.push(format!(
                    "missed = {f} not judged: the beauty-only highlight estimate is \
                     unreliable ({why})"
                ));
                continue;
            }
            if f > limit {
                self.failures.push(format!("{n} = {f:.6e} > {limit:e}"));
            }
        }
        let psnr = c.pixel.psnr_db;
        if let Some(floor) = limits.min_psnr
            && psnr < floor
        {
            self.failures.push(format!("psnr = {psnr:.3} dB < {floor}"));
        }
        if let Some(rule) = &limits.pixels {
            let p = tolerances::pixel_rule(rule, &test.image, reference, exposure);
            if !p.pass {
                self.failures.push(format!(
                    "{} pixels differ by more than {} ({}), {} allowed",
                    p.above,
                    rule.channel,
                    rule.space.word(),
                    p.allowed
                ));
            }
            self.pixels = Some(p);
        }
        if !limits.any_fail() {
            let storage = gate::Storage::of(&test.info);
            let g = gate::default_gate(&test.image, reference, storage);
            if !g.pass() {
                let worst = g
                    .worst
                    .map(|([x, y], q)| format!("; worst at ({x}, {y}), {q:.1}x its tolerance"))
                    .unwrap_or_default();
                self.failures.push(format!(
                    "default gate (no thresholds set): {} of {} pixels differ from the \
                     reference by more than {} storage holds{worst}",
                    g.above, g.total, g.storage
                ));
            }
            self.default_gate = Some(g);
        }
        self.warnings.extend(limits.warnings(&self.figures, psnr));
        self.status = if !self.failures.is_empty() {
            self.hints = gate::hints(
                &test.image,
                reference,
                test.other.as_ref(),
                test.info.encoding,
                test.info.flipped,
            );
            Status::Fail
        } else if !self.warnings.is_empty() {
            Status::Warn
        } else {
            Status::Pass
        };
    }
}

/// A render against the same renderer's earlier render of the scene (`verify --baseline`):
/// strict, by the default gate's rule (every pixel within the render's storage precision
/// of the earlier one), beside the figures against the reference.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Baseline {
    /// The earlier render, relative to the baseline folder (None: the scene has none).
    pub file: Option<String>,
    /// Pixels beyond storage precision of the earlier render (None: no earlier render).
    pub changed: Option<gate::DefaultGate>,
    /// `max |t − t_old|` over the channels.
    pub max_abs: f64,
    /// The shell command that makes the new render the baseline.
    pub accept: String,
}

impl Verdict {
    /// Holds `test` to `earlier` (the baseline's render of the scene, as `file`, read as the
    /// test was; None: there is none): a change beyond storage precision, or another size,
    /// fails the scene; no earlier render is a warning (a new scene). `accept` is printed
    /// with either.
    pub fn against_baseline(
        &mut self,
        test: &crate::image::input::Input,
        earlier: Option<(&str, &crate::image::Image)>,
        accept: String,
    ) {
        let Some((file, old)) = earlier else {
            self.warnings.push(format!(
                "no baseline render (a new scene); accept this one: {accept}"
            ));
            self.baseline = Some(Baseline {
                file: None,
                changed: None,
                max_abs: 0.0,
                accept,
            });
            if self.status == Status::Pass {
                self.status = Status::Warn;
            }
            return;
        };
        if (old.width, old.height) != (test.image.width, test.image.height) {
            self.failures.push(format!(
                "the baseline {file} is {}x{}, this render {}x{}; accept it: {accept}",
                old.width, old.height, test.image.width, test.image.height
            ));
            self.status = Status::Fail;
            self.baseline = Some(Baseline {
                file: Some(file.to_string()),
                changed: None,
                max_abs: f64::INFINITY,
                accept,
            });
            return;
        }
        let g = gate::default_gate(&test.image, old, gate::Storage::of(&test.info));
        let max_abs = test
            .image
            .pixels
            .iter()
            .zip(&old.pixels)
            .flat_map(|(a, b)| (0..3).map(move |c| (a[c] - b[c]).abs() as f64))
            .fold(0.0, f64::max);
        if !g.pass() {
            self.failures.push(format!(
                "changed against the baseline {file}: {} of {} pixels beyond {} storage \
                 precision (max |diff| {max_abs:.3e}); accept it: {accept}",
                g.above, g.total, g.storage
            ));
            self.status = Status::Fail;
        }
        self.baseline = Some(Baseline {
            file: Some(file.to_string()),
            changed: Some(g),
            max_abs,
            accept,
        });
    }
}

/// What a `references` run has to do: the manifest it starts from (the scenes whose entry
/// is still up to date kept), the scenes to render, and the scenes of earlier runs that
/// are no longer in the suite.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The manifest to write: this run's suite, the kept entries, not complete.
    pub manifest: Manifest,
    /// The scenes to render.
    pub todo: Vec<suite::SuiteScene>,
    /// Entries of this shard (or suite) whose scene is no longer in the suite.
    pub stale: BTreeMap<String, Entry>,
}

/// Plans a run over `scenes` (the suite, named from `arguments`) into the folder `dir`:
/// an entry of this version's earlier manifests there (the shard's own, the merged one) is
/// kept when [`Entry::up_to_date`] and not `force`.
pub fn plan(
    dir: &Path,
    arguments: &[PathBuf],
    scenes: &[suite::SuiteScene],
    shard: Option<Shard>,
    force: bool,
) -> Result<Plan, GoldenError> {
    let mut manifest = Manifest::new(shard);
    manifest.arguments = arguments
        .iter()
        .map(|a| suite::relative(a, dir))
        .collect::<Result<_, _>>()?;
    manifest.suite = scenes.iter().map(|s| s.name.clone()).collect();
    let mut known: BTreeMap<String, Entry> = BTreeMap::new();
    for p in [dir.join(MANIFEST), dir.join(manifest.file_name())] {
        if let Ok(m) = read_manifest(&p)
            && (&m.refshade_version, &m.settings)
                == (&manifest.refshade_version, &manifest.settings)
        {
            known.extend(m.stale);
            known.extend(m.scenes);
        }
    }
    let mut todo = Vec::new();
    for s in scenes
        .iter()
        .filter(|s| shard.is_none_or(|k| k.holds(&s.name)))
    {
        match known.remove(&s.name) {
            Some(e) if !force && e.up_to_date(dir, &s.path) => {
                manifest.scenes.insert(s.name.clone(), e);
            }
            _ => todo.push(s.clone()),
        }
    }
    let in_suite: std::collections::BTreeSet<&str> =
        scenes.iter().map(|s| s.name.as_str()).collect();
    let stale = known
        .into_iter()
        .filter(|(n, _)| !in_suite.contains(n.as_str()) && shard.is_none_or(|k| k.holds(n)))
        .collect();
    Ok(Plan {
        manifest,
        todo,
        stale,
    })
}

/// Removes the files of stale entries (those listed, nothing else) and the folders they
/// leave empty; the files removed.
pub fn prune(dir: &Path, stale: &BTreeMap<String, Entry>) -> Result<Vec<String>, GoldenError> {
    let mut removed = Vec::new();
    for e in stale.values() {
        for f in &e.files {
            let p = suite::resolve(dir, f);
            match std::fs::remove_file(&p) {
                Ok(()) => removed.push(f.clone()),
                Err(err) if err.kind() == std::io::ErrorKind::NotFound => {}
                Err(err) => return Err(gerr(format!("{}: cannot remove: {err}", p.display()))),
            }
            // the folders below `dir` it leaves empty (remove_dir refuses a non-empty one)
            let mut d = p.parent().map(Path::to_path_buf);
            while let Some(x) = d {
                if x == dir || !x.starts_with(dir) || std::fs::remove_dir(&x).is_err() {
                    break;
                }
                d = x.parent().map(Path::to_path_buf);
            }
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry() -> Entry {
        Entry {
            scene: "a.toml".into(),
            inputs: vec![],
            image_sha256: "11".into(),
            size: [2, 2],
            files: vec![],
        }
    }

    #[test]
    fn shards_split_every_scene_once_and_parse_k_of_n() {
        let names: Vec<String> = (0..200).map(|i| format!("scene-{i}")).collect();
        for n in [1u32, 2, 3, 7] {
            let mut per = vec![0; n as usize];
            for name in &names {
                let k = Shard::of(name, n);
                assert!((1..=n).contains(&k));
                let holders = (1..=n)
                    .filter(|&i| Shard { index: i, count: n }.holds(name))
                    .count();
                assert_eq!(holders, 1);
                per[k as usize - 1] += 1;
            }
            // a hash spreads 200 names over n shards: none empty
            assert!(per.iter().all(|&c| c > 0), "{per:?}");
        }
        // the same name, the same shard, whatever else is in the suite
        assert_eq!(Shard::of("teapot", 4), Shard::of("teapot", 4));
        assert_eq!("2/4".parse(), Ok(Shard { index: 2, count: 4 }));
        for bad in ["0/4", "5/4", "2", "a/b", "1/0"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    /// Three finished shards of a 30-scene suite.
    fn shards() -> Vec<(PathBuf, Manifest)> {
        let n = 3;
        let suite: Vec<String> = (0..30).map(|i| format!("s{i}")).collect();
        (1..=n)
            .map(|k| {
                let s = Shard { index: k, count: n };
                let mut m = Manifest::new(Some(s));
                m.arguments = vec!["../scenes".into()];
                m.suite = suite.clone();
                for name in m.asked().iter().map(|s| s.to_string()).collect::<Vec<_>>() {
                    m.scenes.insert(name, entry());
                }
                m.complete = true;
                (PathBuf::from(s.file_name()), m)
            })
            .collect()
    }

    #[test]
    fn merging_needs_every_shard_once_finished_and_one_version() {
        let dir = Path::new("refs");
        let parts = shards();
        let all = Manifest::merge(dir, &parts).unwrap();
        assert_eq!(all.scenes.len(), 30);
        assert_eq!(all.shard, None);
        assert!(all.complete && all.unfinished().is_empty());
        let msg = |p: &[(PathBuf, Manifest)]| Manifest::merge(dir, p).unwrap_err().0;
        let e = msg(&parts[..2]);
        assert!(e.contains("shard 3/3 is missing"), "{e}");
        assert!(
            e.contains("--shard 3/3") && e.contains("scenes -o refs"),
            "{e}"
        );
        let mut twice = parts.clone();
        twice[2] = parts[0].clone();
        assert!(msg(&twice).contains("twice"));
        let mut old = parts.clone();
        old[1].1.refshade_version = "0.0.1".into();
        let e = msg(&old);
        assert!(
            e.contains("one version") && e.contains("renderer = "),
            "{e}"
        );
        assert!(
            !e.contains("Settings {"),
            "the format's words, not Rust's: {e}"
        );
        let mut wrong = parts.clone();
        let stray = (0..)
            .map(|i| format!("x{i}"))
            .find(|s| Shard::of(s, 3) != 1)
            .unwrap();
        wrong[0].1.scenes.insert(stray, entry());
        assert!(msg(&wrong).contains("belongs to shard"));
        // killed mid-run: a scene not done, the end never written
        let mut killed = parts.clone();
        let gone = killed[1].1.scenes.keys().next().unwrap().clone();
        killed[1].1.scenes.remove(&gone);
        killed[1].1.complete = false;
        let e = msg(&killed);
        assert!(
            e.contains(&format!("{gone} (not finished)")) && e.contains("--shard 2/3"),
            "{e}"
        );
        // killed before its first scene
        let mut empty = parts.clone();
        empty[0].1.scenes.clear();
        empty[0].1.complete = false;
        assert!(msg(&empty).contains("shard 1/3 is not finished"));
        // all done but the end not written (killed at the last moment)
        let mut late = parts.clone();
        late[2].1.complete = false;
        assert!(msg(&late).contains("did not end"));
        // a failed scene
        let mut failed = parts.clone();
        let bad = failed[0].1.scenes.keys().next().unwrap().clone();
        failed[0].1.scenes.remove(&bad);
        failed[0]
            .1
            .failed
            .insert(bad.clone(), "x.toml:3: bad".into());
        assert!(msg(&failed).contains(&format!("{bad} (failed: x.toml:3: bad)")));
        // shards of two suites
        let mut other = parts.clone();
        other[1].1.suite.pop();
        assert!(msg(&other).contains("from the same scenes"));
    }

    #[test]
    fn shell_words_are_quoted_where_a_shell_would_split_them() {
        assert_eq!(shell_word("scenes/a-b.toml"), "scenes/a-b.toml");
        assert_eq!(shell_word("my scenes"), "'my scenes'");
        assert_eq!(shell_word("it's"), "'it'\\''s'");
    }
}
