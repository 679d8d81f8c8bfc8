//! `compare`: every measure of `refshade compare` on two float images and their AOVs.

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use refshade::image::{Aovs, Image};

use crate::{interruptible, value_error};

/// An `H×W×3` float32 array as an image (copied).
pub(crate) fn image_of(a: &PyReadonlyArray3<f32>) -> PyResult<Image> {
    let shape = a.shape();
    if shape[2] != 3 {
        return Err(value_error(format!(
            "an image is H×W×3; this array is {}×{}×{}",
            shape[0], shape[1], shape[2]
        )));
    }
    let (h, w) = (shape[0] as u32, shape[1] as u32);
    let flat: Vec<f32> = a.as_array().iter().copied().collect();
    let pixels = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    Ok(Image {
        width: w,
        height: h,
        pixels,
    })
}

/// An AOV dict (as a frame's `aov`) back into refshade's buffers (copied), each array
/// checked against the image's size.
pub(crate) fn aovs_of(d: &Bound<'_, PyDict>, w: u32, h: u32) -> PyResult<Aovs> {
    let get = |k: &str| -> PyResult<Bound<'_, PyAny>> {
        d.get_item(k)?
            .ok_or_else(|| value_error(format!("the AOV dict has no {k:?}")))
    };
    let rgb = |k: &str| -> PyResult<Image> {
        let a: PyReadonlyArray3<f32> = get(k)?
            .extract()
            .map_err(|_| value_error(format!("aov[{k:?}] must be an H×W×3 float32 array")))?;
        let im = image_of(&a)?;
        if (im.width, im.height) != (w, h) {
            return Err(value_error(format!(
                "aov[{k:?}] is {}×{}, the image {w}×{h}",
                im.width, im.height
            )));
        }
        Ok(im)
    };
    fn plane<T: numpy::Element + Copy>(
        a: Bound<'_, PyAny>,
        k: &str,
        w: u32,
        h: u32,
    ) -> PyResult<Vec<T>> {
        let a: numpy::PyReadonlyArray2<T> = a
            .extract()
            .map_err(|_| value_error(format!("aov[{k:?}] must be an H×W array of its type")))?;
        if a.shape() != [h as usize, w as usize] {
            return Err(value_error(format!("aov[{k:?}] is not {h}×{w}")));
        }
        Ok(a.as_array().iter().copied().collect())
    }
    Ok(Aovs {
        emissive: rgb("emissive")?,
        ambient: rgb("ambient")?,
        diffuse: rgb("diffuse")?,
        specular: rgb("specular")?,
        background: rgb("background")?,
        normal: rgb("normal")?,
        triangle_id: plane::<u32>(get("triangle_id")?, "triangle_id", w, h)?,
        object_id: plane::<u32>(get("object_id")?, "object_id", w, h)?,
        depth: plane::<f32>(get("depth")?, "depth", w, h)?,
    })
}

/// Every measure of `refshade compare` on two float images (`H×W×3`, linear), as its
/// JSON's `comparison` (text: the Python side parses it).
#[pyfunction]
#[pyo3(signature = (test, reference, test_aov=None, ref_aov=None, ppd=67.0, exposure=1.0, heatmap=false, fail_above=Vec::new()))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn compare<'py>(
    py: Python<'py>,
    test: PyReadonlyArray3<f32>,
    reference: PyReadonlyArray3<f32>,
    test_aov: Option<Bound<'py, PyDict>>,
    ref_aov: Option<Bound<'py, PyDict>>,
    ppd: f64,
    exposure: f64,
    heatmap: bool,
    fail_above: Vec<String>,
) -> PyResult<(String, Option<Bound<'py, PyAny>>, Vec<String>)> {
    // `METRIC=VALUE` limits, checked as `refshade compare --fail-above` checks them (a
    // figure the given AOVs cannot make is refused)
    let have = refshade::metrics::pair::have(test_aov.is_some(), ref_aov.is_some());
    let limits = fail_above
        .iter()
        .map(|spec| refshade::metrics::named::parse_limit(spec, "fail_above", have))
        .collect::<Result<Vec<_>, _>>()
        .map_err(value_error)?;
    if !(ppd.is_finite() && ppd > 0.0) {
        return Err(value_error(format!("ppd {ppd} must be finite and > 0")));
    }
    if !(exposure.is_finite() && exposure > 0.0) {
        return Err(value_error(format!(
            "exposure {exposure} must be finite and > 0"
        )));
    }
    let (t, r) = (image_of(&test)?, image_of(&reference)?);
    let ta = test_aov
        .map(|d| aovs_of(&d, t.width, t.height))
        .transpose()?;
    let ra = ref_aov
        .map(|d| aovs_of(&d, r.width, r.height))
        .transpose()?;
    let (c, map) = interruptible(py, move || {
        let inputs = refshade::metrics::CompareInputs {
            test_aovs: ta.as_ref(),
            reference_aovs: ra.as_ref(),
            test_lambert: None,
            display_scale: exposure as f32,
            ppd,
            kink_threshold: refshade::metrics::mach::DEFAULT_KINK_THRESHOLD,
        };
        let c = refshade::metrics::compare(&t, &r, &inputs)?;
        // the picture `refshade compare --heatmap` writes: the maps side by side
        let map = heatmap.then(|| refshade::report::heatmaps::panels(&c));
        Ok::<_, refshade::metrics::CompareError>((c, map))
    })?
    .map_err(value_error)?;
    let failed = refshade::metrics::named::failures(&c, &limits);
    let json = serde_json::to_string(&c).map_err(value_error)?;
    let map = match map {
        Some(p) => {
            let flat: Vec<u8> = p.pixels.into_iter().flatten().collect();
            Some(
                PyArray1::from_vec(py, flat)
                    .reshape([p.height as usize, p.width as usize, 3])?
                    .into_any(),
            )
        }
        None => None,
    };
    Ok((json, map, failed))
}
