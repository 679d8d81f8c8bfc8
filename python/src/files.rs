//! `save` and `save_aovs`: a frame's files, written as the command line writes them.

use std::path::PathBuf;

use numpy::PyReadonlyArray3;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::compare::{aovs_of, image_of};
use crate::value_error;

/// Writes a frame's AOVs as `refshade render --aov DIR` does (the folder created if
/// missing; every file written atomically), compressed as `--exr-compression` says.
#[pyfunction]
#[pyo3(signature = (aov, width, height, dir, compression="zip"))]
pub(crate) fn save_aovs(
    py: Python<'_>,
    aov: Bound<'_, PyDict>,
    width: u32,
    height: u32,
    dir: PathBuf,
    compression: &str,
) -> PyResult<()> {
    let a = aovs_of(&aov, width, height)?;
    let compression = compression_of(compression)?;
    py.detach(|| {
        if !dir.is_dir() {
            std::fs::create_dir_all(&dir).map_err(|e| refshade::image::io::FileError {
                path: dir.clone(),
                message: e.to_string(),
            })?;
        }
        let out = refshade::image::io::OutputSet::new(Vec::new());
        out.commit_with(refshade::image::io::pending_aovs(&dir, &a, compression))
    })
    .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))
}

/// Writes a float image as refshade's PNG (8-bit after `tone`, JSON as in a frame) and/or
/// EXR, atomically (nothing is left half-written).
#[pyfunction]
#[pyo3(signature = (image, tone, png=None, exr=None, compression="zip", png_encoding="linear"))]
pub(crate) fn save(
    py: Python<'_>,
    image: PyReadonlyArray3<f32>,
    tone: &str,
    png: Option<PathBuf>,
    exr: Option<PathBuf>,
    compression: &str,
    png_encoding: &str,
) -> PyResult<()> {
    let im = image_of(&image)?;
    let tone = tone_of(tone)?;
    let compression = compression_of(compression)?;
    let encoding = png_encoding_of(png_encoding)?;
    py.detach(|| {
        let out = refshade::image::io::OutputSet::new(Vec::new());
        // the CLI's writers, so the same frame gives the same bytes
        let mut pending: Vec<_> = png
            .iter()
            .map(|p| refshade::image::io::pending_png(p, &im, tone, encoding))
            .collect();
        pending.extend(
            exr.iter()
                .map(|p| refshade::image::io::pending_rgb_exr(p, &im, compression)),
        );
        out.commit_with(pending)
    })
    .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))
}

/// `"linear"` or `"srgb"`, the words of the CLI's `--png-encoding`.
fn png_encoding_of(name: &str) -> PyResult<refshade::image::io::PngEncoding> {
    use refshade::image::io::PngEncoding;
    Ok(match name {
        "linear" => PngEncoding::Linear,
        "srgb" => PngEncoding::Srgb,
        _ => {
            return Err(value_error(format!(
                "png_encoding {name:?}: expected \"linear\" or \"srgb\""
            )));
        }
    })
}

/// `"zip"` or `"none"`, the words of the CLI's `--exr-compression`.
fn compression_of(name: &str) -> PyResult<refshade::image::io::ExrCompression> {
    use refshade::image::io::ExrCompression;
    Ok(match name {
        "zip" => ExrCompression::Zip,
        "none" => ExrCompression::None,
        _ => {
            return Err(value_error(format!(
                "compression {name:?}: expected \"zip\" or \"none\""
            )));
        }
    })
}

fn tone_of(json: &str) -> PyResult<refshade::scene::Tone> {
    use refshade::scene::Tone;
    let v: serde_json::Value = serde_json::from_str(json).map_err(value_error)?;
    Ok(match v["tone"].as_str() {
        Some("clamp") => Tone::Clamp,
        Some("normalize") => Tone::Normalize,
        Some("exposure") => Tone::Exposure {
            exposure: v["exposure"].as_f64().unwrap_or(1.0),
        },
        _ => return Err(value_error(format!("tone {json}"))),
    })
}
