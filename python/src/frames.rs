//! The frame functions (`render`, `raster`, `gpu`): a scene's image and AOVs as NumPy
//! arrays, with the record `refshade render --json` writes.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use refshade::image::{Aovs, Image};
use refshade::scene::Scene;

use crate::scene::PyScene;
use crate::{interruptible, pool, value_error};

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
        simd: refshade::simd::path_name(),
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
        // the library leaves the cache off unless it is configured: what it did, if anything
        cache: refshade::cache::take_events(),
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
pub(crate) fn render<'py>(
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
pub(crate) fn raster<'py>(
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
pub(crate) fn gpu<'py>(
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
