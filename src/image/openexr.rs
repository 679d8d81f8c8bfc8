//! EXR encoding: single-part scan-line files in OpenEXR's ZIP compression, every block
//! compressed in parallel, at the fastest deflate level.
//!
//! ZIP is the compression every OpenEXR reader has (the `exr` crate, OpenEXR itself, every
//! tool built on them): blocks of 16 scan lines, each block's little-endian bytes split into
//! even and odd bytes, replaced by their differences (+128, mod 256), then zlib. The `exr`
//! crate writes it too, but always at deflate level 4 and from one thread that gathers the
//! blocks; on a 4096×3072 float image that is ~2 s a file, where level 1 is 4× faster for
//! files 10–20% larger (measured in `docs/benchmarks.md`, "Writing"). So the blocks are
//! formed and compressed here and handed to the `exr` crate's chunk writer, which writes the
//! header and the offset table; reading stays the `exr` crate's.

use std::io::Cursor;
use std::ops::Range;

use exr::block::chunk::{Chunk, CompressedBlock, CompressedScanLineBlock};
use exr::block::writer::ChunksWriter;
use exr::meta::attribute::{ChannelDescription, LineOrder, SampleType};
use exr::meta::header::{Header, LayerAttributes};
use exr::meta::{BlockDescription, Headers};
use rayon::prelude::*;

/// Scan lines per block of OpenEXR's ZIP compression (ZIP16; fixed by the format).
const LINES_PER_BLOCK: usize = 16;

/// The deflate level of every block: the fastest (1). Measured on a 4096×3072 frame's files
/// (`docs/benchmarks.md`, "Writing"): colours, normals and depth have noisy low mantissa
/// bytes that no effort compresses — level 4 (the `exr` crate's) makes them 10–20% smaller
/// at 4× the time — and the ids and the piecewise-constant terms are small at any level.
const DEFLATE_LEVEL: u8 = 1;

/// Where a channel's samples are, row 0 at the top.
#[derive(Clone, Copy)]
pub enum Samples<'a> {
    /// 32-bit floats: sample `i` is `data[i * stride + offset]`, `offset < stride` (an RGB
    /// image's channel is its flattened pixels with stride 3), so no channel is copied out
    /// before encoding.
    F32 {
        /// The samples.
        data: &'a [f32],
        /// Distance between consecutive samples.
        stride: usize,
        /// Index of the first sample.
        offset: usize,
    },
    /// 32-bit unsigned integers, one after another.
    U32(&'a [u32]),
}

/// One channel of an EXR file.
#[derive(Clone, Copy)]
pub struct Channel<'a> {
    /// The channel's name (`R`, `G`, `B`, `Z`, `id`, …).
    pub name: &'a str,
    /// Its samples.
    pub samples: Samples<'a>,
}

impl<'a> Channel<'a> {
    /// A float channel of contiguous samples.
    pub fn f32(name: &'a str, data: &'a [f32]) -> Self {
        Channel {
            name,
            samples: Samples::F32 {
                data,
                stride: 1,
                offset: 0,
            },
        }
    }

    /// An unsigned integer channel.
    pub fn u32(name: &'a str, data: &'a [u32]) -> Self {
        Channel {
            name,
            samples: Samples::U32(data),
        }
    }

    /// Appends the bit patterns of samples `start .. start + count`.
    fn extend_bits(&self, out: &mut Vec<u32>, start: usize, count: usize) {
        match self.samples {
            Samples::F32 {
                data,
                stride: 1,
                offset,
            } => out.extend(data[start + offset..][..count].iter().map(|v| v.to_bits())),
            Samples::F32 {
                data,
                stride,
                offset,
            } => out.extend(
                data[start * stride..][..count * stride]
                    .chunks_exact(stride)
                    .map(|c| c[offset].to_bits()),
            ),
            Samples::U32(data) => out.extend_from_slice(&data[start..start + count]),
        }
    }

    fn sample_type(&self) -> SampleType {
        match self.samples {
            Samples::F32 { .. } => SampleType::F32,
            Samples::U32(_) => SampleType::U32,
        }
    }

    fn len(&self) -> usize {
        match self.samples {
            Samples::F32 {
                data,
                stride,
                offset,
            } => (data.len().saturating_sub(offset)).div_ceil(stride),
            Samples::U32(data) => data.len(),
        }
    }
}

/// Encodes a single-part scan-line EXR of `width × height` pixels, ZIP-compressed, into
/// memory (see [`write`]).
pub fn encode(width: u32, height: u32, channels: &[Channel]) -> Vec<u8> {
    let mut buf = Cursor::new(Vec::new());
    write(width, height, channels, &mut buf)
        .expect("encoding an EXR into memory cannot fail for consistent channels");
    buf.into_inner()
}

/// Blocks compressed together before they are written: enough to keep every worker busy,
/// few enough that the compressed blocks waiting to be written stay small (≈ 64 × 16 rows).
const BLOCKS_PER_BATCH: usize = 64;

/// Writes a single-part scan-line EXR of `width × height` pixels, ZIP-compressed, to `out` (buffered, seekable: the offset table is filled in at the
/// end). Channels may come in any order (the file stores them sorted by name, as the format
/// requires). Blocks are compressed in parallel, a batch at a time, and written in order as
/// each batch is done, so no whole-file buffer is held; the bytes are the same for any
/// thread count.
///
/// # Panics
/// If a channel has fewer than `width × height` samples, or two channels share a name.
pub fn write(
    width: u32,
    height: u32,
    channels: &[Channel],
    out: impl std::io::Write + std::io::Seek,
) -> std::io::Result<()> {
    let (w, h) = (width as usize, height as usize);
    let mut sorted: Vec<Channel> = channels.to_vec();
    sorted.sort_by(|a, b| a.name.cmp(b.name));
    for pair in sorted.windows(2) {
        assert!(pair[0].name != pair[1].name, "EXR channel named twice");
    }
    for c in &sorted {
        assert!(c.len() >= w * h, "EXR channel {} is too short", c.name);
        if let Samples::F32 { stride, offset, .. } = c.samples {
            assert!(
                offset < stride,
                "EXR channel {}: offset beyond the stride",
                c.name
            );
        }
    }
    let descriptions = sorted
        .iter()
        .map(|c| ChannelDescription::named(c.name, c.sample_type()))
        .collect();
    let header = Header::new("".into(), (w, h), descriptions)
        .with_encoding(
            exr::compression::Compression::ZIP16,
            BlockDescription::ScanLines,
            LineOrder::Increasing,
        )
        .with_attributes(LayerAttributes::default());
    let count = h.div_ceil(LINES_PER_BLOCK);
    exr::block::write(
        out,
        Headers::from_vec(vec![header]),
        true,
        |_meta, writer| {
            for batch in (0..count).step_by(BLOCKS_PER_BATCH) {
                let blocks: Vec<Vec<u8>> = (batch..(batch + BLOCKS_PER_BATCH).min(count))
                    .into_par_iter()
                    .map(|b| {
                        let rows = b * LINES_PER_BLOCK..((b + 1) * LINES_PER_BLOCK).min(h);
                        compress_block(&sorted, w, rows)
                    })
                    .collect();
                for (i, bytes) in (batch..).zip(blocks) {
                    let chunk = Chunk {
                        layer_index: 0,
                        compressed_block: CompressedBlock::ScanLine(CompressedScanLineBlock {
                            y_coordinate: (i * LINES_PER_BLOCK) as i32,
                            compressed_pixels_le: bytes,
                        }),
                    };
                    writer.write_chunk(i, chunk)?;
                }
            }
            Ok(())
        },
    )
    .map_err(|e| match e {
        exr::error::Error::Io(e) => e,
        other => std::io::Error::other(other.to_string()),
    })
}

/// One block, compressed: OpenEXR's ZIP predictor (below) then zlib. A block
/// that would not shrink is stored raw, which readers recognise by its size (as OpenEXR
/// does).
fn compress_block(sorted: &[Channel], width: usize, rows: Range<usize>) -> Vec<u8> {
    let predicted = predicted_block(sorted, width, rows.clone());
    let z = miniz_oxide::deflate::compress_to_vec_zlib(&predicted, DEFLATE_LEVEL);
    if z.len() < predicted.len() {
        z
    } else {
        raw_block(sorted, width, rows)
    }
}

/// The uncompressed bytes of one block: for each row, for each channel (sorted), the row's
/// samples in little-endian order.
fn raw_block(sorted: &[Channel], width: usize, rows: Range<usize>) -> Vec<u8> {
    let mut bits = Vec::with_capacity(width);
    let mut raw = Vec::with_capacity(rows.len() * width * 4 * sorted.len());
    for y in rows {
        for c in sorted {
            bits.clear();
            c.extend_bits(&mut bits, y * width, width);
            raw.extend(bits.iter().flat_map(|v| v.to_le_bytes()));
        }
    }
    raw
}

/// OpenEXR's ZIP predictor applied to [`raw_block`]'s bytes: the even bytes, then the odd
/// ones (the split), each replaced by its difference from the one before (+128, wrapping).
/// Every sample is 4 bytes, so a sample's little-endian bytes b0 b1 b2 b3 land at fixed
/// places — b0 b2 in the first half, b1 b3 in the second — and each difference is one
/// between two known bytes of this sample or the one before: one pass over the samples,
/// with no raw or split copy of the block.
fn predicted_block(sorted: &[Channel], width: usize, rows: Range<usize>) -> Vec<u8> {
    let n = rows.len() * width * sorted.len();
    let mut out = vec![0u8; 4 * n];
    if n == 0 {
        return out;
    }
    let (first, second) = out.split_at_mut(2 * n);
    let d = |a: u32, b: u32| (a as u8).wrapping_sub(b as u8).wrapping_add(128);
    let mut bits = Vec::with_capacity(width);
    let (mut j, mut prev, mut first_sample) = (0, 0u32, None);
    for y in rows {
        for c in sorted {
            bits.clear();
            c.extend_bits(&mut bits, y * width, width);
            first_sample.get_or_insert(bits[0]);
            let f = first[2 * j..2 * (j + width)].chunks_exact_mut(2);
            let s = second[2 * j..2 * (j + width)].chunks_exact_mut(2);
            let before = std::iter::once(prev).chain(bits.iter().copied());
            for (((&v, p), f), s) in bits.iter().zip(before).zip(f).zip(s) {
                f[0] = d(v, p >> 16);
                f[1] = d(v >> 16, v);
                s[0] = d(v >> 8, p >> 24);
                s[1] = d(v >> 24, v >> 8);
            }
            prev = bits[width - 1];
            j += width;
        }
    }
    // the two places whose predecessor is not the sample before: the very first byte
    // (kept as is) and the second half's first, which follows the first half's last (b2 of
    // the last sample)
    let s0 = first_sample.expect("n > 0");
    first[0] = s0 as u8;
    second[0] = d(s0 >> 8, prev >> 16);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The predictor against OpenEXR's definition written out literally (ImfZip.cpp: split
    /// the raw bytes into even and odd halves, then differences), on channels of both types,
    /// a strided one among them.
    #[test]
    fn predictor_is_openexrs() {
        let (w, h) = (7usize, 3usize);
        let rgb: Vec<f32> = (0..w * h * 3)
            .map(|i| (i as f32 * 0.37).sin() * 1e3)
            .collect();
        let ids: Vec<u32> = (0..w * h)
            .map(|i| (i as u32).wrapping_mul(2_654_435_761))
            .collect();
        let chans = [
            Channel {
                name: "B",
                samples: Samples::F32 {
                    data: &rgb,
                    stride: 3,
                    offset: 2,
                },
            },
            Channel::u32("id", &ids),
        ];
        let raw = raw_block(&chans, w, 0..h);
        let n = raw.len();
        let mut split = vec![0u8; n];
        let (mut t1, mut t2) = (0, n.div_ceil(2));
        let mut i = 0;
        while i < n {
            split[t1] = raw[i];
            t1 += 1;
            i += 1;
            if i < n {
                split[t2] = raw[i];
                t2 += 1;
                i += 1;
            }
        }
        let mut want = split.clone();
        for k in (1..n).rev() {
            want[k] = (split[k] as i32 - split[k - 1] as i32 + 128 + 256) as u8;
        }
        assert_eq!(predicted_block(&chans, w, 0..h), want);
        // the raw layout: row 0's B samples first, little-endian
        assert_eq!(raw[..4], rgb[2].to_le_bytes());
        assert_eq!(raw[4 * w..4 * w + 4], ids[0].to_le_bytes());
    }

    fn read_back(
        bytes: Vec<u8>,
    ) -> exr::image::Layer<exr::image::AnyChannels<exr::image::FlatSamples>> {
        use exr::prelude::{ReadChannels, ReadLayers};
        exr::prelude::read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(Cursor::new(bytes))
            .expect("the exr crate reads what we write")
            .layer_data
    }

    /// A deterministic stream of bits with no structure (splitmix64), so blocks of it do
    /// not compress and are stored raw.
    fn noise(n: usize, seed: u64) -> Vec<u32> {
        let mut x = seed;
        (0..n)
            .map(|_| {
                x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
                let mut z = x;
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                (z ^ (z >> 31)) as u32
            })
            .collect()
    }

    /// Every sample comes back bit for bit through an independent decoder (the `exr`
    /// crate's reader, zune-inflate), on sizes that leave a partial last block, a one-pixel
    /// image, smooth blocks (compressed) and noise blocks (stored raw), NaN and infinity
    /// bit patterns included; the bytes are the same with one worker and with four.
    #[test]
    fn round_trip_any_size_and_content() {
        for (w, h) in [(1usize, 1usize), (7, 17), (33, 16), (64, 40)] {
            let n = w * h;
            let smooth: Vec<f32> = (0..3 * n).map(|i| (i as f32 * 0.01).sin()).collect();
            let mut specials: Vec<f32> = noise(n, 7).iter().map(|b| f32::from_bits(*b)).collect();
            specials[0] = f32::INFINITY;
            if n > 1 {
                specials[1] = f32::NAN;
            }
            let ids = noise(n, 11);
            let rgb = |offset| Channel {
                name: ["R", "G", "B"][offset],
                samples: Samples::F32 {
                    data: &smooth,
                    stride: 3,
                    offset,
                },
            };
            // given out of order: the file sorts them
            let chans = [
                Channel::u32("id", &ids),
                rgb(2),
                Channel::f32("Z", &specials),
                rgb(0),
                rgb(1),
            ];
            let one = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap();
            let four = rayon::ThreadPoolBuilder::new()
                .num_threads(4)
                .build()
                .unwrap();
            let bytes = one.install(|| encode(w as u32, h as u32, &chans));
            assert_eq!(bytes, four.install(|| encode(w as u32, h as u32, &chans)));
            let layer = read_back(bytes);
            assert_eq!((layer.size.width(), layer.size.height()), (w, h));
            let names: Vec<String> = layer
                .channel_data
                .list
                .iter()
                .map(|c| c.name.to_string())
                .collect();
            assert_eq!(names, ["B", "G", "R", "Z", "id"]);
            for c in &layer.channel_data.list {
                match (&c.sample_data, c.name.to_string().as_str()) {
                    (exr::image::FlatSamples::U32(v), "id") => assert_eq!(*v, ids),
                    (exr::image::FlatSamples::F32(v), name) => {
                        let want: Vec<u32> = match name {
                            "Z" => specials.iter().map(|v| v.to_bits()).collect(),
                            _ => {
                                let k = ["R", "G", "B"].iter().position(|c| *c == name).unwrap();
                                smooth
                                    .iter()
                                    .skip(k)
                                    .step_by(3)
                                    .map(|v| v.to_bits())
                                    .collect()
                            }
                        };
                        let got: Vec<u32> = v.iter().map(|v| v.to_bits()).collect();
                        assert_eq!(got, want, "{name} at {w}x{h}");
                    }
                    _ => panic!("unexpected channel {}", c.name),
                }
            }
        }
    }

    /// A noise block does not shrink, so it is stored raw: the raw layout (rows, then
    /// channels sorted, then samples, little-endian) as the format defines it.
    #[test]
    fn incompressible_blocks_are_stored_raw() {
        let (w, h) = (50usize, 16usize);
        let ids = noise(w * h, 3);
        let chans = [Channel::u32("id", &ids)];
        let block = compress_block(&chans, w, 0..h);
        assert_eq!(block.len(), 4 * w * h);
        assert_eq!(block, raw_block(&chans, w, 0..h));
        assert_eq!(block[..4], ids[0].to_le_bytes());
    }
}
