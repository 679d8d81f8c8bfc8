//! The collapse of obvhs's binary tree into the 8-wide tree, the top level's subtrees
//! collapsed in parallel.
//!
//! Each wide node takes its binary node's children, then repeatedly opens the inner child
//! with the largest surface area until it has eight children or only leaves. The layout is
//! depth first (a subtree is contiguous in memory; its leaves' blocks and triangles are
//! contiguous too), and the same for any thread count: each of the root's subtrees is first
//! counted (wide nodes, blocks, triangles), then collapsed into its own range of the arrays,
//! the ranges in the order a sequential depth-first collapse would fill them.

use std::mem::MaybeUninit;

use glam::Vec3;
use obvhs::bvh2::Bvh2;
use rayon::prelude::*;
use wide::f32x8;

use super::{LEAF, Node8, TriBlock, WIDTH};

/// The wide tree, laid out.
pub(super) struct Wide {
    pub nodes: Vec<Node8>,
    pub blocks: Vec<TriBlock>,
    /// Scene-global ids of the triangles, in leaf order.
    pub leaf_order: Vec<u32>,
    /// Levels of wide nodes (1 for a root whose children are all leaves).
    pub depth: usize,
}

/// The binary children that the wide node made from binary node `n2` takes (a leaf `n2`
/// takes itself), in slot order.
fn kids(bvh: &Bvh2, n2: usize) -> ([usize; WIDTH], usize) {
    let nodes = &bvh.nodes;
    let mut kids = [0usize; WIDTH];
    let node = &nodes[n2];
    let mut count = if node.prim_count > 0 {
        kids[0] = n2;
        1
    } else {
        kids[0] = node.first_index as usize;
        kids[1] = node.first_index as usize + 1;
        2
    };
    while count < WIDTH {
        // the last of the widest inner children (ties by slot order, as `max_by` breaks them)
        let widest = (0..count)
            .filter(|&slot| nodes[kids[slot]].prim_count == 0)
            .max_by(|&a, &b| {
                nodes[kids[a]]
                    .aabb()
                    .half_area()
                    .total_cmp(&nodes[kids[b]].aabb().half_area())
            });
        let Some(slot) = widest else { break };
        // the last child moves into the opened one's slot, and its two children go last
        let first = nodes[kids[slot]].first_index as usize;
        kids[slot] = kids[count - 1];
        kids[count - 1] = first;
        kids[count] = first + 1;
        count += 1;
    }
    (kids, count)
}

/// What a binary subtree becomes in the wide tree.
#[derive(Clone, Copy, Default)]
struct Counts {
    nodes: usize,
    blocks: usize,
    triangles: usize,
}

impl Counts {
    fn of(bvh: &Bvh2, n2: usize) -> Counts {
        let node = &bvh.nodes[n2];
        if node.prim_count > 0 {
            return Counts {
                nodes: 0,
                blocks: 1,
                triangles: node.prim_count as usize,
            };
        }
        let (kids, count) = kids(bvh, n2);
        kids[..count].iter().fold(
            Counts {
                nodes: 1,
                ..Counts::default()
            },
            |c, &k| c.add(Counts::of(bvh, k)),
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
    blocks: Slots<'a, TriBlock>,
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

/// What the collapse reads: the binary tree, the scene-global id of each of its
/// primitives, and the triangles' corners.
pub(super) struct Binary<'a, F> {
    pub bvh: &'a Bvh2,
    pub keep: &'a [u32],
    pub tris: &'a F,
}

impl<F: Fn(usize) -> [Vec3; 3] + Sync> Binary<'_, F> {
    /// The wide tree: the root's node, then its subtrees collapsed in parallel into their
    /// own ranges.
    pub fn wide(&self) -> Wide {
        let (kids, count) = kids(self.bvh, 0);
        let kids = &kids[..count];
        let counts: Vec<Counts> = kids.par_iter().map(|&k| Counts::of(self.bvh, k)).collect();
        let total = counts.iter().fold(
            Counts {
                nodes: 1,
                ..Counts::default()
            },
            |a, &c| a.add(c),
        );
        let mut nodes = Vec::with_capacity(total.nodes);
        let mut blocks = Vec::with_capacity(total.blocks);
        let mut leaf_order = Vec::with_capacity(total.triangles);
        let mut out = Out {
            nodes: Slots::new(&mut nodes),
            blocks: Slots::new(&mut blocks),
            triangles: Slots::new(&mut leaf_order),
        };
        let mut root = out.nodes.take(1);
        let parts: Vec<(usize, Out)> = kids
            .iter()
            .zip(&counts)
            .map(|(&k, &c)| (k, out.take(c)))
            .collect();
        assert!(out.is_full(), "the counts cover the tree");
        let children: Vec<(u32, usize)> = parts
            .into_par_iter()
            .map(|(k, mut part)| {
                let r = if self.bvh.nodes[k].prim_count > 0 {
                    (LEAF | self.leaf(k, &mut part), 0)
                } else {
                    self.collapse(k, &mut part)
                };
                assert!(part.is_full(), "a subtree fills what it was counted");
                r
            })
            .collect();
        let depth = children.iter().map(|&(_, d)| d + 1).max().unwrap_or(1);
        root.push(self.node(kids, children.iter().map(|&(c, _)| c)));
        drop(out);
        drop(root);
        // SAFETY: every slot of the three arrays' counted capacity was written exactly once
        // (the `Slots` ranges partition it, and each was checked full)
        unsafe {
            nodes.set_len(total.nodes);
            blocks.set_len(total.blocks);
            leaf_order.set_len(total.triangles);
        }
        Wide {
            nodes,
            blocks,
            leaf_order,
            depth,
        }
    }

    /// Collapses the binary subtree at inner node `n2` into `out` (its wide node first);
    /// returns the wide node's index and the subtree's depth.
    fn collapse(&self, n2: usize, out: &mut Out) -> (u32, usize) {
        let mut me = out.nodes.take(1);
        let (kids, count) = kids(self.bvh, n2);
        let kids = &kids[..count];
        let mut depth = 1;
        let mut child = [0u32; WIDTH];
        for (slot, &k) in kids.iter().enumerate() {
            child[slot] = if self.bvh.nodes[k].prim_count > 0 {
                LEAF | self.leaf(k, out)
            } else {
                let (c, d) = self.collapse(k, out);
                depth = depth.max(d + 1);
                c
            };
        }
        let index = me.push(self.node(kids, child[..count].iter().copied()));
        (index as u32, depth)
    }

    /// The wide node over `kids` (binary nodes) whose child links are `child`.
    fn node(&self, kids: &[usize], child: impl Iterator<Item = u32>) -> Node8 {
        let mut bounds = [[f32::INFINITY; WIDTH]; 6];
        bounds[3..].fill([f32::NEG_INFINITY; WIDTH]);
        let mut links = [0u32; WIDTH];
        for (slot, (&k, c)) in kids.iter().zip(child).enumerate() {
            let b = self.bvh.nodes[k].aabb();
            for axis in 0..3 {
                bounds[axis][slot] = b.min[axis];
                bounds[axis + 3][slot] = b.max[axis];
            }
            links[slot] = c;
        }
        Node8 {
            bounds: bounds.map(f32x8::new),
            child: links,
        }
    }

    /// Writes the block of binary leaf `k` (its triangles' corners lane by lane) and its
    /// triangles' ids; returns the block's index.
    fn leaf(&self, k: usize, out: &mut Out) -> u32 {
        let b = &self.bvh.nodes[k];
        let n = b.prim_count as usize;
        assert!((1..=WIDTH).contains(&n), "obvhs leaves hold 1 to 8");
        let mut corner = [[[0.0f32; WIDTH]; 3]; 3];
        let mut id = [u32::MAX; WIDTH];
        let first = b.first_index as usize;
        for lane in 0..n {
            let prim = self.keep[self.bvh.primitive_indices[first + lane] as usize];
            for (c, p) in (self.tris)(prim as usize).iter().enumerate() {
                for axis in 0..3 {
                    corner[c][axis][lane] = p[axis];
                }
            }
            id[lane] = prim;
        }
        let first_slot = out.triangles.base as u32;
        for &i in &id[..n] {
            out.triangles.push(i);
        }
        let index = out.blocks.push(TriBlock {
            corner: corner.map(|c| c.map(f32x8::new)),
            id,
            valid: (1u32 << n) - 1,
            first_slot,
        });
        assert!(index < LEAF as usize, "more than 2^31 leaves");
        index as u32
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Accel, Ray};
    use glam::Vec3;
    use rand::{Rng, SeedableRng, rngs::StdRng};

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
        let build = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| Accel::build(&tris).0)
        };
        let one = build(1);
        for threads in [2, 3] {
            let other = build(threads);
            assert_eq!(one.leaf_order, other.leaf_order);
            assert_eq!(one.stack_size, other.stack_size);
            assert_eq!(one.nodes.len(), other.nodes.len());
            for (a, b) in one.nodes.iter().zip(&other.nodes) {
                assert_eq!(a.child, b.child);
                assert_eq!(
                    a.bounds.map(|v| v.to_array()),
                    b.bounds.map(|v| v.to_array())
                );
            }
            for (a, b) in one.blocks.iter().zip(&other.blocks) {
                assert_eq!((a.id, a.valid, a.first_slot), (b.id, b.valid, b.first_slot));
            }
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
