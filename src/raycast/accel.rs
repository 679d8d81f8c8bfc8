//! The acceleration structure: an obvhs BVH2 over the scene's triangles, traversed by our own
//! conservative loop with the watertight triangle test.
//!
//! obvhs builds the tree; everything obvhs-specific (node layout, `primitive_indices`, its
//! sentinels) stays in this file. Callers see [`Accel::intersect`] → `Option<Hit>` with the
//! *original* triangle id, and [`Accel::occluded`] → `bool`.

use std::time::Duration;

use glam::Vec3;
use obvhs::aabb::Aabb;
use obvhs::bvh2::{Bvh2, node::Bvh2Node};
use obvhs::ploc::{PlocBuilder, SortPrecision};
use rayon::prelude::*;

use crate::cache::Slab;

mod collapse;
mod lanes;
mod traverse;

#[cfg(target_arch = "x86_64")]
use lanes::Avx;
use lanes::Row;
use wide::f32x8;

/// A closest hit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Hit {
    /// The scene-global triangle id.
    pub triangle: u32,
    /// The triangle's position in [`Accel::leaf_order`] (for data laid out in that order).
    pub slot: u32,
    /// Distance along the ray direction as given (f32 precision).
    pub t: f32,
}

/// Children per node of the wide tree, and most triangles per leaf.
const WIDTH: usize = 8;

/// Marks a child slot that is a leaf; the other bits are then the index of its
/// leaf ([`Accel::leaf`]).
const LEAF: u32 = 1 << 31;

/// One node of the 8-wide tree, structure-of-arrays so that the eight slab tests of a node
/// are a handful of vector instructions. Empty slots have an inverted box (min = +∞,
/// max = −∞), which every ray misses.
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(64))]
struct Node8 {
    /// `[min x, min y, min z, max x, max y, max z]`, one lane per child.
    bounds: [Row; 6],
    /// Inner child: its node index. Leaf: `LEAF | leaf index`.
    child: [u32; WIDTH],
    /// Zero: the padding to the alignment made explicit, so that a node is plain bytes (a
    /// cache entry holds the nodes as they are in memory).
    pad: [u32; 8],
}

/// A leaf as the triangle test reads it: its triangles are `leaf_order[first .. first + n]`
/// (obvhs leaves hold 1 to 8), one lane each, and their corners in f32 are `rows`: nine rows
/// of `n` values (row `3k + axis`: coordinate `axis` of corner `k`), so that a leaf is one
/// 8-wide watertight test. Eight lanes are loaded from a row wherever it starts; the lanes
/// past `n` hold the next rows' values (or the padding) and are masked off.
///
/// Why packed: 8-lane blocks of a fixed 352 bytes held 4.5 triangles on average (78 bytes a
/// triangle on the 5.2M-triangle icosphere, a third of the frame's memory and of its cache
/// entry); packed, a triangle takes its 36 bytes and a leaf is contiguous.
#[derive(Clone, Copy)]
struct LeafRef<'a> {
    rows: &'a [f32],
    n: usize,
    first: u32,
    ids: &'a [u32],
}

impl<'a> LeafRef<'a> {
    /// Row `3k + axis`, eight lanes from its start.
    #[inline(always)]
    fn row(&self, k: usize, axis: usize) -> &'a [f32; WIDTH] {
        let at = (3 * k + axis) * self.n;
        self.rows[at..at + WIDTH].try_into().expect("eight lanes")
    }

    /// The lanes that hold a triangle.
    #[inline(always)]
    fn valid(&self) -> u32 {
        (1u32 << self.n) - 1
    }

    /// Corner `k` of the triangle in `lane`.
    #[inline(always)]
    fn corner(&self, k: usize, lane: usize) -> Vec3 {
        Vec3::new(
            self.row(k, 0)[lane],
            self.row(k, 1)[lane],
            self.row(k, 2)[lane],
        )
    }
}

/// The BVH and the triangles in traversal order.
///
/// obvhs builds a binary tree (PLOC, leaves of up to 8 triangles); we collapse
/// it into an 8-wide tree, as Embree does on AVX2 machines, and store each leaf's triangles'
/// corners packed row by row ([`LeafRef`]): a node visit tests eight boxes at once and a leaf
/// visit its (up to eight) triangles at once. The results are those of the scalar tests, lane by lane (the same
/// operations in the same order, no contraction), so ids do not depend on the SIMD width.
pub struct Accel {
    nodes: Slab<Node8>,
    /// Per leaf: its triangles' first slot in `leaf_order` and their number.
    leaves: Slab<collapse::Span>,
    /// The leaves' corners (see [`LeafRef`]): 9 values per slot, leaf after leaf in slot
    /// order, then [`WIDTH`] zeros, so that eight lanes can be loaded from any row.
    corners: Slab<f32>,
    /// Scene-global ids of the triangles in the tree, in leaf (depth-first) order.
    leaf_order: Slab<u32>,
    /// Stack entries a traversal can need: (WIDTH − 1) per level of the wide tree, plus one
    /// (each visit pops one entry and pushes at most WIDTH).
    stack_size: usize,
    /// Root box (for a ray that misses the whole scene, one test).
    root: Aabb,
}

/// The scalars of an [`Accel`] in a cache entry (its arrays are the entry's sections).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub(crate) struct AccelMeta {
    nodes: usize,
    leaves: usize,
    triangles: usize,
    stack_size: usize,
    root: [[f32; 3]; 2],
}

/// A ray in f32 for traversal.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    /// Origin.
    pub origin: Vec3,
    /// Direction (need not be unit).
    pub dir: Vec3,
}

/// Rays per packet in [`Accel::intersect_packet`].
pub const PACKET: usize = 16;

/// Scenes of at least this many triangles are cut in two for obvhs, and the halves built at
/// the same time. Why: part of obvhs's PLOC runs on one thread (its merge loop): on the
/// 1.3M-triangle icosphere it took 288 ms on one thread and 183 ms on two, so about 78 ms of
/// it is serial; two builds at once keep both cores busy. The price is a top split that is a
/// plain cut, not PLOC's: the 5.2M icosphere's trace took 4% longer (docs/benchmarks.md,
/// "Stop 28"), and its build saved 5–10 times what its render lost. Smaller scenes (the
/// bunny's 69K triangles build in about 25 ms) keep the one tree.
const HALVES_FROM: usize = 1 << 17;

/// Scenes of at least this many triangles are cut in four (each half in two, as
/// [`halves`] cuts the whole), and the quarters built two at a time: both cores stay busy
/// as with halves, and only half the scene's PLOC buffers (about 100 bytes a triangle) are
/// held at once, where the build's memory peaks.
const QUARTERS_FROM: usize = 1 << 21;

/// Triangles per chunk of the passes over the mesh (fixed, so that what the chunks give does
/// not depend on the thread count).
const CHUNK: usize = 1 << 14;

/// The ids of the triangles a ray can hit (non-zero, finite area in f32), in id order, and
/// the bounds of their box centres (times two: `min + max`).
fn kept<F: Fn(usize) -> [Vec3; 3] + Sync>(count: usize, triangle: &F) -> (Vec<u32>, Aabb) {
    let chunks: Vec<(Vec<u32>, Aabb)> = (0..count.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let ids = c * CHUNK..((c + 1) * CHUNK).min(count);
            let mut keep = Vec::with_capacity(ids.len());
            let mut centres = Aabb::empty();
            for i in ids {
                let [a, b, c] = triangle(i);
                let n = (b - a).cross(c - a);
                if n.length_squared() > 0.0 && n.is_finite() {
                    keep.push(i as u32);
                    centres.extend((a.min(b).min(c) + a.max(b).max(c)).into());
                }
            }
            (keep, centres)
        })
        .collect();
    let mut keep = Vec::with_capacity(chunks.iter().map(|c| c.0.len()).sum());
    let mut centres = Aabb::empty();
    for (k, c) in chunks {
        keep.extend_from_slice(&k);
        centres = centres.union(&c);
    }
    (keep, centres)
}

/// `keep` as one part, or, from [`HALVES_FROM`] triangles, as two: the triangles whose box
/// centre is below the middle of `centres`' longest axis, and the others (each in id order).
/// One part when a half would be empty (every centre in one plane across that axis).
fn halves<F: Fn(usize) -> [Vec3; 3] + Sync>(
    keep: Vec<u32>,
    centres: &Aabb,
    triangle: &F,
) -> Vec<Vec<u32>> {
    if keep.len() < HALVES_FROM {
        return vec![keep];
    }
    let extent = centres.diagonal();
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let mid = (centres.min[axis] + centres.max[axis]) * 0.5;
    let below = |i: u32| {
        let [a, b, c] = triangle(i as usize);
        a.min(b).min(c)[axis] + a.max(b).max(c)[axis] < mid
    };
    let chunks: Vec<(Vec<u32>, Vec<u32>)> = keep
        .par_chunks(CHUNK)
        .map(|ids| ids.iter().copied().partition(|&i| below(i)))
        .collect();
    let (low, high): (Vec<u32>, Vec<u32>) = (
        chunks.iter().flat_map(|c| c.0.iter().copied()).collect(),
        chunks.iter().flat_map(|c| c.1.iter().copied()).collect(),
    );
    if low.is_empty() || high.is_empty() {
        vec![keep]
    } else {
        vec![low, high]
    }
}

/// The bounds of the box centres (times two, as [`kept`] gives them) of triangles `ids`.
fn centre_bounds<F: Fn(usize) -> [Vec3; 3] + Sync>(ids: &[u32], triangle: &F) -> Aabb {
    ids.par_chunks(CHUNK)
        .map(|ids| {
            let mut centres = Aabb::empty();
            for &i in ids {
                let [a, b, c] = triangle(i as usize);
                centres.extend((a.min(b).min(c) + a.max(b).max(c)).into());
            }
            centres
        })
        .reduce(Aabb::empty, |a, b| a.union(&b))
}

/// The parts obvhs builds: [`halves`], and from `quarters_from` ([`QUARTERS_FROM`])
/// triangles each half cut in two the same way (the low half's quarters first).
fn parts<F: Fn(usize) -> [Vec3; 3] + Sync>(
    keep: Vec<u32>,
    centres: &Aabb,
    triangle: &F,
    quarters_from: usize,
) -> Vec<Vec<u32>> {
    let whole = keep.len();
    let halves = halves(keep, centres, triangle);
    if whole < quarters_from || halves.len() < 2 {
        return halves;
    }
    halves
        .into_iter()
        .flat_map(|h| {
            let c = centre_bounds(&h, triangle);
            self::halves(h, &c, triangle)
        })
        .collect()
}

/// obvhs's binary tree over the triangles `keep` names (`primitive_indices` index `keep`),
/// built as its `build_bvh2` with the fast preset builds it — PLOC with a search distance of
/// 6 (1 for the first two levels), 64-bit Morton codes — without the preset's reinsertion,
/// and with the leaves made straight from the triangles, so that no array of boxes (32 bytes
/// a triangle) is held through the build, where the memory peaks. The preset's last step,
/// its leaf collapse (at most 8 triangles, traversal cost 3), is [`leaf_sizes`], applied by
/// the wide collapse.
///
/// Why the fast preset: measured in one process, alternated, it built the 1.3M- and
/// 5.2M-triangle icospheres 5–30% faster than the medium preset and the renders took the
/// same time within noise (docs/benchmarks.md). Why no reinsertion (2% of the nodes in the
/// preset): it was a tenth of the 1.3M-triangle build (41 ms of 0.38 s), and the warm trace
/// of the bunny, the 1.3M icosphere and the area-lit Suzanne took the same time without it
/// within noise (docs/benchmarks.md, "Stop 28"). The tree cannot change an image: the
/// nearest hit wins and ties go to the smaller triangle id.
fn binary_tree<F: Fn(usize) -> [Vec3; 3] + Sync>(keep: &[u32], triangle: &F) -> Bvh2 {
    let n = keep.len();
    let mut ploc = PlocBuilder::with_capacity(n);
    let mut bvh = Bvh2::zeroed(n);
    bvh.reset_for_reuse(n, Some((0..n as u32).collect()));
    // the leaves and their total box, as obvhs's `build_ploc` makes them from boxes (min and
    // max are exact, so the chunks' order does not matter)
    let total = ploc
        .current_nodes
        .par_iter_mut()
        .enumerate()
        .fold(Aabb::empty, |mut total, (i, node)| {
            let [a, b, c] = triangle(keep[i] as usize);
            let aabb = Aabb::new(a.min(b).min(c).into(), a.max(b).max(c).into());
            total.extend(aabb.min);
            total.extend(aabb.max);
            *node = Bvh2Node::new(aabb, 1, i as u32);
            total
        })
        .reduce(Aabb::empty, |a, b| a.union(&b));
    ploc.build_ploc_from_leaves::<6, false>(&mut bvh, total, SortPrecision::U64, 2);
    drop(ploc);
    bvh
}

/// The leaf collapse of obvhs's fast preset: leaves of at most [`WIDTH`] triangles, at a
/// traversal cost of 3 (see [`collapse::leaf_sizes`]).
fn leaf_sizes(bvh: &Bvh2) -> Vec<u8> {
    collapse::leaf_sizes(bvh, WIDTH as u32, 3.0)
}

impl Accel {
    /// Builds the BVH over `triangles` (corner positions; index = scene-global id).
    /// Degenerate triangles (zero area in f32) are left out: no ray can hit them.
    pub fn build(triangles: &[[Vec3; 3]]) -> (Accel, Duration) {
        Self::build_with(triangles.len(), |i| triangles[i])
    }

    /// [`Accel::build`] over the `count` triangles whose corners `triangle(i)` gives: the
    /// same tree, without an array of corners beside the mesh (36 bytes a triangle of
    /// memory written once and read twice; on a 5.2M-triangle mesh, 189 MB whose first
    /// touch costs more than computing the corners again).
    pub fn build_with<F: Fn(usize) -> [Vec3; 3] + Sync>(
        count: usize,
        triangle: F,
    ) -> (Accel, Duration) {
        Self::build_cut(count, triangle, QUARTERS_FROM)
    }

    /// [`Accel::build_with`], cutting the scene in quarters from `quarters_from` triangles
    /// (the tests cut small scenes).
    fn build_cut<F: Fn(usize) -> [Vec3; 3] + Sync>(
        count: usize,
        triangle: F,
        quarters_from: usize,
    ) -> (Accel, Duration) {
        let start = std::time::Instant::now();
        let (keep, centres) = kept(count, &triangle);
        if keep.is_empty() {
            return (
                Accel {
                    nodes: Slab::default(),
                    leaves: Slab::default(),
                    corners: vec![0.0; WIDTH].into(),
                    leaf_order: Slab::default(),
                    stack_size: 0,
                    root: Aabb::INVALID,
                },
                start.elapsed(),
            );
        }
        let parts = parts(keep, &centres, &triangle, quarters_from);
        // two builds at a time (see QUARTERS_FROM)
        let mut trees: Vec<Bvh2> = Vec::with_capacity(parts.len());
        for pair in parts.chunks(2) {
            let built: Vec<Bvh2> = pair.par_iter().map(|k| binary_tree(k, &triangle)).collect();
            trees.extend(built);
        }
        let sizes: Vec<Vec<u8>> = trees.par_iter().map(leaf_sizes).collect();
        let ids: Vec<Vec<u32>> = trees
            .iter()
            .zip(&parts)
            .map(|(t, k)| collapse::scene_ids(t, k))
            .collect();
        drop(parts);
        let binaries: Vec<collapse::Binary> = (0..trees.len())
            .map(|p| collapse::Binary {
                bvh: &trees[p],
                sizes: &sizes[p],
                ids: &ids[p],
            })
            .collect();
        let wide = collapse::wide(&binaries);
        let root = trees
            .iter()
            .fold(Aabb::empty(), |r, t| r.union(t.nodes[0].aabb()));
        drop(binaries);
        drop((trees, sizes, ids));
        let accel = Accel {
            stack_size: (WIDTH - 1) * wide.depth + 1,
            root,
            nodes: wide.nodes.into(),
            corners: collapse::corners(&wide.spans, &wide.leaf_order, &triangle).into(),
            leaves: wide.spans.into(),
            leaf_order: wide.leaf_order.into(),
        };
        (accel, start.elapsed())
    }

    /// The tree as a cache entry holds it: its four arrays as bytes (nodes, leaves,
    /// corners, leaf order) and its scalars.
    pub(crate) fn to_sections(&self) -> ([Slab<u8>; 4], AccelMeta) {
        (
            [
                self.nodes.bytes(),
                self.leaves.bytes(),
                self.corners.bytes(),
                self.leaf_order.bytes(),
            ],
            AccelMeta {
                nodes: self.nodes.len(),
                leaves: self.leaves.len(),
                triangles: self.leaf_order.len(),
                stack_size: self.stack_size,
                root: [self.root.min.to_array(), self.root.max.to_array()],
            },
        )
    }

    /// The tree [`Accel::to_sections`] gave, read in place from a mapped cache entry
    /// (`sections`: byte offset and length of each array), over a scene of `triangle_count`
    /// triangles. `None` if the arrays do not fit `meta` or any link, id or slot is out of
    /// range (checked here, so that a well-formed entry of another scene cannot make the
    /// traversal index past an array).
    pub(crate) fn from_sections(
        map: &std::sync::Arc<memmap2::Mmap>,
        sections: &[(usize, usize)],
        meta: &AccelMeta,
        triangle_count: usize,
    ) -> Option<Accel> {
        let [n, b, c, l] = sections[..] else {
            return None;
        };
        let fits = |(_, len): (usize, usize), count: usize, size: usize| len == count * size;
        if !fits(n, meta.nodes, size_of::<Node8>())
            || !fits(b, meta.leaves, size_of::<collapse::Span>())
            || !fits(c, 9 * meta.triangles + WIDTH, 4)
            || !fits(l, meta.triangles, 4)
        {
            return None;
        }
        let accel = Accel {
            nodes: Slab::mapped(map, n.0, meta.nodes)?,
            leaves: Slab::mapped(map, b.0, meta.leaves)?,
            corners: Slab::mapped(map, c.0, 9 * meta.triangles + WIDTH)?,
            leaf_order: Slab::mapped(map, l.0, meta.triangles)?,
            stack_size: meta.stack_size,
            root: Aabb::new(meta.root[0].into(), meta.root[1].into()),
        };
        let (nodes, leaves, slots) = (
            accel.nodes.len(),
            accel.leaves.len(),
            accel.leaf_order.len(),
        );
        let links_ok = accel.nodes.par_chunks(CHUNK).all(|c| {
            c.iter().flat_map(|node| node.child).all(|c| {
                if c & LEAF != 0 {
                    ((c & !LEAF) as usize) < leaves
                } else {
                    (c as usize) < nodes
                }
            })
        });
        // a leaf's rows must lie in the corners (its slots in the leaf order)
        let leaves_ok = accel.leaves.par_chunks(CHUNK).all(|c| {
            c.iter().all(|s| {
                (1..=WIDTH as u32).contains(&s.count)
                    && s.first as usize + s.count as usize <= slots
            })
        });
        let ids_ok = crate::cache::all_below(&accel.leaf_order, triangle_count);
        let depth_ok = accel.stack_size <= (WIDTH - 1) * 64 + 1 && (nodes > 0) == (slots > 0);
        (links_ok && leaves_ok && ids_ok && depth_ok && slots <= triangle_count).then_some(accel)
    }

    /// Leaf `index` as the triangle test reads it.
    #[inline(always)]
    fn leaf(&self, index: u32) -> LeafRef<'_> {
        let s = self.leaves[index as usize];
        let (first, n) = (s.first as usize, s.count as usize);
        LeafRef {
            rows: &self.corners[9 * first..9 * (first + n) + WIDTH],
            n,
            first: s.first,
            ids: &self.leaf_order[first..first + n],
        }
    }

    /// Number of triangles in the tree.
    pub fn len(&self) -> usize {
        self.leaf_order.len()
    }

    /// True when the tree holds no triangle.
    pub fn is_empty(&self) -> bool {
        self.leaf_order.is_empty()
    }

    /// The scene-global ids of the triangles in the tree, in the order the leaves are laid
    /// out: neighbours in this order are neighbours in space, so per-triangle data stored
    /// in this order ([`Hit::slot`]) is read with few cache misses by coherent rays.
    pub fn leaf_order(&self) -> &[u32] {
        &self.leaf_order
    }

    crate::simd::fast_path! {
        /// The closest hit with `0 < t ≤ t_max`; of hits at equal `t`, the smallest id (so the
        /// answer does not depend on the tree's leaf order).
        pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit>
            = intersect_with::<f32x8, Avx>, intersect_avx2
    }

    crate::simd::fast_path! {
        /// True if any triangle other than `ignore` is hit with `0 < t ≤ t_max` (callers shorten
        /// `t_max` to stop short of the light).
        pub fn occluded(&self, ray: &Ray, t_max: f32, ignore: u32) -> bool
            = occluded_with::<f32x8, Avx>, occluded_avx2
    }

    crate::simd::fast_path! {
        /// The closest hits of up to [`PACKET`] rays from one `origin` (primary rays of
        /// neighbouring pixels), each exactly what [`Accel::intersect`] gives for that ray.
        ///
        /// The rays traverse the tree together: a node's boxes are tested once against the
        /// *beam* of the packet (interval arithmetic over the rays' reciprocal directions, see
        /// [`Beam`]) instead of once per ray, and a leaf the beam enters is tested with the
        /// rays that enter its own box ([`RayLanes::enter`]). Coherent rays share most of their
        /// nodes, so this does far fewer node visits. Rays whose direction components change
        /// sign across the packet, or are zero, or whose dominant axes differ, go one at a time.
        ///
        /// Entry `i` is ray `i`'s hit; entries past `dirs.len()` are `None`.
        pub fn intersect_packet(
            &self,
            origin: Vec3,
            dirs: &[Vec3],
            t_max: f32,
        ) -> [Option<Hit>; PACKET]
            = intersect_packet_with::<f32x8, Avx>, intersect_packet_avx2
    }
}

/// The tree over `tris` built on a pool of `threads` threads (for the tests).
#[cfg(test)]
fn build_on(threads: usize, tris: &[[Vec3; 3]]) -> Accel {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| Accel::build(tris).0)
}

/// Two wide trees' nodes are the same, child links and bounds (for the tests).
#[cfg(test)]
fn assert_same_nodes(a: &[Node8], b: &[Node8]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.child, y.child);
        assert_eq!(x.bounds.map(|v| v.0), y.bounds.map(|v| v.0));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raycast::triangle::ShearedRay;
    use rand::{Rng, SeedableRng, rngs::StdRng};

    /// A soup of random triangles (some sharing vertices, some degenerate) and random rays.
    fn soup(rng: &mut StdRng, n: usize) -> Vec<[Vec3; 3]> {
        let mut v = |s: f32| Vec3::new(rng.random(), rng.random(), rng.random()) * s;
        let mut tris: Vec<[Vec3; 3]> = Vec::with_capacity(n);
        for i in 0..n {
            let a = v(4.0) - Vec3::splat(2.0);
            let t = match i % 7 {
                // shares an edge with the previous triangle (exercises ties)
                0 if i > 0 => {
                    let [p, q, _] = tris[i - 1];
                    [q, p, a]
                }
                1 => [a, a, a + Vec3::X], // degenerate: left out
                _ => [a, a + v(0.5), a + v(0.5)],
            };
            tris.push(t);
        }
        tris
    }

    /// A ray from the cube [−3, 3]³ through the cube [−1, 1]³ (inside the soup's [−2, 2]³).
    fn random_ray(rng: &mut StdRng) -> Ray {
        let origin = Vec3::new(rng.random(), rng.random(), rng.random()) * 6.0 - 3.0;
        let target = Vec3::new(rng.random(), rng.random(), rng.random()) * 2.0 - 1.0;
        Ray {
            origin,
            dir: target - origin,
        }
    }

    /// The closest hit by testing every triangle (the scalar watertight test), ties by id.
    fn brute_closest(tris: &[[Vec3; 3]], ray: &Ray) -> Option<Hit> {
        let r = ShearedRay::new(ray.origin, ray.dir);
        let mut best: Option<Hit> = None;
        for (i, [a, b, c]) in tris.iter().enumerate() {
            let n = (*b - *a).cross(*c - *a);
            if n.length_squared() == 0.0 {
                continue;
            }
            if let Some(h) = r.intersect(*a, *b, *c, f32::INFINITY) {
                if best.is_none_or(|b| h.t < b.t) {
                    best = Some(Hit {
                        triangle: i as u32,
                        slot: 0,
                        t: h.t,
                    });
                }
            }
        }
        best
    }

    #[test]
    fn the_binary_tree_is_obvhs_fast_build_over_the_boxes() {
        // `binary_tree` makes obvhs's leaves itself instead of handing it an array of boxes:
        // the tree must be node for node the one `build_bvh2` builds with the fast preset
        // (less its reinsertion)
        let mut rng = StdRng::seed_from_u64(17);
        let tris = soup(&mut rng, 20_000);
        let keep: Vec<u32> = (0..tris.len() as u32)
            .filter(|&i| {
                let [a, b, c] = tris[i as usize];
                (b - a).cross(c - a).length_squared() > 0.0
            })
            .collect();
        let aabbs: Vec<Aabb> = keep
            .iter()
            .map(|&i| {
                let [a, b, c] = tris[i as usize];
                Aabb::new(a.min(b).min(c).into(), a.max(b).max(c).into())
            })
            .collect();
        let mut core = Duration::ZERO;
        let theirs = obvhs::bvh2::builder::build_bvh2(
            &aabbs,
            obvhs::BvhBuildParams {
                reinsertion_batch_ratio: 0.0,
                ..obvhs::BvhBuildParams::fast_build()
            },
            &mut core,
        );
        // obvhs's preset ends with its leaf collapse, which the build leaves to `leaf_sizes`
        let mut ours = binary_tree(&keep, &|i| tris[i]);
        obvhs::bvh2::leaf_collapser::collapse(&mut ours, WIDTH as u32, 3.0);
        assert_eq!(ours.primitive_indices, theirs.primitive_indices);
        assert_eq!(ours.nodes.len(), theirs.nodes.len());
        for (a, b) in ours.nodes.iter().zip(&theirs.nodes) {
            assert_eq!(
                (a.aabb().min, a.aabb().max, a.prim_count, a.first_index),
                (b.aabb().min, b.aabb().max, b.prim_count, b.first_index)
            );
        }
    }

    /// Every array of the wide tree, compared.
    fn same_wide(a: &collapse::Wide, b: &collapse::Wide) {
        assert_eq!(a.leaf_order, b.leaf_order);
        assert_eq!(a.depth, b.depth);
        assert_same_nodes(&a.nodes, &b.nodes);
        assert_eq!(a.spans, b.spans);
    }

    #[test]
    fn leaf_sizes_give_the_wide_tree_of_obvhs_collapsed_tree() {
        // the wide collapse over the uncollapsed tree with `leaf_sizes` must lay out, array
        // for array, what it lays out over the tree obvhs's `collapse` rewrote (whose leaves
        // are its nodes with primitives); sizes from a few triangles (no collapse) up
        let mut rng = StdRng::seed_from_u64(23);
        for n in [3, 17, 40, 500, 20_000] {
            let tris = soup(&mut rng, n);
            let keep: Vec<u32> = (0..tris.len() as u32)
                .filter(|&i| {
                    let [a, b, c] = tris[i as usize];
                    (b - a).cross(c - a).length_squared() > 0.0
                })
                .collect();
            let triangle = |i: usize| tris[i];
            let bvh = binary_tree(&keep, &triangle);
            let sizes = leaf_sizes(&bvh);
            let ids = collapse::scene_ids(&bvh, &keep);
            let ours = collapse::wide(&[collapse::Binary {
                bvh: &bvh,
                sizes: &sizes,
                ids: &ids,
            }]);
            let mut collapsed = bvh.clone();
            obvhs::bvh2::leaf_collapser::collapse(&mut collapsed, WIDTH as u32, 3.0);
            let leaves: Vec<u8> = collapsed.nodes.iter().map(|n| n.prim_count as u8).collect();
            let their_ids = collapse::scene_ids(&collapsed, &keep);
            let theirs = collapse::wide(&[collapse::Binary {
                bvh: &collapsed,
                sizes: &leaves,
                ids: &their_ids,
            }]);
            same_wide(&ours, &theirs);
            if n == 20_000 {
                // and the collapse did merge leaves (the rule is exercised)
                let binary_leaves = bvh.nodes.iter().filter(|n| n.is_leaf()).count();
                assert!(
                    ours.spans.len() < binary_leaves / 2,
                    "{} blocks",
                    ours.spans.len()
                );
            }
        }
    }

    #[test]
    fn large_scenes_are_built_in_halves_that_hit_as_brute_force_for_any_thread_count() {
        // from `HALVES_FROM` triangles obvhs builds two halves at once and the wide root
        // joins them: the halves must partition the kept triangles, the tree must not depend
        // on the pool, and rays must find the closest hit brute force finds
        let mut rng = StdRng::seed_from_u64(29);
        // a seventh of the soup is degenerate, left out
        let tris = soup(&mut rng, HALVES_FROM * 5 / 4);
        let triangle = |i: usize| tris[i];
        let (keep, centres) = kept(tris.len(), &triangle);
        let parts = halves(keep.clone(), &centres, &triangle);
        assert_eq!(parts.len(), 2);
        assert_cut_tree_is_sound(&parts, &keep, &tris, |t| build_on(t, &tris), &mut rng);
    }

    /// `parts` partition `keep` (each in id order), the tree `build(threads)` gives does not
    /// depend on the pool, and 200 rays find the closest hit brute force finds. The tree
    /// built on one thread is returned.
    fn assert_cut_tree_is_sound(
        parts: &[Vec<u32>],
        keep: &[u32],
        tris: &[[Vec3; 3]],
        build: impl Fn(usize) -> Accel,
        rng: &mut StdRng,
    ) -> Accel {
        assert!(parts.iter().all(|p| p.windows(2).all(|w| w[0] < w[1])));
        let mut all = parts.concat();
        all.sort_unstable();
        assert_eq!(all, keep);
        let one = build(1);
        assert_eq!(one.len(), keep.len());
        for threads in [2, 3] {
            let other = build(threads);
            assert_eq!(*one.leaf_order, *other.leaf_order);
            assert_eq!(one.stack_size, other.stack_size);
            assert_same_nodes(&one.nodes, &other.nodes);
        }
        for _ in 0..200 {
            let ray = random_ray(rng);
            let got = one
                .intersect(&ray, f32::INFINITY)
                .map(|h| Hit { slot: 0, ..h });
            assert_eq!(got, brute_closest(tris, &ray), "ray {ray:?}");
        }
        one
    }

    #[test]
    fn quartered_scenes_hit_as_brute_force_for_any_thread_count() {
        // from `QUARTERS_FROM` triangles (lowered here) each half is cut again and the
        // quarters built two at a time: they must partition the kept triangles, the tree
        // must not depend on the pool, and rays must find what brute force finds
        let mut rng = StdRng::seed_from_u64(31);
        let tris = soup(&mut rng, HALVES_FROM * 3);
        let triangle = |i: usize| tris[i];
        let quarters_from = HALVES_FROM * 2;
        let (keep, centres) = kept(tris.len(), &triangle);
        let parts = parts(keep.clone(), &centres, &triangle, quarters_from);
        assert_eq!(parts.len(), 4);
        let build = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| Accel::build_cut(tris.len(), triangle, quarters_from).0)
        };
        let one = assert_cut_tree_is_sound(&parts, &keep, &tris, build, &mut rng);
        // not the halves' tree: the cut is there
        assert_ne!(*one.leaf_order, *Accel::build(&tris).0.leaf_order);
    }

    #[test]
    fn wide_traversal_equals_brute_force() {
        let mut rng = StdRng::seed_from_u64(7);
        for n in [1, 5, 9, 64, 700] {
            let tris = soup(&mut rng, n);
            let (accel, _) = Accel::build(&tris);
            for _ in 0..3000 {
                let ray = random_ray(&mut rng);
                let want = brute_closest(&tris, &ray);
                let got = accel.intersect(&ray, f32::INFINITY);
                if let Some(h) = got {
                    assert_eq!(accel.leaf_order()[h.slot as usize], h.triangle);
                }
                let got = got.map(|h| Hit { slot: 0, ..h });
                // equal t: either triangle is the closest; the tree must pick the smaller id
                // as brute force (which keeps the first, smallest) does
                assert_eq!(got, want, "n = {n}, ray {ray:?}");
                let Some(hit) = want else {
                    assert!(!accel.occluded(&ray, f32::INFINITY, u32::MAX));
                    continue;
                };
                assert!(accel.occluded(&ray, f32::INFINITY, u32::MAX));
                assert!(
                    !accel.occluded(&ray, hit.t * 0.999, u32::MAX),
                    "nothing before"
                );
                // ignoring the hit triangle: occluded iff brute force finds another
                let others: Vec<[Vec3; 3]> = tris
                    .iter()
                    .enumerate()
                    .map(|(i, t)| {
                        if i as u32 == hit.triangle {
                            [Vec3::ZERO; 3]
                        } else {
                            *t
                        }
                    })
                    .collect();
                assert_eq!(
                    accel.occluded(&ray, f32::INFINITY, hit.triangle),
                    brute_closest(&others, &ray).is_some()
                );
            }
        }
    }

    /// The baseline lanes and the AVX2 copy (when the CPU has it) give the same hits,
    /// packets and shadow answers, bit for bit, on rays that include the axis-parallel and
    /// exactly-on-a-bound cases of the slab test.
    #[test]
    fn the_baseline_and_avx2_traversals_agree() {
        #[cfg(target_arch = "x86_64")]
        {
            if !crate::simd::wide() {
                eprintln!("no AVX2 on this CPU: only the baseline path exists");
                return;
            }
            let mut rng = StdRng::seed_from_u64(23);
            for n in [5, 300, 4000] {
                let tris = soup(&mut rng, n);
                let (accel, _) = Accel::build(&tris);
                for i in 0..2000 {
                    let mut ray = random_ray(&mut rng);
                    if i % 5 == 0 {
                        ray.dir[i % 3] = 0.0; // a slab whose inverse is ±∞
                        ray.origin[(i + 1) % 3] = tris[0][0][(i + 1) % 3]; // on a bound
                    }
                    let t = if i % 3 == 0 { 2.5 } else { f32::INFINITY };
                    // SAFETY: `wide()` checked the CPU's features
                    let fast = unsafe { accel.intersect_avx2(&ray, t) };
                    assert_eq!(fast, accel.intersect_with::<f32x8>(&ray, t), "ray {ray:?}");
                    let ignore = fast.map_or(u32::MAX, |h| h.triangle);
                    assert_eq!(
                        unsafe { accel.occluded_avx2(&ray, t, ignore) },
                        accel.occluded_with::<f32x8>(&ray, t, ignore)
                    );
                    let dirs: Vec<Vec3> = (0..PACKET)
                        .map(|k| ray.dir + Vec3::new((k % 4) as f32, (k / 4) as f32, 1.0) * 0.01)
                        .collect();
                    assert_eq!(
                        unsafe { accel.intersect_packet_avx2(ray.origin, &dirs, t) },
                        accel.intersect_packet_with::<f32x8>(ray.origin, &dirs, t)
                    );
                }
            }
        }
    }

    #[test]
    fn packets_give_each_ray_its_own_closest_hit() {
        let mut rng = StdRng::seed_from_u64(11);
        for n in [3, 40, 700, 3000] {
            let tris = soup(&mut rng, n);
            let (accel, _) = Accel::build(&tris);
            for _ in 0..400 {
                let origin = Vec3::new(rng.random(), rng.random(), rng.random()) * 6.0 - 3.0;
                // a pixel-like fan of rays about a random centre direction; its spread
                // sometimes crosses an axis (sign change) or a dominant-axis boundary
                let centre =
                    Vec3::new(rng.random(), rng.random(), rng.random()) * 2.0 - 1.0 - origin * 0.3;
                let spread: f32 = rng.random::<f32>() * 0.2;
                let count = rng.random_range(1..=PACKET);
                let dirs: Vec<Vec3> = (0..count)
                    .map(|i| {
                        let (u, v) = ((i % 4) as f32, (i / 4) as f32);
                        centre + Vec3::new(u, v, 0.5 * u - v) * spread
                    })
                    .collect();
                let got = accel.intersect_packet(origin, &dirs, f32::INFINITY);
                for (d, g) in dirs.iter().zip(&got) {
                    let want = accel.intersect(&Ray { origin, dir: *d }, f32::INFINITY);
                    assert_eq!(*g, want, "n = {n}, origin {origin}, dir {d}");
                    assert_eq!(
                        g.map(|h| h.triangle),
                        brute_closest(&tris, &Ray { origin, dir: *d }).map(|h| h.triangle)
                    );
                }
            }
        }
    }

    #[test]
    fn axis_parallel_rays_and_empty_trees() {
        let (empty, _) = Accel::build(&[]);
        let ray = Ray {
            origin: Vec3::ZERO,
            dir: Vec3::Z,
        };
        assert_eq!(empty.intersect(&ray, f32::INFINITY), None);
        assert!(!empty.occluded(&ray, f32::INFINITY, u32::MAX));
        // a unit square in z = 1, rays along +z with zero x and y components
        let tris = [
            [
                Vec3::new(0.0, 0.0, 1.0),
                Vec3::new(1.0, 0.0, 1.0),
                Vec3::new(1.0, 1.0, 1.0),
            ],
            [
                Vec3::new(0.0, 0.0, 1.0),
                Vec3::new(1.0, 1.0, 1.0),
                Vec3::new(0.0, 1.0, 1.0),
            ],
        ];
        let (accel, _) = Accel::build(&tris);
        for i in 0..=10 {
            for j in 0..=10 {
                let ray = Ray {
                    origin: Vec3::new(i as f32 / 10.0, j as f32 / 10.0, 0.0),
                    dir: Vec3::Z,
                };
                let h = accel.intersect(&ray, f32::INFINITY);
                assert_eq!(h.map(|h| h.t), Some(1.0), "({i}, {j}): square is closed");
            }
        }
        // a 32×32 grid of unit quads: many inner boxes with faces on the grid lines, rays
        // along ±z (and −0 components) exactly on those lines
        let mut grid = Vec::new();
        for y in 0..32 {
            for x in 0..32 {
                let p = |dx: i32, dy: i32| Vec3::new((x + dx) as f32, (y + dy) as f32, 1.0);
                grid.push([p(0, 0), p(1, 0), p(1, 1)]);
                grid.push([p(0, 0), p(1, 1), p(0, 1)]);
            }
        }
        let (accel, _) = Accel::build(&grid);
        for i in 0..=64 {
            for j in 0..=64 {
                let (x, y) = (i as f32 / 2.0, j as f32 / 2.0);
                for (oz, dir) in [(0.0, Vec3::Z), (2.0, Vec3::new(-0.0, -0.0, -1.0))] {
                    let ray = Ray {
                        origin: Vec3::new(x, y, oz),
                        dir,
                    };
                    let h = accel.intersect(&ray, f32::INFINITY);
                    assert_eq!(h.map(|h| h.t), Some(1.0), "({x}, {y}) along {dir}");
                }
            }
        }
    }
}
