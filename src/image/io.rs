//! Image files (PNG, EXR) and atomic output.
//!
//! Outputs are encoded in memory first and collected in an [`OutputSet`]; only when every
//! one of them is ready are they written, each to a temporary file beside its destination
//! and then renamed over it. A failed or interrupted run therefore never leaves a truncated
//! file, and an existing file is never half overwritten; a signal's handler removes the
//! temporaries not yet renamed ([`remove_temporaries`]). What is at the path decides how it
//! is written: a regular file (or none) as above; a symbolic link is followed, its target
//! replaced and the link kept; a special file (`/dev/null`, a FIFO) is written straight into,
//! never replaced; `-` is standard output. Those two are written last, once every regular
//! file is on disk, since they cannot be taken back.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use exr::prelude as x;
use exr::prelude::{ReadChannels, ReadLayers};

use super::{Aovs, Image};

/// A file that could not be read or written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct FileError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

pub(crate) fn ferr(path: &Path, message: impl std::fmt::Display) -> FileError {
    FileError {
        path: path.to_owned(),
        message: message.to_string(),
    }
}

/// What an 8-bit PNG's values are, and the colour tag written with them, so that viewers
/// show them as they are meant (tested with Chromium, which honours either tag: a linear 128
/// is displayed as sRGB 188).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum PngEncoding {
    /// `round(255 · clamp(I, 0, 1))`: linear light, the inverse of `compare`'s default
    /// reading. Tagged `gAMA` 1.0 with `cHRM` of the BT.709/sRGB primaries and `cICP`
    /// (1, 8, 0, 1): BT.709 primaries, linear transfer, RGB, full range.
    #[default]
    Linear,
    /// `round(255 · OETF(clamp(I, 0, 1)))` with sRGB's OETF: a display-referred preview.
    /// Tagged `sRGB` (perceptual), with its `gAMA`/`cHRM` fallback, and `cICP` (1, 13, 0, 1).
    Srgb,
}

impl PngEncoding {
    /// The `cICP` chunk's four bytes: primaries (1: BT.709), transfer (8: linear,
    /// 13: sRGB), matrix (0: RGB), full range (1).
    fn cicp(self) -> [u8; 4] {
        match self {
            PngEncoding::Linear => [1, 8, 0, 1],
            PngEncoding::Srgb => [1, 13, 0, 1],
        }
    }
}

/// The header of an 8-bit RGB PNG in `encoding`, tagged; the pixels follow.
fn png_writer<W: Write>(
    out: W,
    width: u32,
    height: u32,
    encoding: PngEncoding,
) -> Result<png::Writer<W>, png::EncodingError> {
    let mut enc = png::Encoder::new(out, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    enc.set_filter(png::Filter::Adaptive);
    match encoding {
        PngEncoding::Linear => {
            enc.set_source_gamma(png::ScaledFloat::from_scaled(100_000));
            enc.set_source_chromaticities(png::SourceChromaticities::new(
                (0.3127, 0.3290),
                (0.64, 0.33),
                (0.30, 0.60),
                (0.15, 0.06),
            ));
        }
        PngEncoding::Srgb => enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual),
    }
    let mut writer = enc.write_header()?;
    writer.write_chunk(png::chunk::cICP, &encoding.cicp())?;
    Ok(writer)
}

/// Encodes an 8-bit RGB PNG whose values are `encoding`'s (see [`PngEncoding`]): the
/// colour maps and plots, drawn in sRGB values, are [`PngEncoding::Srgb`].
pub fn encode_png(width: u32, height: u32, pixels: &[[u8; 3]], encoding: PngEncoding) -> Vec<u8> {
    let mut out = Vec::new();
    let raw: Vec<u8> = pixels.iter().flatten().copied().collect();
    let mut writer = png_writer(&mut out, width, height, encoding)
        .expect("a PNG header into memory cannot fail");
    writer
        .write_image_data(&raw)
        .expect("encoding a PNG into memory cannot fail for a consistent buffer");
    writer.finish().expect("a PNG into memory cannot fail");
    out
}

/// Rows of an image converted to bytes at a time by [`write_png`].
const PNG_ROWS_PER_BAND: usize = 64;

/// Writes `im` as an 8-bit RGB PNG after [`Image::to_8bit`]'s tone map, its values in
/// `encoding` and tagged so, to `out` as it is encoded, the same compression and filter as
/// [`encode_png`]. Rows are converted a band at a time into one small buffer: the whole
/// 8-bit image (38 MB at 4096×3072, twice over with the encoder's flat copy) is never held,
/// whose fresh pages cost more than encoding.
pub fn write_png(
    out: impl Write,
    im: &Image,
    tone: super::Tone,
    encoding: PngEncoding,
) -> std::io::Result<()> {
    let scale = im.tone_scale(tone);
    let mut writer =
        png_writer(out, im.width, im.height, encoding).map_err(std::io::Error::other)?;
    let mut stream = writer
        .stream_writer_with_size(1 << 16)
        .map_err(std::io::Error::other)?;
    let row = im.width as usize;
    let mut bytes = Vec::with_capacity(PNG_ROWS_PER_BAND * row * 3);
    for band in im.pixels.chunks(PNG_ROWS_PER_BAND * row.max(1)) {
        bytes.clear();
        match encoding {
            PngEncoding::Linear => {
                bytes.extend(band.iter().flatten().map(|&v| super::to_byte(v * scale)))
            }
            PngEncoding::Srgb => crate::metrics::flip::srgb8_into(band, scale, &mut bytes),
        }
        stream.write_all(&bytes)?;
    }
    stream.finish().map_err(std::io::Error::other)
}

/// The 8-bit PNG of `im` (see [`write_png`]) at `path`, encoded as it is written when the
/// [`OutputSet`] is committed.
pub fn pending_png<'a>(
    path: &Path,
    im: &'a Image,
    tone: super::Tone,
    encoding: PngEncoding,
) -> Pending<'a> {
    Pending::streamed(path, move |out| write_png(out, im, tone, encoding))
}

pub use super::openexr::{Channel, ExrCompression, Samples};

/// Encodes a single-part EXR (OpenEXR's ZIP compression, blocks compressed in parallel; see
/// [`super::openexr`]) with the given channels, row 0 at the top.
pub fn encode_exr(width: u32, height: u32, channels: &[Channel]) -> Vec<u8> {
    super::openexr::encode(width, height, channels)
}

/// An RGB float image as EXR channels R, G, B (borrowed, not copied).
pub fn rgb_channels(im: &Image) -> [Channel<'_>; 3] {
    let data = im.pixels.as_flattened();
    let ch = |name, offset| Channel {
        name,
        samples: Samples::F32 {
            data,
            stride: 3,
            offset,
        },
    };
    [ch("R", 0), ch("G", 1), ch("B", 2)]
}

/// An RGB float image as a colour EXR file.
pub fn encode_rgb_exr(im: &Image) -> Vec<u8> {
    encode_exr(im.width, im.height, &rgb_channels(im))
}

/// An RGB float image as a colour EXR file at `path`, encoded as it is written when the
/// [`OutputSet`] is committed.
pub fn pending_rgb_exr<'a>(path: &Path, im: &'a Image, compression: ExrCompression) -> Pending<'a> {
    Pending::streamed(path, move |out| {
        super::openexr::write(im.width, im.height, &rgb_channels(im), compression, out)
    })
}

/// The channels of an EXR file, by name.
pub struct ExrData {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// `(name, samples)`; integer channels are returned in `u32s`.
    pub floats: Vec<(String, Vec<f32>)>,
    /// Integer channels.
    pub u32s: Vec<(String, Vec<u32>)>,
}

impl ExrData {
    /// A float channel by name.
    pub fn float(&self, name: &str) -> Option<&[f32]> {
        self.floats
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }
    /// An integer channel by name.
    pub fn uint(&self, name: &str) -> Option<&[u32]> {
        self.u32s
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }
    /// The R, G, B channels as an image.
    pub fn rgb(&self) -> Option<Image> {
        let (r, g, b) = (self.float("R")?, self.float("G")?, self.float("B")?);
        Some(Image {
            width: self.width,
            height: self.height,
            pixels: r
                .iter()
                .zip(g)
                .zip(b)
                .map(|((r, g), b)| [*r, *g, *b])
                .collect(),
        })
    }
}

/// Reads every channel of the first layer of an EXR file.
pub fn read_exr(path: &Path) -> Result<ExrData, FileError> {
    exr_claims_fit(path)?;
    let im = x::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| ferr(path, format!("cannot read EXR: {e}")))?;
    let layer = im.layer_data;
    let (w, h) = (layer.size.width() as u32, layer.size.height() as u32);
    let mut out = ExrData {
        width: w,
        height: h,
        floats: Vec::new(),
        u32s: Vec::new(),
    };
    for c in layer.channel_data.list {
        let name = c.name.to_string();
        match c.sample_data {
            x::FlatSamples::U32(v) => out.u32s.push((name, v)),
            other => out.floats.push((name, other.values_as_f32().collect())),
        }
    }
    Ok(out)
}

/// The most a codec can shrink an EXR's samples, as `raw bytes / stored bytes`: none 1;
/// RLE 64 (a run of 128 equal bytes in 2); ZIP, ZIPS 1032 (deflate's best case); PXR24
/// 1376 (f32 cut to 24 bits, then deflate); B44, B44A 11 (a flat 4×4 block of halves, 32
/// bytes, in 3). PIZ, DWAA, DWAB and HTJ2K have no such simple bound; refshade assumes at
/// most 4096:1 for them, four times deflate's best.
fn exr_max_ratio(c: exr::compression::Compression) -> u128 {
    use exr::compression::Compression as C;
    match c {
        C::Uncompressed => 1,
        C::RLE => 64,
        C::ZIP1 | C::ZIP16 => 1032,
        C::PXR24 => 1376,
        C::B44 | C::B44A => 11,
        _ => 4096,
    }
}

/// What an EXR's headers claim, checked against the file's length before the decoder
/// allocates for it (it sizes its sample buffers from the data window): every chunk the
/// data window needs has an 8-byte entry in the offset table, and the raw samples
/// (`width · height · Σ bytes per sample`) fit in the file at the codec's best ratio
/// ([`exr_max_ratio`]). Found by the `image` fuzz target: a 410-byte file whose window
/// claimed 12 × 18,939,905 pixels made the decoder ask for 4.4 GB.
fn exr_claims_fit(path: &Path) -> Result<(), FileError> {
    let len = std::fs::metadata(path)
        .map_err(|e| ferr(path, format!("cannot read EXR: {e}")))?
        .len() as u128;
    // unreadable metadata is left to the decoder, which says why
    let Ok(meta) = exr::meta::MetaData::read_from_file(path, false) else {
        return Ok(());
    };
    for h in &meta.headers {
        let (w, hgt) = (h.layer_size.width() as u128, h.layer_size.height() as u128);
        let chunks = exr::meta::compute_chunk_count(h.compression, h.layer_size, h.blocks) as u128;
        if chunks.saturating_mul(8) > len {
            return Err(ferr(
                path,
                format!(
                    "cannot read EXR: its header claims {w}x{hgt} pixels in {chunks} chunks, \
                     whose offset table alone needs {} bytes; the file holds {len}",
                    chunks.saturating_mul(8)
                ),
            ));
        }
        let per_pixel: u128 = h
            .channels
            .list
            .iter()
            .map(|c| c.sample_type.bytes_per_sample() as u128)
            .sum();
        let raw = w * hgt * per_pixel;
        let ratio = exr_max_ratio(h.compression);
        if raw > len.saturating_mul(ratio) {
            return Err(ferr(
                path,
                format!(
                    "cannot read EXR: its header claims {w}x{hgt} pixels of {per_pixel} bytes \
                     ({raw} bytes of samples); a {len}-byte file holds at most {} with {:?} \
                     compression (at most {ratio}:1)",
                    len * ratio,
                    h.compression
                ),
            ));
        }
    }
    Ok(())
}

/// The AOV files of a render, by name (what `--aov DIR` writes and `--test-aov` reads):
/// RGB float EXRs for the terms and the normal, a `u32` channel `id` for the ids, `Z` for
/// depth.
pub const AOV_FILES: [&str; 9] = [
    "emissive.exr",
    "ambient.exr",
    "diffuse.exr",
    "specular.exr",
    "background.exr",
    "normal.exr",
    "triangle_id.exr",
    "object_id.exr",
    "depth.exr",
];

/// The channels of each AOV file of [`AOV_FILES`], in that order.
pub fn aov_channels(a: &Aovs) -> [(&'static str, Vec<Channel<'_>>); 9] {
    let rgb = |im| rgb_channels(im).to_vec();
    let files = [
        rgb(&a.emissive),
        rgb(&a.ambient),
        rgb(&a.diffuse),
        rgb(&a.specular),
        rgb(&a.background),
        rgb(&a.normal),
        vec![Channel::u32("id", &a.triangle_id)],
        vec![Channel::u32("id", &a.object_id)],
        vec![Channel::f32("Z", &a.depth)],
    ];
    let mut names = AOV_FILES.iter();
    files.map(|channels| (*names.next().unwrap(), channels))
}

/// The AOV files of [`AOV_FILES`] in `dir`, as outputs encoded as they are written when the
/// [`OutputSet`] is committed.
pub fn pending_aovs<'a>(dir: &Path, a: &'a Aovs, compression: ExrCompression) -> Vec<Pending<'a>> {
    let (w, h) = (a.specular.width, a.specular.height);
    aov_channels(a)
        .into_iter()
        .map(|(name, channels)| {
            Pending::streamed(dir.join(name), move |out| {
                super::openexr::write(w, h, &channels, compression, out)
            })
        })
        .collect()
}

/// Encodes every AOV file of [`AOV_FILES`], in that order, in parallel.
pub fn encode_aovs(a: &Aovs) -> Vec<(&'static str, Vec<u8>)> {
    use rayon::prelude::*;
    let (w, h) = (a.specular.width, a.specular.height);
    aov_channels(a)
        .into_par_iter()
        .map(|(name, channels)| (name, encode_exr(w, h, &channels)))
        .collect()
}

/// Reads the AOV files of [`AOV_FILES`] from `dir` (all must exist and have one size).
pub fn read_aovs(dir: &Path) -> Result<Aovs, FileError> {
    let read = |name: &str| read_exr(&dir.join(name));
    let rgb = |name: &str| -> Result<Image, FileError> {
        let d = read(name)?;
        d.rgb()
            .ok_or_else(|| ferr(&dir.join(name), "no R, G, B float channels"))
    };
    let uint = |name: &str| -> Result<(u32, u32, Vec<u32>), FileError> {
        let d = read(name)?;
        let v = d
            .uint("id")
            .ok_or_else(|| ferr(&dir.join(name), "no u32 channel \"id\""))?;
        Ok((d.width, d.height, v.to_vec()))
    };
    let specular = rgb("specular.exr")?;
    let (w, h) = (specular.width, specular.height);
    let same = |name: &str, size: (u32, u32)| -> Result<(), FileError> {
        if size != (w, h) {
            return Err(ferr(
                &dir.join(name),
                format!("{}x{}, but specular.exr is {w}x{h}", size.0, size.1),
            ));
        }
        Ok(())
    };
    let mut terms = Vec::new();
    for name in [
        "emissive.exr",
        "ambient.exr",
        "diffuse.exr",
        "background.exr",
        "normal.exr",
    ] {
        let im = rgb(name)?;
        same(name, (im.width, im.height))?;
        terms.push(im);
    }
    let (tw, th, triangle_id) = uint("triangle_id.exr")?;
    same("triangle_id.exr", (tw, th))?;
    let (ow, oh, object_id) = uint("object_id.exr")?;
    same("object_id.exr", (ow, oh))?;
    let d = read("depth.exr")?;
    same("depth.exr", (d.width, d.height))?;
    let depth = d
        .float("Z")
        .ok_or_else(|| ferr(&dir.join("depth.exr"), "no float channel \"Z\""))?
        .to_vec();
    let mut t = terms.into_iter();
    Ok(Aovs {
        emissive: t.next().unwrap(),
        ambient: t.next().unwrap(),
        diffuse: t.next().unwrap(),
        background: t.next().unwrap(),
        normal: t.next().unwrap(),
        specular,
        triangle_id,
        object_id,
        depth,
    })
}

/// The format an output option writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Written {
    /// 8-bit PNG.
    Png,
    /// OpenEXR.
    Exr,
    /// JSON.
    Json,
    /// TOML.
    Toml,
    /// HTML.
    Html,
}

impl Written {
    fn extension(self) -> &'static str {
        match self {
            Written::Png => "png",
            Written::Exr => "exr",
            Written::Json => "json",
            Written::Toml => "toml",
            Written::Html => "html",
        }
    }
}

/// Refuses an output name whose extension names another format than the one `flag`
/// writes (`-o x.exr` would be a PNG called `.exr`). A name without an extension, or with
/// one naming no format (`-`, `/dev/null`, `out.data`), is taken as given.
pub fn check_extension(flag: &str, path: &Path, writes: Written) -> Result<(), FileError> {
    const FORMATS: &[&str] = &[
        "png", "exr", "json", "toml", "jpg", "jpeg", "tif", "tiff", "hdr", "pfm", "bmp", "tga",
        "webp", "qoi", "ppm", "pgm", "pnm", "gif", "obj", "csv", "html", "xml",
    ];
    let Some(ext) = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
    else {
        return Ok(());
    };
    if !FORMATS.contains(&ext.as_str()) || ext == writes.extension() {
        return Ok(());
    }
    let hint = match (writes, ext.as_str()) {
        (Written::Png, "exr") => " (--exr writes EXR)",
        (Written::Exr, "png") => " (-o writes the PNG)",
        _ => "",
    };
    Err(ferr(
        path,
        format!(
            "{flag} writes {}, but the name says .{ext}: name it .{}{hint}",
            writes.extension().to_uppercase(),
            writes.extension()
        ),
    ))
}

/// Outputs waiting to be written together (see the module docs).
#[derive(Default)]
pub struct OutputSet {
    files: Vec<(PathBuf, Vec<u8>)>,
    inputs: Vec<PathBuf>,
}

impl OutputSet {
    /// An empty set; `inputs` are files the run reads, which no output may overwrite.
    pub fn new(inputs: Vec<PathBuf>) -> Self {
        OutputSet {
            files: Vec::new(),
            inputs,
        }
    }

    /// Checks that `path` can be written (its folder exists, it is not an input) without
    /// touching anything, so a run can refuse bad output paths before doing any work.
    pub fn check(&self, path: &Path) -> Result<(), FileError> {
        if self.files.iter().any(|(p, _)| p == path) {
            return Err(ferr(path, "is named twice as an output"));
        }
        if destination(path) == Destination::Stdout {
            return Ok(());
        }
        let dir = parent_dir(path);
        if !dir.is_dir() {
            return Err(ferr(
                path,
                format!("the folder {} does not exist", dir.display()),
            ));
        }
        if path.is_dir() {
            return Err(ferr(path, "is a folder, not a file"));
        }
        let canon = |p: &Path| std::fs::canonicalize(p).ok();
        if let Some(out) = canon(path) {
            if self.inputs.iter().any(|i| canon(i).as_ref() == Some(&out)) {
                return Err(ferr(
                    path,
                    "is also an input of this run; refusing to overwrite it",
                ));
            }
        }
        if self.files.iter().any(|(p, _)| p == path) {
            return Err(ferr(path, "is named twice as an output"));
        }
        Ok(())
    }

    /// Adds a file (checked as by [`OutputSet::check`]).
    pub fn add(&mut self, path: &Path, bytes: Vec<u8>) -> Result<(), FileError> {
        self.check(path)?;
        self.files.push((path.to_owned(), bytes));
        Ok(())
    }

    /// Paths queued so far.
    pub fn paths(&self) -> impl Iterator<Item = &Path> {
        self.files.iter().map(|(p, _)| p.as_path())
    }

    /// Writes every file: all to temporaries first (synced), then all renamed into place.
    /// On any failure the temporaries are removed and no destination has changed.
    pub fn commit(self) -> Result<(), FileError> {
        self.commit_with(Vec::new())
    }

    /// Like [`OutputSet::commit`], with more files whose bytes are made by `pending`'s
    /// encoders. Every file is encoded and written to its temporary in parallel (an
    /// encoder's file is written as soon as it is ready, so one file's writing overlaps the
    /// next one's encoding); only when all are on disk are they renamed into place.
    pub fn commit_with(self, pending: Vec<Pending<'_>>) -> Result<(), FileError> {
        use rayon::prelude::*;
        for p in &pending {
            self.check(&p.path)?;
        }
        let mut jobs: Vec<(PathBuf, Source)> = self
            .files
            .into_iter()
            .map(|(path, bytes)| (path, Source::Bytes(bytes)))
            .collect();
        for (i, p) in pending.iter().enumerate() {
            if jobs[..].iter().any(|(q, _)| *q == p.path)
                || pending[..i].iter().any(|q| q.path == p.path)
            {
                return Err(ferr(&p.path, "is named twice as an output"));
            }
        }
        jobs.extend(
            pending
                .into_iter()
                .map(|p| (p.path, Source::Encode(p.encode))),
        );
        // files into regular destinations first, in parallel, to temporaries; stdout and
        // special files (which cannot be taken back) only once those are all on disk
        let direct = |p: &PathBuf| !matches!(destination(p), Destination::Regular(_));
        let (later, now): (Vec<_>, Vec<_>) = jobs.into_iter().partition(|(p, _)| direct(p));
        let mut now = now;
        let written: Vec<Result<Option<PathBuf>, FileError>> = now
            .par_iter_mut()
            .map(|(path, source)| write_temp(path, source.take()))
            .collect();
        let temps: Vec<(PathBuf, PathBuf)> = written
            .iter()
            .zip(&now)
            .filter_map(|(w, (path, _))| {
                let tmp = w.as_ref().ok()?.clone()?;
                let Destination::Regular(target) = destination(path) else {
                    return None;
                };
                Some((tmp, target))
            })
            .collect();
        let cleanup = |temps: &[(PathBuf, PathBuf)]| {
            for (t, _) in temps {
                let _ = std::fs::remove_file(t);
                forget_temporary(t);
            }
        };
        if let Some(Err(e)) = written.into_iter().find(|w| w.is_err()) {
            cleanup(&temps);
            return Err(e);
        }
        for (i, (tmp, target)) in temps.iter().enumerate() {
            if let Err(e) = std::fs::rename(tmp, target) {
                cleanup(&temps[i..]);
                return Err(ferr(
                    target,
                    format!("cannot move the finished file into place: {e}"),
                ));
            }
            forget_temporary(tmp);
        }
        for (path, mut source) in later {
            write_temp(&path, source.take())?;
        }
        Ok(())
    }
}

/// A file of an [`OutputSet`] whose bytes are made only when the set is committed.
pub struct Pending<'a> {
    path: PathBuf,
    encode: Encoder<'a>,
}

/// Writes a file's bytes to its (buffered) temporary.
type Encoder<'a> = Box<dyn FnOnce(&mut BufWriter<File>) -> std::io::Result<()> + Send + 'a>;

impl<'a> Pending<'a> {
    /// The file `path`, whose bytes `encode` makes.
    pub fn new(path: impl Into<PathBuf>, encode: impl FnOnce() -> Vec<u8> + Send + 'a) -> Self {
        Pending {
            path: path.into(),
            encode: Box::new(move |w| w.write_all(&encode())),
        }
    }

    /// The file `path`, which `write` writes as it encodes it (so no whole-file buffer is
    /// held in memory).
    pub fn streamed(
        path: impl Into<PathBuf>,
        write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()> + Send + 'a,
    ) -> Self {
        Pending {
            path: path.into(),
            encode: Box::new(write),
        }
    }

    /// Where it goes.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

enum Source<'a> {
    Bytes(Vec<u8>),
    Encode(Encoder<'a>),
    Taken,
}

impl<'a> Source<'a> {
    fn take(&mut self) -> Source<'a> {
        std::mem::replace(self, Source::Taken)
    }
}

/// The temporaries written and not yet moved into place (or removed): what a signal's
/// handler removes before the process leaves.
fn temporaries() -> &'static std::sync::Mutex<Vec<PathBuf>> {
    static T: std::sync::OnceLock<std::sync::Mutex<Vec<PathBuf>>> = std::sync::OnceLock::new();
    T.get_or_init(Default::default)
}

fn forget_temporary(tmp: &Path) {
    let mut t = temporaries().lock().unwrap_or_else(|e| e.into_inner());
    t.retain(|p| p != tmp);
}

/// Removes every temporary not yet moved into place (a signal's handler calls it before
/// the process exits): how many there were.
///
/// The list stays locked afterwards, for good: a writer on another thread that is about to
/// start a temporary waits on the lock until the process is gone, instead of creating a file
/// between this cleanup and the exit (which left one behind about one run in three).
pub fn remove_temporaries() -> usize {
    let mut t = temporaries().lock().unwrap_or_else(|e| e.into_inner());
    for p in t.iter() {
        let _ = std::fs::remove_file(p);
    }
    let n = std::mem::take(&mut *t).len();
    std::mem::forget(t);
    n
}

/// Where an output goes, by what is at its path now.
#[derive(Clone, Debug, PartialEq)]
enum Destination {
    /// Standard output (`-`).
    Stdout,
    /// Not a regular file (a device such as `/dev/null`, a FIFO): written straight into,
    /// never replaced.
    Special(PathBuf),
    /// A regular file or none yet: a temporary beside it renamed over it. A symbolic link
    /// is followed: its target is the file replaced, the link stays.
    Regular(PathBuf),
}

/// What `path` names: stdout, a special file, or the regular file (a link's target) to
/// replace.
fn destination(path: &Path) -> Destination {
    if path.as_os_str() == "-" {
        return Destination::Stdout;
    }
    let target = match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => link_target(path),
        _ => path.to_owned(),
    };
    match std::fs::metadata(&target) {
        Ok(m) if !m.is_file() && !m.is_dir() => Destination::Special(target),
        _ => Destination::Regular(target),
    }
}

/// The file a symbolic link leads to (through every link; a dangling link's last target).
fn link_target(path: &Path) -> PathBuf {
    if let Ok(p) = std::fs::canonicalize(path) {
        return p;
    }
    let mut p = path.to_owned();
    for _ in 0..40 {
        match std::fs::read_link(&p) {
            Ok(t) => p = parent_dir(&p).join(t),
            Err(_) => break,
        }
    }
    p
}

/// Encodes (if need be) and writes one file to a temporary beside `path`, synced;
/// the temporary's path, or the error (with the temporary removed). A special file or
/// stdout is written straight into: `None`.
fn write_temp(path: &Path, source: Source) -> Result<Option<PathBuf>, FileError> {
    let target = match destination(path) {
        Destination::Stdout => return write_direct(path, None, source).map(|_| None),
        Destination::Special(p) => return write_direct(path, Some(&p), source).map(|_| None),
        Destination::Regular(p) => p,
    };
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = parent_dir(&target).join(format!(".{name}.refshade-tmp-{}", std::process::id()));
    let res = (|| {
        // created and listed under one lock: a signal's cleanup (which keeps the lock) sees
        // every temporary that exists, and none is created after it
        let file = {
            let mut t = temporaries().lock().unwrap_or_else(|e| e.into_inner());
            let file = File::create(&tmp)?;
            t.push(tmp.clone());
            file
        };
        let mut f = BufWriter::with_capacity(1 << 20, file);
        write_source(&mut f, source)?;
        f.into_inner().map_err(|e| e.into_error())?.sync_all()
    })();
    match res {
        Ok(()) => Ok(Some(tmp)),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            forget_temporary(&tmp);
            Err(ferr(path, format!("cannot write: {e}")))
        }
    }
}

fn write_source(f: &mut BufWriter<File>, source: Source) -> std::io::Result<()> {
    match source {
        Source::Bytes(b) => f.write_all(&b),
        Source::Encode(encode) => encode(f),
        Source::Taken => unreachable!("each file is written once"),
    }
}

/// Writes into stdout (`special` None) or a special file, opened for writing as it is.
fn write_direct(path: &Path, special: Option<&Path>, source: Source) -> Result<(), FileError> {
    let res = (|| {
        let file = match special {
            Some(p) => std::fs::OpenOptions::new().write(true).open(p)?,
            None => stdout_file()?,
        };
        let mut f = BufWriter::with_capacity(1 << 20, file);
        write_source(&mut f, source)?;
        f.flush()
    })();
    res.map_err(|e| ferr(path, format!("cannot write: {e}")))
}

/// Standard output as a `File` (the encoders write to one).
#[cfg(unix)]
fn stdout_file() -> std::io::Result<File> {
    use std::os::fd::AsFd as _;
    Ok(File::from(std::io::stdout().as_fd().try_clone_to_owned()?))
}

#[cfg(windows)]
fn stdout_file() -> std::io::Result<File> {
    use std::os::windows::io::AsHandle as _;
    Ok(File::from(
        std::io::stdout().as_handle().try_clone_to_owned()?,
    ))
}

#[cfg(not(any(unix, windows)))]
fn stdout_file() -> std::io::Result<File> {
    Err(std::io::Error::new(
        std::io::ErrorKind::Unsupported,
        "`-` (stdout) is not supported on this platform",
    ))
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_owned(),
        _ => PathBuf::from("."),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Tone;

    /// The streamed PNG decodes to exactly [`Image::to_8bit`]'s bytes, for every tone map,
    /// on an image whose height is not a multiple of the band and whose values cover
    /// below 0, within, above 1, and non-finite.
    #[test]
    fn streamed_png_decodes_to_the_8bit_image() {
        let (w, h) = (37u32, 2 * PNG_ROWS_PER_BAND as u32 + 5);
        let pixels = (0..w * h)
            .map(|i| {
                let t = i as f32 * 0.013;
                match i % 97 {
                    0 => [f32::NAN, f32::INFINITY, -1.0],
                    _ => [t.sin() * 1.4, (t * 0.7).cos(), (i % 7) as f32 * 0.2 - 0.1],
                }
            })
            .collect();
        let im = Image {
            width: w,
            height: h,
            pixels,
        };
        for tone in [
            Tone::Clamp,
            Tone::Normalize,
            Tone::Exposure { exposure: 0.6 },
        ] {
            let mut bytes = Vec::new();
            write_png(&mut bytes, &im, tone, PngEncoding::Linear).expect("in memory");
            let decoded = image::load_from_memory(&bytes).expect("a PNG").to_rgb8();
            assert_eq!((decoded.width(), decoded.height()), (w, h));
            let want: Vec<u8> = im.to_8bit(tone).into_iter().flatten().collect();
            assert_eq!(decoded.as_raw(), &want, "{tone:?}");
            // the same pixels as the whole-image encoder
            let whole =
                image::load_from_memory(&encode_png(w, h, &im.to_8bit(tone), PngEncoding::Linear))
                    .expect("a PNG")
                    .to_rgb8();
            assert_eq!(decoded, whole);
            // the sRGB preview: every byte `round(255·OETF(clamp(s·I)))`, computed here
            // directly from the formula (the writer goes through thresholds)
            let mut bytes = Vec::new();
            write_png(&mut bytes, &im, tone, PngEncoding::Srgb).expect("in memory");
            let decoded = image::load_from_memory(&bytes).expect("a PNG").to_rgb8();
            let s = im.tone_scale(tone);
            let want: Vec<u8> = im
                .pixels
                .iter()
                .flatten()
                .map(|&v| {
                    let c = if v * s > 0.0 { (v * s).min(1.0) } else { 0.0 };
                    (crate::metrics::flip::srgb_encode(c) * 255.0).round() as u8
                })
                .collect();
            assert_eq!(decoded.as_raw(), &want, "sRGB, {tone:?}");
        }
    }
}
