//! The GPU path: flat, Gouraud and Phong shading through a real graphics pipeline (wgpu;
//! Vulkan, Metal, DX12 or GL), measured against the reference like the CPU rasterizer.
//!
//! The scene is prepared exactly as for [`crate::raster`] (view space, f64 then f32: the
//! same vertex positions, normals, face normals, facing and materials) and drawn with the
//! illumination model of `illuminate.wgsl`, the GPU's copy of [`crate::shading::illuminate`]
//! (held to it by tests/gpu.rs). What differs from `raster` is what a driver does: its
//! rasterizer's fill rule and sub-pixel snapping, its interpolation of varyings, its depth
//! buffer, and its shader compiler's arithmetic (fused multiply-adds, `exp`, `log`, `pow`,
//! `sqrt` within WGSL's stated accuracies) — docs/gpu.md measures each.
//!
//! Conventions (OpenGL's, converted explicitly in [`clip_from_view`]): view space looks
//! down −z; one sample per pixel at pixel centres; image row 0 at the top; depth reversed
//! (1 at the near plane, 0 at the far one, `Greater` test in a 32-bit float buffer, so its
//! relative precision is the same at every distance, like `raster`'s 1/w buffer). Equal
//! depths go to the triangle drawn first, i.e. the smaller id, as in `raster`.

pub mod device;
pub mod eval;
pub mod pack;
pub mod pipeline;

use std::time::Instant;

use glam::DMat4;
use wgpu::util::DeviceExt;

pub use device::{AdapterFilter, AdapterSummary, BackendChoice, Gpu, GpuError};
use pipeline::{FrameConstants, Target};

use crate::image::{Aovs, Image};
use crate::scene::{Interpolation, Scene, ShadingMode};
use crate::shading::Plan;

/// Options of one GPU frame.
#[derive(Clone, Copy, Debug)]
pub struct GpuOptions {
    /// Flat, Gouraud or Phong.
    pub shading: ShadingMode,
    /// Perspective-correct (`@interpolate(perspective)`) or screen-linear
    /// (`@interpolate(linear)`).
    pub interpolation: Interpolation,
    /// Also produce the per-term, id, depth and normal buffers.
    pub aovs: bool,
    /// Draw this many more frames after a warm-up, for `frame_median_s` (0: only the frame
    /// written).
    pub frames: u32,
    /// Draw at most this many triangles per draw call (default: as many as the adapter's
    /// buffer limits allow). Smaller values test the split into draws.
    pub max_draw_triangles: Option<usize>,
    /// Draw non-indexed even where the indexed draw is possible (Gouraud and Phong on an
    /// adapter with `primitive_index`): to compare the two.
    pub non_indexed: bool,
}

impl GpuOptions {
    /// The scene's own `render.shading` and `render.interpolation`, no AOVs, no extra frames.
    pub fn of(scene: &Scene) -> Self {
        GpuOptions {
            shading: scene.render.shading,
            interpolation: scene.render.interpolation,
            aovs: false,
            frames: 0,
            max_draw_triangles: None,
            non_indexed: false,
        }
    }
}

/// What a GPU frame counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct GpuCounts {
    /// Indexed or not (see [`pipeline::Draw`]).
    pub draw: pipeline::Draw,
    /// Triangles in the scene.
    pub triangles: u64,
    /// Triangles of zero area in 3D (not drawn, as in every path).
    pub degenerate_triangles: u64,
    /// Draw calls per pass (the geometry split to fit the adapter's buffer limits).
    pub draws: u64,
    /// Passes per frame (the targets split to fit the adapter's attachment limits).
    pub passes: u64,
    /// Vertex-shader invocations asked for: three per triangle (non-indexed draws).
    pub vertices_submitted: u64,
    /// Pixels with a visible surface.
    pub covered_pixels: u64,
    /// Pixels of the image with a NaN or infinite channel: what a driver gives its
    /// `@interpolate(linear)` attributes on triangles it clips, on lavapipe (docs/gpu.md).
    pub non_finite_pixels: u64,
    /// Calls of the illumination model in the first pass: flat, one per non-degenerate
    /// triangle (on its first corner); Gouraud, one per corner of those (non-indexed) or one
    /// per vertex invocation, twice with `two_sided` (indexed: the invocation count is the
    /// adapter's); Phong, one per fragment shaded — early depth rejects some, so it needs
    /// the adapter's fragment invocation count. `None` where that count is needed and the
    /// adapter has no pipeline statistics.
    pub illumination_evaluations: Option<u64>,
    /// The adapter's pipeline statistics of the first pass, where it has them.
    pub statistics: Option<PipelineStatistics>,
}

/// Shader invocation counts reported by the driver (`PIPELINE_STATISTICS_QUERY`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct PipelineStatistics {
    /// Vertex shader invocations (a post-transform cache may make it fewer than submitted).
    pub vertex_shader_invocations: u64,
    /// Primitives out of the clipper.
    pub clipper_primitives_out: u64,
    /// Fragment shader invocations (before the late depth test; after early depth, where
    /// the driver does it).
    pub fragment_shader_invocations: u64,
}

/// How a GPU duration was measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Clock {
    /// The adapter's timestamps at the start and end of the passes (GPU time).
    TimestampQuery,
    /// Wall time from submission to completion (includes the submission's overhead).
    Wall,
}

/// Timings of a GPU frame, in seconds.
#[derive(Clone, Debug, serde::Serialize)]
pub struct GpuTimings {
    /// How `draw_s` and the frame times were measured.
    pub clock: Clock,
    /// Finding the adapter and opening the device (set by the caller that opened it; 0
    /// when the device was opened before).
    pub device_s: f64,
    /// Creating the buffers and copying the scene to the device.
    pub upload_s: f64,
    /// Compiling the pipelines (the driver's shader compiler).
    pub compile_s: f64,
    /// The draw of the frame written (every pass).
    pub draw_s: f64,
    /// Copying the targets back and unpacking them.
    pub readback_s: f64,
    /// The median of the `frames` timed frames after one warm-up (every pass, no
    /// read-back); `None` when no extra frames were asked for.
    pub frame_median_s: Option<f64>,
    /// Every timed frame.
    pub frames_s: Vec<f64>,
}

/// The result of a GPU frame (the same buffers as the other paths').
pub struct GpuOutput {
    /// `I` per pixel (linear, before tone mapping).
    pub image: Image,
    /// The extra buffers, if asked for.
    pub aovs: Option<Aovs>,
    /// What was counted.
    pub counts: GpuCounts,
    /// The shading plan used (compiled into the shaders).
    pub plan: Plan,
    /// Seconds moving geometry to view space and into the GPU's layout.
    pub build_s: f64,
    /// Seconds uploading, compiling, drawing and reading back the frame written.
    pub render_s: f64,
    /// The parts of `render_s`, and the extra frames.
    pub timings: GpuTimings,
}

/// The clip-from-view matrix in the API's conventions: `raster`'s gluPerspective
/// ([`crate::scene::Camera::clip_from_view`], depth −1 at the near plane to +1 at the far
/// one) followed by `z' = (w − z)/2`, which maps it to wgpu's [0, 1] range reversed (1 at
/// the near plane, 0 at the far one). x, y and w are unchanged: wgpu's NDC has y up and its
/// framebuffer row 0 at the top, as `raster`'s screen mapping has.
pub fn clip_from_view(camera: &crate::scene::Camera, aspect: f64) -> DMat4 {
    let reverse_depth = DMat4::from_cols_array(&[
        1.0, 0.0, 0.0, 0.0, //
        0.0, 1.0, 0.0, 0.0, //
        0.0, 0.0, -0.5, 0.0, //
        0.0, 0.0, 0.5, 1.0,
    ]);
    reverse_depth * camera.clip_from_view(aspect)
}

fn limit(what: &str, name: &'static str, needed: u64, allowed: u64) -> Result<(), GpuError> {
    if needed > allowed {
        return Err(GpuError::Limit {
            what: what.into(),
            limit: name,
            needed,
            allowed,
        });
    }
    Ok(())
}

/// Renders `scene` on `gpu`.
pub fn render(gpu: &Gpu, scene: &Scene, opt: &GpuOptions) -> Result<GpuOutput, GpuError> {
    let t0 = Instant::now();
    let rs = &scene.render;
    let (w, h) = (rs.width, rs.height);
    let l = &gpu.limits;
    limit(
        "the image width",
        "max_texture_dimension_2d",
        w as u64,
        l.max_texture_dimension_2d as u64,
    )?;
    limit(
        "the image height",
        "max_texture_dimension_2d",
        h as u64,
        l.max_texture_dimension_2d as u64,
    )?;
    let prep = crate::raster::prepare(scene);
    let plan = scene.plan();
    let geometry = Geometry::pack(gpu, &prep, opt.max_draw_triangles)?;
    let build_s = t0.elapsed().as_secs_f64();

    let t1 = Instant::now();
    let aspect = w as f64 / h as f64;
    let uploaded = Uploaded::new(
        gpu,
        scene,
        &prep,
        &geometry,
        clip_from_view(&scene.camera, aspect),
    )?;
    drop(geometry);
    gpu.wait()?;
    let upload_s = t1.elapsed().as_secs_f64();

    let t2 = Instant::now();
    let targets: &[Target] = if opt.aovs {
        &Target::ALL
    } else {
        &[Target::Beauty]
    };
    let passes = pipeline::passes(
        targets,
        l.max_color_attachments,
        l.max_color_attachment_bytes_per_sample,
    );
    let constants = FrameConstants {
        shading: opt.shading,
        flat_at: rs.flat_at,
        two_sided: rs.two_sided,
        viewer: rs.viewer,
        one_material: prep.materials.len() == 1,
    };
    let draw = if opt.shading == ShadingMode::Flat || !gpu.primitive_index || opt.non_indexed {
        pipeline::Draw::NonIndexed
    } else {
        pipeline::Draw::Indexed
    };
    let frame = FrameTargets::new(gpu, &uploaded, &plan, &constants, opt, draw, &passes, w, h)?;
    gpu.check()?;
    let compile_s = t2.elapsed().as_secs_f64();

    let first = frame.draw(gpu, &uploaded, true)?;
    let t3 = Instant::now();
    let planes = frame.read(gpu)?;
    let bg = rs.background.map(|c| c as f32);
    let (image, aovs, covered) = unpack(&planes, w, h, bg, &prep, opt.aovs);
    let readback_s = t3.elapsed().as_secs_f64();
    let render_s = t1.elapsed().as_secs_f64();

    let frames_s = frame.timed(gpu, &uploaded, opt.frames)?;
    let frame_median_s = median(&frames_s);
    let valid = prep.valid.iter().filter(|&&v| v).count() as u64;
    let statistics = first.statistics;
    let sides = if rs.two_sided { 2 } else { 1 };
    let counts = GpuCounts {
        draw,
        triangles: prep.triangles.len() as u64,
        degenerate_triangles: prep.triangles.len() as u64 - valid,
        draws: uploaded.chunks.len() as u64,
        passes: passes.len() as u64,
        vertices_submitted: 3 * prep.triangles.len() as u64,
        covered_pixels: covered,
        non_finite_pixels: image.non_finite_pixels(),
        illumination_evaluations: match opt.shading {
            ShadingMode::Flat => Some(valid),
            ShadingMode::Gouraud => match draw {
                pipeline::Draw::NonIndexed => Some(3 * valid),
                pipeline::Draw::Indexed => statistics.map(|s| sides * s.vertex_shader_invocations),
            },
            ShadingMode::Phong => statistics.map(|s| s.fragment_shader_invocations),
        },
        statistics,
    };
    Ok(GpuOutput {
        image,
        aovs,
        counts,
        plan,
        build_s,
        render_s,
        timings: GpuTimings {
            clock: first.clock,
            device_s: 0.0,
            upload_s,
            compile_s,
            draw_s: first.seconds,
            readback_s,
            frame_median_s,
            frames_s,
        },
    })
}

/// The median of `v` (`None` when empty).
fn median(v: &[f64]) -> Option<f64> {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(s[n / 2]),
        _ => Some(0.5 * (s[n / 2 - 1] + s[n / 2])),
    }
}

/// The scene's geometry in the GPU's layout, split into draws.
struct Geometry {
    chunks: Vec<pack::Chunk>,
}

impl Geometry {
    fn pack(
        gpu: &Gpu,
        prep: &crate::raster::Prepared,
        max_draw: Option<usize>,
    ) -> Result<Geometry, GpuError> {
        let l = &gpu.limits;
        let binding = l.max_storage_buffer_binding_size.min(l.max_buffer_size);
        limit(
            "drawing from storage buffers",
            "max_storage_buffers_per_shader_stage",
            6,
            l.max_storage_buffers_per_shader_stage as u64,
        )?;
        limit(
            "the shading varyings",
            "max_inter_stage_shader_variables",
            8,
            l.max_inter_stage_shader_variables as u64,
        )?;
        limit(
            "the materials",
            "max_storage_buffer_binding_size",
            64 * prep.materials.len() as u64,
            binding,
        )?;
        let nt = prep.triangles.len() as u64;
        let nv = prep.pos.len() as u64;
        // one draw if every array fits one binding and 3 vertices per triangle fit a u32
        let fits = 16 * nt.max(nv) <= binding && 3 * nt <= u32::MAX as u64;
        let per_draw = match max_draw {
            Some(m) => m,
            None if fits => usize::MAX,
            None => (binding / pack::WORST_BYTES_PER_TRIANGLE).min(u32::MAX as u64 / 3) as usize,
        };
        if per_draw == 0 {
            return Err(GpuError::Limit {
                what: "one triangle".into(),
                limit: "max_storage_buffer_binding_size",
                needed: pack::WORST_BYTES_PER_TRIANGLE,
                allowed: binding,
            });
        }
        if prep.materials.len() >= pack::MAX_MATERIALS {
            return Err(GpuError::Limit {
                what: "the materials".into(),
                limit: "2^30 materials (the triangle record's bits)",
                needed: prep.materials.len() as u64,
                allowed: pack::MAX_MATERIALS as u64 - 1,
            });
        }
        // Gouraud lights a vertex with one material: as `raster`, the last triangle's
        let mut vertex_material = vec![0u32; prep.pos.len()];
        for (t, tri) in prep.triangles.iter().enumerate() {
            for &v in tri {
                vertex_material[v as usize] = prep.material_of[t];
            }
        }
        let v3 = |v: &crate::math::V3<f32>| [v.x, v.y, v.z];
        let pos: Vec<[f32; 3]> = prep.pos.iter().map(v3).collect();
        let nrm: Vec<[f32; 3]> = prep.nrm.iter().map(v3).collect();
        let face: Vec<[f32; 3]> = prep.face.iter().map(v3).collect();
        let chunks = pack::chunks(
            &pos,
            &nrm,
            &vertex_material,
            &prep.triangles,
            &prep.material_of,
            &face,
            &prep.front,
            &prep.valid,
            per_draw,
        );
        Ok(Geometry { chunks })
    }
}

/// The scene on the device: the frame's constants, lights and materials (group 0) and one
/// bind group per draw (group 1).
struct Uploaded {
    layouts: [wgpu::BindGroupLayout; 2],
    shared: wgpu::BindGroup,
    /// The draws.
    chunks: Vec<Draw>,
    light_count: u32,
}

/// One draw call's resources.
struct Draw {
    group: wgpu::BindGroup,
    vertices: wgpu::Buffer,
    normals: wgpu::Buffer,
    indices: wgpu::Buffer,
    triangles: u32,
}

impl Draw {
    /// One draw's buffers on the device and its bind group (group 1).
    fn upload(gpu: &Gpu, layout: &wgpu::BindGroupLayout, c: &pack::Chunk) -> Draw {
        let storage = wgpu::BufferUsages::STORAGE;
        let bufs = [
            // storage for the non-indexed draw, vertex buffers for the indexed one
            buffer(
                gpu,
                "vertices",
                bytemuck::cast_slice(&c.vertices),
                16,
                storage | wgpu::BufferUsages::VERTEX,
            ),
            buffer(
                gpu,
                "normals",
                bytemuck::cast_slice(&c.normals),
                16,
                storage | wgpu::BufferUsages::VERTEX,
            ),
            // read by the non-indexed draw's vertices, or the indexed draw's index buffer
            buffer(
                gpu,
                "indices",
                bytemuck::cast_slice(&c.indices),
                16,
                storage | wgpu::BufferUsages::INDEX,
            ),
            buffer(
                gpu,
                "triangles",
                bytemuck::cast_slice(&c.triangles),
                16,
                storage,
            ),
            buffer(
                gpu,
                "draw",
                bytemuck::cast_slice(&[c.first_triangle, 0, 0, 0]),
                16,
                wgpu::BufferUsages::UNIFORM,
            ),
        ];
        let group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("draw"),
            layout,
            entries: &entries(&bufs.each_ref()),
        });
        let [vertices, normals, indices, ..] = bufs;
        Draw {
            group,
            vertices,
            normals,
            indices,
            triangles: c.triangles.len() as u32,
        }
    }
}

/// The indexed draw's vertex buffers: `GpuVertex` (position, material) and the normals.
const VERTEX_BUFFERS: [Option<wgpu::VertexBufferLayout<'static>>; 2] = [
    Some(wgpu::VertexBufferLayout {
        array_stride: 16,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &[
            wgpu::VertexAttribute {
                format: wgpu::VertexFormat::Float32x3,
                offset: 0,
                shader_location: 0,
            },
            wgpu::VertexAttribute {
                format: wgpu::VertexFormat::Uint32,
                offset: 12,
                shader_location: 1,
            },
        ],
    }),
    Some(wgpu::VertexBufferLayout {
        array_stride: 16,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &[wgpu::VertexAttribute {
            format: wgpu::VertexFormat::Float32x4,
            offset: 0,
            shader_location: 2,
        }],
    }),
];

/// Bind group entries for whole buffers, bound at 0, 1, 2, … in order.
pub(crate) fn entries<'a>(buffers: &[&'a wgpu::Buffer]) -> Vec<wgpu::BindGroupEntry<'a>> {
    buffers
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: b.as_entire_binding(),
        })
        .collect()
}

fn storage_entry(binding: u32, vis: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: vis,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: true },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn uniform_entry(binding: u32, vis: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: vis,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// A buffer holding `bytes` (one zero record of `record` bytes when empty: bindings cannot
/// be empty).
fn buffer(
    gpu: &Gpu,
    label: &str,
    bytes: &[u8],
    record: usize,
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    let zero = vec![0u8; record];
    gpu.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: if bytes.is_empty() { &zero } else { bytes },
            usage,
        })
}

impl Uploaded {
    fn new(
        gpu: &Gpu,
        scene: &Scene,
        prep: &crate::raster::Prepared,
        geometry: &Geometry,
        clip: DMat4,
    ) -> Result<Uploaded, GpuError> {
        let d = &gpu.device;
        let vs_fs = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT;
        let shared_layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("scene"),
            entries: &[
                storage_entry(0, vs_fs),
                uniform_entry(1, vs_fs),
                storage_entry(2, vs_fs),
            ],
        });
        let draw_layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("draw"),
            entries: &[
                storage_entry(0, vs_fs),
                storage_entry(1, vs_fs),
                storage_entry(2, vs_fs),
                storage_entry(3, vs_fs),
                uniform_entry(4, vs_fs),
            ],
        });
        let lights = pack::lights(&prep.lights);
        let binding = gpu
            .limits
            .max_storage_buffer_binding_size
            .min(gpu.limits.max_buffer_size);
        limit(
            "the light samples",
            "max_storage_buffer_binding_size",
            (lights.len() * std::mem::size_of::<pack::GpuLight>()) as u64,
            binding,
        )?;
        let materials: Vec<pack::GpuMaterial> = prep.materials.iter().map(Into::into).collect();
        let a = scene.ambient;
        let frame = pack::GpuFrame {
            clip_from_view: clip.as_mat4().to_cols_array_2d(),
            ambient: [a.r as f32, a.g as f32, a.b as f32],
            light_count: lights.len() as u32,
        };
        let storage = wgpu::BufferUsages::STORAGE;
        let light_buf = buffer(gpu, "lights", bytemuck::cast_slice(&lights), 64, storage);
        let frame_buf = buffer(
            gpu,
            "frame",
            bytemuck::bytes_of(&frame),
            16,
            wgpu::BufferUsages::UNIFORM,
        );
        let mat_buf = buffer(
            gpu,
            "materials",
            bytemuck::cast_slice(&materials),
            64,
            storage,
        );
        let shared = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("scene"),
            layout: &shared_layout,
            entries: &entries(&[&light_buf, &frame_buf, &mat_buf]),
        });
        let chunks = geometry
            .chunks
            .iter()
            .filter(|c| !c.triangles.is_empty())
            .map(|c| Draw::upload(gpu, &draw_layout, c))
            .collect();
        Ok(Uploaded {
            layouts: [shared_layout, draw_layout],
            shared,
            chunks,
            light_count: lights.len() as u32,
        })
    }
}

/// The render pipeline of one pass: its WGSL, the plan's and the frame's override
/// constants, reversed depth with `Greater`, no culling, the indexed draw's vertex buffers.
#[allow(clippy::too_many_arguments)]
fn render_pipeline(
    gpu: &Gpu,
    layout: &wgpu::PipelineLayout,
    plan: &Plan,
    constants: &FrameConstants,
    opt: &GpuOptions,
    draw: pipeline::Draw,
    targets: &[Target],
    light_count: u32,
) -> wgpu::RenderPipeline {
    let d = &gpu.device;
    let src = pipeline::source(
        opt.shading,
        opt.interpolation,
        draw,
        constants.two_sided,
        constants.one_material,
        targets,
    );
    let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("raster"),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    });
    let mut consts = pipeline::plan_constants(plan, light_count as usize);
    consts.extend(constants.constants(targets));
    let states: Vec<Option<wgpu::ColorTargetState>> = targets
        .iter()
        .map(|t| {
            Some(wgpu::ColorTargetState {
                format: t.format(),
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })
        })
        .collect();
    let options = wgpu::PipelineCompilationOptions {
        constants: &consts,
        zero_initialize_workgroup_memory: false,
    };
    d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("raster"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_main"),
            compilation_options: options.clone(),
            buffers: match draw {
                pipeline::Draw::Indexed => &VERTEX_BUFFERS,
                pipeline::Draw::NonIndexed => &[],
            },
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            front_face: wgpu::FrontFace::Ccw,
            // no culling: render.two_sided decides how back faces are lit
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: wgpu::TextureFormat::Depth32Float,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Greater),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs_pass"),
            compilation_options: options,
            targets: &states,
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// One pass: its pipeline and target textures.
struct Pass {
    targets: Vec<Target>,
    pipeline: wgpu::RenderPipeline,
    textures: Vec<wgpu::Texture>,
}

/// The frame's passes, depth buffer and queries.
struct FrameTargets {
    draw: pipeline::Draw,
    passes: Vec<Pass>,
    depth: wgpu::TextureView,
    timestamps: Option<(wgpu::QuerySet, wgpu::Buffer, wgpu::Buffer)>,
    statistics: Option<(wgpu::QuerySet, wgpu::Buffer, wgpu::Buffer)>,
    width: u32,
    height: u32,
}

/// What one draw of the frame measured.
struct Drawn {
    seconds: f64,
    clock: Clock,
    statistics: Option<PipelineStatistics>,
}

fn query_buffers(gpu: &Gpu, bytes: u64) -> (wgpu::Buffer, wgpu::Buffer) {
    let resolve = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("query resolve"),
        size: bytes,
        usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let read = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("query read"),
        size: bytes,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    (resolve, read)
}

impl FrameTargets {
    #[allow(clippy::too_many_arguments)]
    fn new(
        gpu: &Gpu,
        up: &Uploaded,
        plan: &Plan,
        constants: &FrameConstants,
        opt: &GpuOptions,
        draw: pipeline::Draw,
        passes: &[Vec<Target>],
        width: u32,
        height: u32,
    ) -> Result<FrameTargets, GpuError> {
        let d = &gpu.device;
        let layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("raster"),
            bind_group_layouts: &[Some(&up.layouts[0]), Some(&up.layouts[1])],
            immediate_size: 0,
        });
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let texture = |label: &str, format: wgpu::TextureFormat, usage: wgpu::TextureUsages| {
            d.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
                texture_binding_view_dimension: None,
            })
        };
        let mut out = Vec::new();
        for targets in passes {
            let pipeline = render_pipeline(
                gpu,
                &layout,
                plan,
                constants,
                opt,
                draw,
                targets,
                up.light_count,
            );
            let textures = targets
                .iter()
                .map(|t| {
                    texture(
                        "target",
                        t.format(),
                        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                    )
                })
                .collect();
            out.push(Pass {
                targets: targets.clone(),
                pipeline,
                textures,
            });
        }
        let depth = texture(
            "depth",
            wgpu::TextureFormat::Depth32Float,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        )
        .create_view(&Default::default());
        let timestamps = gpu.timestamps.then(|| {
            let qs = d.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            });
            let (a, b) = query_buffers(gpu, 16);
            (qs, a, b)
        });
        let statistics = gpu.statistics.then(|| {
            let qs = d.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("statistics"),
                ty: wgpu::QueryType::PipelineStatistics(
                    wgpu::PipelineStatisticsTypes::VERTEX_SHADER_INVOCATIONS
                        | wgpu::PipelineStatisticsTypes::CLIPPER_PRIMITIVES_OUT
                        | wgpu::PipelineStatisticsTypes::FRAGMENT_SHADER_INVOCATIONS,
                ),
                count: 1,
            });
            let (a, b) = query_buffers(gpu, 24);
            (qs, a, b)
        });
        Ok(FrameTargets {
            draw,
            passes: out,
            depth,
            timestamps,
            statistics,
            width,
            height,
        })
    }

    /// Draws every pass once and waits for it; with `statistics`, counts the first pass's
    /// shader invocations where the adapter can (the timed extra frames do not: a CPU
    /// driver counts in the shaders themselves, which the frames being compared do not do).
    fn draw(&self, gpu: &Gpu, up: &Uploaded, statistics: bool) -> Result<Drawn, GpuError> {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        let last = self.passes.len() - 1;
        for (k, pass) in self.passes.iter().enumerate() {
            let views: Vec<wgpu::TextureView> = pass
                .textures
                .iter()
                .map(|t| t.create_view(&Default::default()))
                .collect();
            let attachments: Vec<Option<wgpu::RenderPassColorAttachment>> = views
                .iter()
                .map(|v| {
                    Some(wgpu::RenderPassColorAttachment {
                        view: v,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                            store: wgpu::StoreOp::Store,
                        },
                    })
                })
                .collect();
            let timestamp_writes =
                self.timestamps
                    .as_ref()
                    .map(|(qs, _, _)| wgpu::RenderPassTimestampWrites {
                        query_set: qs,
                        beginning_of_pass_write_index: (k == 0).then_some(0),
                        end_of_pass_write_index: (k == last).then_some(1),
                    });
            let mut rp = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("raster"),
                color_attachments: &attachments,
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.depth,
                    depth_ops: Some(wgpu::Operations {
                        // reversed depth: 0 is the far plane
                        load: wgpu::LoadOp::Clear(0.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: if k == 0 || k == last {
                    timestamp_writes
                } else {
                    None
                },
                occlusion_query_set: None,
                multiview_mask: None,
            });
            let stats = k == 0 && statistics && self.statistics.is_some();
            if let (true, Some((qs, _, _))) = (stats, &self.statistics) {
                rp.begin_pipeline_statistics_query(qs, 0);
            }
            rp.set_pipeline(&pass.pipeline);
            rp.set_bind_group(0, &up.shared, &[]);
            for d in &up.chunks {
                rp.set_bind_group(1, &d.group, &[]);
                match self.draw {
                    pipeline::Draw::NonIndexed => rp.draw(0..3 * d.triangles, 0..1),
                    pipeline::Draw::Indexed => {
                        rp.set_vertex_buffer(0, d.vertices.slice(..));
                        rp.set_vertex_buffer(1, d.normals.slice(..));
                        rp.set_index_buffer(d.indices.slice(..), wgpu::IndexFormat::Uint32);
                        rp.draw_indexed(0..3 * d.triangles, 0, 0..1);
                    }
                }
            }
            if stats {
                rp.end_pipeline_statistics_query();
            }
        }
        if let Some((qs, resolve, read)) = &self.timestamps {
            enc.resolve_query_set(qs, 0..2, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, read, 0, 16);
        }
        if let (true, Some((qs, resolve, read))) = (statistics, &self.statistics) {
            enc.resolve_query_set(qs, 0..1, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, read, 0, 24);
        }
        let t = Instant::now();
        gpu.queue.submit([enc.finish()]);
        gpu.wait()?;
        let wall = t.elapsed().as_secs_f64();
        let (seconds, clock) = match &self.timestamps {
            Some((_, _, read)) => {
                let b = gpu.read_buffer(read, 16)?;
                let t0 = u64::from_le_bytes(b[0..8].try_into().unwrap());
                let t1 = u64::from_le_bytes(b[8..16].try_into().unwrap());
                let period = gpu.queue.get_timestamp_period() as f64;
                (
                    t1.wrapping_sub(t0) as f64 * period * 1e-9,
                    Clock::TimestampQuery,
                )
            }
            None => (wall, Clock::Wall),
        };
        let statistics = match (statistics, &self.statistics) {
            (true, Some((_, _, read))) => {
                let b = gpu.read_buffer(read, 24)?;
                let v = |i: usize| u64::from_le_bytes(b[8 * i..8 * i + 8].try_into().unwrap());
                Some(PipelineStatistics {
                    vertex_shader_invocations: v(0),
                    clipper_primitives_out: v(1),
                    fragment_shader_invocations: v(2),
                })
            }
            _ => None,
        };
        Ok(Drawn {
            seconds,
            clock,
            statistics,
        })
    }

    /// `n` frames after one warm-up (none when `n` = 0): their times on the draw's clock.
    fn timed(&self, gpu: &Gpu, up: &Uploaded, n: u32) -> Result<Vec<f64>, GpuError> {
        if n == 0 {
            return Ok(Vec::new());
        }
        self.draw(gpu, up, false)?;
        (0..n)
            .map(|_| Ok(self.draw(gpu, up, false)?.seconds))
            .collect()
    }

    /// Every target's texels, rows tightly packed, in target order across passes.
    fn read(&self, gpu: &Gpu) -> Result<Vec<(Target, Vec<u8>)>, GpuError> {
        let mut out = Vec::new();
        for pass in &self.passes {
            for (t, tex) in pass.targets.iter().zip(&pass.textures) {
                out.push((
                    *t,
                    read_texture(gpu, tex, t.bytes(), self.width, self.height)?,
                ));
            }
        }
        Ok(out)
    }
}

/// Copies a texture back in bands of rows that fit the adapter's buffer size; returns the
/// texels with tightly packed rows.
fn read_texture(
    gpu: &Gpu,
    texture: &wgpu::Texture,
    texel: u32,
    width: u32,
    height: u32,
) -> Result<Vec<u8>, GpuError> {
    let row = (texel * width) as u64;
    let padded = row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT as u64)
        * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT as u64;
    let rows_per_band = (gpu.limits.max_buffer_size / padded).clamp(1, height as u64) as u32;
    let staging = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("read-back"),
        size: padded * rows_per_band as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut out = Vec::with_capacity((row * height as u64) as usize);
    let mut y = 0;
    while y < height {
        let rows = rows_per_band.min(height - y);
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture,
                mip_level: 0,
                origin: wgpu::Origin3d { x: 0, y, z: 0 },
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &staging,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded as u32),
                    rows_per_image: Some(rows),
                },
            },
            wgpu::Extent3d {
                width,
                height: rows,
                depth_or_array_layers: 1,
            },
        );
        gpu.queue.submit([enc.finish()]);
        let bytes = gpu.read_buffer(&staging, padded * rows as u64)?;
        for r in 0..rows as usize {
            let s = r * padded as usize;
            out.extend_from_slice(&bytes[s..s + row as usize]);
        }
        y += rows;
    }
    Ok(out)
}

/// The read-back targets as the image and AOV buffers every path writes; returns the
/// covered pixel count too. Pixels no triangle covers get the background colour (bit for
/// bit the `f32` of the scene's, as in `raster`), no ids, infinite depth and zero normal.
fn unpack(
    planes: &[(Target, Vec<u8>)],
    w: u32,
    h: u32,
    bg: [f32; 3],
    prep: &crate::raster::Prepared,
    want_aovs: bool,
) -> (Image, Option<Aovs>, u64) {
    let rgba = |t: Target| -> Option<&[[f32; 4]]> {
        planes
            .iter()
            .find(|p| p.0 == t)
            .map(|p| bytemuck::cast_slice::<u8, [f32; 4]>(&p.1))
    };
    let beauty = rgba(Target::Beauty).expect("the beauty target is always drawn");
    let covered: Vec<bool> = beauty.iter().map(|p| p[3] > 0.0).collect();
    let mut image = Image::new(w, h);
    for (i, p) in beauty.iter().enumerate() {
        image.pixels[i] = if covered[i] { [p[0], p[1], p[2]] } else { bg };
    }
    let n_covered = covered.iter().filter(|&&c| c).count() as u64;
    if !want_aovs {
        return (image, None, n_covered);
    }
    let mut a = Aovs::new(w, h);
    let ids: &[u32] = planes
        .iter()
        .find(|p| p.0 == Target::TriangleId)
        .map(|p| bytemuck::cast_slice(&p.1))
        .expect("drawn with AOVs");
    let [e, am, d, s] = [
        Target::EmissiveDepth,
        Target::AmbientNx,
        Target::DiffuseNy,
        Target::SpecularNz,
    ]
    .map(|t| rgba(t).expect("drawn with AOVs"));
    let rgb = |p: [f32; 4]| [p[0], p[1], p[2]];
    for i in 0..covered.len() {
        if !covered[i] {
            a.background.pixels[i] = bg;
            continue;
        }
        a.emissive.pixels[i] = rgb(e[i]);
        a.ambient.pixels[i] = rgb(am[i]);
        a.diffuse.pixels[i] = rgb(d[i]);
        a.specular.pixels[i] = rgb(s[i]);
        a.depth[i] = e[i][3];
        a.normal.pixels[i] = [am[i][3], d[i][3], s[i][3]];
        a.triangle_id[i] = ids[i];
        a.object_id[i] = prep.object_of(ids[i]);
    }
    (image, Some(a), n_covered)
}
