//! refshade's Python extension (`refshade._refshade`): scenes, the reference, the rasterizer
//! and the comparison measures, with frames handed to NumPy. The Python package
//! (`pysrc/refshade/__init__.py`) wraps these functions in its `Frame` and keyword
//! arguments; every rendering and measuring call here releases the GIL.

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyFileNotFoundError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use refshade::image::{Aovs, Image};
use refshade::scene::Scene;
use refshade::scene::gltf::CameraChoice;

// the same allocator as the command line, so that a call costs what the CLI's render does
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

create_exception!(
    _refshade,
    SceneError,
    PyValueError,
    "A scene that cannot be loaded; the message names the file, line and field."
);

fn scene_error(e: refshade::scene::SceneError) -> PyErr {
    SceneError::new_err(e.to_string())
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A loaded, validated scene (the scene format, a bare OBJ, or a glTF file).
#[pyclass(name = "Scene", module = "refshade", frozen)]
struct PyScene {
    inner: Scene,
}

#[pymethods]
impl PyScene {
    /// Loads a scene file, an OBJ (a bare mesh) or a glTF file (`camera`: its index, its or
    /// its node's name, or "frame").
    #[staticmethod]
    #[pyo3(signature = (path, camera=None))]
    fn load(py: Python<'_>, path: PathBuf, camera: Option<String>) -> PyResult<PyScene> {
        if !path.exists() {
            return Err(PyFileNotFoundError::new_err(format!(
                "{}: no such file",
                path.display()
            )));
        }
        let choice = camera
            .as_deref()
            .map(CameraChoice::parse)
            .unwrap_or_default();
        let inner = py
            .detach(|| Scene::open(&path, &choice))
            .map_err(scene_error)?;
        Ok(PyScene { inner })
    }

    /// A scene from the text of a scene file (`name` in messages; mesh paths relative to
    /// `directory`).
    #[staticmethod]
    #[pyo3(signature = (text, directory=PathBuf::from("."), name="<toml>".to_string()))]
    fn from_toml(text: &str, directory: PathBuf, name: String) -> PyResult<PyScene> {
        let inner = Scene::parse(text, &name, &directory).map_err(scene_error)?;
        Ok(PyScene { inner })
    }

    /// The scene file's text, where refshade made the scene (a bare mesh, a glTF file).
    #[getter]
    fn generated_toml(&self) -> Option<String> {
        self.inner.generated.clone()
    }

    /// Non-fatal problems found while loading.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.inner.warnings.clone()
    }

    /// `[render]`'s width and height.
    #[getter]
    fn size(&self) -> (u32, u32) {
        (self.inner.render.width, self.inner.render.height)
    }

    /// The total number of triangles.
    #[getter]
    fn triangle_count(&self) -> usize {
        self.inner.triangle_count()
    }

    /// The objects' names, in file order.
    #[getter]
    fn object_names(&self) -> Vec<String> {
        self.inner.objects.iter().map(|o| o.name.clone()).collect()
    }

    /// The SHA-256 of the scene's file (or text).
    #[getter]
    fn content_hash(&self) -> String {
        self.inner.content_hash.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "Scene({:?}, {} objects, {} triangles, {} lights)",
            self.inner.display_name,
            self.inner.objects.len(),
            self.inner.triangle_count(),
            self.inner.lights.len()
        )
    }
}

/// A pool of `threads` workers (None: every core).
fn pool(threads: Option<usize>) -> PyResult<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n == 0 {
            return Err(value_error("threads must be at least 1"));
        }
        b = b.num_threads(n);
    }
    b.build().map_err(value_error)
}

/// A float image as an `H×W×3` float32 array, its buffer handed over without a copy.
fn image_array<'py>(py: Python<'py>, im: Image) -> PyResult<Bound<'py, PyAny>> {
    let (w, h) = (im.width as usize, im.height as usize);
    let flat: Vec<f32> = bytemuck::allocation::try_cast_vec(im.pixels)
        .unwrap_or_else(|(_, v)| v.into_iter().flatten().collect());
    Ok(PyArray1::from_vec(py, flat).reshape([h, w, 3])?.into_any())
}

fn plane_array<'py, T: numpy::Element>(
    py: Python<'py>,
    v: Vec<T>,
    w: u32,
    h: u32,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, v)
        .reshape([h as usize, w as usize])?
        .into_any())
}

/// The AOVs as a dict of arrays (the names of `refshade render --aov`'s files).
fn aov_dict<'py>(py: Python<'py>, a: Aovs, w: u32, h: u32) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("emissive", image_array(py, a.emissive)?)?;
    d.set_item("ambient", image_array(py, a.ambient)?)?;
    d.set_item("diffuse", image_array(py, a.diffuse)?)?;
    d.set_item("specular", image_array(py, a.specular)?)?;
    d.set_item("background", image_array(py, a.background)?)?;
    d.set_item("normal", image_array(py, a.normal)?)?;
    d.set_item("triangle_id", plane_array(py, a.triangle_id, w, h)?)?;
    d.set_item("object_id", plane_array(py, a.object_id, w, h)?)?;
    d.set_item("depth", plane_array(py, a.depth, w, h)?)?;
    Ok(d)
}

/// What a frame function returns to the Python side, which makes it a `Frame`.
fn frame_dict<'py>(
    py: Python<'py>,
    scene: &Scene,
    image: Image,
    aovs: Option<Aovs>,
    counts: serde_json::Value,
    timings: serde_json::Value,
    renderer: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let (w, h) = (scene.render.width, scene.render.height);
    let d = PyDict::new(py);
    d.set_item("image_sha256", image.checksum())?;
    d.set_item("image", image_array(py, image)?)?;
    match aovs {
        Some(a) => d.set_item("aov", aov_dict(py, a, w, h)?)?,
        None => d.set_item("aov", py.None())?,
    }
    d.set_item("counts", counts.to_string())?;
    d.set_item("timings", timings.to_string())?;
    d.set_item("renderer", renderer)?;
    d.set_item(
        "tone",
        serde_json::to_string(&scene.render.tone).map_err(value_error)?,
    )?;
    d.set_item("warnings", scene.warnings.clone())?;
    Ok(d)
}

fn sized(scene: &Scene, width: Option<u32>, height: Option<u32>) -> PyResult<Scene> {
    let mut s = scene.clone();
    for (v, name, field) in [
        (width, "width", &mut s.render.width),
        (height, "height", &mut s.render.height),
    ] {
        if let Some(v) = v {
            if v == 0 || v > refshade::scene::load::MAX_SIDE {
                return Err(value_error(format!(
                    "{name} {v} is outside 1..={}",
                    refshade::scene::load::MAX_SIDE
                )));
            }
            *field = v;
        }
    }
    Ok(s)
}

/// The reference (ray-cast) frame of a scene.
#[pyfunction]
#[pyo3(signature = (scene, width=None, height=None, spp=None, precision="f64", truth="mesh", threads=None, aov=true))]
#[allow(clippy::too_many_arguments)]
fn render<'py>(
    py: Python<'py>,
    scene: &PyScene,
    width: Option<u32>,
    height: Option<u32>,
    spp: Option<u32>,
    precision: &str,
    truth: &str,
    threads: Option<usize>,
    aov: bool,
) -> PyResult<Bound<'py, PyDict>> {
    use refshade::raycast::{Precision, RayCastOptions, Space, Truth};
    let mut s = sized(&scene.inner, width, height)?;
    if let Some(n) = spp {
        if n == 0 || n > refshade::scene::load::MAX_SPP {
            return Err(value_error(format!(
                "spp {n} is outside 1..={}",
                refshade::scene::load::MAX_SPP
            )));
        }
        s.render.spp = n;
    }
    let precision = match precision {
        "f64" => Precision::F64,
        "f32" => Precision::F32,
        p => return Err(value_error(format!("precision {p:?}: \"f64\" or \"f32\""))),
    };
    let truth = match truth {
        "mesh" => Truth::Mesh,
        "analytic" => Truth::Analytic,
        t => {
            return Err(value_error(format!(
                "truth {t:?}: \"mesh\" or \"analytic\""
            )));
        }
    };
    let workers = pool(threads)?;
    let opt = RayCastOptions {
        aovs: aov,
        space: Space::View,
        progress: false,
        precision,
    };
    let out = py
        .detach(|| workers.install(|| refshade::raycast::render_truth(&s, &opt, truth)))
        .map_err(value_error)?;
    let counts = serde_json::to_value(out.counts).map_err(value_error)?;
    let timings = serde_json::json!({"build_s": out.build_s, "render_s": out.render_s});
    frame_dict(py, &s, out.image, out.aovs, counts, timings, "raycast")
}

/// A rasterized frame (flat, Gouraud or Phong shading; f32).
#[pyfunction]
#[pyo3(signature = (scene, shading=None, interpolation=None, width=None, height=None, threads=None, aov=true))]
#[allow(clippy::too_many_arguments)]
fn raster<'py>(
    py: Python<'py>,
    scene: &PyScene,
    shading: Option<&str>,
    interpolation: Option<&str>,
    width: Option<u32>,
    height: Option<u32>,
    threads: Option<usize>,
    aov: bool,
) -> PyResult<Bound<'py, PyDict>> {
    use refshade::scene::{Interpolation, ShadingMode};
    let mut s = sized(&scene.inner, width, height)?;
    if let Some(m) = shading {
        s.render.shading = match m {
            "flat" => ShadingMode::Flat,
            "gouraud" => ShadingMode::Gouraud,
            "phong" => ShadingMode::Phong,
            m => {
                return Err(value_error(format!(
                    "shading {m:?}: \"flat\", \"gouraud\" or \"phong\""
                )));
            }
        };
    }
    if let Some(i) = interpolation {
        s.render.interpolation = match i {
            "perspective" => Interpolation::Perspective,
            "screen" => Interpolation::Screen,
            i => {
                return Err(value_error(format!(
                    "interpolation {i:?}: \"perspective\" or \"screen\""
                )));
            }
        };
    }
    let workers = pool(threads)?;
    let opt = refshade::raster::RasterOptions {
        aovs: aov,
        progress: false,
        ..refshade::raster::RasterOptions::of(&s)
    };
    let out = py.detach(|| workers.install(|| refshade::raster::render(&s, &opt)));
    let counts = serde_json::to_value(out.counts).map_err(value_error)?;
    let timings = serde_json::json!({"build_s": out.build_s, "render_s": out.render_s});
    frame_dict(py, &s, out.image, out.aovs, counts, timings, "raster")
}

/// An `H×W×3` float32 array as an image (copied).
fn image_of(a: &PyReadonlyArray3<f32>) -> PyResult<Image> {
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

/// Every measure of `refshade compare` on two float images (`H×W×3`, linear), as its
/// JSON's `comparison` (text: the Python side parses it).
#[pyfunction]
#[pyo3(signature = (test, reference, ppd=67.0, exposure=1.0))]
fn compare(
    py: Python<'_>,
    test: PyReadonlyArray3<f32>,
    reference: PyReadonlyArray3<f32>,
    ppd: f64,
    exposure: f64,
) -> PyResult<String> {
    if !(ppd.is_finite() && ppd > 0.0) {
        return Err(value_error(format!("ppd {ppd} must be finite and > 0")));
    }
    if !(exposure.is_finite() && exposure > 0.0) {
        return Err(value_error(format!(
            "exposure {exposure} must be finite and > 0"
        )));
    }
    let (t, r) = (image_of(&test)?, image_of(&reference)?);
    let inputs = refshade::metrics::CompareInputs {
        test_aovs: None,
        reference_aovs: None,
        test_lambert: None,
        display_scale: exposure as f32,
        ppd,
        kink_threshold: refshade::metrics::mach::DEFAULT_KINK_THRESHOLD,
    };
    let c = py
        .detach(|| refshade::metrics::compare(&t, &r, &inputs))
        .map_err(value_error)?;
    serde_json::to_string(&c).map_err(value_error)
}

/// Writes a float image as refshade's PNG (8-bit after `tone`, JSON as in a frame) and/or
/// EXR, atomically (nothing is left half-written).
#[pyfunction]
#[pyo3(signature = (image, tone, png=None, exr=None))]
fn save(
    py: Python<'_>,
    image: PyReadonlyArray3<f32>,
    tone: &str,
    png: Option<PathBuf>,
    exr: Option<PathBuf>,
) -> PyResult<()> {
    let im = image_of(&image)?;
    let tone = tone_of(tone)?;
    py.detach(|| {
        let mut out = refshade::image::io::OutputSet::new(Vec::new());
        if let Some(p) = &png {
            out.add(
                p,
                refshade::image::io::encode_png(im.width, im.height, &im.to_8bit(tone)),
            )?;
        }
        if let Some(p) = &exr {
            out.add(p, refshade::image::io::encode_rgb_exr(&im))?;
        }
        out.commit()
    })
    .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))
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

#[pymodule]
fn _refshade(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add_class::<PyScene>()?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(raster, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(save, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
