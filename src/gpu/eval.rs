//! The GPU's illumination function evaluated directly, in a compute shader, at given
//! surface points: how tests/gpu.rs holds `illuminate.wgsl` to [`crate::shading::illuminate`].

use bytemuck::{Pod, Zeroable};

use super::{Gpu, GpuError, pack};
use crate::math::{Rgb, V3};
use crate::shading::{Light, Material, Plan, SurfacePoint, Terms};

/// The compute entry point.
const EVAL_WGSL: &str = include_str!("eval.wgsl");

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Case {
    p: [f32; 3],
    material: u32,
    n: [f32; 3],
    _pad0: u32,
    v: [f32; 3],
    _pad1: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Params {
    ambient: [f32; 3],
    light_count: u32,
    count: u32,
    _pad: [u32; 3],
}

/// Evaluates illuminate.wgsl on `gpu` with `plan` compiled in, at every `(material index,
/// point)` of `cases`, with `ambient` and `lights` (in the points' space). Returns the four
/// terms per case, in order.
pub fn illuminate(
    gpu: &Gpu,
    plan: &Plan,
    materials: &[Material<f32>],
    ambient: Rgb<f32>,
    lights: &[Light<f32>],
    cases: &[(u32, SurfacePoint<f32>)],
) -> Result<Vec<Terms<f32>>, GpuError> {
    let d = &gpu.device;
    let v = |x: V3<f32>| [x.x, x.y, x.z];
    let records = pack::lights(lights);
    let mats: Vec<pack::GpuMaterial> = materials.iter().map(Into::into).collect();
    let cs: Vec<Case> = cases
        .iter()
        .map(|(m, s)| Case {
            p: v(s.p),
            material: *m,
            n: v(s.n),
            _pad0: 0,
            v: v(s.v),
            _pad1: 0,
        })
        .collect();
    let params = Params {
        ambient: [ambient.r, ambient.g, ambient.b],
        light_count: records.len() as u32,
        count: cs.len() as u32,
        _pad: [0; 3],
    };
    // (an empty list is bound as one zero record: bindings cannot be empty)
    let init = |label: &str, bytes: &[u8], usage| super::buffer(gpu, label, bytes, 64, usage);
    let storage = wgpu::BufferUsages::STORAGE;
    let bufs = [
        init("lights", bytemuck::cast_slice(&records), storage),
        init(
            "params",
            bytemuck::bytes_of(&params),
            wgpu::BufferUsages::UNIFORM,
        ),
        init("materials", bytemuck::cast_slice(&mats), storage),
        init("cases", bytemuck::cast_slice(&cs), storage),
    ];
    let out_bytes = (cs.len().max(1) * 64) as u64;
    let results = d.create_buffer(&wgpu::BufferDescriptor {
        label: Some("results"),
        size: out_bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let read = d.create_buffer(&wgpu::BufferDescriptor {
        label: Some("results read"),
        size: out_bytes,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("eval"),
        source: wgpu::ShaderSource::Wgsl(
            format!("{}\n{EVAL_WGSL}", super::pipeline::ILLUMINATE_WGSL).into(),
        ),
    });
    let consts = super::pipeline::plan_constants(plan, records.len());
    let pipeline = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("eval"),
        layout: None,
        module: &module,
        entry_point: Some("eval_main"),
        compilation_options: wgpu::PipelineCompilationOptions {
            constants: &consts,
            zero_initialize_workgroup_memory: false,
        },
        cache: None,
    });
    let [lights, params, materials, cases] = &bufs;
    let group = d.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("eval"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &super::entries(&[lights, params, materials, cases, &results]),
    });
    gpu.check()?;
    let mut enc = d.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &group, &[]);
        pass.dispatch_workgroups((cs.len() as u32).div_ceil(64).max(1), 1, 1);
    }
    enc.copy_buffer_to_buffer(&results, 0, &read, 0, out_bytes);
    gpu.queue.submit([enc.finish()]);
    let bytes = gpu.read_buffer(&read, out_bytes)?;
    let f: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
    let rgb = |x: [f32; 4]| Rgb::new(x[0], x[1], x[2]);
    Ok((0..cs.len())
        .map(|i| Terms {
            emissive: rgb(f[4 * i]),
            ambient: rgb(f[4 * i + 1]),
            diffuse: rgb(f[4 * i + 2]),
            specular: rgb(f[4 * i + 3]),
        })
        .collect())
}
