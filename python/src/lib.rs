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

mod images;

use refshade::image::{Aovs, Image};
use refshade::scene::Scene;
use refshade::scene::gltf::CameraChoice;

// the same allocator as the command line, so that a call costs what the CLI's render does
#[global_allocator]
static GLOBAL: refshade::alloc::Allocator = refshade::alloc::Allocator;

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
    /// Shared with a call running in the background (see [`interruptible`]).
    inner: std::sync::Arc<Scene>,
    /// The scene file's text, where there is one (a file, text, a dict, a conversion).
    text: Option<String>,
    /// Meshes from arrays, by the `mesh` key the text gives them.
    arrays: Vec<(String, refshade::geometry::SourceMesh)>,
}

/// The prefix of the `mesh` keys that name meshes from arrays.
const ARRAY_KEY: &str = "<array ";

/// A mesh from NumPy arrays: vertices N×3 (finite), faces M×3 (indices below N), normals N×3.
fn array_mesh(
    field: &str,
    vertices: numpy::PyReadonlyArray2<f64>,
    faces: numpy::PyReadonlyArray2<i64>,
    normals: Option<numpy::PyReadonlyArray2<f64>>,
) -> PyResult<refshade::geometry::SourceMesh> {
    use refshade::geometry::SourceMesh;
    let bad = |m: String| SceneError::new_err(format!("<dict>: {field}: {m}"));
    let rows3 = |a: &numpy::ndarray::ArrayView2<f64>, what: &str| -> PyResult<Vec<glam::DVec3>> {
        if a.ncols() != 3 {
            return Err(bad(format!("{what} must be N×3, not N×{}", a.ncols())));
        }
        let v: Vec<glam::DVec3> = a
            .rows()
            .into_iter()
            .map(|r| glam::DVec3::new(r[0], r[1], r[2]))
            .collect();
        if let Some(i) = v.iter().position(|p| !p.is_finite()) {
            return Err(bad(format!("{what} row {i} is not finite: {}", v[i])));
        }
        Ok(v)
    };
    let positions = rows3(&vertices.as_array(), "vertices")?;
    let f = faces.as_array();
    if f.ncols() != 3 {
        return Err(bad(format!("faces must be M×3, not M×{}", f.ncols())));
    }
    let n = positions.len() as i64;
    let mut triangles = Vec::with_capacity(f.nrows());
    for (k, r) in f.rows().into_iter().enumerate() {
        if let Some(i) = r.iter().find(|&&i| i < 0 || i >= n) {
            return Err(bad(format!(
                "face {k} has vertex {i}; there are {n} vertices"
            )));
        }
        triangles.push([r[0] as u32, r[1] as u32, r[2] as u32]);
    }
    let normals = match normals {
        Some(a) => {
            let v = rows3(&a.as_array(), "normals")?;
            if v.len() != positions.len() {
                return Err(bad(format!(
                    "{} normals for {} vertices",
                    v.len(),
                    positions.len()
                )));
            }
            Some(v)
        }
        None => None,
    };
    Ok(SourceMesh {
        material_ids: vec![0; triangles.len()],
        positions,
        normals,
        triangles,
        normal_triangles: None,
    })
}

/// Parses scene text with the array meshes in memory.
fn parse_with_arrays(
    text: &str,
    name: &str,
    dir: &std::path::Path,
    arrays: &[(String, refshade::geometry::SourceMesh)],
) -> Result<Scene, refshade::scene::SceneError> {
    use refshade::scene::load::{MemoryMesh, MeshMap};
    let mut map = MeshMap::new();
    for (key, mesh) in arrays {
        map.insert(
            key.clone(),
            MemoryMesh {
                mesh: mesh.clone(),
                source: refshade::scene::ObjectSource::File(PathBuf::from(key)),
                materials: vec![None],
            },
        );
    }
    Scene::parse_with_meshes(text, name, dir, &map)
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
        let text = match &inner.generated {
            Some(t) => Some(t.clone()),
            None => std::fs::read_to_string(&path).ok(),
        };
        Ok(PyScene {
            inner: inner.into(),
            text,
            arrays: Vec::new(),
        })
    }

    /// A scene from the scene format's tables as JSON text (the Python side's `from_dict`),
    /// objects with `vertices`/`faces`/`normals` arrays given by position in `meshes`.
    #[staticmethod]
    #[pyo3(signature = (json, meshes, directory=PathBuf::from(".")))]
    #[allow(clippy::type_complexity)]
    fn _from_json(
        json: &str,
        meshes: Vec<(
            String,
            numpy::PyReadonlyArray2<f64>,
            numpy::PyReadonlyArray2<i64>,
            Option<numpy::PyReadonlyArray2<f64>>,
        )>,
        directory: PathBuf,
    ) -> PyResult<PyScene> {
        let value: serde_json::Value = serde_json::from_str(json).map_err(value_error)?;
        let table = toml::Value::try_from(value)
            .map_err(|e| SceneError::new_err(format!("<dict>: {e}")))?;
        let text =
            toml::to_string(&table).map_err(|e| SceneError::new_err(format!("<dict>: {e}")))?;
        let mut arrays = Vec::new();
        for (i, (field, v, f, n)) in meshes.into_iter().enumerate() {
            arrays.push((format!("{ARRAY_KEY}{i}>"), array_mesh(&field, v, f, n)?));
        }
        // a dict has no lines: the error names the field's path alone
        let inner = parse_with_arrays(&text, "<dict>", &directory, &arrays).map_err(|mut e| {
            e.line = None;
            scene_error(e)
        })?;
        Ok(PyScene {
            inner: inner.into(),
            text: Some(text),
            arrays,
        })
    }

    /// The scene as a scene file's text. With meshes from arrays, `path` is needed: they
    /// are written as OBJ files in `STEM-meshes/` beside it, and the text written to `path`
    /// names them (rendering that file from the CLI gives the same image).
    #[pyo3(signature = (path=None))]
    fn to_toml(&self, py: Python<'_>, path: Option<PathBuf>) -> PyResult<String> {
        let Some(text) = &self.text else {
            return Err(value_error("this scene has no text form"));
        };
        let Some(path) = path else {
            if !self.arrays.is_empty() {
                return Err(value_error(
                    "the scene has meshes from arrays: give a path, and they are written as \
                     OBJ files beside it",
                ));
            }
            return Ok(text.clone());
        };
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into());
        let dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("."));
        let mut out_text = text.clone();
        let mut out = refshade::image::io::OutputSet::new(Vec::new());
        let os =
            |e: refshade::image::io::FileError| pyo3::exceptions::PyOSError::new_err(e.to_string());
        for (i, (key, mesh)) in self.arrays.iter().enumerate() {
            let rel = format!("{stem}-meshes/array{i}.obj");
            out_text = out_text.replace(&format!("\"{key}\""), &format!("{:?}", rel));
            std::fs::create_dir_all(dir.join(format!("{stem}-meshes")))?;
            let obj = refshade::geometry::obj::write_source(mesh, "refshade: a mesh from arrays");
            out.add(&dir.join(rel), obj.into_bytes()).map_err(os)?;
        }
        out.add(&path, out_text.clone().into_bytes()).map_err(os)?;
        py.detach(|| out.commit()).map_err(os)?;
        Ok(out_text)
    }

    /// A scene from the text of a scene file (`name` in messages; mesh paths relative to
    /// `directory`).
    #[staticmethod]
    #[pyo3(signature = (text, directory=PathBuf::from("."), name="<toml>".to_string()))]
    fn from_toml(text: &str, directory: PathBuf, name: String) -> PyResult<PyScene> {
        let inner = Scene::parse(text, &name, &directory).map_err(scene_error)?;
        Ok(PyScene {
            inner: inner.into(),
            text: Some(text.to_string()),
            arrays: Vec::new(),
        })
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

/// How a frame was made, for its JSON record.
struct Made {
    path: refshade::summary::Path,
    counts: refshade::summary::Counts,
    precision: &'static str,
    threads: usize,
    build_s: f64,
    /// The reference's BVH build within `build_s` (the CLI's `timings.bvh_build_s`).
    bvh_build_s: Option<f64>,
    render_s: f64,
    plan: refshade::shading::Plan,
}

/// What a frame function returns to the Python side, which makes it a `Frame`: the arrays,
/// and the record `refshade render --json` writes (no load or write time: this call did
/// neither; no outputs).
fn frame_dict<'py>(
    py: Python<'py>,
    scene: &Scene,
    image: Image,
    aovs: Option<Aovs>,
    made: Made,
) -> PyResult<Bound<'py, PyDict>> {
    use refshade::summary::{self, RenderSummary, SceneInfo, Timings};
    let (w, h) = (scene.render.width, scene.render.height);
    let record = RenderSummary {
        refshade_version: env!("CARGO_PKG_VERSION"),
        scene: SceneInfo::of(scene),
        path: made.path,
        render: scene.render,
        camera: scene.camera,
        precision: made.precision,
        adapter: None,
        threads: made.threads,
        image_size: [w, h],
        objects: summary::objects(scene),
        lights: scene.lights.len(),
        light_samples: scene.lights.iter().map(|l| l.sample_count()).sum(),
        plan: made.plan,
        counts: made.counts,
        timings: Timings {
            build_s: made.build_s,
            bvh_build_s: made.bvh_build_s,
            render_s: made.render_s,
            ..Timings::default()
        },
        image_sha256: image.checksum(),
        outputs: Vec::new(),
        warnings: scene.warnings.clone(),
    };
    let d = PyDict::new(py);
    d.set_item(
        "summary",
        serde_json::to_string(&record).map_err(value_error)?,
    )?;
    d.set_item("image", image_array(py, image)?)?;
    match aovs {
        Some(a) => d.set_item("aov", aov_dict(py, a, w, h)?)?,
        None => d.set_item("aov", py.None())?,
    }
    d.set_item(
        "tone",
        serde_json::to_string(&scene.render.tone).map_err(value_error)?,
    )?;
    Ok(d)
}

/// Runs `work` on a thread of its own while this one, without the GIL, waits for it and
/// every 50 ms lets Python handle its signals: Ctrl-C raises `KeyboardInterrupt` at once
/// (the abandoned work finishes in the background and its result is dropped; it writes
/// nothing). A panic becomes a Python exception, never a crash.
fn interruptible<T: Send + 'static>(
    py: Python<'_>,
    work: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    use std::sync::mpsc::RecvTimeoutError;
    let (tx, rx) = std::sync::mpsc::channel();
    let rx = std::sync::Mutex::new(rx);
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(work));
        let _ = tx.send(r);
    });
    loop {
        let wait = || {
            rx.lock()
                .expect("only this thread waits")
                .recv_timeout(std::time::Duration::from_millis(50))
        };
        match py.detach(wait) {
            Ok(Ok(v)) => return Ok(v),
            Ok(Err(panic)) => {
                let what = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                return Err(pyo3::exceptions::PyRuntimeError::new_err(format!(
                    "refshade failed (a bug; please report it): {what}"
                )));
            }
            Err(RecvTimeoutError::Timeout) => py.check_signals()?,
            Err(RecvTimeoutError::Disconnected) => {
                return Err(pyo3::exceptions::PyRuntimeError::new_err(
                    "refshade's worker ended without a result",
                ));
            }
        }
    }
}

/// The scene with the call's size (a copy only when the size changes).
fn sized(
    scene: &std::sync::Arc<Scene>,
    width: Option<u32>,
    height: Option<u32>,
) -> PyResult<std::sync::Arc<Scene>> {
    let r = &scene.render;
    if width.is_none_or(|w| w == r.width) && height.is_none_or(|h| h == r.height) {
        return Ok(scene.clone());
    }
    let mut s = (**scene).clone();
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
    Ok(s.into())
}

/// The scene with the call's `shading` and `interpolation` (a copy only when they change).
fn interpolated(
    mut s: std::sync::Arc<Scene>,
    shading: Option<&str>,
    interpolation: Option<&str>,
) -> PyResult<std::sync::Arc<Scene>> {
    use refshade::scene::{Interpolation, ShadingMode, keyword};
    if let Some(m) = shading {
        let m: ShadingMode = keyword("shading", m).map_err(value_error)?;
        if m != s.render.shading {
            std::sync::Arc::make_mut(&mut s).render.shading = m;
        }
    }
    if let Some(i) = interpolation {
        let i: Interpolation = keyword("interpolation", i).map_err(value_error)?;
        if i != s.render.interpolation {
            std::sync::Arc::make_mut(&mut s).render.interpolation = i;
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
    if let Some(n) = spp.filter(|&n| n != s.render.spp) {
        if n == 0 || n > refshade::scene::load::MAX_SPP {
            return Err(value_error(format!(
                "spp {n} is outside 1..={}",
                refshade::scene::load::MAX_SPP
            )));
        }
        std::sync::Arc::make_mut(&mut s).render.spp = n;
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
    let job = s.clone();
    let threads = workers.current_num_threads();
    let out = interruptible(py, move || {
        workers.install(|| refshade::raycast::render_truth(&job, &opt, truth))
    })?
    .map_err(value_error)?;
    let made = Made {
        path: refshade::summary::Path::RayCast {
            space: Space::View,
            truth,
        },
        counts: refshade::summary::Counts::RayCast(out.counts),
        precision: match precision {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        },
        threads,
        build_s: out.build_s,
        bvh_build_s: Some(out.bvh_build_s),
        render_s: out.render_s,
        plan: out.plan,
    };
    frame_dict(py, &s, out.image, out.aovs, made)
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
    let s = interpolated(sized(&scene.inner, width, height)?, shading, interpolation)?;
    let workers = pool(threads)?;
    let opt = refshade::raster::RasterOptions {
        aovs: aov,
        progress: false,
        ..refshade::raster::RasterOptions::of(&s)
    };
    let job = s.clone();
    let threads = workers.current_num_threads();
    let out = interruptible(py, move || {
        workers.install(|| refshade::raster::render(&job, &opt))
    })?;
    let made = Made {
        path: refshade::summary::Path::Raster {
            shading: s.render.shading,
            interpolation: s.render.interpolation,
        },
        counts: refshade::summary::Counts::Raster(out.counts),
        precision: "f32",
        threads,
        build_s: out.build_s,
        bvh_build_s: None,
        render_s: out.render_s,
        plan: out.plan,
    };
    frame_dict(py, &s, out.image, out.aovs, made)
}

/// A frame through the GPU's own pipeline (wgpu: Vulkan, Metal, DX12 or GL), with the
/// same outputs as `raster`; `adapter` a substring of the adapter's name.
#[pyfunction]
#[pyo3(signature = (scene, shading=None, interpolation=None, width=None, height=None, adapter=None, backend=None, aov=true))]
#[allow(clippy::too_many_arguments)]
fn gpu<'py>(
    py: Python<'py>,
    scene: &PyScene,
    shading: Option<&str>,
    interpolation: Option<&str>,
    width: Option<u32>,
    height: Option<u32>,
    adapter: Option<String>,
    backend: Option<&str>,
    aov: bool,
) -> PyResult<Bound<'py, PyDict>> {
    use refshade::gpu::{AdapterFilter, BackendChoice, Gpu, GpuOptions};
    let s = interpolated(sized(&scene.inner, width, height)?, shading, interpolation)?;
    let backend = match backend {
        None => None,
        Some("vulkan") => Some(BackendChoice::Vulkan),
        Some("gl") => Some(BackendChoice::Gl),
        Some("metal") => Some(BackendChoice::Metal),
        Some("dx12") => Some(BackendChoice::Dx12),
        Some(b) => {
            return Err(value_error(format!(
                "backend {b:?}: \"vulkan\", \"gl\", \"metal\" or \"dx12\""
            )));
        }
    };
    let filter = AdapterFilter {
        name: adapter,
        backend,
    };
    let job = s.clone();
    let (out, adapter) = interruptible(py, move || {
        let device = Gpu::open(&filter)?;
        let opt = GpuOptions {
            aovs: aov,
            ..GpuOptions::of(&job)
        };
        let out = refshade::gpu::render(&device, &job, &opt)?;
        Ok::<_, refshade::gpu::GpuError>((out, device.adapter.clone()))
    })?
    .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    let made = Made {
        path: refshade::summary::Path::Gpu {
            shading: s.render.shading,
            interpolation: s.render.interpolation,
        },
        counts: refshade::summary::Counts::Gpu(out.counts),
        precision: "f32",
        threads: rayon::current_num_threads(),
        build_s: out.build_s,
        bvh_build_s: None,
        render_s: out.render_s,
        plan: out.plan,
    };
    let d = frame_dict(py, &s, out.image, out.aovs, made)?;
    d.set_item(
        "adapter",
        serde_json::to_string(&adapter).map_err(value_error)?,
    )?;
    Ok(d)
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

/// An AOV dict (as a frame's `aov`) back into refshade's buffers (copied), each array
/// checked against the image's size.
fn aovs_of(d: &Bound<'_, PyDict>, w: u32, h: u32) -> PyResult<Aovs> {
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
fn compare<'py>(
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
        let map = heatmap.then(|| {
            let maps = refshade::report::heatmaps::heatmaps(&c);
            let pics: Vec<_> = maps.into_iter().map(|m| m.picture).collect();
            refshade::image::heatmap::side_by_side(&pics)
        });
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

/// Writes a frame's AOVs as `refshade render --aov DIR` does (the folder created if
/// missing; every file written atomically), compressed as `--exr-compression` says.
#[pyfunction]
#[pyo3(signature = (aov, width, height, dir, compression="zip"))]
fn save_aovs(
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
#[pyo3(signature = (image, tone, png=None, exr=None, compression="zip"))]
fn save(
    py: Python<'_>,
    image: PyReadonlyArray3<f32>,
    tone: &str,
    png: Option<PathBuf>,
    exr: Option<PathBuf>,
    compression: &str,
) -> PyResult<()> {
    let im = image_of(&image)?;
    let tone = tone_of(tone)?;
    let compression = compression_of(compression)?;
    py.detach(|| {
        let out = refshade::image::io::OutputSet::new(Vec::new());
        // the CLI's writers, so the same frame gives the same bytes
        let mut pending: Vec<_> = png
            .iter()
            .map(|p| refshade::image::io::pending_png(p, &im, tone))
            .collect();
        pending.extend(
            exr.iter()
                .map(|p| refshade::image::io::pending_rgb_exr(p, &im, compression)),
        );
        out.commit_with(pending)
    })
    .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))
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

#[pymodule]
fn _refshade(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add_class::<PyScene>()?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(raster, m)?)?;
    m.add_function(wrap_pyfunction!(gpu, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(save, m)?)?;
    m.add_function(wrap_pyfunction!(save_aovs, m)?)?;
    m.add_function(wrap_pyfunction!(images::image_from_array, m)?)?;
    m.add_function(wrap_pyfunction!(images::read_image, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
