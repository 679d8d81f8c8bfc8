//! The scene's triangles in the render space, laid out in the BVH's leaf order, and the BVH
//! over them: built, or read in place from the frame cache ([`crate::cache`]).

use std::time::Duration;

use glam::{DMat4, DVec3};
use rayon::prelude::*;

use super::accel::{Accel, AccelMeta};
use super::render::Space;
use crate::cache::{self, Config, Key, Kind, Outcome, Slab};
use crate::geometry::Mesh;
use crate::scene::Scene;

/// What the reference traces: the frame's geometry and its BVH.
///
/// The per-triangle and per-vertex arrays used after a hit are laid out in the BVH's leaf
/// order ([`Accel::leaf_order`]; vertices renumbered by first use in that order), not in
/// file order: adjacent pixels then read adjacent memory. With file order, refining and
/// shading a hit cost more than finding it on a 1.3M-triangle mesh (cache misses).
pub(super) struct FrameGeometry {
    /// Vertex positions in the frame (`frame_from_world · world_from_object · p`), in
    /// first-use order of `triangles`.
    pub positions: Slab<DVec3>,
    /// Vertex normals in the frame (by the cofactor matrix, renormalized), same order.
    pub normals: Slab<DVec3>,
    /// Per BVH slot: its corners, as indices into `positions` / `normals`.
    pub triangles: Slab<[u32; 3]>,
    /// Per BVH slot: index into the scene's joined material list.
    pub material_of: Slab<u32>,
    /// First triangle id of each object (and the total at the end).
    pub object_start: Vec<u32>,
    /// Triangles in the scene (including degenerate ones, which have no slot).
    pub triangle_count: usize,
    /// The BVH.
    pub accel: Accel,
    /// [`Accel::build`]'s own time (zero when read from the cache).
    pub bvh_build: Duration,
}

/// The JSON part of a frame entry.
#[derive(serde::Serialize, serde::Deserialize)]
struct Meta {
    vertices: usize,
    slots: usize,
    triangle_count: usize,
    object_start: Vec<u32>,
    accel: AccelMeta,
}

/// The frame geometry of `scene` in the frame `frame_from_world`: from the frame cache when
/// it is on and holds it, else built (and written there when the scene is big enough).
pub(super) fn frame_geometry(
    scene: &Scene,
    space: Space,
    frame_from_world: &DMat4,
    meshes: Meshes,
) -> FrameGeometry {
    let Some((config, key)) =
        cache::config().and_then(|c| Some((c, key(scene, space, frame_from_world)?)))
    else {
        return build(scene, frame_from_world, meshes);
    };
    let path = config.entry_path(Kind::Frame, &key);
    let rebuilt = match cache::lookup(&config, Kind::Frame, &key) {
        Ok(Some(m)) => match from_entry(&m, scene, meshes.triangle_count(scene)) {
            Some(g) => {
                cache::record(Kind::Frame, path, Outcome::Hit);
                return g;
            }
            None => Some("its arrays do not fit the scene".to_string()),
        },
        Ok(None) => None,
        Err(why) => Some(why),
    };
    let g = build(scene, frame_from_world, meshes);
    store(&config, &key, &g, rebuilt);
    g
}

/// Where the frame's build reads the objects' meshes.
pub(super) enum Meshes {
    /// The scene's own, which it keeps.
    Scene,
    /// Taken from the scene ([`Scene::take_meshes`]), one per object: dropped as soon as the
    /// frame has its copy, before the BVH build, where the memory peaks.
    Taken(Vec<Mesh>),
}

impl Meshes {
    fn triangle_count(&self, scene: &Scene) -> usize {
        match self {
            Meshes::Scene => scene.triangle_count(),
            Meshes::Taken(m) => m.iter().map(|m| m.triangle_count()).sum(),
        }
    }
}

/// The key of `scene`'s frame: every object's [`geometry_key`](crate::scene::Object), its
/// transform and material count (the joined material indices), the frame's matrix and
/// space. `None` when an object's mesh has no key (given in memory).
fn key(scene: &Scene, space: Space, frame_from_world: &DMat4) -> Option<[u8; 32]> {
    let mut k = Key::new(Kind::Frame);
    // the sections' layout (2: packed leaves, 2026-12-24): an entry of another layout is
    // another key even where the build's identity would not tell them apart
    k.text("frame layout 2");
    k.text(&format!("{space:?}"));
    k.numbers(&frame_from_world.to_cols_array());
    for o in &scene.objects {
        k.bytes(&o.geometry_key?);
        k.numbers(&o.world_from_object.to_cols_array());
        k.bytes(&(o.materials.len() as u64).to_le_bytes());
    }
    Some(k.finish())
}

fn from_entry(
    m: &cache::entry::Mapped,
    scene: &Scene,
    triangle_count: usize,
) -> Option<FrameGeometry> {
    let meta: Meta = serde_json::from_slice(&m.json).ok()?;
    let [p, n, t, mat, ref tree @ ..] = m.sections[..] else {
        return None;
    };
    let (v, s) = (meta.vertices, meta.slots);
    let sized = |(off, len): (usize, usize), count: usize, size: usize| {
        (len == count * size).then_some(off)
    };
    let g = FrameGeometry {
        positions: Slab::mapped(&m.map, sized(p, v, 24)?, v)?,
        normals: Slab::mapped(&m.map, sized(n, v, 24)?, v)?,
        triangles: Slab::mapped(&m.map, sized(t, s, 12)?, s)?,
        material_of: Slab::mapped(&m.map, sized(mat, s, 4)?, s)?,
        accel: Accel::from_sections(&m.map, tree, &meta.accel, meta.triangle_count)?,
        object_start: meta.object_start,
        triangle_count: meta.triangle_count,
        bvh_build: Duration::ZERO,
    };
    // the scene's own counts must be the entry's, and every index in range
    let materials: usize = scene.objects.iter().map(|o| o.materials.len()).sum();
    let ok = g.triangle_count == triangle_count
        && g.object_start.len() == scene.objects.len() + 1
        && g.accel.len() == s
        && cache::all_below(bytemuck::cast_slice(&g.triangles), v)
        && cache::all_below(&g.material_of, materials);
    ok.then_some(g)
}

fn store(config: &Config, key: &[u8; 32], g: &FrameGeometry, rebuilt: Option<String>) {
    if g.triangle_count < config.min_triangles {
        cache::record(
            Kind::Frame,
            config.entry_path(Kind::Frame, key),
            Outcome::Small,
        );
        return;
    }
    let ([nodes, leaves, corners, order], accel) = g.accel.to_sections();
    let meta = Meta {
        vertices: g.positions.len(),
        slots: g.triangles.len(),
        triangle_count: g.triangle_count,
        object_start: g.object_start.clone(),
        accel,
    };
    let json = serde_json::to_vec(&meta).expect("plain fields");
    // the sections share the frame's arrays: a deferred write keeps them, not a copy
    cache::store_owned(
        config,
        Kind::Frame,
        key,
        json,
        vec![
            g.positions.bytes(),
            g.normals.bytes(),
            g.triangles.bytes(),
            g.material_of.bytes(),
            nodes,
            leaves,
            corners,
            order,
        ],
        rebuilt,
    );
}

/// Builds the frame geometry: the objects moved into the frame and joined, the BVH over
/// them, then every array laid out in leaf order.
fn build(scene: &Scene, frame_from_world: &DMat4, meshes: Meshes) -> FrameGeometry {
    let taken = match meshes {
        Meshes::Taken(m) => Some(m),
        Meshes::Scene => None,
    };
    let list: Vec<&Mesh> = match &taken {
        Some(m) => m.iter().collect(),
        None => scene.objects.iter().map(|o| &o.mesh).collect(),
    };
    let frames: Vec<DMat4> = (scene.objects.iter())
        .map(|o| *frame_from_world * o.world_from_object)
        .collect();
    let vertex_count: usize = list.iter().map(|m| m.positions.len()).sum();
    let triangle_count: usize = list.iter().map(|m| m.triangles.len()).sum();
    let mut positions = Vec::with_capacity(vertex_count);
    let mut triangles = Vec::with_capacity(triangle_count);
    let mut object_start = Vec::with_capacity(scene.objects.len() + 1);
    let mut material_base = Vec::with_capacity(scene.objects.len());
    let mut materials = 0u32;
    // What the BVH needs first (positions and triangles); the normals and materials are
    // joined after it is built, so that they are not held through obvhs's build, where the
    // memory peaks, unless the meshes were taken: then they are joined first and the meshes
    // dropped, which frees more than the normals and materials hold.
    for ((o, mesh), m) in scene.objects.iter().zip(&list).zip(&frames) {
        // moved into the frame straight into the joined arrays (what `Object::mesh_in`
        // computes, without its copy of the mesh)
        let base = positions.len() as u32;
        material_base.push(materials);
        materials += o.materials.len() as u32;
        object_start.push(triangles.len() as u32);
        positions.par_extend(mesh.positions.par_iter().map(|x| m.transform_point3(*x)));
        triangles.extend(mesh.triangles.iter().map(|t| t.map(|i| i + base)));
    }
    object_start.push(triangles.len() as u32);
    let early = taken
        .is_some()
        .then(|| join_normals(&list, &frames, &material_base));
    drop(list);
    drop(taken);
    let (accel, bvh_build) = Accel::build_with(triangles.len(), |t| {
        triangles[t].map(|i| positions[i as usize].as_vec3())
    });
    let (normals, material_of) = early.unwrap_or_else(|| {
        let list: Vec<&Mesh> = scene.objects.iter().map(|o| &o.mesh).collect();
        join_normals(&list, &frames, &material_base)
    });
    let triangle_count = triangles.len();
    let mut arrays = Arrays {
        positions,
        normals,
        triangles,
        material_of,
    };
    arrays.lay_out_in_leaf_order(accel.leaf_order());
    FrameGeometry {
        positions: arrays.positions.into(),
        normals: arrays.normals.into(),
        triangles: arrays.triangles.into(),
        material_of: arrays.material_of.into(),
        object_start,
        triangle_count,
        accel,
        bvh_build,
    }
}

/// The meshes' normals moved into the frame (`frames`: each object's
/// `frame_from_world · world_from_object`; normals by its cofactor matrix) and their
/// triangles' material indices into the scene's joined list, joined in object order.
fn join_normals(
    meshes: &[&Mesh],
    frames: &[DMat4],
    material_base: &[u32],
) -> (Vec<DVec3>, Vec<u32>) {
    let mut normals = Vec::with_capacity(meshes.iter().map(|m| m.normals.len()).sum());
    let mut material_of = Vec::with_capacity(meshes.iter().map(|m| m.triangles.len()).sum());
    for ((mesh, m), &mat_base) in meshes.iter().zip(frames).zip(material_base) {
        let cof = crate::geometry::cofactor(glam::DMat3::from_mat4(*m));
        normals.par_extend(
            mesh.normals
                .par_iter()
                .map(|n| crate::geometry::transform_normal(&cof, *n)),
        );
        material_of.extend(mesh.material_ids.iter().map(|&i| i + mat_base));
    }
    (normals, material_of)
}

/// Triangles ahead of the numbering whose vertices' entries are asked for (a few hundred
/// nanoseconds of memory latency at a few nanoseconds a triangle).
const NUMBER_AHEAD: usize = 8;

/// The joined arrays as built, in id order.
struct Arrays {
    positions: Vec<DVec3>,
    normals: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    material_of: Vec<u32>,
}

impl Arrays {
    /// Reorders triangles into `leaf_order` (the BVH slots; degenerate triangles, which
    /// have none, are dropped) and vertices by first use in that order.
    fn lay_out_in_leaf_order(&mut self, leaf_order: &[u32]) {
        // the triangles gathered into leaf order first, in parallel (independent random
        // reads), then numbered in one sequential pass that reads them in order and asks
        // for its lookups ahead: on the 5.2M mesh the one pass doing both was 0.2–0.4 s
        let mut triangles: Vec<[u32; 3]> = leaf_order
            .par_iter()
            .map(|&id| self.triangles[id as usize])
            .collect();
        self.triangles = Vec::new();
        let mut new_index = vec![u32::MAX; self.positions.len()];
        let mut order: Vec<u32> = Vec::with_capacity(self.positions.len());
        for i in 0..triangles.len() {
            if let Some(ahead) = triangles.get(i + NUMBER_AHEAD) {
                for &v in ahead {
                    crate::simd::prefetch(&new_index[v as usize]);
                }
            }
            triangles[i] = triangles[i].map(|v| {
                let slot = &mut new_index[v as usize];
                if *slot == u32::MAX {
                    *slot = order.len() as u32;
                    order.push(v);
                }
                *slot
            });
        }
        self.triangles = triangles;
        self.material_of = leaf_order
            .par_iter()
            .map(|&id| self.material_of[id as usize])
            .collect();
        self.positions = order
            .par_iter()
            .map(|&v| self.positions[v as usize])
            .collect();
        self.normals = order
            .par_iter()
            .map(|&v| self.normals[v as usize])
            .collect();
    }
}
