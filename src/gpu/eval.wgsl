// Evaluates `illuminate` (illuminate.wgsl, prepended) at a list of points: the check that
// the GPU's copy of the equation is the Rust one (gpu::eval, tests/gpu.rs).

struct Case {
    p: vec3<f32>,
    material: u32,
    n: vec3<f32>,
    _pad0: u32,
    v: vec3<f32>,
    _pad1: u32,
}

struct Params {
    ambient: vec3<f32>,
    light_count: u32,
    count: u32,
}

@group(0) @binding(1) var<uniform> params: Params;
@group(0) @binding(2) var<storage, read> materials: array<Material>;
@group(0) @binding(3) var<storage, read> cases: array<Case>;
@group(0) @binding(4) var<storage, read_write> results: array<vec4<f32>>;

@compute @workgroup_size(64)
fn eval_main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= params.count {
        return;
    }
    let c = cases[i];
    let t = illuminate(materials[c.material], c.p, c.n, c.v, params.ambient);
    results[4u * i + 0u] = vec4<f32>(t.emissive, 0.0);
    results[4u * i + 1u] = vec4<f32>(t.ambient, 0.0);
    results[4u * i + 2u] = vec4<f32>(t.diffuse, 0.0);
    results[4u * i + 3u] = vec4<f32>(t.specular, 0.0);
}
