//! The golden-image workflow for other renderers' CI: a reference folder with a manifest
//! (`refshade references`), split into shards for batch systems, and the verdicts of a
//! folder of renders against it (`refshade verify`): tolerances, JUnit XML, a page.
//!
//! **Reference folder.** `DIR/NAME/{reference.exr, reference.png, aov/, render.json}` per
//! scene (`NAME` = the scene file's stem), and `DIR/manifest.json`: the refshade version,
//! the settings, and per scene the SHA-256 of the scene file and of each input it reads
//! (meshes, materials), the image's checksum and the files written.
//!
//! **Shards.** `--shard K/N` renders the scenes whose name hashes to `K`:
//! `K = 1 + (first 8 bytes of SHA-256(NAME), big-endian) mod N`. The hash of the name, not
//! its position in a list, so a scene stays on its shard when others are added or removed
//! (its cached reference stays valid). A shard writes `manifest.shard-K-of-N.json`; copying
//! the shards' folders into one and running `refshade references --merge DIR` combines them
//! into `manifest.json`, refusing a missing shard, a scene in two, or mixed versions.

pub mod junit;
pub mod page;
pub mod tolerances;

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
    /// Every threshold met.
    Pass,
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

/// One file a scene reads, and its hash.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct InputHash {
    /// The path, as the scene resolves it.
    pub path: String,
    /// SHA-256 of its bytes (None: the file does not exist, e.g. an optional `.mtl`).
    pub sha256: Option<String>,
}

/// One scene of a reference folder.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Entry {
    /// The scene file, as given.
    pub scene: String,
    /// SHA-256 of the scene file.
    pub scene_sha256: String,
    /// The files it reads besides itself.
    pub inputs: Vec<InputHash>,
    /// The image's checksum (SHA-256 of its floats: equal means bit-identical).
    pub image_sha256: String,
    /// Width and height.
    pub size: [u32; 2],
    /// The files written, relative to the folder.
    pub files: Vec<String>,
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
    /// The scenes, by name.
    pub scenes: BTreeMap<String, Entry>,
}

impl Manifest {
    /// An empty manifest of this refshade.
    pub fn new(shard: Option<Shard>) -> Self {
        Manifest {
            refshade_version: env!("CARGO_PKG_VERSION").to_string(),
            settings: Settings::reference(),
            shard,
            scenes: BTreeMap::new(),
        }
    }

    /// The file name it is written to.
    pub fn file_name(&self) -> String {
        self.shard.map_or(MANIFEST.to_string(), |s| s.file_name())
    }

    /// Combines shard manifests into the suite's: one version and settings, every shard
    /// `1..=N` once, no scene in two.
    pub fn merge(parts: &[(PathBuf, Manifest)]) -> Result<Manifest, GoldenError> {
        let Some((first_path, first)) = parts.first() else {
            return Err(gerr("no shard manifests to merge"));
        };
        let count = first
            .shard
            .ok_or_else(|| gerr(format!("{}: not a shard manifest", first_path.display())))?
            .count;
        let mut seen = vec![None; count as usize];
        let mut out = Manifest::new(None);
        out.refshade_version = first.refshade_version.clone();
        out.settings = first.settings.clone();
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
                    "{}: refshade {} {:?}, but {} is refshade {} {:?}: render every shard with one version",
                    path.display(),
                    m.refshade_version,
                    m.settings,
                    first_path.display(),
                    first.refshade_version,
                    first.settings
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
        }
        let missing: Vec<String> = (1..=count)
            .filter(|k| seen[*k as usize - 1].is_none())
            .map(|k| format!("{k}/{count}"))
            .collect();
        if !missing.is_empty() {
            return Err(gerr(format!(
                "missing shard manifests: {} (manifest.shard-K-of-{count}.json)",
                missing.join(", ")
            )));
        }
        Ok(out)
    }
}

/// Reads one manifest file.
pub fn read_manifest(path: &Path) -> Result<Manifest, GoldenError> {
    let bytes =
        std::fs::read(path).map_err(|e| gerr(format!("{}: cannot read: {e}", path.display())))?;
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

/// The suite manifest of a reference folder: `manifest.json`, or else the combination of
/// its shard manifests (which must be complete).
pub fn load_suite(dir: &Path) -> Result<Manifest, GoldenError> {
    let main = dir.join(MANIFEST);
    if main.exists() {
        return read_manifest(&main);
    }
    let shards = shard_manifests(dir)?;
    if shards.is_empty() {
        return Err(gerr(format!(
            "{}: no {MANIFEST} (or shard manifests): not a reference folder of `refshade references`",
            dir.display()
        )));
    }
    Manifest::merge(&shards)
}

/// SHA-256 of a file's bytes, hex (None: it does not exist).
pub fn file_sha256(path: &Path) -> std::io::Result<Option<String>> {
    use sha2::{Digest, Sha256};
    match std::fs::read(path) {
        Ok(b) => Ok(Some(hex(&Sha256::digest(&b)))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e),
    }
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// The scene names (file stems) of `scenes`, refusing two files with one stem.
pub fn names(scenes: &[PathBuf]) -> Result<Vec<(String, PathBuf)>, GoldenError> {
    let mut by: BTreeMap<String, PathBuf> = BTreeMap::new();
    for p in scenes {
        let name = p
            .file_stem()
            .and_then(|s| s.to_str())
            .ok_or_else(|| {
                gerr(format!(
                    "{}: no file name to name the scene by",
                    p.display()
                ))
            })?
            .to_string();
        if let Some(other) = by.insert(name.clone(), p.clone()) {
            return Err(gerr(format!(
                "two scenes are named {name}: {} and {} (a scene's name is its file's stem; rename one)",
                other.display(),
                p.display()
            )));
        }
    }
    Ok(by.into_iter().collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry() -> Entry {
        Entry {
            scene: "a.toml".into(),
            scene_sha256: "00".into(),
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

    #[test]
    fn merging_needs_every_shard_once_and_one_version() {
        let n = 3;
        let mut parts = Vec::new();
        for k in 1..=n {
            let s = Shard { index: k, count: n };
            let mut m = Manifest::new(Some(s));
            for i in 0..30 {
                let name = format!("s{i}");
                if s.holds(&name) {
                    m.scenes.insert(name, entry());
                }
            }
            parts.push((PathBuf::from(s.file_name()), m));
        }
        let all = Manifest::merge(&parts).unwrap();
        assert_eq!(all.scenes.len(), 30);
        assert_eq!(all.shard, None);
        let msg = |p: &[(PathBuf, Manifest)]| Manifest::merge(p).unwrap_err().0;
        assert!(msg(&parts[..2]).contains("missing shard manifests: 3/3"));
        let mut twice = parts.clone();
        twice[2] = parts[0].clone();
        assert!(msg(&twice).contains("twice"));
        let mut old = parts.clone();
        old[1].1.refshade_version = "0.0.1".into();
        assert!(msg(&old).contains("one version"));
        let mut wrong = parts.clone();
        let stray = (0..)
            .map(|i| format!("x{i}"))
            .find(|s| Shard::of(s, n) != 1)
            .unwrap();
        wrong[0].1.scenes.insert(stray, entry());
        assert!(msg(&wrong).contains("belongs to shard"));
    }

    #[test]
    fn two_scenes_with_one_stem_are_refused_naming_both() {
        let e = names(&[PathBuf::from("a/x.toml"), PathBuf::from("b/x.toml")]).unwrap_err();
        assert!(e.0.contains("a/x.toml") && e.0.contains("b/x.toml"), "{e}");
        let ok = names(&[PathBuf::from("b.toml"), PathBuf::from("a.toml")]).unwrap();
        assert_eq!(ok[0].0, "a");
    }
}
