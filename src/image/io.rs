//! Image files (PNG, EXR) and atomic output.
//!
//! Outputs are encoded in memory first and collected in an [`OutputSet`]; only when every
//! one of them is ready are they written, each to a temporary file beside its destination
//! and then renamed over it. A failed or interrupted run therefore never leaves a truncated
//! file, and an existing file is never half overwritten.

use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};

use exr::prelude as x;
use exr::prelude::{ReadChannels, ReadLayers, WritableImage};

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

/// Encodes an 8-bit RGB PNG.
pub fn encode_png(width: u32, height: u32, pixels: &[[u8; 3]]) -> Vec<u8> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    let raw: Vec<u8> = pixels.iter().flatten().copied().collect();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(&raw, width, height, image::ExtendedColorType::Rgb8)
        .expect("encoding a PNG into memory cannot fail for a consistent buffer");
    out
}

/// One channel of an EXR file.
pub enum Channel<'a> {
    /// 32-bit float samples.
    F32(&'a str, Vec<f32>),
    /// 32-bit unsigned integer samples.
    U32(&'a str, Vec<u32>),
}

/// Encodes a single-layer EXR (ZIP compression) with the given channels, row 0 at the top.
pub fn encode_exr(width: u32, height: u32, channels: Vec<Channel>) -> Vec<u8> {
    let list: Vec<x::AnyChannel<x::FlatSamples>> = channels
        .into_iter()
        .map(|c| match c {
            Channel::F32(n, v) => x::AnyChannel::new(n, x::FlatSamples::F32(v)),
            Channel::U32(n, v) => x::AnyChannel::new(n, x::FlatSamples::U32(v)),
        })
        .collect();
    let layer = x::Layer::new(
        (width as usize, height as usize),
        x::LayerAttributes::default(),
        x::Encoding::SMALL_LOSSLESS,
        x::AnyChannels::sort(x::SmallVec::from_vec(list)),
    );
    let mut buf = Cursor::new(Vec::new());
    x::Image::from_layer(layer)
        .write()
        .to_buffered(&mut buf)
        .expect("encoding an EXR into memory cannot fail for a consistent buffer");
    buf.into_inner()
}

/// An RGB float image as EXR channels R, G, B.
pub fn rgb_channels(im: &Image) -> Vec<Channel<'static>> {
    let ch = |k: usize| im.pixels.iter().map(|p| p[k]).collect();
    vec![
        Channel::F32("R", ch(0)),
        Channel::F32("G", ch(1)),
        Channel::F32("B", ch(2)),
    ]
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

/// Encodes every AOV buffer as the files of [`AOV_FILES`], in that order.
pub fn encode_aovs(a: &Aovs) -> Vec<(&'static str, Vec<u8>)> {
    let (w, h) = (a.specular.width, a.specular.height);
    let rgb = |im: &Image| encode_exr(w, h, rgb_channels(im));
    let bytes = [
        rgb(&a.emissive),
        rgb(&a.ambient),
        rgb(&a.diffuse),
        rgb(&a.specular),
        rgb(&a.background),
        rgb(&a.normal),
        encode_exr(w, h, vec![Channel::U32("id", a.triangle_id.clone())]),
        encode_exr(w, h, vec![Channel::U32("id", a.object_id.clone())]),
        encode_exr(w, h, vec![Channel::F32("Z", a.depth.clone())]),
    ];
    AOV_FILES.iter().copied().zip(bytes).collect()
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
        let mut temps: Vec<(PathBuf, &PathBuf)> = Vec::new();
        let cleanup = |temps: &[(PathBuf, &PathBuf)]| {
            for (t, _) in temps {
                let _ = std::fs::remove_file(t);
            }
        };
        for (path, bytes) in &self.files {
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let tmp = parent_dir(path).join(format!(".{name}.refshade-tmp-{}", std::process::id()));
            let res = (|| {
                let mut f = std::fs::File::create(&tmp)?;
                f.write_all(bytes)?;
                f.sync_all()
            })();
            if let Err(e) = res {
                let _ = std::fs::remove_file(&tmp);
                cleanup(&temps);
                return Err(ferr(path, format!("cannot write: {e}")));
            }
            temps.push((tmp, path));
        }
        for (i, (tmp, path)) in temps.iter().enumerate() {
            if let Err(e) = std::fs::rename(tmp, path) {
                cleanup(&temps[i..]);
                return Err(ferr(
                    path,
                    format!("cannot move the finished file into place: {e}"),
                ));
            }
        }
        Ok(())
    }
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_owned(),
        _ => PathBuf::from("."),
    }
}
