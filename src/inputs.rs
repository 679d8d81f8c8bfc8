//! The files a scene's render reads, recorded by the loaders as they read them.
//!
//! Every loader (the scene file, OBJ and its `mtllib` targets, glTF and its external
//! buffers) opens its files through [`read`] or [`read_then`], and the scene keeps the
//! records ([`Inputs`]): the path it opened and the SHA-256 of the bytes it read. That list,
//! not a second guess of what a scene might read, is what a reference folder's manifest
//! hashes (`refshade references`), so an edited material or buffer is seen as a change.
//! It sits below `scene` and `geometry`, which both use it.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// Bytes as lower-case hex.
pub fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write as _;
    let mut s = String::with_capacity(bytes.len() * 2);
    for b in bytes {
        let _ = write!(s, "{b:02x}");
    }
    s
}

/// One file read: the path as the loader opened it, and SHA-256 of the bytes read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InputFile {
    /// The path opened (as the loader resolved it: relative to the working directory, or
    /// absolute).
    pub path: PathBuf,
    /// SHA-256 of the bytes, lower-case hex.
    pub sha256: String,
}

/// The files a load read, in the order first read (each path once).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Inputs {
    files: Vec<InputFile>,
}

impl Inputs {
    /// Records a file read (a path already recorded is kept once, with its first hash).
    pub fn push(&mut self, f: InputFile) {
        if !self.files.iter().any(|g| g.path == f.path) {
            self.files.push(f);
        }
    }

    /// Records every file of `other`.
    pub fn extend(&mut self, other: Inputs) {
        for f in other.files {
            self.push(f);
        }
    }

    /// The files, in the order first read.
    pub fn files(&self) -> &[InputFile] {
        &self.files
    }

    /// No file read (the built-in scene, a scene parsed from text).
    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }
}

/// Reads `path` whole: its bytes and the record of them.
pub fn read(path: &Path) -> std::io::Result<(Vec<u8>, InputFile)> {
    read_at_most(path, u64::MAX)
}

/// Opens `path` for reading, refusing what is not a regular file (a device such as
/// `/dev/zero`, a FIFO, a folder): an input is read to its end, and those have none.
/// Its size comes with it: the buffer that reads it is sized by the file, not by a number
/// in it.
fn open_regular(path: &Path) -> std::io::Result<(std::fs::File, u64)> {
    let f = std::fs::File::open(path)?;
    let meta = f.metadata()?;
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    Ok((f, meta.len()))
}

/// Reads at most `max` bytes of the regular file `path` (a glTF buffer is read up to its
/// `byteLength`, whatever the file holds beyond), and records them: the bytes read are
/// the ones hashed. The buffer grows as bytes arrive, never sized by `max`.
pub fn read_at_most(path: &Path, max: u64) -> std::io::Result<(Vec<u8>, InputFile)> {
    use std::io::Read as _;
    let (f, len) = open_regular(path)?;
    let mut bytes = Vec::with_capacity(len.min(max) as usize);
    f.take(max).read_to_end(&mut bytes)?;
    let file = InputFile {
        path: path.to_path_buf(),
        sha256: sha256_hex(&bytes),
    };
    Ok((bytes, file))
}

/// Reads `path` whole and runs `f` on its bytes while they are hashed on another worker
/// (a 233 MB OBJ hashes in about the time its parse takes on one core, so the record
/// costs nothing on two): `f`'s result and the record.
pub fn read_then<T: Send>(
    path: &Path,
    f: impl FnOnce(&[u8]) -> T + Send,
) -> std::io::Result<(T, InputFile)> {
    use std::io::Read as _;
    let (mut file, len) = open_regular(path)?;
    let mut bytes = Vec::with_capacity(len as usize);
    file.read_to_end(&mut bytes)?;
    let (sha256, out) = rayon::join(|| sha256_hex(&bytes), || f(&bytes));
    Ok((
        out,
        InputFile {
            path: path.to_path_buf(),
            sha256,
        },
    ))
}

/// SHA-256 of a file's bytes now (`None`: it does not exist), to see whether a recorded
/// input changed.
/// Only a regular file is read (a recorded path naming `/dev/zero` or a FIFO, as a crafted
/// manifest may, is an error, not a read without end).
pub fn file_sha256(path: &Path) -> std::io::Result<Option<String>> {
    match read(path) {
        Ok((_, f)) => Ok(Some(f.sha256)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hash_is_sha256_and_a_path_is_recorded_once() {
        // FIPS 180-2's test vector for "abc"
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.obj");
        std::fs::write(&p, b"abc").unwrap();
        let (n, f) = read_then(&p, |b| b.len()).unwrap();
        assert_eq!(n, 3);
        assert_eq!(f.sha256, sha256_hex(b"abc"));
        assert_eq!(read(&p).unwrap().1, f);
        let mut i = Inputs::default();
        i.push(f.clone());
        i.push(InputFile {
            sha256: "other".into(),
            ..f.clone()
        });
        assert_eq!(i.files(), [f]);
        assert_eq!(file_sha256(&d.path().join("none")).unwrap(), None);
    }

    #[test]
    fn only_regular_files_are_read_and_at_most_what_is_asked() {
        let d = tempfile::tempdir().unwrap();
        let e = read(d.path()).unwrap_err();
        assert_eq!(e.to_string(), "not a regular file", "a folder");
        #[cfg(unix)]
        {
            // a device: read whole, /dev/zero never ends
            let e = read_at_most(Path::new("/dev/zero"), 16).unwrap_err();
            assert_eq!(e.to_string(), "not a regular file");
        }
        let p = d.path().join("b.bin");
        std::fs::write(&p, b"0123456789").unwrap();
        let (b, f) = read_at_most(&p, 4).unwrap();
        assert_eq!(b, b"0123");
        assert_eq!(f.sha256, sha256_hex(b"0123"), "the bytes read are hashed");
        assert_eq!(read_at_most(&p, 100).unwrap().0.len(), 10);
    }
}
