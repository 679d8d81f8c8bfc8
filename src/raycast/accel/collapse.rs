//! The collapse of obvhs's binary tree into the 8-wide tree, the top level's subtrees
//! collapsed in parallel.
//!
//! Each wide node takes its binary node's children, then repeatedly opens the inner child
//! with the largest surface area until it has eight children or only leaves. The layout is
//! depth first (a subtree is contiguous in memory; its leaves' blocks and triangles are
//! contiguous too), and the same for any thread count: each of the root's subtrees is first
//! counted (wide nodes, blocks, triangles), then collapsed into its own range of the arrays,
//! the ranges in the order a sequential depth-first collapse would fill them.
//!
//! Which binary subtrees become leaves is obvhs's SAH leaf collapse ([`leaf_sizes`]), decided
//! here rather than by rewriting the tree. The collapse writes each leaf's triangle ids and
//! their span; the leaves' packed corners ([`corners`]) are made after the binary tree is
//! dropped.

use std::mem::MaybeUninit;

use glam::Vec3;
use obvhs::bvh2::Bvh2;
use rayon::prelude::*;

use super::{LEAF, Node8, Row, WIDTH};

/// The wide tree, laid out.
pub(super) struct Wide {
    pub nodes: Vec<Node8>,
    /// Each leaf's triangles in [`Wide::leaf_order`] (their corners are laid out by
    /// [`corners`]).
    pub spans: Vec<Span>,
    /// Scene-global ids of the triangles, in leaf order.
    pub leaf_order: Vec<u32>,
    /// Levels of wide nodes (1 for a root whose children are all leaves).
    pub depth: usize,
}

/// A leaf's triangles: `leaf_order[first .. first + count]` (plain bytes: a cache entry holds
/// the leaves as they are in memory).
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub(crate) struct Span {
    pub first: u32,
    pub count: u32,
}

/// Opens the widest inner child of `kids[..count]` — the last of the widest, ties by slot
/// order, as `max_by` breaks them — until there are eight or only leaves; returns the count.
/// The opened child's slot takes the last child, and its two children go last. `children`
/// gives an inner child's two children (`None` for a leaf), `area` its half area.
fn open_widest<K: Copy>(
    kids: &mut [K; WIDTH],
    mut count: usize,
    area: impl Fn(K) -> f32,
    children: impl Fn(K) -> Option<(K, K)>,
) -> usize {
    while count < WIDTH {
        let widest = (0..count)
            .filter(|&slot| children(kids[slot]).is_some())
            .max_by(|&a, &b| area(kids[a]).total_cmp(&area(kids[b])));
        let Some((first, second)) = widest.and_then(|slot| {
            let c = children(kids[slot]);
            kids[slot] = kids[count - 1];
            c
        }) else {
            break;
        };
        kids[count - 1] = first;
        kids[count] = second;
        count += 1;
    }
    count
}

/// The binary children that the wide node made from binary node `n2` takes (a leaf `n2`
/// takes itself), in slot order.
fn kids(bvh: &Bvh2, sizes: &[u8], n2: usize) -> ([usize; WIDTH], usize) {
    let nodes = &bvh.nodes;
    let mut kids = [0usize; WIDTH];
    let count = if sizes[n2] > 0 {
        kids[0] = n2;
        1
    } else {
        kids[0] = nodes[n2].first_index as usize;
        kids[1] = nodes[n2].first_index as usize + 1;
        2
    };
    let count = open_widest(
        &mut kids,
        count,
        |k| nodes[k].aabb().half_area(),
        |k| {
            (sizes[k] == 0).then(|| {
                (
                    nodes[k].first_index as usize,
                    nodes[k].first_index as usize + 1,
                )
            })
        },
    );
    (kids, count)
}

/// The root's children when the tree is a forest of binary trees (obvhs's builds of the
/// scene's parts, [`Binary`] each): `(part, binary node)` pairs, starting from the parts'
/// roots and opening the widest inner one, as [`kids`] does below the root. With one part
/// this is `kids(bvh, sizes, 0)`.
fn root_kids(parts: &[Binary]) -> Vec<(usize, usize)> {
    assert!((1..=WIDTH).contains(&parts.len()), "1 to 8 parts");
    let mut kids = [(0usize, 0usize); WIDTH];
    for (p, k) in kids.iter_mut().zip(0..parts.len()) {
        *p = (k, 0);
    }
    let count = open_widest(
        &mut kids,
        parts.len(),
        |(p, n)| parts[p].bvh.nodes[n].aabb().half_area(),
        |(p, n)| {
            let first = parts[p].bvh.nodes[n].first_index as usize;
            (parts[p].sizes[n] == 0).then_some(((p, first), (p, first + 1)))
        },
    );
    kids[..count].to_vec()
}

/// What a binary subtree becomes in the wide tree.
#[derive(Clone, Copy, Default)]
struct Counts {
    nodes: usize,
    blocks: usize,
    triangles: usize,
}

impl Counts {
    fn of(bvh: &Bvh2, sizes: &[u8], n2: usize) -> Counts {
        if sizes[n2] > 0 {
            return Counts {
                nodes: 0,
                blocks: 1,
                triangles: sizes[n2] as usize,
            };
        }
        let (kids, count) = kids(bvh, sizes, n2);
        kids[..count].iter().fold(
            Counts {
                nodes: 1,
                ..Counts::default()
            },
            |c, &k| c.add(Counts::of(bvh, sizes, k)),
        )
    }

    fn add(self, o: Counts) -> Counts {
        Counts {
            nodes: self.nodes + o.nodes,
            blocks: self.blocks + o.blocks,
            triangles: self.triangles + o.triangles,
        }
    }
}

/// Unwritten slots of an array, filled front to back; `base` is the array index of the
/// first.
struct Slots<'a, T> {
    free: &'a mut [MaybeUninit<T>],
    base: usize,
}

impl<'a, T> Slots<'a, T> {
    fn new(v: &'a mut Vec<T>) -> Self {
        Slots {
            base: v.len(),
            free: v.spare_capacity_mut(),
        }
    }

    /// Writes the next slot; returns its index.
    fn push(&mut self, value: T) -> usize {
        let (first, rest) = std::mem::take(&mut self.free)
            .split_first_mut()
            .expect("the subtree was counted");
        first.write(value);
        self.free = rest;
        self.base += 1;
        self.base - 1
    }

    /// The next `n` slots, for a subtree of their own.
    fn take(&mut self, n: usize) -> Slots<'a, T> {
        let (head, rest) = std::mem::take(&mut self.free).split_at_mut(n);
        self.free = rest;
        let base = self.base;
        self.base += n;
        Slots { free: head, base }
    }
}

/// A subtree's ranges of the three arrays.
struct Out<'a> {
    nodes: Slots<'a, Node8>,
    blocks: Slots<'a, Span>,
    triangles: Slots<'a, u32>,
}

impl<'a> Out<'a> {
    fn take(&mut self, c: Counts) -> Out<'a> {
        Out {
            nodes: self.nodes.take(c.nodes),
            blocks: self.blocks.take(c.blocks),
            triangles: self.triangles.take(c.triangles),
        }
    }

    fn is_full(&self) -> bool {
        self.nodes.free.is_empty() && self.blocks.free.is_empty() && self.triangles.free.is_empty()
    }
}

/// The leaves of obvhs's SAH leaf collapse (`bvh2::leaf_collapser::collapse`, after
/// madmann91's `bvh`), decided without rewriting the tree: per binary node, the number of
/// primitives of the leaf it is or becomes, 0 for a node that stays inner. The rule, bottom
/// up: two sibling leaves merge into their parent when the parent's
/// `half_area · (count − traversal_cost)` is at most the children's `Σ half_area · count` and
/// the count is at most `max_prims`.
///
/// Why here: obvhs's pass copies the whole tree and its primitive indices into new arrays
/// (with parent links and prefix sums to place them) — a quarter of the build on the
/// 1.3M-triangle icosphere — while the wide collapse reads the tree once anyway and can
/// gather a collapsed leaf's primitives from its subtree, in the same order obvhs would.
///
/// One sweep from the last node to the root: PLOC writes a node's children after it (the
/// tree's `children_are_ordered_after_parents`), so the sweep meets children first and reads
/// the array in reverse order where a walk down the tree jumps about it (on the
/// 1.3M-triangle icosphere the walk took 22–30 ms on two threads; the sweeps of both halves,
/// one thread each, 14–19 ms).
pub(super) fn leaf_sizes(bvh: &Bvh2, max_prims: u32, traversal_cost: f32) -> Vec<u8> {
    assert!(
        bvh.children_are_ordered_after_parents,
        "a PLOC tree from leaves, children after parents"
    );
    // obvhs leaves small trees as they are
    let collapse = max_prims > 1
        && bvh.nodes.len() as u32 > max_prims * 2 + 1
        && bvh.primitive_indices.len() as u32 > max_prims
        && !bvh.nodes[0].is_leaf();
    let mut sizes = vec![0u8; bvh.nodes.len()];
    for i in (0..bvh.nodes.len()).rev() {
        let node = &bvh.nodes[i];
        let s = if node.is_leaf() {
            node.prim_count
        } else {
            let l = node.first_index as usize;
            assert!(l > i, "children after their parent");
            let (a, b) = (sizes[l] as u32, sizes[l + 1] as u32);
            if collapse && a > 0 && b > 0 && a + b <= max_prims {
                // obvhs's arithmetic, operation for operation
                let (left, right) = (&bvh.nodes[l], &bvh.nodes[l + 1]);
                let total = a + b;
                let collapse_cost = node.aabb().half_area() * (total as f32 - traversal_cost);
                let base_cost =
                    left.aabb().half_area() * a as f32 + right.aabb().half_area() * b as f32;
                let same_prim = left.first_index == right.first_index && total == 2;
                if collapse_cost <= base_cost || same_prim {
                    total
                } else {
                    0
                }
            } else {
                0
            }
        };
        assert!(s <= u8::MAX as u32, "a leaf of more than 255 primitives");
        sizes[i] = s as u8;
    }
    sizes
}

/// What the collapse reads: the binary tree, its leaves ([`leaf_sizes`]) and the
/// scene-global id of each entry of its `primitive_indices` ([`scene_ids`]).
pub(super) struct Binary<'a> {
    pub bvh: &'a Bvh2,
    pub sizes: &'a [u8],
    pub ids: &'a [u32],
}

/// The scene-global id of each entry of `bvh.primitive_indices`, whose values index `keep`.
///
/// Why before the collapse: looked up leaf by leaf during the depth-first walk, each id was
/// a dependent random read into `keep` (a tenth of the 5.2M-triangle build); mapped here in
/// one parallel pass, the reads are independent and overlap.
pub(super) fn scene_ids(bvh: &Bvh2, keep: &[u32]) -> Vec<u32> {
    bvh.primitive_indices
        .par_iter()
        .map(|&p| keep[p as usize])
        .collect()
}

/// The wide tree over the scene's parts: the root's node, then its subtrees collapsed in
/// parallel into their own ranges.
pub(super) fn wide(parts: &[Binary]) -> Wide {
    let kids = root_kids(parts);
    let counts: Vec<Counts> = kids
        .par_iter()
        .map(|&(p, k)| Counts::of(parts[p].bvh, parts[p].sizes, k))
        .collect();
    let total = counts.iter().fold(
        Counts {
            nodes: 1,
            ..Counts::default()
        },
        |a, &c| a.add(c),
    );
    let mut nodes = Vec::with_capacity(total.nodes);
    let mut spans = Vec::with_capacity(total.blocks);
    let mut leaf_order = Vec::with_capacity(total.triangles);
    let mut out = Out {
        nodes: Slots::new(&mut nodes),
        blocks: Slots::new(&mut spans),
        triangles: Slots::new(&mut leaf_order),
    };
    let mut root = out.nodes.take(1);
    let ranges: Vec<((usize, usize), Out)> = kids
        .iter()
        .zip(&counts)
        .map(|(&k, &c)| (k, out.take(c)))
        .collect();
    assert!(out.is_full(), "the counts cover the tree");
    let children: Vec<(u32, usize)> = ranges
        .into_par_iter()
        .map(|((p, k), mut range)| {
            let part = &parts[p];
            let r = if part.sizes[k] > 0 {
                (LEAF | part.leaf(k, &mut range), 0)
            } else {
                part.collapse(k, &mut range)
            };
            assert!(range.is_full(), "a subtree fills what it was counted");
            r
        })
        .collect();
    let depth = children.iter().map(|&(_, d)| d + 1).max().unwrap_or(1);
    let boxes = kids.iter().map(|&(p, k)| parts[p].bvh.nodes[k].aabb());
    root.push(node(boxes, children.iter().map(|&(c, _)| c)));
    drop(out);
    drop(root);
    // SAFETY: every slot of the three arrays' counted capacity was written exactly once
    // (the `Slots` ranges partition it, and each was checked full)
    unsafe {
        nodes.set_len(total.nodes);
        spans.set_len(total.blocks);
        leaf_order.set_len(total.triangles);
    }
    Wide {
        nodes,
        spans,
        leaf_order,
        depth,
    }
}

/// The wide node over the binary nodes whose boxes are `boxes`, with child links `child`.
fn node<'a>(
    boxes: impl Iterator<Item = &'a obvhs::aabb::Aabb>,
    child: impl Iterator<Item = u32>,
) -> Node8 {
    let mut bounds = [[f32::INFINITY; WIDTH]; 6];
    bounds[3..].fill([f32::NEG_INFINITY; WIDTH]);
    let mut links = [0u32; WIDTH];
    for (slot, (b, c)) in boxes.zip(child).enumerate() {
        for axis in 0..3 {
            bounds[axis][slot] = b.min[axis];
            bounds[axis + 3][slot] = b.max[axis];
        }
        links[slot] = c;
    }
    Node8 {
        bounds: bounds.map(Row),
        child: links,
        pad: [0; 8],
    }
}

impl Binary<'_> {
    /// Collapses the binary subtree at inner node `n2` into `out` (its wide node first);
    /// returns the wide node's index and the subtree's depth.
    fn collapse(&self, n2: usize, out: &mut Out) -> (u32, usize) {
        let mut me = out.nodes.take(1);
        let (kids, count) = kids(self.bvh, self.sizes, n2);
        let kids = &kids[..count];
        let mut depth = 1;
        let mut child = [0u32; WIDTH];
        for (slot, &k) in kids.iter().enumerate() {
            child[slot] = if self.sizes[k] > 0 {
                LEAF | self.leaf(k, out)
            } else {
                let (c, d) = self.collapse(k, out);
                depth = depth.max(d + 1);
                c
            };
        }
        let boxes = kids.iter().map(|&k| self.bvh.nodes[k].aabb());
        let index = me.push(node(boxes, child[..count].iter().copied()));
        (index as u32, depth)
    }

    /// The scene ids of the primitives of the leaf that binary node `k` is or becomes, left
    /// subtree first (the order obvhs's collapse gives them), into `prims`; returns their
    /// number.
    fn gather(&self, k: usize, prims: &mut [u32; WIDTH], n: usize) -> usize {
        let node = &self.bvh.nodes[k];
        if node.is_leaf() {
            let first = node.first_index as usize;
            let count = node.prim_count as usize;
            prims[n..n + count].copy_from_slice(&self.ids[first..first + count]);
            n + count
        } else {
            let n = self.gather(node.first_index as usize, prims, n);
            self.gather(node.first_index as usize + 1, prims, n)
        }
    }

    /// Writes the triangles' ids of the leaf binary node `k` is or becomes into the leaf
    /// order, and the span they take as its block; returns the block's index.
    fn leaf(&self, k: usize, out: &mut Out) -> u32 {
        let n = self.sizes[k] as usize;
        assert!((1..=WIDTH).contains(&n), "leaves hold 1 to 8 triangles");
        let mut prims = [0u32; WIDTH];
        assert_eq!(
            self.gather(k, &mut prims, 0),
            n,
            "a leaf holds what it was sized"
        );
        let first = out.triangles.base as u32;
        for &id in &prims[..n] {
            out.triangles.push(id);
        }
        let index = out.blocks.push(Span {
            first,
            count: n as u32,
        });
        assert!(index < LEAF as usize, "more than 2^31 leaves");
        index as u32
    }
}

/// The leaves' corners ([`super::LeafRef`]: each leaf's nine rows of its triangles'
/// coordinates, leaf after leaf in slot order), then [`WIDTH`] zeros; made once the binary
/// tree is gone, so that the two are never held together.
pub(super) fn corners<F: Fn(usize) -> [Vec3; 3] + Sync>(
    spans: &[Span],
    leaf_order: &[u32],
    tris: &F,
) -> Vec<f32> {
    // the collapse lays leaves and triangles out in the same depth-first order, so the
    // leaves' rows, joined in leaf order, are in slot order
    let tiled = spans.first().is_none_or(|s| s.first == 0)
        && spans
            .windows(2)
            .all(|w| w[0].first + w[0].count == w[1].first)
        && spans
            .last()
            .is_none_or(|s| (s.first + s.count) as usize == leaf_order.len());
    assert!(tiled, "the leaves tile the leaf order");
    let mut out = vec![0.0f32; 9 * leaf_order.len() + WIDTH];
    // runs of leaves, each given its own part of `out` (the leaves' rows are contiguous)
    let runs: Vec<&[Span]> = spans.chunks(CHUNK_LEAVES).collect();
    let mut parts = Vec::with_capacity(runs.len());
    let mut rest = &mut out[..];
    for run in &runs {
        let len: usize = run.iter().map(|s| 9 * s.count as usize).sum();
        let (part, tail) = rest.split_at_mut(len);
        parts.push(part);
        rest = tail;
    }
    runs.into_par_iter().zip(parts).for_each(|(run, part)| {
        let mut at = 0;
        for s in run {
            let ids = &leaf_order[s.first as usize..][..s.count as usize];
            let n = ids.len();
            let rows = &mut part[at..at + 9 * n];
            for (lane, &prim) in ids.iter().enumerate() {
                for (k, p) in tris(prim as usize).iter().enumerate() {
                    for axis in 0..3 {
                        rows[(3 * k + axis) * n + lane] = p[axis];
                    }
                }
            }
            at += 9 * n;
        }
    });
    out
}

/// Leaves per parallel item of [`corners`].
const CHUNK_LEAVES: usize = 4096;

#[cfg(test)]
mod tests {
    use super::super::Ray;
    use glam::Vec3;
    use rand::{Rng, SeedableRng, rngs::StdRng};

    #[test]
    fn one_part_gives_the_root_the_kids_of_its_tree_root() {
        // the forest's root opening, over one tree, is `kids` of that tree's root: a scene
        // below `HALVES_FROM` triangles gets the tree it got before the halves
        let mut rng = StdRng::seed_from_u64(31);
        for n in [1usize, 2, 9, 300, 5000] {
            let tris: Vec<[Vec3; 3]> = (0..n)
                .map(|_| {
                    let a = Vec3::new(rng.random(), rng.random(), rng.random()) * 8.0;
                    [a, a + Vec3::X, a + Vec3::Y]
                })
                .collect();
            let keep: Vec<u32> = (0..n as u32).collect();
            let bvh = super::super::binary_tree(&keep, &|i| tris[i]);
            let sizes = super::super::leaf_sizes(&bvh);
            let ids = super::scene_ids(&bvh, &keep);
            let part = super::Binary {
                bvh: &bvh,
                sizes: &sizes,
                ids: &ids,
            };
            let (kids, count) = super::kids(&bvh, &sizes, 0);
            let want: Vec<(usize, usize)> = kids[..count].iter().map(|&k| (0, k)).collect();
            assert_eq!(super::root_kids(&[part]), want, "n = {n}");
        }
    }

    #[test]
    fn the_wide_tree_is_the_same_for_any_thread_count() {
        // the root's subtrees are collapsed in parallel into ranges fixed by counting first:
        // nodes, blocks and leaf order must not depend on the pool
        let mut rng = StdRng::seed_from_u64(5);
        let tris: Vec<[Vec3; 3]> = (0..30_000)
            .map(|_| {
                let a = Vec3::new(rng.random(), rng.random(), rng.random()) * 8.0;
                [
                    a,
                    a + Vec3::new(rng.random(), 0.0, 0.1),
                    a + Vec3::new(0.0, rng.random(), 0.2),
                ]
            })
            .collect();
        let one = super::super::build_on(1, &tris);
        for threads in [2, 3] {
            let other = super::super::build_on(threads, &tris);
            assert_eq!(*one.leaf_order, *other.leaf_order);
            assert_eq!(one.stack_size, other.stack_size);
            super::super::assert_same_nodes(&one.nodes, &other.nodes);
            assert_eq!(*one.leaves, *other.leaves);
            let bits = |c: &[f32]| c.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&one.corners), bits(&other.corners));
        }
        // and the tree is a working one: every triangle's centroid ray finds a hit
        for i in (0..tris.len()).step_by(997) {
            let [a, b, c] = tris[i];
            let target = (a + b + c) / 3.0;
            let origin = target + Vec3::new(0.0, 0.0, 50.0);
            let ray = Ray {
                origin,
                dir: target - origin,
            };
            assert!(one.intersect(&ray, 2.0).is_some(), "triangle {i}");
        }
    }
}
