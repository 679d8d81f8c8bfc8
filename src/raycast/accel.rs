//! The acceleration structure: an obvhs BVH2 over the scene's triangles, traversed by our own
//! conservative loop with the watertight triangle test.
//!
//! obvhs builds the tree; everything obvhs-specific (node layout, `primitive_indices`, its
//! sentinels) stays in this file. Callers see [`Accel::intersect`] → `Option<Hit>` with the
//! *original* triangle id, and [`Accel::occluded`] → `bool`.

use std::time::Duration;

use glam::{Vec3, Vec3A};
use obvhs::{BvhBuildParams, aabb::Aabb, bvh2::Bvh2};

use super::triangle::{Shear, dominant_axis};

/// A closest hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// The scene-global triangle id.
    pub triangle: u32,
    /// Distance along the ray direction as given (f32 precision).
    pub t: f32,
}

/// The BVH and the triangles in traversal order.
pub struct Accel {
    nodes: Vec<obvhs::bvh2::node::Bvh2Node>,
    /// Triangle corners, in BVH leaf order.
    tris: Vec<[Vec3; 3]>,
    /// For each entry of `tris`, its scene-global triangle id.
    ids: Vec<u32>,
    max_depth: usize,
}

/// A ray in f32 for traversal.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    /// Origin.
    pub origin: Vec3,
    /// Direction (need not be unit).
    pub dir: Vec3,
}

/// `1 + 2γ₃` with `γ₃ = 3ε/(1 − 3ε)`, `ε = 2⁻²⁴`: the factor by which a slab test's far
/// distance is enlarged so that rounding never culls a box the ray touches (Ize 2013, as in
/// pbrt-v4's `Bounds3::IntersectP`) — without it a watertight triangle test can still leak
/// through boxes.
const SLAB_GROW: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

struct Slab {
    org: Vec3A,
    inv: Vec3A,
}

impl Slab {
    fn new(ray: &Ray) -> Self {
        // A zero component becomes ±1e-30 so that (bound − origin)·inv is never 0·∞ = NaN;
        // the interval it gives is then (−huge, +huge) or [0, huge): still conservative.
        let fix = |d: f32| if d == 0.0 { 1e-30f32.copysign(d) } else { d };
        let d = Vec3A::new(fix(ray.dir.x), fix(ray.dir.y), fix(ray.dir.z));
        Slab {
            org: ray.origin.into(),
            inv: Vec3A::ONE / d,
        }
    }
    /// Entry distance of the box, or ∞ if the ray misses it within `[0, t_max]`.
    #[inline(always)]
    fn enter(&self, b: &Aabb, t_max: f32) -> f32 {
        let t1 = (b.min - self.org) * self.inv;
        let t2 = (b.max - self.org) * self.inv;
        let near = t1.min(t2).max_element().max(0.0);
        let far = t1.max(t2).min_element() * SLAB_GROW;
        if near <= far && near <= t_max {
            near
        } else {
            f32::INFINITY
        }
    }
}

impl Accel {
    /// Builds the BVH over `triangles` (corner positions; index = scene-global id).
    /// Degenerate triangles (zero area in f32) are left out: no ray can hit them.
    pub fn build(triangles: &[[Vec3; 3]]) -> (Accel, Duration) {
        let start = std::time::Instant::now();
        let keep: Vec<u32> = (0..triangles.len() as u32)
            .filter(|&i| {
                let [a, b, c] = triangles[i as usize];
                let n = (b - a).cross(c - a);
                n.length_squared() > 0.0 && n.is_finite()
            })
            .collect();
        if keep.is_empty() {
            return (
                Accel {
                    nodes: Vec::new(),
                    tris: Vec::new(),
                    ids: Vec::new(),
                    max_depth: 0,
                },
                start.elapsed(),
            );
        }
        let aabbs: Vec<Aabb> = keep
            .iter()
            .map(|&i| {
                let [a, b, c] = triangles[i as usize];
                Aabb::new(a.min(b).min(c).into(), a.max(b).max(c).into())
            })
            .collect();
        let mut core = Duration::ZERO;
        let bvh: Bvh2 =
            obvhs::bvh2::builder::build_bvh2(&aabbs, BvhBuildParams::medium_build(), &mut core);
        let tris = bvh
            .primitive_indices
            .iter()
            .map(|&p| triangles[keep[p as usize] as usize])
            .collect();
        let ids = bvh
            .primitive_indices
            .iter()
            .map(|&p| keep[p as usize])
            .collect();
        let accel = Accel {
            max_depth: bvh.max_depth,
            nodes: bvh.nodes,
            tris,
            ids,
        };
        (accel, start.elapsed())
    }

    /// Number of triangles in the tree.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// True when the tree holds no triangle.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// The closest hit with `0 < t ≤ t_max`.
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        match dominant_axis(ray.dir) {
            0 => self.closest(ray, t_max, Shear::<0>::new(ray.origin, ray.dir)),
            1 => self.closest(ray, t_max, Shear::<1>::new(ray.origin, ray.dir)),
            _ => self.closest(ray, t_max, Shear::<2>::new(ray.origin, ray.dir)),
        }
    }

    /// True if any triangle other than `ignore` is hit with `0 < t ≤ t_max` (callers shorten
    /// `t_max` to stop short of the light).
    pub fn occluded(&self, ray: &Ray, t_max: f32, ignore: u32) -> bool {
        match dominant_axis(ray.dir) {
            0 => self.any(ray, t_max, ignore, Shear::<0>::new(ray.origin, ray.dir)),
            1 => self.any(ray, t_max, ignore, Shear::<1>::new(ray.origin, ray.dir)),
            _ => self.any(ray, t_max, ignore, Shear::<2>::new(ray.origin, ray.dir)),
        }
    }

    #[inline(always)]
    fn closest<const K: usize>(&self, ray: &Ray, t_max: f32, sheared: Shear<K>) -> Option<Hit> {
        let mut best: Option<(usize, f32)> = None;
        let mut t_max = t_max;
        self.traverse(ray, &mut t_max, |i, t_max| {
            let [a, b, c] = self.tris[i];
            if let Some(h) = sheared.intersect(a, b, c, *t_max) {
                // ties at equal t resolved by the smaller id, so the answer does not depend
                // on the tree's leaf order
                let better = match best {
                    Some((j, bt)) => h.t < bt || (h.t == bt && self.ids[i] < self.ids[j]),
                    None => true,
                };
                if better {
                    best = Some((i, h.t));
                    *t_max = h.t;
                }
            }
            false
        });
        best.map(|(i, t)| Hit {
            triangle: self.ids[i],
            t,
        })
    }

    #[inline(always)]
    fn any<const K: usize>(&self, ray: &Ray, t_max: f32, ignore: u32, sheared: Shear<K>) -> bool {
        let mut hit = false;
        let mut limit = t_max;
        self.traverse(ray, &mut limit, |i, t_max| {
            if self.ids[i] == ignore {
                return false;
            }
            let [a, b, c] = self.tris[i];
            if sheared.intersect(a, b, c, *t_max).is_some() {
                hit = true;
                return true;
            }
            false
        });
        hit
    }

    /// Visits every leaf triangle whose box the ray enters before `t_max` (near child
    /// first); `leaf(i, t_max)` may shrink `t_max` and returns `true` to stop.
    #[inline(always)]
    fn traverse(&self, ray: &Ray, t_max: &mut f32, mut leaf: impl FnMut(usize, &mut f32) -> bool) {
        if self.nodes.is_empty() {
            return;
        }
        let slab = Slab::new(ray);
        let mut small = [0u32; 128];
        let mut big: Vec<u32> = Vec::new();
        let stack: &mut [u32] = if self.max_depth < small.len() {
            &mut small
        } else {
            big.resize(self.max_depth * 2 + 2, 0);
            &mut big
        };
        let mut sp = 0usize;
        let root = &self.nodes[0];
        if slab.enter(&root.aabb, *t_max) == f32::INFINITY {
            return;
        }
        let mut node = 0u32;
        loop {
            let n = &self.nodes[node as usize];
            if n.prim_count > 0 {
                for i in n.first_index..n.first_index + n.prim_count {
                    if leaf(i as usize, t_max) {
                        return;
                    }
                }
            } else {
                let (l, r) = (n.first_index, n.first_index + 1);
                let tl = slab.enter(&self.nodes[l as usize].aabb, *t_max);
                let tr = slab.enter(&self.nodes[r as usize].aabb, *t_max);
                match (tl.is_finite(), tr.is_finite()) {
                    (true, true) => {
                        let (near, far) = if tl <= tr { (l, r) } else { (r, l) };
                        stack[sp] = far;
                        sp += 1;
                        node = near;
                        continue;
                    }
                    (true, false) => {
                        node = l;
                        continue;
                    }
                    (false, true) => {
                        node = r;
                        continue;
                    }
                    (false, false) => {}
                }
            }
            // pop the next box still in front of the current closest hit
            loop {
                if sp == 0 {
                    return;
                }
                sp -= 1;
                node = stack[sp];
                if slab
                    .enter(&self.nodes[node as usize].aabb, *t_max)
                    .is_finite()
                {
                    break;
                }
            }
        }
    }
}
