// The GPU's rasterization path: flat, Gouraud and Phong shading through `illuminate`
// (illuminate.wgsl, prepended to this file). Everything is in view space; the clip matrix is
// `raster`'s gluPerspective converted to the API's depth range (gpu::clip_from_view).
//
// Geometry comes in one of two draws:
// - indexed (Gouraud and Phong where the adapter has `primitive_index`), as applications
//   draw meshes: vertex buffers and an index buffer, one invocation per vertex, the
//   triangle id from @builtin(primitive_index);
// - non-indexed (flat shading, or no `primitive_index`), pulled from storage buffers: three
//   invocations per triangle, so `vertex_index / 3` is the triangle and every corner reads
//   its triangle's data.
// A line ending in `// only: TAGS` is kept only when every tag holds (gpu::pipeline
// selects them): `indexed` / `non-indexed` for the draw, and one tag per varying the pass
// needs — `p` (position: Phong, depth), `n` (normal: Phong, the normal AOV), `total`
// (flat and Gouraud), `terms` (their four terms, AOV passes), `back` (two-sided indexed
// Gouraud) — so a varying nobody reads is not even declared: the driver neither stores
// nor interpolates it. `$SMOOTH` and `$FLAT_TERMS` become the frame's interpolation
// qualifiers (perspective or linear; flat for flat shading).

// 0: flat, 1: Gouraud, 2: Phong
override SHADING: u32 = 2u;
// flat shading lights the first vertex (true) or the centroid (false)
override FLAT_FIRST: bool = false;
// render.two_sided: back faces are lit with −N
override TWO_SIDED: bool = false;
// render.viewer: local (V = −P/|P|) or infinite (V = +z)
override VIEWER_LOCAL: bool = true;
// every triangle has material 0 (then a fragment reads no triangle record for it)
override ONE_MATERIAL: bool = false;
// the pass writes the terms, the normal or the depth (AOV passes) besides the beauty image
override WANT_TERMS: bool = false;
override WANT_NORMAL: bool = false;
override WANT_DEPTH: bool = false;

struct Frame {
    clip_from_view: mat4x4<f32>,
    ambient: vec3<f32>,
    light_count: u32,
}

struct Vertex {
    position: vec3<f32>,
    // Gouraud: the material the vertex is lit with (as `raster`: the last triangle's)
    material: u32,
}

struct Triangle {
    // unit geometric normal from the winding (view space)
    face: vec3<f32>,
    // bits 0..29: material; bit 30: seen from the front; bit 31: non-zero area
    packed: u32,
}

struct Chunk {
    // scene triangle id of this draw's first triangle
    first_triangle: u32,
}

@group(0) @binding(1) var<uniform> frame: Frame;
@group(0) @binding(2) var<storage, read> materials: array<Material>;
@group(1) @binding(0) var<storage, read> vertices: array<Vertex>;
@group(1) @binding(1) var<storage, read> normals: array<vec4<f32>>;
@group(1) @binding(2) var<storage, read> indices: array<u32>;
@group(1) @binding(3) var<storage, read> triangles: array<Triangle>;
@group(1) @binding(4) var<uniform> chunk: Chunk;

const MATERIAL_MASK: u32 = 0x3fffffffu;
const FRONT_BIT: u32 = 0x40000000u;
const VALID_BIT: u32 = 0x80000000u;

struct Varyings {
    // (invariant: every pass computes the same positions, so the same depths)
    @builtin(position) @invariant clip: vec4<f32>,
    // the triangle within the chunk (flat: the first vertex's, which all corners share)
    @location(0) @interpolate(flat) triangle: u32, // only: non-indexed
    @location(1) @interpolate($SMOOTH) p: vec3<f32>, // only: p
    @location(2) @interpolate($SMOOTH) n: vec3<f32>, // only: n
    @location(3) @interpolate($FLAT_TERMS) total: vec3<f32>, // only: total
    @location(4) @interpolate($FLAT_TERMS) emissive: vec3<f32>, // only: terms
    @location(5) @interpolate($FLAT_TERMS) ambient: vec3<f32>, // only: terms
    @location(6) @interpolate($FLAT_TERMS) diffuse: vec3<f32>, // only: terms
    @location(7) @interpolate($FLAT_TERMS) specular: vec3<f32>, // only: terms
    // two-sided Gouraud in the indexed draw: the vertex does not know which side its
    // triangle shows, so it is lit for both and the fragment picks (the same rule as
    // `raster`: the triangle's facing in 3D)
    @location(8) @interpolate($FLAT_TERMS) total_back: vec3<f32>, // only: indexed back
    @location(9) @interpolate($FLAT_TERMS) emissive_back: vec3<f32>, // only: indexed back terms
    @location(10) @interpolate($FLAT_TERMS) ambient_back: vec3<f32>, // only: indexed back terms
    @location(11) @interpolate($FLAT_TERMS) diffuse_back: vec3<f32>, // only: indexed back terms
    @location(12) @interpolate($FLAT_TERMS) specular_back: vec3<f32>, // only: indexed back terms
}

fn view_vector(p: vec3<f32>) -> vec3<f32> {
    if VIEWER_LOCAL {
        // (−p).try_normalize(), +z where p is the eye
        let l = sqrt(dot(p, p));
        if l > 0.0 && l <= 3.4028235e38 {
            return -p * (1.0 / l);
        }
    }
    return vec3<f32>(0.0, 0.0, 1.0);
}

// n / |n| where that is defined (V3::try_normalize), else the triangle's face normal (read
// only then: a fragment of a smooth mesh reads no triangle record for its normal).
fn normalize_or_face(n: vec3<f32>, triangle: u32) -> vec3<f32> {
    let l = sqrt(dot(n, n));
    if l > 0.0 && l <= 3.4028235e38 {
        return n * (1.0 / l);
    }
    return triangles[triangle].face;
}

// The face normal where the pass has no triangle id (an indexed pass that needs nothing else
// of its triangle: declaring @builtin(primitive_index) costs lavapipe 13-23% of a frame):
// the plane of the interpolated position, cross(∂p/∂x, ∂p/∂y), turned to the winding's side
// (towards the eye on a front face). It differs from the triangle's f64 face normal by the
// derivatives' rounding; it is used only where the interpolated normals cancel.
fn face_from_derivatives(p: vec3<f32>, front_facing: bool) -> vec3<f32> {
    let c = cross(dpdx(p), dpdy(p));
    let l = sqrt(dot(c, c));
    if !(l > 0.0 && l <= 3.4028235e38) {
        return vec3<f32>(0.0, 0.0, 1.0);
    }
    let f = c * (1.0 / l);
    if (dot(f, -p) >= 0.0) != front_facing {
        return -f;
    }
    return f;
}

fn normalize_or(n: vec3<f32>, fallback: vec3<f32>) -> vec3<f32> {
    let l = sqrt(dot(n, n));
    if l > 0.0 && l <= 3.4028235e38 {
        return n * (1.0 / l);
    }
    return fallback;
}

// The triangle is seen from its front (read only where the side matters: two-sided).
fn front_of(triangle: u32) -> bool {
    if !TWO_SIDED {
        return true;
    }
    return (triangles[triangle].packed & FRONT_BIT) != 0u;
}

fn material_of(triangle: u32) -> u32 {
    if ONE_MATERIAL {
        return 0u;
    }
    return triangles[triangle].packed & MATERIAL_MASK;
}

// shading::orient_normal: −N for a back face when two-sided.
fn orient(n: vec3<f32>, front: bool) -> vec3<f32> {
    if TWO_SIDED && !front {
        return -n;
    }
    return n;
}

fn shade_point(material: u32, p: vec3<f32>, n: vec3<f32>) -> Terms {
    return illuminate(materials[material], p, n, view_vector(p), frame.ambient);
}

// the indexed draw's vertex attributes (the same records as `vertices` and `normals`)
struct Attributes { // only: indexed
    @location(0) position: vec3<f32>, // only: indexed
    @location(1) material: u32, // only: indexed
    @location(2) normal: vec4<f32>, // only: indexed
} // only: indexed

@vertex
fn vs_main(@builtin(vertex_index) index: u32) -> Varyings { // only: non-indexed
fn vs_main(attr: Attributes) -> Varyings { // only: indexed
    var out: Varyings;
    let t = index / 3u; // only: non-indexed
    let corner = index - 3u * t; // only: non-indexed
    let tri = triangles[t]; // only: non-indexed
    let vi = indices[index]; // only: non-indexed
    out.triangle = t; // only: non-indexed
    if (tri.packed & VALID_BIT) == 0u { // only: non-indexed
        // zero area in 3D: no path draws it (z < 0 is outside the clip volume)
        out.clip = vec4<f32>(0.0, 0.0, -1.0, 1.0); // only: non-indexed
        return out; // only: non-indexed
    } // only: non-indexed
    let front = (tri.packed & FRONT_BIT) != 0u; // only: non-indexed
    let front = true; // only: indexed
    let vert = vertices[vi]; // only: non-indexed
    let vn = normals[vi].xyz; // only: non-indexed
    let vert = Vertex(attr.position, attr.material); // only: indexed
    let vn = attr.normal.xyz; // only: indexed
    out.clip = frame.clip_from_view * vec4<f32>(vert.position, 1.0);
    out.p = vert.position; // only: p
    out.n = vn; // only: n
    var lit: Terms;
    var shaded = false;
    if SHADING == 0u {
        // flat (non-indexed only): one evaluation per triangle, on its first corner (the
        // provoking vertex, whose flat outputs every fragment receives), with the face normal
        if corner == 0u { // only: non-indexed
            var at = vert.position;
            if !FLAT_FIRST {
                let b = vertices[indices[index + 1u]].position; // only: non-indexed
                let c = vertices[indices[index + 2u]].position; // only: non-indexed
                at = (vert.position + b + c) * (1.0 / 3.0); // only: non-indexed
            }
            lit = shade_point(tri.packed & MATERIAL_MASK, at, orient(tri.face, front)); // only: non-indexed
            shaded = true;
        } // only: non-indexed
    } else if SHADING == 1u {
        // Gouraud: the equation at the vertex, on the side its triangle shows
        lit = shade_point(vert.material, vert.position, orient(vn, front));
        shaded = true;
        if TWO_SIDED { // only: indexed
            let back = shade_point(vert.material, vert.position, -vn); // only: indexed
            out.total_back = terms_total(back); // only: indexed back
            out.emissive_back = back.emissive; // only: indexed back terms
            out.ambient_back = back.ambient; // only: indexed back terms
            out.diffuse_back = back.diffuse; // only: indexed back terms
            out.specular_back = back.specular; // only: indexed back terms
        } // only: indexed
    }
    if shaded {
        out.total = terms_total(lit); // only: total
        out.emissive = lit.emissive; // only: terms
        out.ambient = lit.ambient; // only: terms
        out.diffuse = lit.diffuse; // only: terms
        out.specular = lit.specular; // only: terms
    }
    return out;
}

// What one fragment produces; the generated entry point writes the parts its pass wants.
struct Shaded {
    total: vec3<f32>,
    terms: Terms,
    n: vec3<f32>,
    depth: f32,
    triangle: u32,
}

// `triangle`: the triangle within the chunk (the primitive index, or the flat varying; 0 in
// an indexed pass that reads nothing of it); `facing`: @builtin(front_facing) where that pass
// needs the face normal's side.
fn shade_fragment(in: Varyings, triangle: u32, facing: bool) -> Shaded {
    let front = front_of(triangle);
    var s: Shaded;
    s.triangle = chunk.first_triangle + triangle;
    if SHADING == 2u || WANT_NORMAL {
        // interpolated normals that cancel fall back to the face normal, as in `raster`
        s.n = orient(normalize_or_face(in.n, triangle), front); // only: n triangle
        s.n = orient(normalize_or(in.n, face_from_derivatives(in.p, facing)), front); // only: n no-triangle
    }
    if SHADING == 0u {
        s.n = orient(triangles[triangle].face, front);
    }
    if WANT_DEPTH {
        s.depth = sqrt(dot(in.p, in.p)); // only: p
    }
    if SHADING == 2u {
        s.terms = shade_point(material_of(triangle), in.p, s.n); // only: p
        s.total = terms_total(s.terms);
    } else {
        s.total = in.total; // only: total
        if WANT_TERMS {
            s.terms.emissive = in.emissive; // only: terms
            s.terms.ambient = in.ambient; // only: terms
            s.terms.diffuse = in.diffuse; // only: terms
            s.terms.specular = in.specular; // only: terms
        }
        if TWO_SIDED && !front { // only: indexed
            s.total = in.total_back; // only: indexed back
            s.terms.emissive = in.emissive_back; // only: indexed back terms
            s.terms.ambient = in.ambient_back; // only: indexed back terms
            s.terms.diffuse = in.diffuse_back; // only: indexed back terms
            s.terms.specular = in.specular_back; // only: indexed back terms
        } // only: indexed
    }
    return s;
}
