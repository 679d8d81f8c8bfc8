//! Images into refshade: NumPy arrays and image files read exactly as `refshade compare`
//! reads a file (`refshade::image::input`): integers over `2^b − 1` and decoded by their
//! encoding, floats linear, a 4th channel's alpha composited over the background in linear
//! light (straight alpha, as a PNG's) or ignored, rows reversed by `flip_y`.

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use refshade::image::Image;
use refshade::image::input::{self, AlphaMode, Encoding, ReadOptions, Samples};

use crate::value_error;

/// The reading options from their Python spellings (the command line's words).
pub(crate) fn options(
    encoding: &str,
    alpha: &str,
    background: Option<[f32; 3]>,
    flip_y: bool,
) -> PyResult<ReadOptions> {
    let encoding: Encoding = refshade::scene::keyword("encoding", encoding).map_err(value_error)?;
    let alpha: AlphaMode = refshade::scene::keyword("alpha", alpha).map_err(value_error)?;
    let background = background.unwrap_or([0.0; 3]);
    if background.iter().any(|c| !c.is_finite() || *c < 0.0) {
        return Err(value_error(format!(
            "background {background:?}: three finite values ≥ 0 (linear RGB)"
        )));
    }
    Ok(ReadOptions {
        encoding,
        alpha,
        background,
        flip_y,
    })
}

/// An image as an `H×W×3` float32 array.
pub(crate) fn to_array<'py>(py: Python<'py>, im: Image) -> PyResult<Bound<'py, PyAny>> {
    let (h, w) = (im.height as usize, im.width as usize);
    let flat: Vec<f32> = im.pixels.into_iter().flatten().collect();
    Ok(PyArray1::from_vec(py, flat).reshape([h, w, 3])?.into_any())
}

/// An `H×W×3` or `H×W×4` array of uint8, uint16, float32 or float64, read as
/// [`input::from_samples`] says.
pub(crate) fn read_array(a: &Bound<'_, PyAny>, opt: &ReadOptions) -> PyResult<input::Input> {
    fn shape_of(s: &[usize]) -> PyResult<(u32, u32, u8)> {
        if s[2] != 3 && s[2] != 4 {
            return Err(value_error(format!(
                "an image is H x W x 3 (RGB) or H x W x 4 (RGBA); this array is {}x{}x{}",
                s[0], s[1], s[2]
            )));
        }
        let side = |n: usize| {
            u32::try_from(n).map_err(|_| value_error(format!("a side of {n} pixels is too large")))
        };
        Ok((side(s[1])?, side(s[0])?, s[2] as u8))
    }
    let read = |w, h, c, s: Samples| input::from_samples(w, h, c, s, opt).map_err(value_error);
    if let Ok(x) = a.extract::<PyReadonlyArray3<u8>>() {
        let (w, h, c) = shape_of(x.shape())?;
        let v: Vec<u8> = x.as_array().iter().copied().collect();
        return read(w, h, c, Samples::U8(&v));
    }
    if let Ok(x) = a.extract::<PyReadonlyArray3<u16>>() {
        let (w, h, c) = shape_of(x.shape())?;
        let v: Vec<u16> = x.as_array().iter().copied().collect();
        return read(w, h, c, Samples::U16(&v));
    }
    if let Ok(x) = a.extract::<PyReadonlyArray3<f32>>() {
        let (w, h, c) = shape_of(x.shape())?;
        let v: Vec<f32> = x.as_array().iter().copied().collect();
        return read(w, h, c, Samples::F32(&v));
    }
    if let Ok(x) = a.extract::<PyReadonlyArray3<f64>>() {
        let (w, h, c) = shape_of(x.shape())?;
        let v: Vec<f32> = x.as_array().iter().map(|&v| v as f32).collect();
        return read(w, h, c, Samples::F32(&v));
    }
    Err(value_error(
        "an image is a 3-dimensional array of uint8, uint16, float32 or float64 (H x W x 3 or 4)",
    ))
}

/// An array read as `refshade compare` reads a file of the same samples: the `H×W×3`
/// float32 linear image and how it was read (JSON of `refshade::image::input::InputInfo`).
#[pyfunction]
#[pyo3(signature = (array, encoding="linear", alpha="over", background=None, flip_y=false))]
pub(crate) fn image_from_array<'py>(
    py: Python<'py>,
    array: Bound<'py, PyAny>,
    encoding: &str,
    alpha: &str,
    background: Option<[f32; 3]>,
    flip_y: bool,
) -> PyResult<(Bound<'py, PyAny>, String)> {
    let opt = options(encoding, alpha, background, flip_y)?;
    let im = read_array(&array, &opt)?;
    let info = serde_json::to_string(&im.info).map_err(value_error)?;
    Ok((to_array(py, im.image)?, info))
}

/// An image file read as `refshade compare` reads it (EXR, PFM, Radiance HDR, 8- and 16-bit
/// PNG, and what else the `image` crate reads): the linear image and how it was read.
#[pyfunction]
#[pyo3(signature = (path, encoding="linear", alpha="over", background=None, flip_y=false))]
pub(crate) fn read_image<'py>(
    py: Python<'py>,
    path: PathBuf,
    encoding: &str,
    alpha: &str,
    background: Option<[f32; 3]>,
    flip_y: bool,
) -> PyResult<(Bound<'py, PyAny>, String)> {
    let opt = options(encoding, alpha, background, flip_y)?;
    let im = py
        .detach(|| input::read(&path, &opt))
        .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))?;
    let info = serde_json::to_string(&im.info).map_err(value_error)?;
    Ok((to_array(py, im.image)?, info))
}
