//! The float data a viewer page carries: planes of numbers as text a `<script>` can hold.
//!
//! A plane is `n` numbers stored little-endian, each replaced by its difference from the one
//! before as an unsigned integer of its width (wrapping: neighbouring pixels' bit patterns
//! are close, so the differences are small), byte-plane shuffled (all first bytes, then all
//! second bytes, …, as Blosc's shuffle: the high bytes of small differences are runs of 0
//! and 255), zlib-deflated (RFC 1950, what the browser's `DecompressionStream('deflate')`
//! reads) and base64-encoded. The difference halves a 1920×1080 render's deflated size
//! against the shuffle alone (5.4 to 2.7 MB). The images are stored as
//! `f32`, exactly: the readout shows the value the EXR holds. The maps, which are only
//! looked at, are stored as IEEE binary16 (half: 11 significant bits, relative error ≤ 2⁻¹¹).

use base64::Engine;

/// How a plane's numbers are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Storage {
    /// IEEE binary32, exact.
    F32,
    /// IEEE binary16, rounded to nearest (even).
    F16,
    /// One byte per value (masks and labels).
    U8,
}

impl Storage {
    /// Bytes per value.
    pub fn width(self) -> usize {
        match self {
            Storage::F32 => 4,
            Storage::F16 => 2,
            Storage::U8 => 1,
        }
    }
}

/// `values` as [`Storage::F32`]'s little-endian bytes.
pub fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// `values` rounded to [`Storage::F16`]'s little-endian bytes.
pub fn f16_bytes(values: &[f32]) -> Vec<u8> {
    values
        .iter()
        .flat_map(|v| half::f16::from_f32(*v).to_bits().to_le_bytes())
        .collect()
}

/// Byte-plane shuffle of values `width` bytes wide: byte `k` of value `i` goes to
/// `k·n + i`.
pub fn shuffle(bytes: &[u8], width: usize) -> Vec<u8> {
    let n = bytes.len() / width;
    let mut out = vec![0u8; bytes.len()];
    for (i, v) in bytes.chunks_exact(width).enumerate() {
        for (k, b) in v.iter().enumerate() {
            out[k * n + i] = *b;
        }
    }
    out
}

/// The inverse of [`shuffle`].
pub fn unshuffle(bytes: &[u8], width: usize) -> Vec<u8> {
    let n = bytes.len() / width;
    let mut out = vec![0u8; bytes.len()];
    for (i, v) in out.chunks_exact_mut(width).enumerate() {
        for (k, b) in v.iter_mut().enumerate() {
            *b = bytes[k * n + i];
        }
    }
    out
}

/// Each value (`width` bytes, little-endian) minus the one before, wrapping.
pub fn delta(bytes: &[u8], width: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(bytes.len());
    let mut prev = 0u64;
    let mask = if width == 8 {
        u64::MAX
    } else {
        (1u64 << (8 * width)) - 1
    };
    for v in bytes.chunks_exact(width) {
        let mut x = 0u64;
        for (k, b) in v.iter().enumerate() {
            x |= (*b as u64) << (8 * k);
        }
        let d = x.wrapping_sub(prev) & mask;
        out.extend_from_slice(&d.to_le_bytes()[..width]);
        prev = x;
    }
    out
}

/// The inverse of [`delta`]: the running sum, wrapping.
pub fn undelta(bytes: &[u8], width: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(bytes.len());
    let mut acc = 0u64;
    let mask = if width == 8 {
        u64::MAX
    } else {
        (1u64 << (8 * width)) - 1
    };
    for v in bytes.chunks_exact(width) {
        let mut d = 0u64;
        for (k, b) in v.iter().enumerate() {
            d |= (*b as u64) << (8 * k);
        }
        acc = acc.wrapping_add(d) & mask;
        out.extend_from_slice(&acc.to_le_bytes()[..width]);
    }
    out
}

/// Deflate's level: zlib's default. For a 1920×1080 case the page is 12.7 MB and costs
/// `compare` 1.0–1.3 s more; level 1 gives 16.0 MB for 0.7 s, level 3 13.0 MB for 1.2 s.
const LEVEL: u8 = 6;

/// A plane as the page's text: [`delta`], [`shuffle`]d, zlib-deflated, base64.
pub fn encode(bytes: &[u8], storage: Storage) -> String {
    let w = storage.width();
    let z = miniz_oxide::deflate::compress_to_vec_zlib(&shuffle(&delta(bytes, w), w), LEVEL);
    base64::engine::general_purpose::STANDARD.encode(z)
}

/// The inverse of [`encode`] (for tests, and for a reader of the pages).
pub fn decode(text: &str, storage: Storage) -> Result<Vec<u8>, String> {
    let z = base64::engine::general_purpose::STANDARD
        .decode(text)
        .map_err(|e| format!("base64: {e}"))?;
    let raw =
        miniz_oxide::inflate::decompress_to_vec_zlib(&z).map_err(|e| format!("deflate: {e:?}"))?;
    let w = storage.width();
    Ok(undelta(&unshuffle(&raw, w), w))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every f32 bit pattern class survives the page's encoding bit for bit, and half
    /// rounding is the `half` crate's round-to-nearest (checked against f64 arithmetic:
    /// 1 + 2⁻¹¹ is a tie and goes to even, 1 + 3·2⁻¹² rounds up to 1 + 2⁻¹⁰).
    #[test]
    fn planes_round_trip_and_halves_round_to_nearest() {
        let v = [
            0.0f32,
            -0.0,
            1.0,
            f32::MIN_POSITIVE / 3.0,
            f32::INFINITY,
            f32::NAN,
            0.1,
            123456.78,
        ];
        let back = decode(&encode(&f32_bytes(&v), Storage::F32), Storage::F32).unwrap();
        assert_eq!(back, f32_bytes(&v));
        let h = f16_bytes(&[1.0 + 2f32.powi(-11), 1.0 + 3.0 * 2f32.powi(-12), 65520.0]);
        let bits: Vec<u16> = h
            .chunks(2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
            .collect();
        // 0x3c00 = 1.0, 0x3c01 = 1 + 2^-10, 0x7c00 = +inf (65520 is past the largest half)
        assert_eq!(bits, [0x3c00, 0x3c01, 0x7c00]);
        let s = shuffle(&[1, 2, 3, 4, 5, 6], 2);
        assert_eq!(s, [1, 3, 5, 2, 4, 6]);
        assert_eq!(unshuffle(&s, 2), [1, 2, 3, 4, 5, 6]);
        // differences as 16-bit integers, wrapping: 0x0201 − 0 = 0x0201, 0x0403 − 0x0201 =
        // 0x0202, 0x0001 − 0x0403 = 0xfbfe
        let d = delta(&[1, 2, 3, 4, 1, 0], 2);
        assert_eq!(d, [1, 2, 2, 2, 0xfe, 0xfb]);
        assert_eq!(undelta(&d, 2), [1, 2, 3, 4, 1, 0]);
    }
}
