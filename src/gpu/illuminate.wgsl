// The illumination model on the GPU: the second copy of `shading::illuminate` (Rust), kept
// to it by tests/gpu.rs, which evaluates this function in a compute shader over a grid of
// inputs (extremes included) and compares each term with `shading::illuminate::<f32>`.
//
// For one surface point, unit vectors N, L_i (towards light sample i), V (towards the eye),
// all in view space:
//
//   I = ke + I_a·ka + Σ_i f_att,i · spot_i · I_p,i · [ kd·max(0, N·L_i) + ks·spec_i ]
//   spec_i = max(0, R_i·V)^n (Phong) or max(0, N·H_i)^n (Blinn-Phong); 0 where N·L_i ≤ 0
//   f_att  = min(1, 1/(c1 + c2·d + c3·d²))
//
// The same branches as the Rust, in the same order; where WGSL lacks a function the Rust
// uses (ln_1p) it is written here with a stated accuracy.
//
// "Model only what the scene requires": the plan's switches are pipeline-overridable
// constants, so a term no material or light can produce is removed by the compiler.

// --- the shading plan (shading::Plan), fixed per pipeline ---
override EMISSIVE: bool = true;
override AMBIENT: bool = true;
override DIFFUSE: bool = true;
// 0: no specular term, 1: Phong (R·V), 2: Blinn-Phong (N·H)
override SPECULAR: u32 = 1u;
// some light has a position (point, spot or area samples)
override POSITIONAL: bool = true;
// some light attenuates
override ATTENUATION: bool = true;
// some light is a spot
override SPOT: bool = true;
// the light records (an area light counts its samples): a constant, so the compiler can
// unroll the loop over them
override LIGHT_COUNT: u32 = 0u;

const KIND_DIRECTIONAL: u32 = 0u;
const KIND_POINT: u32 = 1u;
const KIND_SPOT: u32 = 2u;
// ln of the smallest positive normal f32 (Real::EXP_UNDERFLOW for f32)
const EXP_UNDERFLOW: f32 = -87.33654;

// One point-like light sample in view space (an area light is one record per sample, each
// carrying intensity / count, computed in f32 as the Rust does).
struct Light {
    // position, or the unit direction of travel for a directional light
    position: vec3<f32>,
    kind: u32,
    intensity: vec3<f32>,
    attenuates: u32,
    attenuation: vec3<f32>,
    cos_cutoff: f32,
    axis: vec3<f32>,
    exponent: f32,
}

struct Material {
    ke: vec3<f32>,
    shininess: f32,
    ka: vec3<f32>,
    _pad0: f32,
    kd: vec3<f32>,
    _pad1: f32,
    ks: vec3<f32>,
    _pad2: f32,
}

struct Terms {
    emissive: vec3<f32>,
    ambient: vec3<f32>,
    diffuse: vec3<f32>,
    specular: vec3<f32>,
}

@group(0) @binding(0) var<storage, read> lights: array<Light>;

// I = emissive + ambient + diffuse + specular, in the order of Terms::total.
fn terms_total(t: Terms) -> vec3<f32> {
    return t.emissive + t.ambient + t.diffuse + t.specular;
}

// ln(1 + x) for x in (−1, 0]: the series for |x| < 2^-4 (six terms; the first omitted term
// x^7/7 is below 2.3e-10·|x|, far under f32's 6e-8), log(1 + x) elsewhere (there 1 + x is
// exact to 1 ulp of a number ≥ 0.5 and log's absolute error 2^-21 is relatively small
// against |ln(1 + x)| ≥ 0.06).
fn ln_1p(x: f32) -> f32 {
    if abs(x) < 0.0625 {
        return x * (1.0 + x * (-0.5 + x * (1.0 / 3.0 + x * (-0.25 + x * (0.2 + x * (-1.0 / 6.0))))));
    }
    return log(1.0 + x);
}

// max(0, cos)^n as exp(n·ln(1 − δ)) (terms::specular_power).
fn specular_power(cos_a: f32, delta: f32, n: f32) -> f32 {
    if n == 0.0 {
        return 1.0;
    }
    if !(cos_a > 0.0) {
        return 0.0;
    }
    var ln_c: f32;
    if delta < 0.5 {
        ln_c = ln_1p(-delta);
    } else {
        ln_c = log(min(cos_a, 1.0));
    }
    let e = n * ln_c;
    if e < EXP_UNDERFLOW {
        return 0.0;
    }
    return min(exp(e), 1.0);
}

// f_att = min(1, 1/(c1 + c2·d + c3·d²)) (terms::attenuation).
fn attenuation(c: vec3<f32>, d: f32) -> f32 {
    let den = c.x + c.y * d + c.z * d * d;
    if den <= 1.0 {
        return 1.0;
    }
    return 1.0 / den;
}

// 0 outside the cone, else (cos to axis)^exponent (terms::spot_factor).
fn spot_factor(cos_to_axis: f32, cos_cutoff: f32, exponent: f32) -> f32 {
    if cos_to_axis < cos_cutoff {
        return 0.0;
    }
    if exponent == 0.0 {
        return 1.0;
    }
    return pow(clamp(cos_to_axis, 0.0, 1.0), exponent);
}

// The equation at point p with oriented unit normal n and unit view vector v, for material
// m, ambient intensity ambient and the LIGHT_COUNT records of `lights`.
fn illuminate(m: Material, p: vec3<f32>, n: vec3<f32>, v: vec3<f32>, ambient: vec3<f32>) -> Terms {
    var out: Terms;
    out.emissive = vec3<f32>(0.0);
    out.ambient = vec3<f32>(0.0);
    out.diffuse = vec3<f32>(0.0);
    out.specular = vec3<f32>(0.0);
    if EMISSIVE {
        out.emissive = m.ke;
    }
    if AMBIENT {
        out.ambient = ambient * m.ka;
    }
    let diffuse = DIFFUSE && any(m.kd != vec3<f32>(0.0));
    let specular = SPECULAR != 0u && any(m.ks != vec3<f32>(0.0));
    if !diffuse && !specular {
        return out;
    }
    for (var i = 0u; i < LIGHT_COUNT; i++) {
        let light = lights[i];
        var l: vec3<f32>;
        var d = 0.0;
        var weight = 1.0;
        var positional = false;
        if !POSITIONAL || light.kind == KIND_DIRECTIONAL {
            l = -light.position;
        } else {
            // L and d towards a positional sample; a sample at the point itself is skipped
            let to = light.position - p;
            d = sqrt(dot(to, to));
            let inv = 1.0 / d;
            // (1/d finite) as the Rust's is_finite: |inv| below the largest f32
            if !(d > 0.0 && abs(inv) <= 3.4028235e38) {
                continue;
            }
            l = to * inv;
            positional = true;
            if SPOT && light.kind == KIND_SPOT {
                weight = spot_factor(dot(light.axis, -l), light.cos_cutoff, light.exponent);
                if !(weight > 0.0) {
                    continue;
                }
            }
        }
        let n_dot_l = dot(n, l);
        if !(n_dot_l > 0.0) {
            continue; // a light behind the surface lights nothing
        }
        var f_att = 1.0;
        if ATTENUATION && positional && light.attenuates != 0u {
            f_att = attenuation(light.attenuation, d);
        }
        let w = weight * f_att;
        if !(w > 0.0) {
            continue;
        }
        let li = light.intensity * w;
        if diffuse {
            out.diffuse += m.kd * li * clamp(n_dot_l, 0.0, 1.0);
        }
        if specular {
            var cos_a: f32;
            var delta: f32;
            if SPECULAR == 1u {
                // R = 2(N·L)N − L; δ = |R − V|²/2 is well conditioned where R·V ≈ 1
                let r = n * (2.0 * n_dot_l) - l;
                cos_a = dot(r, v);
                let rv = r - v;
                delta = dot(rv, rv) * 0.5;
            } else {
                let h0 = l + v;
                let h2 = dot(h0, h0);
                if !(h2 >= 1e-12) {
                    // L = −V: the halfway vector is undefined, no highlight
                    cos_a = 0.0;
                    delta = 1.0;
                } else {
                    let h = h0 * (1.0 / sqrt(h2));
                    cos_a = dot(n, h);
                    let nh = n - h;
                    delta = dot(nh, nh) * 0.5;
                }
            }
            let spec = specular_power(cos_a, delta, m.shininess);
            if spec > 0.0 {
                out.specular += m.ks * li * spec;
            }
        }
    }
    return out;
}
