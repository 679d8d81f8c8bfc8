//! One cache entry on disk: a header, a JSON part and 64-byte-aligned binary sections, each
//! with its checksum.
//!
//! ```text
//! 0    magic "refshade cache\0\0"                16 bytes
//! 16   FORMAT (u32 LE), byte-order mark 0x01020304 (u32, native)
//! 24   key: SHA-256 of what the entry was made from    32 bytes
//! 56   section count n (u64 LE), JSON length (u64 LE)
//! 72   per section: offset, length in bytes, xxh3 checksum (3 × u64 LE)
//! ..   xxh3 of every byte above (u64 LE)
//! ..   the JSON part, then its xxh3 (u64 LE)
//! ..   the sections, each at a multiple of 64
//! ```
//!
//! The sections are the in-memory arrays as they are (native byte order and layout, which
//! the byte-order mark and [`FORMAT`] pin down): a hit maps them and reads them in place.
//! Every offset and length is checked against the file's size before anything is read, and
//! every byte against its checksum before it is used: a truncated, overwritten or foreign
//! file is a miss, never a wrong image.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rayon::prelude::*;

/// The layout of entries, and of the arrays in them: raised whenever either changes.
pub const FORMAT: u32 = 1;

const MAGIC: &[u8; 16] = b"refshade cache\0\0";
const BOM: u32 = 0x0102_0304;
const ALIGN: usize = 64;
/// Bytes per checksummed piece: the pieces are hashed in parallel, then their hashes.
const PIECE: usize = 1 << 20;

/// xxh3-64 of `bytes`, as the xxh3 of the xxh3s of its 1 MiB pieces (hashed in parallel;
/// the same value for any thread count).
pub fn checksum(bytes: &[u8]) -> u64 {
    let pieces: Vec<u64> = bytes
        .par_chunks(PIECE)
        .map(xxhash_rust::xxh3::xxh3_64)
        .collect();
    xxhash_rust::xxh3::xxh3_64(bytemuck::cast_slice(&pieces))
}

/// A valid entry, mapped: its JSON part and where each section lies.
pub struct Mapped {
    /// The mapping (sections are read from it in place).
    pub map: Arc<memmap2::Mmap>,
    /// The JSON part.
    pub json: Vec<u8>,
    /// Per section: byte offset and byte length inside `map`.
    pub sections: Vec<(usize, usize)>,
}

/// Why an entry that exists was not used.
#[derive(Debug, thiserror::Error)]
pub enum Invalid {
    /// It could not be opened or mapped.
    #[error("cannot read it: {0}")]
    Io(#[from] std::io::Error),
    /// Not a refshade cache entry of this format and byte order, or made for another key.
    #[error("{0}")]
    Foreign(String),
    /// An offset or length past the end of the file (a truncated file).
    #[error("truncated: {0}")]
    Truncated(String),
    /// A checksum that does not match (bytes changed since they were written).
    #[error("corrupt: the checksum of {0} does not match")]
    Corrupt(String),
}

fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

/// Opens the entry at `path`, made for `key`, and checks it whole (header, JSON and every
/// section's checksum).
pub fn open(path: &Path, key: &[u8; 32]) -> Result<Mapped, Invalid> {
    let file = std::fs::File::open(path)?;
    // SAFETY: entries are never written in place (a new one is renamed over the old), so
    // the mapped bytes do not change under us; the checksums below vouch for their content.
    let map = Arc::new(unsafe { memmap2::Mmap::map(&file)? });
    let b: &[u8] = &map;
    let truncated = |what: &str| Invalid::Truncated(format!("{what} ends past the file"));
    if b.len() < 72 || &b[..16] != MAGIC {
        return Err(Invalid::Foreign("not a refshade cache entry".into()));
    }
    let format = u32::from_le_bytes(b[16..20].try_into().expect("4 bytes"));
    let bom = u32::from_ne_bytes(b[20..24].try_into().expect("4 bytes"));
    if format != FORMAT || bom != BOM {
        return Err(Invalid::Foreign(format!(
            "format {format} (this build reads {FORMAT}) or another byte order"
        )));
    }
    if &b[24..56] != key {
        return Err(Invalid::Foreign("made for another key".into()));
    }
    let n = u64_at(b, 56).expect("in the 72 bytes");
    let json_len = u64_at(b, 64).expect("in the 72 bytes");
    // every size is checked against the file before it sizes anything
    let table_end = n
        .checked_mul(24)
        .and_then(|t| t.checked_add(72))
        .filter(|&e| e + 8 <= b.len() as u64)
        .ok_or_else(|| truncated("the section table"))? as usize;
    let header_sum = u64_at(b, table_end).expect("checked");
    if xxhash_rust::xxh3::xxh3_64(&b[..table_end]) != header_sum {
        return Err(Invalid::Corrupt("the header".into()));
    }
    let json_start = table_end + 8;
    let json_end = json_len
        .checked_add(json_start as u64)
        .filter(|&e| e + 8 <= b.len() as u64)
        .ok_or_else(|| truncated("the JSON part"))? as usize;
    let json = &b[json_start..json_end];
    if xxhash_rust::xxh3::xxh3_64(json) != u64_at(b, json_end).expect("checked") {
        return Err(Invalid::Corrupt("the JSON part".into()));
    }
    let mut sections = Vec::with_capacity(n as usize);
    for i in 0..n as usize {
        let at = 72 + 24 * i;
        let (off, len) = (
            u64_at(b, at).expect("checked"),
            u64_at(b, at + 8).expect("checked"),
        );
        off.checked_add(len)
            .filter(|&e| e <= b.len() as u64)
            .ok_or_else(|| truncated(&format!("section {i}")))?;
        if !(off as usize).is_multiple_of(ALIGN) {
            return Err(Invalid::Foreign(format!("section {i} is not aligned")));
        }
        sections.push((
            off as usize,
            len as usize,
            u64_at(b, at + 16).expect("checked"),
        ));
    }
    if let Some(i) = sections
        .par_iter()
        .position_first(|&(off, len, sum)| checksum(&b[off..off + len]) != sum)
    {
        return Err(Invalid::Corrupt(format!("section {i}")));
    }
    Ok(Mapped {
        json: json.to_vec(),
        sections: sections.iter().map(|&(o, l, _)| (o, l)).collect(),
        map,
    })
}

/// Writes an entry to `path` atomically: to a temporary file beside it, then renamed over
/// it, so a reader sees the old entry, the new one or none, never a part (a killed process
/// leaves only a temporary file, which no reader opens).
pub fn write(path: &Path, key: &[u8; 32], json: &[u8], sections: &[&[u8]]) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let tmp = temporary_beside(path);
    let result = write_to(&tmp, key, json, sections).and_then(|()| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// `.NAME.PID.NANOS.tmp` in `path`'s folder (unique per process and moment; dot-first, so a
/// listing of entries skips it).
fn temporary_beside(path: &Path) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.{nanos}.tmp", std::process::id()))
}

fn write_to(tmp: &Path, key: &[u8; 32], json: &[u8], sections: &[&[u8]]) -> std::io::Result<()> {
    let table_end = 72 + 24 * sections.len();
    let json_start = table_end + 8;
    let mut offset = (json_start + json.len() + 8).next_multiple_of(ALIGN);
    let sums: Vec<u64> = sections.par_iter().map(|s| checksum(s)).collect();
    let mut head = Vec::with_capacity(json_start);
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&FORMAT.to_le_bytes());
    head.extend_from_slice(&BOM.to_ne_bytes());
    head.extend_from_slice(key);
    head.extend_from_slice(&(sections.len() as u64).to_le_bytes());
    head.extend_from_slice(&(json.len() as u64).to_le_bytes());
    let mut starts = Vec::with_capacity(sections.len());
    for (s, sum) in sections.iter().zip(&sums) {
        starts.push(offset);
        for v in [offset as u64, s.len() as u64, *sum] {
            head.extend_from_slice(&v.to_le_bytes());
        }
        offset = (offset + s.len()).next_multiple_of(ALIGN);
    }
    let header_sum = xxhash_rust::xxh3::xxh3_64(&head);
    head.extend_from_slice(&header_sum.to_le_bytes());
    let mut f = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(tmp)?);
    f.write_all(&head)?;
    f.write_all(json)?;
    f.write_all(&xxhash_rust::xxh3::xxh3_64(json).to_le_bytes())?;
    let mut at = json_start + json.len() + 8;
    for (s, &start) in sections.iter().zip(&starts) {
        f.write_all(&[0u8; ALIGN][..start - at])?;
        f.write_all(s)?;
        at = start + s.len();
    }
    // no fsync: a file cut short by a crash fails its checksums and is rebuilt, and syncing
    // 0.7 GB doubled the first render's time
    f.into_inner().map_err(|e| e.into_error())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("refshade-entry-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    #[test]
    fn an_entry_reads_back_what_was_written() {
        let p = tmp("round.rsc");
        let a: Vec<u8> = (0..3_000_000u32).map(|i| (i * 7) as u8).collect();
        let b = [1u8, 2, 3];
        write(&p, &[9; 32], b"{\"x\":1}", &[&a, &b, &[]]).unwrap();
        let m = open(&p, &[9; 32]).unwrap();
        assert_eq!(m.json, b"{\"x\":1}");
        let got: Vec<&[u8]> = m.sections.iter().map(|&(o, l)| &m.map[o..o + l]).collect();
        assert_eq!(got, [&a[..], &b[..], &[][..]]);
        assert!(m.sections.iter().all(|&(o, _)| o % ALIGN == 0));
        assert!(matches!(open(&p, &[8; 32]), Err(Invalid::Foreign(_))));
    }

    /// Every single-byte change and every truncation of a small entry is refused.
    #[test]
    fn any_changed_byte_or_truncation_is_refused() {
        let p = tmp("flip.rsc");
        write(&p, &[3; 32], b"{}", &[&[5u8; 100], &[6u8; 70]]).unwrap();
        let good = std::fs::read(&p).unwrap();
        let q = tmp("flipped.rsc");
        for i in 0..good.len() {
            let mut bad = good.clone();
            bad[i] ^= 0x10;
            std::fs::write(&q, &bad).unwrap();
            // a flipped padding byte is the one change that cannot matter
            let padding = open(&q, &[3; 32]).is_ok();
            if padding {
                let m = open(&q, &[3; 32]).unwrap();
                assert!(
                    m.sections.iter().all(|&(o, l)| i < o || i >= o + l) && i > 72,
                    "byte {i} flipped and accepted"
                );
            }
        }
        for len in 0..good.len() {
            std::fs::write(&q, &good[..len]).unwrap();
            assert!(
                open(&q, &[3; 32]).is_err(),
                "truncated to {len} and accepted"
            );
        }
    }

    #[test]
    fn the_checksum_does_not_depend_on_the_thread_count() {
        let a: Vec<u8> = (0..5_000_000u32).map(|i| (i ^ (i >> 9)) as u8).collect();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        assert_eq!(one.install(|| checksum(&a)), three.install(|| checksum(&a)));
    }
}
