//! Vertex normals: from the source, averaged from the faces, or one per face.

// Fx hashing: the keys are our own vertex indices and float bits, not attacker-chosen, and
// SipHash was most of the load time of a 1.3M-triangle mesh.
use rustc_hash::FxHashMap as HashMap;

use glam::DVec3;

use super::{Mesh, SourceMesh};

/// Where vertex normals come from (`normals` in the scene).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NormalSource {
    /// The source's own normals: the OBJ's `vn`, or a procedural shape's exact normals.
    File,
    /// Averaged from the adjacent faces (see [`Weighting`], `weld`, `crease_deg`).
    Smooth,
    /// Each triangle its own face normal (vertices are split).
    Faceted,
}

/// How face normals are weighted when averaged at a vertex (`weighting` in the scene).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Weighting {
    /// The seed's plain mean: `n_v = Σ n_f / |Σ n_f|` over unit face normals.
    Uniform,
    /// Each face normal weighted by the face's area (the unnormalized cross product).
    Area,
    /// Each unit face normal weighted by the face's angle at the vertex
    /// (Thürmer & Wüthrich 1998).
    Angle,
}

/// The normal settings of one object.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct NormalOptions {
    /// Where normals come from.
    pub source: NormalSource,
    /// Smooth normals: the weighting.
    pub weighting: Weighting,
    /// Smooth normals: an edge whose dihedral angle (between the two face normals) exceeds
    /// this many degrees keeps separate normals on each side; 180 = no creases.
    pub crease_deg: f64,
    /// Smooth normals: merge vertices at exactly equal positions first.
    pub weld: bool,
}

/// Why normals could not be produced.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NormalError {
    /// `normals = "file"` on a source without normals.
    #[error(
        "normals = \"file\" but the mesh has no vertex normals (use \"smooth\" or \"faceted\")"
    )]
    NoFileNormals,
}

/// Builds the final mesh: chooses the vertex normals, and splits vertices wherever a corner
/// needs its own normal or material.
///
/// A corner whose normal would be zero or undefined (a vertex whose averaged normal
/// vanishes, a zero `vn`) takes the normal of its face instead (research §4.6).
pub fn build(src: &SourceMesh, opt: &NormalOptions) -> Result<Mesh, NormalError> {
    let face: Vec<DVec3> = src.triangles.iter().map(|t| face_cross(src, t)).collect();
    let unit_face: Vec<DVec3> = face.iter().map(|c| c.normalize_or_zero()).collect();
    let corner_normals: Vec<[DVec3; 3]> = match opt.source {
        NormalSource::File => {
            let ns = src.normals.as_ref().ok_or(NormalError::NoFileNormals)?;
            let idx = src.normal_triangles.as_ref().unwrap_or(&src.triangles);
            idx.iter().map(|t| t.map(|i| ns[i as usize])).collect()
        }
        NormalSource::Faceted => unit_face.iter().map(|n| [*n; 3]).collect(),
        NormalSource::Smooth => smooth(src, opt, &face, &unit_face),
    };
    // Welded smooth meshes share a vertex wherever position, normal and material agree.
    let topo = match (opt.source, opt.weld) {
        (NormalSource::Smooth, true) => weld(&src.positions),
        _ => (0..src.positions.len() as u32).collect(),
    };
    Ok(assemble(src, &topo, &corner_normals, &unit_face))
}

fn face_cross(src: &SourceMesh, t: &[u32; 3]) -> DVec3 {
    let [a, b, c] = t.map(|i| src.positions[i as usize]);
    (b - a).cross(c - a)
}

/// For each vertex, the first vertex at exactly the same position (−0 and +0 equal).
fn weld(positions: &[DVec3]) -> Vec<u32> {
    let mut seen: HashMap<[u64; 3], u32> =
        HashMap::with_capacity_and_hasher(positions.len(), Default::default());
    positions
        .iter()
        .enumerate()
        .map(|(i, p)| {
            *seen
                .entry(p.to_array().map(|x| (x + 0.0).to_bits()))
                .or_insert(i as u32)
        })
        .collect()
}

/// One vertex per distinct (topological vertex, normal bits, material) triple, in order of
/// first use.
fn assemble(src: &SourceMesh, topo: &[u32], corners: &[[DVec3; 3]], unit_face: &[DVec3]) -> Mesh {
    let mut map: HashMap<(u32, [u64; 3], u32), u32> =
        HashMap::with_capacity_and_hasher(src.positions.len(), Default::default());
    let mut mesh = Mesh {
        positions: Vec::with_capacity(src.positions.len()),
        normals: Vec::with_capacity(src.positions.len()),
        triangles: Vec::with_capacity(src.triangles.len()),
        material_ids: src.material_ids.clone(),
    };
    for (t, tri) in src.triangles.iter().enumerate() {
        let mat = src.material_ids.get(t).copied().unwrap_or(0);
        let mut out = [0u32; 3];
        for k in 0..3 {
            let n = corners[t][k];
            let n = match n.try_normalize() {
                Some(n) => n,
                None => unit_face[t],
            };
            let key = (
                topo[tri[k] as usize],
                n.to_array().map(|x| (x + 0.0).to_bits()),
                mat,
            );
            out[k] = *map.entry(key).or_insert_with(|| {
                mesh.positions.push(src.positions[tri[k] as usize]);
                mesh.normals.push(n);
                mesh.positions.len() as u32 - 1
            });
        }
        mesh.triangles.push(out);
    }
    if mesh.material_ids.len() != mesh.triangles.len() {
        mesh.material_ids = vec![0; mesh.triangles.len()];
    }
    mesh
}

/// Averaged normals per corner.
fn smooth(
    src: &SourceMesh,
    opt: &NormalOptions,
    face: &[DVec3],
    unit_face: &[DVec3],
) -> Vec<[DVec3; 3]> {
    // Topological vertex of each source vertex: welded by exact position, or itself.
    let topo: Vec<u32> = if opt.weld {
        weld(&src.positions)
    } else {
        (0..src.positions.len() as u32).collect()
    };
    let tri_topo = |t: usize| src.triangles[t].map(|i| topo[i as usize]);
    // The weight of triangle t at its corner k.
    let weighted = |t: usize, k: usize| -> DVec3 {
        match opt.weighting {
            Weighting::Uniform => unit_face[t],
            Weighting::Area => face[t] * 0.5,
            Weighting::Angle => {
                let p = src.triangles[t].map(|i| src.positions[i as usize]);
                let (a, b) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
                unit_face[t]
                    * a.angle_between(b).max(0.0)
                    * f64::from(face[t].length_squared() > 0.0)
            }
        }
    };
    let weight_norm = |t: usize, k: usize| -> f64 {
        match opt.weighting {
            Weighting::Uniform => unit_face[t].length(),
            _ => weighted(t, k).length(),
        }
    };
    let n_tris = src.triangles.len();
    // Corner groups sharing one averaged normal: every corner at a vertex (crease 180), or
    // corners joined across edges no sharper than the crease angle.
    let mut uf = UnionFind::new(n_tris * 3);
    if opt.crease_deg >= 180.0 {
        // the first corner seen at each topological vertex
        let mut first = vec![usize::MAX; src.positions.len()];
        for t in 0..n_tris {
            for (k, v) in tri_topo(t).into_iter().enumerate() {
                let c = &mut first[v as usize];
                if *c == usize::MAX {
                    *c = t * 3 + k;
                }
                uf.union(*c, t * 3 + k);
            }
        }
    } else {
        let cos_crease = opt.crease_deg.to_radians().cos();
        let mut edges: HashMap<(u32, u32), Vec<(usize, usize, usize)>> = HashMap::default();
        for t in 0..n_tris {
            let v = tri_topo(t);
            for k in 0..3 {
                let (a, b) = (v[k], v[(k + 1) % 3]);
                if a != b {
                    let (ka, kb) = if a < b {
                        (k, (k + 1) % 3)
                    } else {
                        ((k + 1) % 3, k)
                    };
                    edges
                        .entry((a.min(b), a.max(b)))
                        .or_default()
                        .push((t, ka, kb));
                }
            }
        }
        for list in edges.values() {
            for i in 0..list.len() {
                for j in i + 1..list.len() {
                    let (t1, a1, b1) = list[i];
                    let (t2, a2, b2) = list[j];
                    let (n1, n2) = (unit_face[t1], unit_face[t2]);
                    if n1 == DVec3::ZERO || n2 == DVec3::ZERO {
                        continue;
                    }
                    // dihedral angle ≤ crease  ⇔  n1·n2 ≥ cos(crease)
                    if n1.dot(n2) >= cos_crease {
                        uf.union(t1 * 3 + a1, t2 * 3 + a2);
                        uf.union(t1 * 3 + b1, t2 * 3 + b2);
                    }
                }
            }
        }
    }
    let mut sum = vec![DVec3::ZERO; n_tris * 3];
    let mut mass = vec![0.0f64; n_tris * 3];
    for t in 0..n_tris {
        for k in 0..3 {
            let r = uf.find(t * 3 + k);
            sum[r] += weighted(t, k);
            mass[r] += weight_norm(t, k);
        }
    }
    (0..n_tris)
        .map(|t| {
            [0, 1, 2].map(|k| {
                let r = uf.find(t * 3 + k);
                // A sum that cancels (opposed faces at one vertex) is no direction at all.
                if sum[r].length() > 1e-6 * mass[r] {
                    sum[r]
                } else {
                    unit_face[t]
                }
            })
        })
        .collect()
}

struct UnionFind(Vec<usize>);

impl UnionFind {
    fn new(n: usize) -> Self {
        UnionFind((0..n).collect())
    }
    fn find(&mut self, mut x: usize) -> usize {
        while self.0[x] != x {
            self.0[x] = self.0[self.0[x]];
            x = self.0[x];
        }
        x
    }
    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.0[ra.max(rb)] = ra.min(rb);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Shape;

    fn opts(
        source: NormalSource,
        weighting: Weighting,
        crease_deg: f64,
        weld: bool,
    ) -> NormalOptions {
        NormalOptions {
            source,
            weighting,
            crease_deg,
            weld,
        }
    }

    #[test]
    fn cube_crease_keeps_face_normals_and_180_averages_corners() {
        let src = Shape::Cube {
            size: 2.0,
            subdivisions: 0,
        }
        .mesh();
        let m = build(
            &src,
            &opts(NormalSource::Smooth, Weighting::Angle, 45.0, true),
        )
        .unwrap();
        for (t, tri) in m.triangles.iter().enumerate() {
            let f = m.face_cross(t).normalize();
            for &v in tri {
                assert!((m.normals[v as usize] - f).length() < 1e-15);
            }
        }
        // crease 180, angle weights: every corner of a cube gets (±1, ±1, ±1)/√3 (each face
        // meets the corner at 90° in total).
        let m = build(
            &src,
            &opts(NormalSource::Smooth, Weighting::Angle, 180.0, true),
        )
        .unwrap();
        for (p, n) in m.positions.iter().zip(&m.normals) {
            assert!((*n - p.normalize()).length() < 1e-14, "{p} {n}");
        }
        assert_eq!(m.positions.len(), 8);
    }

    #[test]
    fn uniform_weighting_is_the_plain_mean_of_unit_face_normals() {
        // Two triangles meeting at the origin: one in the xy plane (normal +z), one tilted
        // 90° about x (normal −y... ) — the mean of the two unit normals, normalized.
        let src = SourceMesh {
            positions: vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(0.0, 0.0, -1.0)],
            normals: None,
            normal_triangles: None,
            triangles: vec![[0, 1, 2], [0, 3, 1]],
            material_ids: vec![0, 0],
        };
        let m = build(
            &src,
            &opts(NormalSource::Smooth, Weighting::Uniform, 180.0, true),
        )
        .unwrap();
        let f0 = DVec3::Z;
        let f1 = DVec3::new(0.0, 0.0, -1.0).cross(DVec3::X).normalize(); // (0,1,0)×… = +y
        let want = (f0 + f1).normalize();
        assert!((m.normals[0] - want).length() < 1e-15, "{}", m.normals[0]);
    }

    #[test]
    fn opposed_faces_fall_back_to_the_face_normal() {
        // A two-sided sheet: the same triangle twice, opposite windings, welded.
        let src = SourceMesh {
            positions: vec![DVec3::ZERO, DVec3::X, DVec3::Y],
            normals: None,
            normal_triangles: None,
            triangles: vec![[0, 1, 2], [0, 2, 1]],
            material_ids: vec![0, 0],
        };
        let m = build(
            &src,
            &opts(NormalSource::Smooth, Weighting::Uniform, 180.0, true),
        )
        .unwrap();
        assert_eq!(m.normals[m.triangles[0][0] as usize], DVec3::Z);
        assert_eq!(m.normals[m.triangles[1][0] as usize], -DVec3::Z);
    }

    #[test]
    fn file_normals_are_required_for_file() {
        let src = SourceMesh {
            normals: None,
            ..Default::default()
        };
        assert_eq!(
            build(
                &src,
                &opts(NormalSource::File, Weighting::Uniform, 180.0, true)
            ),
            Err(NormalError::NoFileNormals)
        );
    }
}
