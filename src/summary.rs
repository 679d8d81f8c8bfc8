//! The JSON record of a run: the scene, every effective setting, the plan, counts, timings.

use serde::Serialize;

use crate::raster::RasterCounts;
use crate::raycast::Space;
use crate::scene::{Camera, RenderSettings, Scene};
use crate::shading::Plan;

/// Which renderer made the image, and its settings.
#[derive(Clone, Copy, Debug, Serialize)]
#[serde(tag = "renderer", rename_all = "kebab-case")]
pub enum Path {
    /// The per-pixel ray-cast reference.
    RayCast {
        /// The space it evaluated in.
        space: Space,
        /// The triangles or the true surfaces.
        truth: crate::raycast::Truth,
    },
    /// The rasterizer.
    Raster {
        /// Flat, Gouraud or Phong.
        shading: crate::scene::ShadingMode,
        /// Perspective-correct or screen-linear.
        interpolation: crate::scene::Interpolation,
    },
    /// The GPU's pipeline (wgpu).
    Gpu {
        /// Flat, Gouraud or Phong.
        shading: crate::scene::ShadingMode,
        /// Perspective-correct or screen-linear.
        interpolation: crate::scene::Interpolation,
    },
}

/// What the renderer counted (rays for the reference, triangles and fragments for the
/// rasterizer; both have `illumination_evaluations` and `triangles`).
#[derive(Clone, Copy, Debug, Serialize)]
#[serde(untagged)]
pub enum Counts {
    /// The reference's counts.
    RayCast(crate::raycast::Counts),
    /// The rasterizer's counts.
    Raster(RasterCounts),
    /// The GPU's counts.
    Gpu(crate::gpu::GpuCounts),
}

/// Timings in seconds.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timings {
    /// Reading the scene and its meshes, building normals.
    pub load_s: f64,
    /// Moving geometry to the render space and building the BVH (reference) or to view
    /// and clip space (rasterizer).
    pub build_s: f64,
    /// The reference: the BVH's own build within `build_s` (the triangles' boxes, obvhs'
    /// binary tree and its collapse into the 8-wide tree), the figure to set beside
    /// another ray caster's BVH build.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bvh_build_s: Option<f64>,
    /// Casting rays and shading (reference); lighting, setup, rasterizing and shading
    /// (rasterizer).
    pub render_s: f64,
    /// Encoding and writing the image files (not this JSON).
    pub write_s: f64,
    /// The GPU path: how it was timed (`clock`), upload, compile, draw and read-back, and
    /// the extra frames' median (`frame_median_s`).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub gpu: Option<crate::gpu::GpuTimings>,
}

/// The scene file a run used.
#[derive(Clone, Debug, Serialize)]
pub struct SceneInfo {
    /// Path as given (or `<built-in default scene>`).
    pub path: String,
    /// SHA-256 of the file's bytes.
    pub sha256: String,
    /// A scene refshade made (a bare mesh): its text as a scene file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub generated_toml: Option<String>,
}

impl SceneInfo {
    /// The record of `scene`.
    pub fn of(scene: &crate::scene::Scene) -> Self {
        SceneInfo {
            path: scene.display_name.clone(),
            sha256: scene.content_hash.clone(),
            generated_toml: scene.generated.clone(),
        }
    }
}

/// One object, as rendered.
#[derive(Clone, Debug, Serialize)]
pub struct ObjectInfo {
    /// Name.
    pub name: String,
    /// Source: a shape with its parameters, or a file.
    pub source: crate::scene::ObjectSource,
    /// Normal settings.
    pub normals: crate::geometry::NormalOptions,
    /// Triangles.
    pub triangles: usize,
    /// Unique vertices (after splitting for normals and materials).
    pub vertices: usize,
    /// First scene-global triangle id.
    pub first_triangle: usize,
}

/// The record written by `render --json`.
#[derive(Clone, Debug, Serialize)]
pub struct RenderSummary {
    /// `refshade` version.
    pub refshade_version: &'static str,
    /// The run-time path of the hot loops: `"avx2"` or `"baseline"` ([`crate::simd`]; the
    /// image is the same either way).
    pub simd: &'static str,
    /// The scene file.
    pub scene: SceneInfo,
    /// The renderer and its settings (flattened: `"renderer"` and its fields).
    #[serde(flatten)]
    pub path: Path,
    /// Effective `[render]` settings (after command-line overrides).
    pub render: RenderSettings,
    /// Effective camera.
    pub camera: Camera,
    /// `"f64"` for the reference, `"f32"` for the rasterizer and the GPU.
    pub precision: &'static str,
    /// The GPU path: the adapter that drew the image.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adapter: Option<crate::gpu::AdapterSummary>,
    /// Threads used.
    pub threads: usize,
    /// `[width, height]`.
    pub image_size: [u32; 2],
    /// Objects.
    pub objects: Vec<ObjectInfo>,
    /// Number of lights and of light samples.
    pub lights: usize,
    /// Total point-like light samples (area lights count their grid).
    pub light_samples: usize,
    /// The shading plan.
    pub plan: Plan,
    /// Counts.
    pub counts: Counts,
    /// Timings.
    pub timings: Timings,
    /// SHA-256 of the float image (bit-identical images have equal checksums).
    pub image_sha256: String,
    /// Files written.
    pub outputs: Vec<String>,
    /// Warnings from loading.
    pub warnings: Vec<String>,
    /// What the mesh and frame cache did, per entry (empty when it was off): always
    /// present, so that every path's record (the command line's, the Python package's) has
    /// the same fields.
    pub cache: Vec<crate::cache::Event>,
}

/// Per-object information of a scene.
pub fn objects(scene: &Scene) -> Vec<ObjectInfo> {
    let mut first = 0;
    scene
        .objects
        .iter()
        .map(|o| {
            let info = ObjectInfo {
                name: o.name.clone(),
                source: o.source.clone(),
                normals: o.normal_options,
                triangles: o.mesh.triangle_count(),
                vertices: o.mesh.positions.len(),
                first_triangle: first,
            };
            first += info.triangles;
            info
        })
        .collect()
}
