//! The on-disk cache of what a big mesh costs to prepare: the mesh with its vertex normals
//! (an OBJ read and `normals::build`), and the reference's frame geometry with its BVH.
//!
//! An entry is found by its *key*, the SHA-256 of everything it was made from: the bytes of
//! every input file (the same hashes the scene's [`Inputs`](crate::inputs::Inputs) record),
//! the settings that shape the result (normal options, transforms, camera, space), the
//! entry [`FORMAT`](entry::FORMAT) and the build of refshade that made it
//! ([`code_identity`]). A changed input, setting or program is a different key: never a
//! stale entry. A damaged entry (truncated, overwritten, a changed byte) fails its
//! checksums and is rebuilt. Entries are written atomically ([`entry::write`]).
//!
//! Only scenes of at least [`Config::min_triangles`] triangles are written (below that the
//! preparation is quicker than the cache's own work); hits are looked for at any size.
//! Where it lives: `REFSHADE_CACHE_DIR`, else the platform's cache folder + `refshade`
//! (`~/.cache/refshade` on Linux, `~/Library/Caches/refshade` on macOS,
//! `%LOCALAPPDATA%\refshade` on Windows). `--no-cache` turns it off.

pub mod entry;
pub mod mesh;
mod slab;

use std::path::PathBuf;
use std::sync::{Mutex, OnceLock};

use sha2::{Digest, Sha256};
pub use slab::Slab;

/// Where entries live and which scenes are written.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// The folder of entries (`v{FORMAT}/` below it).
    pub dir: PathBuf,
    /// Scenes (and meshes) of fewer triangles are not written.
    pub min_triangles: usize,
    /// After a write, the oldest entries are removed until the folder holds at most this.
    pub max_bytes: u64,
}

/// Triangles from which a mesh or scene is written by default: 2²⁰. The 1.3M-triangle
/// icosphere takes about 0.6 s to load and build; the 69K-triangle bunny 40 ms, less than
/// checking and mapping an entry would save.
pub const DEFAULT_MIN_TRIANGLES: usize = 1 << 20;

/// The folder's default size limit: 8 GiB (a 5.2M-triangle scene's two entries are about
/// 1 GB).
pub const DEFAULT_MAX_BYTES: u64 = 8 << 30;

impl Config {
    /// The configuration the environment gives: `REFSHADE_CACHE_DIR` (else the platform's
    /// cache folder), `REFSHADE_CACHE_MIN_TRIANGLES`, `REFSHADE_CACHE_MAX_BYTES`. `None`
    /// when no folder can be named (no home directory).
    pub fn from_env() -> Result<Option<Config>, String> {
        let dir = match std::env::var_os("REFSHADE_CACHE_DIR") {
            Some(d) if !d.is_empty() => PathBuf::from(d),
            _ => match dirs::cache_dir() {
                Some(d) => d.join("refshade"),
                None => return Ok(None),
            },
        };
        let number = |name: &str, default: u64| -> Result<u64, String> {
            match std::env::var(name) {
                Ok(v) => v
                    .trim()
                    .parse()
                    .map_err(|_| format!("{name}={v}: not a whole number")),
                Err(_) => Ok(default),
            }
        };
        Ok(Some(Config {
            dir,
            min_triangles: number("REFSHADE_CACHE_MIN_TRIANGLES", DEFAULT_MIN_TRIANGLES as u64)?
                as usize,
            max_bytes: number("REFSHADE_CACHE_MAX_BYTES", DEFAULT_MAX_BYTES)?,
        }))
    }

    /// Where the entry of `kind` with `key` lives.
    pub fn entry_path(&self, kind: Kind, key: &[u8; 32]) -> PathBuf {
        self.dir.join(format!("v{}", entry::FORMAT)).join(format!(
            "{}-{}.rsc",
            kind.name(),
            crate::inputs::hex(key)
        ))
    }
}

static CONFIG: Mutex<Option<Config>> = Mutex::new(None);
static EVENTS: Mutex<Vec<Event>> = Mutex::new(Vec::new());

/// Turns the cache on (with `config`) or off (`None`, the library's default) for this
/// process. The command line turns it on unless `--no-cache`.
pub fn configure(config: Option<Config>) {
    *CONFIG.lock().unwrap_or_else(|e| e.into_inner()) = config;
}

/// The process's configuration (`None`: off).
pub fn config() -> Option<Config> {
    CONFIG.lock().unwrap_or_else(|e| e.into_inner()).clone()
}

/// What an entry holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// An object's mesh after its normals are built (object space).
    Mesh,
    /// The reference's frame: the scene's triangles in the render space, in BVH leaf order,
    /// and the BVH.
    Frame,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Mesh => "mesh",
            Kind::Frame => "frame",
        }
    }
}

/// What the cache did for one entry.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case", tag = "outcome", content = "why")]
pub enum Outcome {
    /// Read from the entry; nothing was prepared.
    Hit,
    /// Prepared and written.
    Written,
    /// Prepared and not written (below the size threshold).
    Small,
    /// An entry was there but unusable (the reason); prepared again and written over it.
    Rebuilt(String),
    /// Prepared; writing the entry failed (the reason). The render is unaffected.
    WriteFailed(String),
}

/// One use of the cache, for the run's JSON summary.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Event {
    /// What the entry holds.
    pub kind: Kind,
    /// The entry's file.
    pub entry: PathBuf,
    /// What happened.
    #[serde(flatten)]
    pub outcome: Outcome,
}

/// Records a use of the cache (see [`take_events`]).
pub fn record(kind: Kind, entry: PathBuf, outcome: Outcome) {
    EVENTS
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(Event {
            kind,
            entry,
            outcome,
        });
}

/// The uses recorded since the last call, in order.
pub fn take_events() -> Vec<Event> {
    std::mem::take(&mut *EVENTS.lock().unwrap_or_else(|e| e.into_inner()))
}

/// [`take_events`], with a note on stderr for each use that did not go as it should (an
/// entry rebuilt, or not written): the command line's report of them.
pub fn take_events_noted() -> Vec<Event> {
    let events = take_events();
    for e in &events {
        match &e.outcome {
            Outcome::Rebuilt(why) => eprintln!(
                "note: cache entry {} was unusable ({why}); rebuilt",
                e.entry.display()
            ),
            Outcome::WriteFailed(why) => eprintln!(
                "note: cache entry {} could not be written ({why}); the render is unaffected",
                e.entry.display()
            ),
            _ => {}
        }
    }
    events
}

/// What identifies the program that makes entries: its version and its executable's size
/// and modification time. Why the executable: an entry holds the *result* of the loader's
/// and the BVH builder's code, so a rebuilt refshade (a changed normal or tree algorithm,
/// even at the same version) must not read its predecessor's entries.
pub fn code_identity() -> &'static [u8; 32] {
    static ID: OnceLock<[u8; 32]> = OnceLock::new();
    ID.get_or_init(|| {
        let mut h = Sha256::new();
        h.update(env!("CARGO_PKG_VERSION").as_bytes());
        if let Some(m) = std::env::current_exe()
            .ok()
            .and_then(|p| std::fs::metadata(p).ok())
        {
            h.update(m.len().to_le_bytes());
            if let Ok(t) = m.modified() {
                let d = t.duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
                h.update(d.as_nanos().to_le_bytes());
            }
        }
        h.finalize().into()
    })
}

/// The key of an entry: SHA-256 over its kind, the format, [`code_identity`] and the fields
/// added, each length-prefixed (so that no two field lists give the same byte stream).
pub struct Key(Sha256);

impl Key {
    /// A key of `kind`.
    pub fn new(kind: Kind) -> Key {
        let mut k = Key(Sha256::new());
        k.bytes(kind.name().as_bytes());
        k.bytes(&entry::FORMAT.to_le_bytes());
        k.bytes(code_identity());
        k
    }

    /// Adds bytes.
    pub fn bytes(&mut self, b: &[u8]) -> &mut Key {
        self.0.update((b.len() as u64).to_le_bytes());
        self.0.update(b);
        self
    }

    /// Adds a text.
    pub fn text(&mut self, s: &str) -> &mut Key {
        self.bytes(s.as_bytes())
    }

    /// Adds numbers by their bits (`-0.0` and `0.0` differ, as they may in a result).
    pub fn numbers(&mut self, xs: &[f64]) -> &mut Key {
        let bits: Vec<u64> = xs.iter().map(|x| x.to_bits()).collect();
        self.bytes(bytemuck::cast_slice(&bits))
    }

    /// The key.
    pub fn finish(&self) -> [u8; 32] {
        self.0.clone().finalize().into()
    }
}

/// Every value `< bound`: the check that an index read from an entry stays inside its
/// array (by chunks in parallel, each a vectorized maximum; a rayon item per element costs
/// more than its comparison).
pub fn all_below(values: &[u32], bound: usize) -> bool {
    use rayon::prelude::*;
    values
        .par_chunks(1 << 16)
        .all(|c| (c.iter().fold(0u32, |m, &x| m.max(x)) as usize) < bound)
}

/// The entry of `kind` with `key`, checked whole, if the cache is on and it is there and
/// valid. An entry that is there but invalid is reported in the returned `Err` (the caller
/// rebuilds and records [`Outcome::Rebuilt`]); no entry is `Ok(None)`.
pub fn lookup(
    config: &Config,
    kind: Kind,
    key: &[u8; 32],
) -> Result<Option<entry::Mapped>, String> {
    let path = config.entry_path(kind, key);
    match entry::open(&path, key) {
        Ok(m) => {
            // the eviction removes the least recently *used* entries first
            if let Ok(f) = std::fs::File::options().append(true).open(&path) {
                let _ = f.set_modified(std::time::SystemTime::now());
            }
            Ok(Some(m))
        }
        Err(entry::Invalid::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e.to_string()),
    }
}

/// Writes the entry of `kind` with `key` (see [`entry::write`]), then keeps the folder
/// within [`Config::max_bytes`]; records what happened (`rebuilt`: the reason an entry that
/// was there could not be used).
pub fn store(
    config: &Config,
    kind: Kind,
    key: &[u8; 32],
    json: &[u8],
    sections: &[&[u8]],
    rebuilt: Option<String>,
) {
    let path = config.entry_path(kind, key);
    let outcome = match entry::write(&path, key, json, sections) {
        Ok(()) => {
            evict(config, &path);
            rebuilt.map_or(Outcome::Written, Outcome::Rebuilt)
        }
        Err(e) => Outcome::WriteFailed(e.to_string()),
    };
    record(kind, path, outcome);
}

/// [`store`] of sections that own their bytes ([`Slab`]s sharing the renderer's arrays):
/// queued while a [`Deferred`] is alive, so that the entry is written after the command's
/// own outputs, else written now.
pub fn store_owned(
    config: &Config,
    kind: Kind,
    key: &[u8; 32],
    json: Vec<u8>,
    sections: Vec<Slab<u8>>,
    rebuilt: Option<String>,
) {
    let entry = Queued {
        config: config.clone(),
        kind,
        key: *key,
        json,
        sections,
        rebuilt,
    };
    match QUEUED.lock().unwrap_or_else(|e| e.into_inner()).as_mut() {
        Some(queue) => queue.push(entry),
        None => entry.write(),
    }
}

/// An entry waiting to be written.
struct Queued {
    config: Config,
    kind: Kind,
    key: [u8; 32],
    json: Vec<u8>,
    sections: Vec<Slab<u8>>,
    rebuilt: Option<String>,
}

impl Queued {
    fn write(self) {
        let sections: Vec<&[u8]> = self.sections.iter().map(|s| &s[..]).collect();
        store(
            &self.config,
            self.kind,
            &self.key,
            &self.json,
            &sections,
            self.rebuilt,
        );
    }
}

/// `Some` while a [`Deferred`] is alive: the entries [`store_owned`] queued.
static QUEUED: Mutex<Option<Vec<Queued>>> = Mutex::new(None);

/// While alive, the entries [`store_owned`] is given wait in memory, to be written by
/// [`Deferred::flush`]: a render writes its PNG first and its cache entries after, so the
/// user's image does not wait for them (writing the 5.2M-triangle frame's 497 MB took longer
/// than tracing it). Dropped without a flush (the command failed), the queue is discarded:
/// an entry not written is only a later rebuild.
pub struct Deferred(());

impl Deferred {
    /// Starts queueing.
    pub fn begin() -> Deferred {
        *QUEUED.lock().unwrap_or_else(|e| e.into_inner()) = Some(Vec::new());
        Deferred(())
    }

    /// Writes the queued entries, in the order they were queued, and stops queueing.
    pub fn flush(self) {
        let queued = QUEUED.lock().unwrap_or_else(|e| e.into_inner()).take();
        for entry in queued.into_iter().flatten() {
            entry.write();
        }
    }
}

impl Drop for Deferred {
    fn drop(&mut self) {
        QUEUED.lock().unwrap_or_else(|e| e.into_inner()).take();
    }
}

/// Removes the least recently used entries (by modification time, which a hit renews)
/// until the folder holds at most `max_bytes`, never `keep` (the entry just written).
fn evict(config: &Config, keep: &std::path::Path) {
    let Some(dir) = keep.parent() else { return };
    let Ok(list) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<(std::time::SystemTime, u64, PathBuf)> = list
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "rsc"))
        .filter_map(|e| {
            let m = e.metadata().ok()?;
            Some((m.modified().ok()?, m.len(), e.path()))
        })
        .collect();
    let mut total: u64 = entries.iter().map(|e| e.1).sum();
    entries.sort();
    for (_, len, path) in entries {
        if total <= config.max_bytes {
            break;
        }
        if path != keep && std::fs::remove_file(&path).is_ok() {
            total -= len;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// While a `Deferred` is alive an entry waits in memory; a flush writes it, a drop
    /// without one discards it; with none alive it is written at once. (No other unit test
    /// writes entries, so the process-wide queue is this test's alone.)
    #[test]
    fn deferred_entries_wait_for_the_flush_and_a_drop_discards_them() {
        let dir = std::env::temp_dir().join(format!("refshade-deferred-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let config = Config {
            dir: dir.clone(),
            min_triangles: 0,
            max_bytes: DEFAULT_MAX_BYTES,
        };
        let values: Slab<u32> = vec![7u32, 8, 9].into();
        let put = |key: &[u8; 32]| {
            store_owned(
                &config,
                Kind::Frame,
                key,
                b"{}".to_vec(),
                vec![values.bytes()],
                None,
            )
        };
        let exists = |key: &[u8; 32]| config.entry_path(Kind::Frame, key).exists();
        let (k1, k2, k3) = ([1u8; 32], [2u8; 32], [3u8; 32]);

        let d = Deferred::begin();
        put(&k1);
        assert!(!exists(&k1), "written while deferred");
        d.flush();
        assert!(exists(&k1), "not written by the flush");
        let m = entry::open(&config.entry_path(Kind::Frame, &k1), &k1).unwrap();
        let written: &[u8] = &m.map[m.sections[0].0..][..12];
        assert_eq!(written, bytemuck::cast_slice::<u32, u8>(&values[..]));

        let d = Deferred::begin();
        put(&k2);
        drop(d);
        assert!(!exists(&k2), "a dropped queue was written");

        put(&k3);
        assert!(exists(&k3), "not written at once without a Deferred");
        let _ = std::fs::remove_dir_all(&dir);
        take_events();
    }
}
