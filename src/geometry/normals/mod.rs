//! Vertex normals: from the source, averaged from the faces, or one per face.

// Fx hashing: the keys are our own vertex indices and float bits, not attacker-chosen, and
// SipHash was most of the load time of a 1.3M-triangle mesh.
use rustc_hash::FxHashMap as HashMap;

use glam::DVec3;

use super::{Mesh, SourceMesh};

mod parallel;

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
    build_with(src, opt, true)
}

/// [`build`] by its sequential steps alone, the parallel steps' oracle: the same bits.
/// Public for `benches/load.rs`, which sets the two side by side.
#[doc(hidden)]
pub fn build_sequential(src: &SourceMesh, opt: &NormalOptions) -> Result<Mesh, NormalError> {
    build_with(src, opt, false)
}

/// [`build`] with its weld parallel or sequential (the tests hold one to the other).
fn build_with(src: &SourceMesh, opt: &NormalOptions, parallel: bool) -> Result<Mesh, NormalError> {
    use rayon::prelude::*;
    let unit_face: Vec<DVec3> = src
        .triangles
        .par_iter()
        .map(|t| face_cross(src, t).normalize_or_zero())
        .collect();
    // Welded smooth meshes share a vertex wherever position, normal and material agree.
    let topo = match (opt.source, opt.weld) {
        (NormalSource::Smooth, true) if parallel => parallel::weld(&src.positions),
        (NormalSource::Smooth, true) => weld(&src.positions),
        _ => (0..src.positions.len() as u32).into_par_iter().collect(),
    };
    Ok(match opt.source {
        NormalSource::File => {
            let ns = src.normals.as_ref().ok_or(NormalError::NoFileNormals)?;
            let idx = src.normal_triangles.as_ref().unwrap_or(&src.triangles);
            assemble(src, &topo, |t, k| ns[idx[t][k] as usize], &unit_face)
        }
        NormalSource::Faceted => assemble(src, &topo, |t, _| unit_face[t], &unit_face),
        // No creases: every corner at a vertex shares one average, so it is summed per
        // vertex (in the same order as the corner groups below, so to the same bits).
        NormalSource::Smooth if opt.crease_deg >= 180.0 => {
            let vertex = vertex_averages(src, opt, &topo, &unit_face);
            assemble(
                src,
                &topo,
                |t, k| vertex[topo[src.triangles[t][k] as usize] as usize].unwrap_or(unit_face[t]),
                &unit_face,
            )
        }
        NormalSource::Smooth => {
            let groups = smooth(src, opt, &topo, &unit_face);
            assemble(src, &topo, |t, k| groups[t][k], &unit_face)
        }
    })
}

/// A vector's bits as a map key, −0 and +0 equal.
fn bits_key(n: DVec3) -> [u64; 3] {
    n.to_array().map(|x| (x + 0.0).to_bits())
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
        .map(|(i, p)| *seen.entry(bits_key(*p)).or_insert(i as u32))
        .collect()
}

/// The weight of triangle `t` at its corner `k`, and that weight's length (the sum's "mass",
/// against which a cancelling sum is judged).
fn corner_weight(
    src: &SourceMesh,
    w: Weighting,
    unit_face: &[DVec3],
    t: usize,
    k: usize,
) -> (DVec3, f64) {
    match w {
        Weighting::Uniform => (unit_face[t], unit_face[t].length()),
        Weighting::Area => {
            let v = face_cross(src, &src.triangles[t]) * 0.5;
            (v, v.length())
        }
        Weighting::Angle => {
            let p = src.triangles[t].map(|i| src.positions[i as usize]);
            let (a, b) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
            let area = face_cross(src, &src.triangles[t]).length_squared();
            let v = unit_face[t] * a.angle_between(b).max(0.0) * f64::from(area > 0.0);
            (v, v.length())
        }
    }
}

/// The averaged normal of each topological vertex (unnormalized), or `None` where the sum
/// cancels (opposed faces at one vertex: no direction at all).
fn vertex_averages(
    src: &SourceMesh,
    opt: &NormalOptions,
    topo: &[u32],
    unit_face: &[DVec3],
) -> Vec<Option<DVec3>> {
    let mut sum = vec![DVec3::ZERO; src.positions.len()];
    let mut mass = vec![0.0f64; src.positions.len()];
    for (t, tri) in src.triangles.iter().enumerate() {
        for (k, &i) in tri.iter().enumerate() {
            let v = topo[i as usize] as usize;
            let (w, m) = corner_weight(src, opt.weighting, unit_face, t, k);
            sum[v] += w;
            mass[v] += m;
        }
    }
    sum.iter()
        .zip(&mass)
        .map(|(s, m)| (s.length() > 1e-6 * m).then_some(*s))
        .collect()
}

/// One vertex per distinct (topological vertex, normal bits, material) triple, in order of
/// first use; `corner(t, k)` is the (unnormalized) normal of triangle `t`'s corner `k`.
fn assemble(
    src: &SourceMesh,
    topo: &[u32],
    corner: impl Fn(usize, usize) -> DVec3,
    unit_face: &[DVec3],
) -> Mesh {
    // The first output vertex made at each topological vertex, found by index; the rarer
    // further ones (a crease, a material seam, a face-normal fallback) in a map.
    let mut first = vec![u32::MAX; src.positions.len()];
    let mut more: HashMap<(u32, [u64; 3], u32), u32> = HashMap::default();
    let mut made_material: Vec<u32> = Vec::with_capacity(src.positions.len());
    let mut mesh = Mesh {
        positions: Vec::with_capacity(src.positions.len()),
        normals: Vec::with_capacity(src.positions.len()),
        triangles: Vec::with_capacity(src.triangles.len()),
        material_ids: src.material_ids.clone(),
    };
    let bits = bits_key;
    for (t, tri) in src.triangles.iter().enumerate() {
        let mat = src.material_ids.get(t).copied().unwrap_or(0);
        let mut out = [0u32; 3];
        for k in 0..3 {
            let n = corner(t, k).try_normalize().unwrap_or(unit_face[t]);
            let v = topo[tri[k] as usize];
            let f = first[v as usize];
            out[k] = if f != u32::MAX
                && made_material[f as usize] == mat
                && bits(mesh.normals[f as usize]) == bits(n)
            {
                f
            } else {
                let key = (v, bits(n), mat);
                match more.get(&key) {
                    Some(&o) => o,
                    None => {
                        let o = mesh.positions.len() as u32;
                        mesh.positions.push(src.positions[tri[k] as usize]);
                        mesh.normals.push(n);
                        made_material.push(mat);
                        if f == u32::MAX {
                            first[v as usize] = o;
                        } else {
                            more.insert(key, o);
                        }
                        o
                    }
                }
            };
        }
        mesh.triangles.push(out);
    }
    if mesh.material_ids.len() != mesh.triangles.len() {
        mesh.material_ids = vec![0; mesh.triangles.len()];
    }
    mesh
}

/// Averaged normals per corner, corners grouped across edges no sharper than the crease
/// angle (any crease angle; [`build`] takes [`vertex_averages`] when there are none).
fn smooth(
    src: &SourceMesh,
    opt: &NormalOptions,
    topo: &[u32],
    unit_face: &[DVec3],
) -> Vec<[DVec3; 3]> {
    let tri_topo = |t: usize| src.triangles[t].map(|i| topo[i as usize]);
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
        if n_tris * 3 <= u32::MAX as usize {
            join_across_edges(src, topo, unit_face, cos_crease, &mut uf);
        } else {
            join_across_edges_by_map(src, topo, unit_face, cos_crease, &mut uf);
        }
    }
    let mut sum = vec![DVec3::ZERO; n_tris * 3];
    let mut mass = vec![0.0f64; n_tris * 3];
    for t in 0..n_tris {
        for k in 0..3 {
            let r = uf.find(t * 3 + k);
            let (w, m) = corner_weight(src, opt.weighting, unit_face, t, k);
            sum[r] += w;
            mass[r] += m;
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

/// Joins, for each edge no sharper than the crease (`n1·n2 ≥ cos_crease` between the unit
/// normals of two triangles sharing it), the two triangles' corners at each of its ends.
///
/// The half-edges are sorted by their edge (a key of its two topological vertices), so
/// each edge's triangles lie side by side; the groups the unions make do not depend on the
/// order they are made in.
fn join_across_edges(
    src: &SourceMesh,
    topo: &[u32],
    unit_face: &[DVec3],
    cos_crease: f64,
    uf: &mut UnionFind,
) {
    use rayon::prelude::*;
    // (edge key, corner at the lower vertex, corner at the higher), corners below 2³²
    let mut half: Vec<(u64, u32, u32)> = src
        .triangles
        .par_iter()
        .enumerate()
        .flat_map_iter(|(t, tri)| {
            let v = tri.map(|i| topo[i as usize]);
            (0..3).filter_map(move |k| {
                let (a, b) = (v[k], v[(k + 1) % 3]);
                let (ca, cb) = ((3 * t + k) as u32, (3 * t + (k + 1) % 3) as u32);
                match a.cmp(&b) {
                    std::cmp::Ordering::Less => Some(((a as u64) << 32 | b as u64, ca, cb)),
                    std::cmp::Ordering::Greater => Some(((b as u64) << 32 | a as u64, cb, ca)),
                    std::cmp::Ordering::Equal => None,
                }
            })
        })
        .collect();
    half.par_sort_unstable_by_key(|h| h.0);
    for run in half.chunk_by(|x, y| x.0 == y.0) {
        for (i, &(_, a1, b1)) in run.iter().enumerate() {
            for &(_, a2, b2) in &run[i + 1..] {
                let (n1, n2) = (unit_face[a1 as usize / 3], unit_face[a2 as usize / 3]);
                if n1 == DVec3::ZERO || n2 == DVec3::ZERO {
                    continue;
                }
                // dihedral angle ≤ crease  ⇔  n1·n2 ≥ cos(crease)
                if n1.dot(n2) >= cos_crease {
                    uf.union(a1 as usize, a2 as usize);
                    uf.union(b1 as usize, b2 as usize);
                }
            }
        }
    }
}

/// [`join_across_edges`] by a map from each edge to its triangles: its oracle, and the way
/// past 2³² corners.
fn join_across_edges_by_map(
    src: &SourceMesh,
    topo: &[u32],
    unit_face: &[DVec3],
    cos_crease: f64,
    uf: &mut UnionFind,
) {
    let tri_topo = |t: usize| src.triangles[t].map(|i| topo[i as usize]);
    let n_tris = src.triangles.len();
    // (triangle, its corner at the lower vertex, at the higher) for each edge
    type Sides = Vec<(usize, usize, usize)>;
    let mut edges: HashMap<(u32, u32), Sides> = HashMap::default();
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

    /// Without creases, [`build`] sums per vertex; the corner-group path (union-find over
    /// corners, what any crease angle uses) must give the same mesh to the bit: on shapes,
    /// on a soup with repeated positions, several materials, zero-area and opposed faces,
    /// for every weighting, welded or not.
    #[test]
    fn vertex_sums_equal_corner_groups_without_creases() {
        let mut soup = SourceMesh::default();
        let mut x = 12345u64;
        let mut r = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 33) % 7) as f64 * 0.25 - 0.75
        };
        for _ in 0..60 {
            soup.positions.push(DVec3::new(r(), r(), r()));
        }
        let n = soup.positions.len() as u32;
        for t in 0..200u32 {
            let tri = [t % n, (t * 7 + 3) % n, (t * 13 + 5) % n];
            soup.triangles.push(tri);
            soup.material_ids.push(t % 3);
            if t % 17 == 0 {
                soup.triangles.push([tri[0], tri[2], tri[1]]); // opposed
                soup.material_ids.push(t % 3);
            }
        }
        soup.triangles.push([0, 0, 1]); // zero area
        soup.material_ids.push(0);
        let meshes = [
            soup,
            Shape::Icosphere {
                radius: 1.0,
                subdivisions: 2,
            }
            .mesh(),
            Shape::Torus {
                major_radius: 1.0,
                minor_radius: 0.3,
                segments: 12,
                rings: 8,
            }
            .mesh(),
            Shape::Cube {
                size: 2.0,
                subdivisions: 1,
            }
            .mesh(),
        ];
        for src in &meshes {
            for weighting in [Weighting::Uniform, Weighting::Area, Weighting::Angle] {
                for weld_on in [true, false] {
                    let o = opts(NormalSource::Smooth, weighting, 180.0, weld_on);
                    let fast = build(src, &o).unwrap();
                    let unit_face: Vec<DVec3> = src
                        .triangles
                        .iter()
                        .map(|t| face_cross(src, t).normalize_or_zero())
                        .collect();
                    let topo: Vec<u32> = if weld_on {
                        weld(&src.positions)
                    } else {
                        (0..src.positions.len() as u32).collect()
                    };
                    let corners = smooth(src, &o, &topo, &unit_face);
                    let slow = assemble(src, &topo, |t, k| corners[t][k], &unit_face);
                    assert!(same_bits(&fast, &slow), "{weighting:?} weld={weld_on}");
                }
            }
        }
    }

    /// The assembly's index-then-map lookup against one map over every (vertex, normal bits,
    /// material) key, written out plainly: the same vertices in the same order, on meshes
    /// with creases, material seams and face-normal fallbacks.
    #[test]
    fn assembly_is_one_vertex_per_key_in_first_use_order() {
        let src = Shape::Cube {
            size: 2.0,
            subdivisions: 2,
        }
        .mesh();
        let mut src = src;
        src.material_ids = (0..src.triangles.len() as u32)
            .map(|t| (t / 5) % 2)
            .collect();
        for (source, crease) in [
            (NormalSource::Smooth, 45.0),
            (NormalSource::Smooth, 180.0),
            (NormalSource::Faceted, 180.0),
            (NormalSource::File, 180.0),
        ] {
            let o = opts(source, Weighting::Angle, crease, true);
            let got = build(&src, &o).unwrap();
            // the plain version
            let unit_face: Vec<DVec3> = src
                .triangles
                .iter()
                .map(|t| face_cross(&src, t).normalize_or_zero())
                .collect();
            let topo: Vec<u32> = match source {
                NormalSource::Smooth => weld(&src.positions),
                _ => (0..src.positions.len() as u32).collect(),
            };
            let corners: Vec<[DVec3; 3]> = match source {
                NormalSource::Smooth => smooth(&src, &o, &topo, &unit_face),
                NormalSource::Faceted => unit_face.iter().map(|n| [*n; 3]).collect(),
                NormalSource::File => {
                    let ns = src.normals.as_ref().unwrap();
                    src.triangles
                        .iter()
                        .map(|t| t.map(|i| ns[i as usize]))
                        .collect()
                }
            };
            let mut map = std::collections::HashMap::new();
            let (mut positions, mut normals, mut triangles) = (vec![], vec![], vec![]);
            for (t, tri) in src.triangles.iter().enumerate() {
                let mut out = [0u32; 3];
                for k in 0..3 {
                    let n = corners[t][k].try_normalize().unwrap_or(unit_face[t]);
                    let key = (
                        topo[tri[k] as usize],
                        n.to_array().map(|x| (x + 0.0).to_bits()),
                        src.material_ids[t],
                    );
                    out[k] = *map.entry(key).or_insert_with(|| {
                        positions.push(src.positions[tri[k] as usize]);
                        normals.push(n);
                        positions.len() as u32 - 1
                    });
                }
                triangles.push(out);
            }
            assert_eq!(got.positions, positions, "{source:?} {crease}");
            assert_eq!(got.normals, normals);
            assert_eq!(got.triangles, triangles);
            assert!(got.positions.len() > 8, "seams and creases split vertices");
        }
    }

    /// A mesh meant to break the parallel steps: repeated positions (and −0 against +0),
    /// several materials, opposed and zero-area faces, a fan of 40 faces about one vertex
    /// (past the 32 keys a vertex keeps in a list), unused vertices, `vn` indexed apart.
    /// The two meshes hold the same bits (`==` on f64 would take −0 for +0).
    fn same_bits(a: &Mesh, b: &Mesh) -> bool {
        let bits = |v: &[DVec3]| {
            v.iter()
                .map(|&p| p.to_array().map(f64::to_bits))
                .collect::<Vec<_>>()
        };
        bits(&a.positions) == bits(&b.positions)
            && bits(&a.normals) == bits(&b.normals)
            && a.triangles == b.triangles
            && a.material_ids == b.material_ids
    }

    fn hostile_soup() -> SourceMesh {
        let mut soup = SourceMesh::default();
        let mut x = 987654321u64;
        let mut r = move || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 33) % 5) as f64 * 0.5 - 1.0
        };
        for i in 0..300 {
            let mut p = DVec3::new(r(), r(), r());
            if i % 11 == 0 {
                p.x = -0.0; // r() gives +0 elsewhere: the weld must join them
            }
            soup.positions.push(p);
        }
        let n = soup.positions.len() as u32 - 10; // the last ten unused
        for t in 0..2000u32 {
            let tri = [t % n, (t * 7 + 3) % n, (t * 13 + 5) % n];
            soup.triangles.push(tri);
            soup.material_ids.push(t % 4);
            if t % 17 == 0 {
                soup.triangles.push([tri[0], tri[2], tri[1]]);
                soup.material_ids.push(t % 4);
            }
        }
        soup.triangles.push([0, 0, 1]);
        soup.material_ids.push(0);
        let centre = soup.positions.len() as u32;
        soup.positions.push(DVec3::new(0.1, 0.2, 0.3));
        for k in 0..40u32 {
            let a = f64::from(k) * std::f64::consts::TAU / 40.0;
            soup.positions
                .push(DVec3::new(a.cos(), a.sin(), 0.05 * f64::from(k % 3)));
        }
        for k in 0..40u32 {
            soup.triangles
                .push([centre, centre + 1 + k, centre + 1 + (k + 1) % 40]);
            soup.material_ids.push(k % 2);
        }
        let m = soup.positions.len();
        soup.normals = Some(
            (0..m / 2)
                .map(|i| DVec3::new(i as f64, 1.0, (i % 3) as f64 - 1.0))
                .chain([DVec3::ZERO])
                .collect(),
        );
        soup.normal_triangles = Some(
            (0..soup.triangles.len() as u32)
                .map(|t| [t % 7, (t * 5) % (m as u32 / 2), m as u32 / 2])
                .collect(),
        );
        soup
    }

    /// The parallel steps (sharded weld, corners listed by vertex, per-vertex sums, the
    /// numbering by blocks) give the sequential steps' mesh to the bit, for every source,
    /// weighting, weld and crease, on 1, 2 and 3 threads.
    #[test]
    fn parallel_steps_give_the_sequential_bits() {
        let mut big = Shape::Icosphere {
            radius: 1.0,
            subdivisions: 6, // 81,920 triangles: many blocks of corners and shards
        }
        .mesh();
        big.material_ids = (0..big.triangles.len() as u32)
            .map(|t| (t / 1000) % 3)
            .collect();
        let meshes = [
            hostile_soup(),
            big,
            Shape::Torus {
                major_radius: 1.0,
                minor_radius: 0.3,
                segments: 12,
                rings: 8,
            }
            .mesh(),
        ];
        let sources = [
            NormalSource::File,
            NormalSource::Smooth,
            NormalSource::Faceted,
        ];
        let weightings = [Weighting::Uniform, Weighting::Area, Weighting::Angle];
        for (m, src) in meshes.iter().enumerate() {
            for source in sources {
                for weighting in weightings {
                    for weld_on in [true, false] {
                        for crease in [180.0, 30.0] {
                            let o = opts(source, weighting, crease, weld_on);
                            let slow = build_with(src, &o, false).unwrap();
                            for threads in [1, 2, 3] {
                                let pool = rayon::ThreadPoolBuilder::new()
                                    .num_threads(threads)
                                    .build()
                                    .unwrap();
                                let fast = pool.install(|| build_with(src, &o, true)).unwrap();
                                assert!(
                                    same_bits(&fast, &slow),
                                    "mesh {m} {o:?} on {threads} threads: {} vs {} vertices",
                                    fast.positions.len(),
                                    slow.positions.len()
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    /// The sharded weld finds each position's first vertex, as the one map does, on a mesh
    /// of many shards with every position repeated.
    #[test]
    fn sorted_edges_join_the_corners_the_edge_map_joins() {
        // A union-find root is its group's least corner whatever the union order, so the
        // two joins agree exactly when every corner's root does.
        let mut bent = Shape::Icosphere {
            radius: 1.0,
            subdivisions: 4,
        }
        .mesh();
        for (i, p) in bent.positions.iter_mut().enumerate() {
            *p *= 1.0 + 0.3 * ((i * 7919) % 13) as f64 / 13.0; // bumps: edges of every angle
        }
        let meshes = [
            hostile_soup(),
            bent,
            Shape::Cube {
                size: 1.0,
                subdivisions: 2,
            }
            .mesh(),
        ];
        for (m, src) in meshes.iter().enumerate() {
            let unit_face: Vec<DVec3> = src
                .triangles
                .iter()
                .map(|t| face_cross(src, t).normalize_or_zero())
                .collect();
            for weld_on in [true, false] {
                let topo: Vec<u32> = if weld_on {
                    weld(&src.positions)
                } else {
                    (0..src.positions.len() as u32).collect()
                };
                let mut joined = 0;
                for crease in [0.0f64, 10.0, 30.0, 60.0, 90.0, 179.0] {
                    let cos = crease.to_radians().cos();
                    let n = src.triangles.len() * 3;
                    let (mut a, mut b) = (UnionFind::new(n), UnionFind::new(n));
                    join_across_edges(src, &topo, &unit_face, cos, &mut a);
                    join_across_edges_by_map(src, &topo, &unit_face, cos, &mut b);
                    for c in 0..n {
                        assert_eq!(a.find(c), b.find(c), "mesh {m} crease {crease} corner {c}");
                    }
                    joined = joined.max((0..n).filter(|&c| a.find(c) != c).count());
                }
                assert!(
                    joined > 0,
                    "mesh {m}: no corners joined, the test tests nothing"
                );
            }
        }
    }

    #[test]
    fn sharded_weld_is_the_one_map_weld() {
        let ico = Shape::Icosphere {
            radius: 1.0,
            subdivisions: 6,
        }
        .mesh();
        let mut positions = ico.positions.clone();
        // again backwards, and again with every zero coordinate −0
        positions.extend(ico.positions.iter().rev());
        let minus_zero =
            |p: &DVec3| DVec3::from_array(p.to_array().map(|x| if x == 0.0 { -0.0 } else { x }));
        positions.extend(ico.positions.iter().map(minus_zero));
        assert!(
            positions
                .iter()
                .any(|p| p.x.to_bits() == (-0.0f64).to_bits())
        );
        let got = parallel::weld(&positions);
        assert_eq!(got, weld(&positions));
        assert!(
            got[ico.positions.len()..]
                .iter()
                .all(|&i| (i as usize) < ico.positions.len())
        );
    }
}
