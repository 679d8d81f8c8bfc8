//! Procedural shapes, in object space, each with its exact surface normal.
//!
//! Every shape is centred on the origin with `+y` up. Triangles are wound counter-clockwise
//! seen from outside (checked against the exact normal at each triangle's centroid), and
//! each vertex carries the exact normal of the true surface there (these are the shape's
//! `normals = "file"`).

use std::collections::HashMap;

use glam::DVec3;

use super::SourceMesh;

/// A procedural shape and its parameters (scene fields in brackets, defaults after `=`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "shape", rename_all = "kebab-case")]
pub enum Shape {
    /// A sphere of `radius` (= 1) from an icosahedron whose faces are split in four
    /// `subdivisions` (= 3) times, new vertices projected onto the sphere:
    /// `20·4^s` triangles, `10·4^s + 2` vertices.
    Icosphere {
        /// Sphere radius.
        radius: f64,
        /// Number of 1-to-4 splits.
        subdivisions: u32,
    },
    /// A latitude–longitude sphere of `radius` (= 1) with `segments` (= 32) around the
    /// y axis and `rings` (= 16) bands from pole to pole: `2·segments·(rings − 1)` triangles.
    UvSphere {
        /// Sphere radius.
        radius: f64,
        /// Divisions around the y axis (≥ 3).
        segments: u32,
        /// Bands from pole to pole (≥ 2).
        rings: u32,
    },
    /// A torus around the y axis: tube centre at distance `major_radius` (= 1) from the axis,
    /// tube radius `minor_radius` (= 0.3); `segments` (= 64) around the axis, `rings` (= 32)
    /// around the tube: `2·segments·rings` triangles.
    Torus {
        /// Distance from the axis to the tube's centre line.
        major_radius: f64,
        /// Tube radius.
        minor_radius: f64,
        /// Divisions around the y axis (≥ 3).
        segments: u32,
        /// Divisions around the tube (≥ 3).
        rings: u32,
    },
    /// A square of side `size` (= 2) in the xz plane, normal `+y`, split into
    /// `2^subdivisions` (= 0) cells per side, two triangles per cell.
    Plane {
        /// Side length.
        size: f64,
        /// log2 of the cells per side.
        subdivisions: u32,
    },
    /// An axis-aligned cube of edge `size` (= 2), each face a `2^subdivisions` (= 0) grid;
    /// faces do not share vertices (each has its own flat normal).
    Cube {
        /// Edge length.
        size: f64,
        /// log2 of the cells per face side.
        subdivisions: u32,
    },
    /// A closed cylinder around the y axis of `radius` (= 1) and `height` (= 2), `segments`
    /// (= 32) around; the side and the two caps (fans around their centres) have their own
    /// vertices: `4·segments` triangles.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Height (from −height/2 to +height/2).
        height: f64,
        /// Divisions around the y axis (≥ 3).
        segments: u32,
    },
}

impl Shape {
    /// The shape's name as written in scene files.
    pub fn name(&self) -> &'static str {
        match self {
            Shape::Icosphere { .. } => "icosphere",
            Shape::UvSphere { .. } => "uv-sphere",
            Shape::Torus { .. } => "torus",
            Shape::Plane { .. } => "plane",
            Shape::Cube { .. } => "cube",
            Shape::Cylinder { .. } => "cylinder",
        }
    }

    /// The same surface tessellated at level `s` (what `refshade sweep --subdivisions` sets):
    /// icosphere, plane and cube get `subdivisions = s` (`×4` triangles per level); the torus
    /// `segments = 6·2^s`, `rings = 3·2^s`, the uv-sphere `segments = 6·2^s`,
    /// `rings = 3·2^s + 1` (both `×4`: `2·6·3·4^s` triangles); the cylinder
    /// `segments = 6·2^s` (its caps and side are flat along y, so `×2`). Sizes and radii stay.
    pub fn at_level(&self, s: u32) -> Shape {
        let seg = 6u32.saturating_mul(1u32.checked_shl(s).unwrap_or(u32::MAX));
        let rings = seg / 2;
        match *self {
            Shape::Icosphere { radius, .. } => Shape::Icosphere {
                radius,
                subdivisions: s,
            },
            Shape::UvSphere { radius, .. } => Shape::UvSphere {
                radius,
                segments: seg,
                rings: rings + 1,
            },
            Shape::Torus {
                major_radius,
                minor_radius,
                ..
            } => Shape::Torus {
                major_radius,
                minor_radius,
                segments: seg,
                rings,
            },
            Shape::Plane { size, .. } => Shape::Plane {
                size,
                subdivisions: s,
            },
            Shape::Cube { size, .. } => Shape::Cube {
                size,
                subdivisions: s,
            },
            Shape::Cylinder { radius, height, .. } => Shape::Cylinder {
                radius,
                height,
                segments: seg,
            },
        }
    }

    /// The number of triangles [`Shape::mesh`] will produce (computed without building it,
    /// so the loader can refuse absurd sizes up front).
    pub fn triangle_count(&self) -> u64 {
        match *self {
            Shape::Icosphere { subdivisions, .. } => 20 * 4u64.saturating_pow(subdivisions),
            Shape::UvSphere {
                segments, rings, ..
            } => 2 * segments as u64 * (rings as u64 - 1),
            Shape::Torus {
                segments, rings, ..
            } => 2 * segments as u64 * rings as u64,
            Shape::Plane { subdivisions, .. } => 2 * 4u64.saturating_pow(subdivisions),
            Shape::Cube { subdivisions, .. } => 12 * 4u64.saturating_pow(subdivisions),
            Shape::Cylinder { segments, .. } => 4 * segments as u64,
        }
    }

    /// The exact unit normal of the true surface at (or nearest to) the object-space point `p`.
    ///
    /// Sphere: `p/|p|`. Torus: `(p − c)/|p − c|` with `c` the nearest point of the tube's
    /// centre circle. Plane: `+y`. Cube: the axis of the largest `|p_i|`, signed. Cylinder:
    /// `±y` on the caps (`|y| = h/2` up to 10⁻⁹·h), otherwise `(x, 0, z)/√(x² + z²)`.
    pub fn exact_normal(&self, p: DVec3) -> DVec3 {
        match *self {
            Shape::Icosphere { .. } | Shape::UvSphere { .. } => p.normalize_or_zero(),
            Shape::Torus { major_radius, .. } => {
                let radial = DVec3::new(p.x, 0.0, p.z).normalize_or(DVec3::X);
                (p - radial * major_radius).normalize_or_zero()
            }
            Shape::Plane { .. } => DVec3::Y,
            Shape::Cube { .. } => {
                let a = p.abs();
                if a.x >= a.y && a.x >= a.z {
                    DVec3::X * p.x.signum()
                } else if a.y >= a.z {
                    DVec3::Y * p.y.signum()
                } else {
                    DVec3::Z * p.z.signum()
                }
            }
            Shape::Cylinder { height, .. } => {
                if (p.y.abs() - height / 2.0).abs() <= 1e-9 * height {
                    DVec3::Y * p.y.signum()
                } else {
                    DVec3::new(p.x, 0.0, p.z).normalize_or_zero()
                }
            }
        }
    }

    /// Builds the triangle mesh, with exact vertex normals and outward (CCW) winding.
    pub fn mesh(&self) -> SourceMesh {
        // Vertices on creases (cube edges, cylinder rims) are split per face, and take the
        // normal of their own face; the smooth shapes take the exact normal at the vertex.
        let mut face_normals: Option<Vec<DVec3>> = None;
        let (positions, mut triangles) = match *self {
            Shape::Icosphere {
                radius,
                subdivisions,
            } => icosphere(radius, subdivisions),
            Shape::UvSphere {
                radius,
                segments,
                rings,
            } => uv_sphere(radius, segments, rings),
            Shape::Torus {
                major_radius,
                minor_radius,
                segments,
                rings,
            } => torus(major_radius, minor_radius, segments, rings),
            Shape::Plane { size, subdivisions } => {
                let mut pos = Vec::new();
                let mut tris = Vec::new();
                grid(
                    &mut pos,
                    &mut tris,
                    DVec3::ZERO,
                    DVec3::X * size,
                    DVec3::Z * size,
                    1 << subdivisions,
                );
                (pos, tris)
            }
            Shape::Cube { size, subdivisions } => {
                let h = size / 2.0;
                let mut pos = Vec::new();
                let mut tris = Vec::new();
                let mut normals = Vec::new();
                for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
                    for sign in [1.0, -1.0] {
                        let n = axis * sign;
                        let u = DVec3::new(axis.y, axis.z, axis.x) * size;
                        let v = n.cross(u).normalize() * size;
                        grid(&mut pos, &mut tris, n * h, u, v, 1 << subdivisions);
                        normals.resize(pos.len(), n);
                    }
                }
                face_normals = Some(normals);
                (pos, tris)
            }
            Shape::Cylinder {
                radius,
                height,
                segments,
            } => {
                let (pos, tris, normals) = cylinder(radius, height, segments);
                face_normals = Some(normals);
                (pos, tris)
            }
        };
        // Orient every triangle outward: its geometric normal must agree with the exact
        // normal at its centroid (all these surfaces are orientable and closed or planar).
        for t in triangles.iter_mut() {
            let [a, b, c] = t.map(|i| positions[i as usize]);
            let centroid = (a + b + c) / 3.0;
            if (b - a).cross(c - a).dot(self.exact_normal(centroid)) < 0.0 {
                t.swap(1, 2);
            }
        }
        let normals = face_normals
            .unwrap_or_else(|| positions.iter().map(|p| self.exact_normal(*p)).collect());
        let material_ids = vec![0; triangles.len()];
        SourceMesh {
            positions,
            normals: Some(normals),
            triangles,
            normal_triangles: None,
            material_ids,
        }
    }
}

fn icosphere(radius: f64, subdivisions: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut pos: Vec<DVec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize() * radius)
    .collect();
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::with_capacity(tris.len() * 3 / 2);
        let mut next = Vec::with_capacity(tris.len() * 4);
        let mut midpoint = |a: u32, b: u32, pos: &mut Vec<DVec3>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                pos.push(((pos[a as usize] + pos[b as usize]) / 2.0).normalize() * radius);
                pos.len() as u32 - 1
            })
        };
        for &[a, b, c] in &tris {
            let ab = midpoint(a, b, &mut pos);
            let bc = midpoint(b, c, &mut pos);
            let ca = midpoint(c, a, &mut pos);
            next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        tris = next;
    }
    (pos, tris)
}

fn uv_sphere(radius: f64, segments: u32, rings: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    use std::f64::consts::{PI, TAU};
    let mut pos = vec![DVec3::Y * radius];
    for r in 1..rings {
        let theta = PI * r as f64 / rings as f64;
        for s in 0..segments {
            let phi = TAU * s as f64 / segments as f64;
            pos.push(
                DVec3::new(
                    theta.sin() * phi.cos(),
                    theta.cos(),
                    theta.sin() * phi.sin(),
                ) * radius,
            );
        }
    }
    pos.push(-DVec3::Y * radius);
    let south = pos.len() as u32 - 1;
    let ring = |r: u32, s: u32| 1 + (r - 1) * segments + s % segments;
    let mut tris = Vec::new();
    for s in 0..segments {
        tris.push([0, ring(1, s), ring(1, s + 1)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            let (a, b, c, d) = (
                ring(r, s),
                ring(r, s + 1),
                ring(r + 1, s),
                ring(r + 1, s + 1),
            );
            tris.push([a, c, d]);
            tris.push([a, d, b]);
        }
    }
    for s in 0..segments {
        tris.push([south, ring(rings - 1, s + 1), ring(rings - 1, s)]);
    }
    (pos, tris)
}

fn torus(major: f64, minor: f64, segments: u32, rings: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    use std::f64::consts::TAU;
    let mut pos = Vec::with_capacity((segments * rings) as usize);
    for s in 0..segments {
        let u = TAU * s as f64 / segments as f64;
        for r in 0..rings {
            let v = TAU * r as f64 / rings as f64;
            let w = major + minor * v.cos();
            pos.push(DVec3::new(w * u.cos(), minor * v.sin(), w * u.sin()));
        }
    }
    let idx = |s: u32, r: u32| (s % segments) * rings + r % rings;
    let mut tris = Vec::new();
    for s in 0..segments {
        for r in 0..rings {
            let (a, b, c, d) = (idx(s, r), idx(s + 1, r), idx(s, r + 1), idx(s + 1, r + 1));
            tris.push([a, b, d]);
            tris.push([a, d, c]);
        }
    }
    (pos, tris)
}

/// Appends an `n×n` grid of quads centred on `centre`, spanned by the full edges `u` and `v`.
fn grid(pos: &mut Vec<DVec3>, tris: &mut Vec<[u32; 3]>, centre: DVec3, u: DVec3, v: DVec3, n: u32) {
    let base = pos.len() as u32;
    for j in 0..=n {
        for i in 0..=n {
            let s = i as f64 / n as f64 - 0.5;
            let t = j as f64 / n as f64 - 0.5;
            pos.push(centre + u * s + v * t);
        }
    }
    let id = |i: u32, j: u32| base + j * (n + 1) + i;
    for j in 0..n {
        for i in 0..n {
            tris.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            tris.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
}

fn cylinder(radius: f64, height: f64, segments: u32) -> (Vec<DVec3>, Vec<[u32; 3]>, Vec<DVec3>) {
    use std::f64::consts::TAU;
    let h = height / 2.0;
    let rim = |s: u32, y: f64| {
        let a = TAU * (s % segments) as f64 / segments as f64;
        DVec3::new(radius * a.cos(), y, radius * a.sin())
    };
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    let mut normals = Vec::new();
    // side: its own ring of vertices at each end
    for s in 0..segments {
        pos.push(rim(s, -h));
        pos.push(rim(s, h));
        let n = DVec3::new(rim(s, 0.0).x, 0.0, rim(s, 0.0).z) / radius;
        normals.extend([n, n]);
    }
    for s in 0..segments {
        let (a, b) = (2 * s, 2 * s + 1);
        let (c, d) = (2 * ((s + 1) % segments), 2 * ((s + 1) % segments) + 1);
        tris.push([a, c, d]);
        tris.push([a, d, b]);
    }
    // caps: a centre vertex and a rim of their own
    for y in [h, -h] {
        let centre = pos.len() as u32;
        pos.push(DVec3::new(0.0, y, 0.0));
        for s in 0..segments {
            pos.push(rim(s, y));
        }
        normals.resize(pos.len(), DVec3::Y * y.signum());
        for s in 0..segments {
            tris.push([centre, centre + 1 + s, centre + 1 + (s + 1) % segments]);
        }
    }
    (pos, tris, normals)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_level_multiplies_the_triangles_as_documented() {
        for shape in all_shapes() {
            for s in 0..4 {
                let (a, b) = (shape.at_level(s), shape.at_level(s + 1));
                assert_eq!(a.mesh().triangles.len() as u64, a.triangle_count());
                let factor = if matches!(shape, Shape::Cylinder { .. }) {
                    2
                } else {
                    4
                };
                assert_eq!(
                    b.triangle_count(),
                    factor * a.triangle_count(),
                    "{shape:?} {s}"
                );
                // the surface itself is untouched: same exact normal everywhere
                let p = DVec3::new(0.3, 0.4, 0.5);
                assert_eq!(a.exact_normal(p), shape.exact_normal(p));
            }
        }
    }

    fn all_shapes() -> Vec<Shape> {
        vec![
            Shape::Icosphere {
                radius: 1.5,
                subdivisions: 2,
            },
            Shape::UvSphere {
                radius: 1.0,
                segments: 12,
                rings: 7,
            },
            Shape::Torus {
                major_radius: 1.0,
                minor_radius: 0.3,
                segments: 16,
                rings: 8,
            },
            Shape::Plane {
                size: 2.0,
                subdivisions: 2,
            },
            Shape::Cube {
                size: 2.0,
                subdivisions: 1,
            },
            Shape::Cylinder {
                radius: 1.0,
                height: 2.0,
                segments: 10,
            },
        ]
    }

    #[test]
    fn triangle_counts_match_the_documented_formulas() {
        for s in all_shapes() {
            assert_eq!(
                s.mesh().triangles.len() as u64,
                s.triangle_count(),
                "{}",
                s.name()
            );
        }
    }

    #[test]
    fn vertices_lie_on_the_true_surface() {
        for s in all_shapes() {
            let m = s.mesh();
            for p in &m.positions {
                let off = match s {
                    Shape::Icosphere { radius, .. } | Shape::UvSphere { radius, .. } => {
                        p.length() - radius
                    }
                    Shape::Torus {
                        major_radius,
                        minor_radius,
                        ..
                    } => {
                        (DVec3::new(p.x, 0.0, p.z).length() - major_radius).hypot(p.y)
                            - minor_radius
                    }
                    Shape::Plane { .. } => p.y,
                    Shape::Cube { size, .. } => p.abs().max_element() - size / 2.0,
                    Shape::Cylinder { radius, height, .. } => {
                        let r = DVec3::new(p.x, 0.0, p.z).length();
                        (r - radius).max(p.y.abs() - height / 2.0)
                    }
                };
                assert!(off.abs() < 1e-12, "{}: {p} off by {off}", s.name());
            }
        }
    }

    #[test]
    fn vertex_normals_are_the_exact_normals_of_their_faces() {
        // at every triangle's centroid (strictly inside one face of the true surface) the
        // exact normal lies among the triangle's vertex normals: its angle to each is at most
        // their largest pairwise angle (0 on flat faces: cube, plane, cylinder caps)
        for s in all_shapes() {
            let m = s.mesh();
            let ns = m.normals.as_ref().unwrap();
            for t in &m.triangles {
                let [a, b, c] = t.map(|i| m.positions[i as usize]);
                let exact = s.exact_normal((a + b + c) / 3.0);
                let n = t.map(|i| ns[i as usize]);
                let spread = n[0]
                    .angle_between(n[1])
                    .max(n[1].angle_between(n[2]))
                    .max(n[2].angle_between(n[0]));
                for v in n {
                    let ang = v.angle_between(exact);
                    assert!(
                        ang <= spread + 1e-7,
                        "{}: vertex normal {v} vs face {exact}",
                        s.name()
                    );
                }
            }
        }
    }

    #[test]
    fn closed_shapes_have_every_edge_shared_by_two_opposite_triangles() {
        // On a closed, consistently wound mesh every directed edge appears once and its
        // reverse once. The cube and cylinder split vertices at creases, so weld by position.
        for s in all_shapes()
            .into_iter()
            .filter(|s| !matches!(s, Shape::Plane { .. }))
        {
            let m = s.mesh();
            let key = |i: u32| {
                let p = m.positions[i as usize];
                (
                    (p.x * 1e9).round() as i64,
                    (p.y * 1e9).round() as i64,
                    (p.z * 1e9).round() as i64,
                )
            };
            let mut edges: HashMap<_, i32> = HashMap::new();
            for t in &m.triangles {
                for k in 0..3 {
                    let (a, b) = (key(t[k]), key(t[(k + 1) % 3]));
                    *edges.entry((a, b)).or_default() += 1;
                }
            }
            for ((a, b), n) in &edges {
                assert_eq!(*n, 1, "{}: directed edge used {n} times", s.name());
                assert_eq!(
                    edges.get(&(*b, *a)),
                    Some(&1),
                    "{}: edge without its twin",
                    s.name()
                );
            }
        }
    }
}
