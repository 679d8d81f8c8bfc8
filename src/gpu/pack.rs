//! The scene in the GPU's memory layout: the structs of `illuminate.wgsl` and `raster.wgsl`
//! as `#[repr(C)]` Pod types, and the split of a mesh into draws that fit the adapter's
//! buffer limits.

use bytemuck::{Pod, Zeroable};

use crate::math::Rgb;
use crate::shading::{Emitter, Light, Material};

/// `Light` of illuminate.wgsl: one point-like sample, view space.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuLight {
    /// Position, or the unit direction of travel (directional).
    pub position: [f32; 3],
    /// 0 directional, 1 point (and area sample), 2 spot.
    pub kind: u32,
    /// `I_p` (an area light's `intensity / count`).
    pub intensity: [f32; 3],
    /// 1 if the light attenuates.
    pub attenuates: u32,
    /// `(c1, c2, c3)`.
    pub attenuation: [f32; 3],
    /// Spot: `cos(cutoff)`.
    pub cos_cutoff: f32,
    /// Spot: the unit axis.
    pub axis: [f32; 3],
    /// Spot: the falloff exponent.
    pub exponent: f32,
}

/// `Material` of illuminate.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuMaterial {
    ke: [f32; 3],
    shininess: f32,
    ka: [f32; 3],
    _pad0: f32,
    kd: [f32; 3],
    _pad1: f32,
    ks: [f32; 3],
    _pad2: f32,
}

impl From<&Material<f32>> for GpuMaterial {
    fn from(m: &Material<f32>) -> Self {
        let c = |x: Rgb<f32>| [x.r, x.g, x.b];
        GpuMaterial {
            ke: c(m.ke),
            shininess: m.shininess,
            ka: c(m.ka),
            _pad0: 0.0,
            kd: c(m.kd),
            _pad1: 0.0,
            ks: c(m.ks),
            _pad2: 0.0,
        }
    }
}

/// The lights as the GPU iterates them: one record per sample, in the order
/// `shading::illuminate` visits them (lights in order, an area light's samples row by row),
/// so the sums are added in the same order.
pub fn lights(lights: &[Light<f32>]) -> Vec<GpuLight> {
    let mut out = Vec::new();
    for l in lights {
        let i = l.intensity;
        let (attenuates, attenuation) = match l.attenuation {
            Some(c) => (1, c),
            None => (0, [0.0; 3]),
        };
        let base = GpuLight {
            position: [0.0; 3],
            kind: 1,
            intensity: [i.r, i.g, i.b],
            attenuates,
            attenuation,
            cos_cutoff: -1.0,
            axis: [0.0; 3],
            exponent: 0.0,
        };
        let v = |p: &crate::math::V3<f32>| [p.x, p.y, p.z];
        match &l.emitter {
            Emitter::Directional { direction } => out.push(GpuLight {
                position: v(direction),
                kind: 0,
                attenuates: 0,
                ..base
            }),
            Emitter::Point { position } => out.push(GpuLight {
                position: v(position),
                ..base
            }),
            Emitter::Spot {
                position,
                axis,
                cos_cutoff,
                exponent,
            } => out.push(GpuLight {
                position: v(position),
                kind: 2,
                axis: v(axis),
                cos_cutoff: *cos_cutoff,
                exponent: *exponent,
                ..base
            }),
            Emitter::Area { samples } => {
                // the Rust's i_p = intensity · (1/count), in f32
                let share = i * (1.0 / samples.len() as f32);
                for s in samples {
                    out.push(GpuLight {
                        position: v(s),
                        intensity: [share.r, share.g, share.b],
                        ..base
                    });
                }
            }
        }
    }
    out
}

/// `Frame` of raster.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuFrame {
    /// Column-major clip-from-view matrix (the API's depth range).
    pub clip_from_view: [[f32; 4]; 4],
    /// `I_a`.
    pub ambient: [f32; 3],
    /// Light records in use.
    pub light_count: u32,
}

/// `Vertex` of raster.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuVertex {
    /// View-space position.
    pub position: [f32; 3],
    /// Material for Gouraud lighting.
    pub material: u32,
}

/// `Triangle` of raster.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuTriangle {
    /// Unit geometric normal, view space.
    pub face: [f32; 3],
    /// Material (bits 0..29), front (bit 30), valid (bit 31).
    pub packed: u32,
}

/// Material indices must fit the 30 bits `GpuTriangle::packed` gives them.
pub const MAX_MATERIALS: usize = 1 << 30;

/// One draw: a run of the scene's triangles and the vertices they use.
pub struct Chunk {
    /// Scene id of the first triangle.
    pub first_triangle: u32,
    /// Vertices (positions and Gouraud materials).
    pub vertices: Vec<GpuVertex>,
    /// Unit vertex normals (w = 0).
    pub normals: Vec<[f32; 4]>,
    /// Three indices per triangle, into this chunk's vertices (three equal ones for a
    /// triangle of zero area).
    pub indices: Vec<u32>,
    /// Per-triangle data.
    pub triangles: Vec<GpuTriangle>,
}

/// Bytes per triangle in the largest per-draw buffer when every corner has its own vertex:
/// three 16-byte vertices (positions, and as many normals).
pub const WORST_BYTES_PER_TRIANGLE: u64 = 48;

/// The scene's geometry split into draws of at most `max_triangles` triangles (all of it in
/// one draw, with the shared vertex arrays as they are, when it fits).
///
/// `pos`, `nrm`: view-space vertices; `triangles`: vertex indices; `material_of`, `face`,
/// `front`, `valid`: per triangle; `vertex_material`: per vertex.
#[allow(clippy::too_many_arguments)]
pub fn chunks(
    pos: &[[f32; 3]],
    nrm: &[[f32; 3]],
    vertex_material: &[u32],
    triangles: &[[u32; 3]],
    material_of: &[u32],
    face: &[[f32; 3]],
    front: &[bool],
    valid: &[bool],
    max_triangles: usize,
) -> Vec<Chunk> {
    let tri = |t: usize| GpuTriangle {
        face: face[t],
        packed: material_of[t]
            | if front[t] { 1 << 30 } else { 0 }
            | if valid[t] { 1 << 31 } else { 0 },
    };
    let vertex = |v: usize| GpuVertex {
        position: pos[v],
        material: vertex_material[v],
    };
    let normal = |v: usize| {
        let n = nrm[v];
        [n[0], n[1], n[2], 0.0]
    };
    if triangles.len() <= max_triangles {
        return vec![Chunk {
            first_triangle: 0,
            vertices: (0..pos.len()).map(vertex).collect(),
            normals: (0..pos.len()).map(normal).collect(),
            indices: triangles
                .iter()
                .zip(valid)
                .flat_map(|(t, &v)| if v { *t } else { [t[0]; 3] })
                .collect(),
            triangles: (0..triangles.len()).map(tri).collect(),
        }];
    }
    let max_triangles = max_triangles.max(1);
    let mut out = Vec::new();
    // local index of each scene vertex in the chunk being built (u32::MAX: not yet in it)
    let mut local = vec![u32::MAX; pos.len()];
    for start in (0..triangles.len()).step_by(max_triangles) {
        let end = (start + max_triangles).min(triangles.len());
        let mut c = Chunk {
            first_triangle: start as u32,
            vertices: Vec::new(),
            normals: Vec::new(),
            indices: Vec::with_capacity(3 * (end - start)),
            triangles: (start..end).map(tri).collect(),
        };
        let mut used = Vec::new();
        for (k, t) in triangles[start..end].iter().enumerate() {
            // a zero-area triangle is drawn as three copies of one vertex: nothing to
            // rasterize in an indexed draw (a non-indexed one reads its valid bit)
            let t = if valid[start + k] { *t } else { [t[0]; 3] };
            for v in t {
                let v = v as usize;
                if local[v] == u32::MAX {
                    local[v] = c.vertices.len() as u32;
                    c.vertices.push(vertex(v));
                    c.normals.push(normal(v));
                    used.push(v);
                }
                c.indices.push(local[v]);
            }
        }
        for v in used {
            local[v] = u32::MAX;
        }
        out.push(c);
    }
    out
}
