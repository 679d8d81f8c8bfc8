//! EXR encoding: single-part scan-line files in OpenEXR's ZIP compression (or, chosen by
//! the caller, none: [`ExrCompression`]), every block compressed in parallel, at the
//! fastest deflate level.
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

/// How an EXR file's blocks are stored. Both are lossless and in every OpenEXR reader; they
/// trade the file's size against the time to write it and to read it back (measured on a
/// 4096×3072 frame in `docs/benchmarks.md`, "Writing"). OpenEXR's RLE is not offered: it
/// pairs bytes as for 16-bit samples, so a 32-bit float image of constant pixels becomes
/// alternating byte pairs that it cannot shorten (measured there too).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum ExrCompression {
    /// OpenEXR's ZIP: blocks of 16 scan lines, OpenEXR's byte predictor, then zlib at
    /// deflate level 1; the smaller files (2–216× smaller than none, file by file, on a
    /// 4096×3072 frame's beauty and AOVs).
    #[default]
    Zip,
    /// No compression: blocks of one scan line, 4 bytes a sample; the fastest to write and
    /// to read.
    None,
}

impl ExrCompression {
    /// Scan lines per block (fixed by the format for each compression).
    fn lines_per_block(self) -> usize {
        match self {
            ExrCompression::Zip => 16,
            ExrCompression::None => 1,
        }
    }

    fn exr(self) -> exr::compression::Compression {
        match self {
            ExrCompression::Zip => exr::compression::Compression::ZIP16,
            ExrCompression::None => exr::compression::Compression::Uncompressed,
        }
    }
}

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

    /// The bit patterns of samples `start .. start + count`: the channel's own memory where
    /// its samples are contiguous, else gathered into `gathered`.
    fn row_bits<'b>(&'b self, start: usize, count: usize, gathered: &'b mut Vec<u32>) -> &'b [u32] {
        match self.samples {
            Samples::F32 {
                data,
                stride: 1,
                offset,
            } => bytemuck::cast_slice(&data[start + offset..][..count]),
            Samples::U32(data) => &data[start..start + count],
            Samples::F32 {
                data,
                stride,
                offset,
            } => {
                gathered.clear();
                gathered.extend(
                    data[start * stride..][..count * stride]
                        .chunks_exact(stride)
                        .map(|c| c[offset].to_bits()),
                );
                gathered
            }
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
    encode_with(width, height, channels, ExrCompression::Zip)
}

/// [`encode`] with the given compression.
pub fn encode_with(
    width: u32,
    height: u32,
    channels: &[Channel],
    compression: ExrCompression,
) -> Vec<u8> {
    let mut buf = Cursor::new(Vec::new());
    write(width, height, channels, compression, &mut buf)
        .expect("encoding an EXR into memory cannot fail for consistent channels");
    buf.into_inner()
}

/// Scan lines compressed together before they are written: enough to keep every worker
/// busy, few enough that the compressed blocks waiting to be written stay small.
const LINES_PER_BATCH: usize = 1024;

/// Writes a single-part scan-line EXR of `width × height` pixels, compressed as
/// `compression` says, to `out` (buffered, seekable: the offset table is filled in at the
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
    compression: ExrCompression,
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
            compression.exr(),
            BlockDescription::ScanLines,
            LineOrder::Increasing,
        )
        .with_attributes(LayerAttributes::default());
    let lines = compression.lines_per_block();
    let count = h.div_ceil(lines);
    let per_batch = LINES_PER_BATCH / lines;
    exr::block::write(
        out,
        Headers::from_vec(vec![header]),
        true,
        |_meta, writer| {
            for batch in (0..count).step_by(per_batch) {
                let blocks: Vec<Vec<u8>> = (batch..(batch + per_batch).min(count))
                    .into_par_iter()
                    .map(|b| {
                        let rows = b * lines..((b + 1) * lines).min(h);
                        compress_block(&sorted, w, rows, compression)
                    })
                    .collect();
                for (i, bytes) in (batch..).zip(blocks) {
                    let chunk = Chunk {
                        layer_index: 0,
                        compressed_block: CompressedBlock::ScanLine(CompressedScanLineBlock {
                            y_coordinate: (i * lines) as i32,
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

/// One block, compressed: OpenEXR's predictor (below) then zlib, or the samples as they
/// are. A ZIP block that would not shrink is stored raw, which readers recognise by its
/// size (as OpenEXR does).
fn compress_block(
    sorted: &[Channel],
    width: usize,
    rows: Range<usize>,
    compression: ExrCompression,
) -> Vec<u8> {
    match compression {
        ExrCompression::None => raw_block(sorted, width, rows),
        ExrCompression::Zip => {
            let z = zip_block(sorted, width, rows.clone());
            if z.len() < 4 * rows.len() * width * sorted.len() {
                z
            } else {
                raw_block(sorted, width, rows)
            }
        }
    }
}

/// What a worker keeps between ZIP blocks, so that a block allocates only its own result:
/// the predicted bytes, the deflate output, and the compressor (its ≈ 300 KB of tables and
/// buffers are cleared by `reset`, which leaves it as new).
struct ZipScratch {
    predicted: Vec<u8>,
    deflated: Vec<u8>,
    compressor: miniz_oxide::deflate::core::CompressorOxide,
}

thread_local! {
    // boxed: the compressor holds a 64 KB buffer inline, too large for the static TLS block
    // of a library loaded at run time (the Python module)
    static ZIP_SCRATCH: std::cell::RefCell<Option<Box<ZipScratch>>> =
        const { std::cell::RefCell::new(None) };
}

/// One block in OpenEXR's ZIP: the predictor, then zlib at [`DEFLATE_LEVEL`] — the bytes
/// `miniz_oxide::deflate::compress_to_vec_zlib` gives (a test holds it to that).
fn zip_block(sorted: &[Channel], width: usize, rows: Range<usize>) -> Vec<u8> {
    use miniz_oxide::deflate::core::{
        CompressorOxide, TDEFLFlush, TDEFLStatus, compress, create_comp_flags_from_zip_params,
    };
    ZIP_SCRATCH.with_borrow_mut(|scratch| {
        let z = scratch.get_or_insert_with(|| {
            Box::new(ZipScratch {
                predicted: Vec::new(),
                deflated: Vec::new(),
                // window bits > 0: the zlib wrapper; strategy 0: the default
                compressor: CompressorOxide::new(create_comp_flags_from_zip_params(
                    DEFLATE_LEVEL.into(),
                    1,
                    0,
                )),
            })
        });
        z.compressor.reset();
        predict_into(sorted, width, rows, &mut z.predicted);
        // the output room `compress_to_vec_zlib` gives, half the input then doubled when
        // under 30 bytes are left: miniz_oxide's blocks end where the room runs out, so the
        // same room gives the same bytes
        let mut room = (z.predicted.len() / 2).max(2);
        let (mut input, mut written) = (&z.predicted[..], 0);
        loop {
            if z.deflated.len() < room {
                z.deflated.resize(room, 0);
            }
            let (status, read, wrote) = compress(
                &mut z.compressor,
                input,
                &mut z.deflated[written..room],
                TDEFLFlush::Finish,
            );
            written += wrote;
            input = &input[read..];
            match status {
                TDEFLStatus::Done => break,
                TDEFLStatus::Okay if room - written < 30 => room *= 2,
                TDEFLStatus::Okay => {}
                other => panic!("deflate into memory failed: {other:?}"),
            }
        }
        z.deflated[..written].to_vec()
    })
}

/// The uncompressed bytes of one block: for each row, for each channel (sorted), the row's
/// samples in little-endian order.
fn raw_block(sorted: &[Channel], width: usize, rows: Range<usize>) -> Vec<u8> {
    let mut gathered = Vec::with_capacity(width);
    let mut raw = Vec::with_capacity(rows.len() * width * 4 * sorted.len());
    for y in rows {
        for c in sorted {
            let bits = c.row_bits(y * width, width, &mut gathered);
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
/// with no raw or split copy of the block. `out` is resized to the block's bytes, and every
/// byte of it written.
fn predict_into(sorted: &[Channel], width: usize, rows: Range<usize>, out: &mut Vec<u8>) {
    let n = rows.len() * width * sorted.len();
    out.resize(4 * n, 0);
    if n == 0 {
        return;
    }
    let (first, second) = out.split_at_mut(2 * n);
    let mut gathered = Vec::with_capacity(width);
    let (mut j, mut prev, mut first_sample) = (0, 0u32, None);
    for y in rows {
        for c in sorted {
            let bits = c.row_bits(y * width, width, &mut gathered);
            first_sample.get_or_insert(bits[0]);
            let span = 2 * j..2 * (j + width);
            predict_run(bits, prev, &mut first[span.clone()], &mut second[span]);
            prev = bits[width - 1];
            j += width;
        }
    }
    // the two places whose predecessor is not the sample before: the very first byte
    // (kept as is) and the second half's first, which follows the first half's last (b2 of
    // the last sample)
    let s0 = first_sample.expect("n > 0");
    first[0] = s0 as u8;
    second[0] = difference(s0 >> 8, prev >> 16);
}

/// [`predict_into`] a new vector.
#[cfg(test)]
fn predicted_block(sorted: &[Channel], width: usize, rows: Range<usize>) -> Vec<u8> {
    let mut out = Vec::new();
    predict_into(sorted, width, rows, &mut out);
    out
}

/// The predictor's difference of two bytes (the low 8 bits of `a` and `b`): `a − b + 128`,
/// wrapping.
#[inline(always)]
fn difference(a: u32, b: u32) -> u8 {
    (a as u8).wrapping_sub(b as u8).wrapping_add(128)
}

/// The predicted bytes of a run of samples that follows the sample `prev`: two bytes a
/// sample in each half. Sample `k`'s pairs depend on samples `k` and `k − 1` only, so the
/// loop over `k ≥ 1` has no carried state (it vectorizes).
#[inline]
fn predict_run(bits: &[u32], prev: u32, first: &mut [u8], second: &mut [u8]) {
    let pair = |v: u32, p: u32| {
        (
            [difference(v, p >> 16), difference(v >> 16, v)],
            [difference(v >> 8, p >> 24), difference(v >> 24, v >> 8)],
        )
    };
    let (f, s) = pair(bits[0], prev);
    first[..2].copy_from_slice(&f);
    second[..2].copy_from_slice(&s);
    let pairs = first[2..]
        .chunks_exact_mut(2)
        .zip(second[2..].chunks_exact_mut(2));
    for ((f, s), (&v, &p)) in pairs.zip(bits[1..].iter().zip(&bits[..bits.len() - 1])) {
        let (a, b) = pair(v, p);
        f.copy_from_slice(&a);
        s.copy_from_slice(&b);
    }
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
    /// bit patterns included, in ZIP and uncompressed; the bytes are the same with one
    /// worker and with four.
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
            for compression in [ExrCompression::Zip, ExrCompression::None] {
                let encode = || encode_with(w as u32, h as u32, &chans, compression);
                let bytes = one.install(encode);
                assert_eq!(bytes, four.install(encode));
                check_read_back(bytes, (w, h), &smooth, &specials, &ids);
            }
        }
    }

    /// What [`round_trip_any_size_and_content`] reads back: the channels sorted, each
    /// sample's bits.
    fn check_read_back(
        bytes: Vec<u8>,
        (w, h): (usize, usize),
        smooth: &[f32],
        specials: &[f32],
        ids: &[u32],
    ) {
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

    /// The per-worker compressor and buffers change nothing: every block's bytes are
    /// `compress_to_vec_zlib`'s, over blocks of different sizes and contents one after
    /// another on the same thread (smooth, constant, noise, a short last block).
    #[test]
    fn zip_blocks_are_miniz_oxides_one_shot_bytes() {
        let w = 4096usize;
        let smooth: Vec<f32> = (0..w * 16 * 3).map(|i| (i as f32 * 0.003).sin()).collect();
        let constant = vec![0.25f32; w * 16];
        let ids = noise(w * 16, 5);
        let files: [Vec<Channel>; 3] = [
            ["R", "G", "B"]
                .iter()
                .enumerate()
                .map(|(offset, name)| Channel {
                    name,
                    samples: Samples::F32 {
                        data: &smooth,
                        stride: 3,
                        offset,
                    },
                })
                .collect(),
            vec![Channel::f32("Z", &constant)],
            vec![Channel::u32("id", &ids)],
        ];
        for rows in [0..16, 0..3, 5..16, 0..16] {
            for chans in &files {
                let want = miniz_oxide::deflate::compress_to_vec_zlib(
                    &predicted_block(chans, w, rows.clone()),
                    DEFLATE_LEVEL,
                );
                assert_eq!(zip_block(chans, w, rows.clone()), want, "rows {rows:?}");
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
        let block = compress_block(&chans, w, 0..h, ExrCompression::Zip);
        assert_eq!(block.len(), 4 * w * h);
        assert_eq!(block, raw_block(&chans, w, 0..h));
        assert_eq!(block[..4], ids[0].to_le_bytes());
    }
}
