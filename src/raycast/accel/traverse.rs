//! The traversal: the closest hit of a ray or of a packet of coherent rays, and the
//! any-hit test of a shadow ray, each generic over the eight lanes it computes in
//! ([`Lanes8`]) so that [`crate::simd::fast_path`] can compile it for the baseline and for
//! AVX2 from one text.

use glam::Vec3;
use obvhs::aabb::Aabb;
use std::mem::MaybeUninit;

use super::lanes::{Lanes8, Row};
use super::{Accel, Hit, LEAF, LeafRef, Node8, PACKET, Ray, WIDTH};
use crate::raycast::triangle::{Shear, dominant_axis};

/// `[V::splat(x[0]), V::splat(x[1]), V::splat(x[2])]`, without `map`'s closure (compiled out
/// of line, it would be baseline code in the AVX2 copy).
#[inline(always)]
fn splat3<V: Lanes8>(x: [f32; 3]) -> [V; 3] {
    [V::splat(x[0]), V::splat(x[1]), V::splat(x[2])]
}

/// `1 + 2γ₃` with `γ₃ = 3ε/(1 − 3ε)`, `ε = 2⁻²⁴`: the factor by which a slab test's far
/// distance is enlarged so that rounding never culls a box the ray touches (Ize 2013, as in
/// pbrt-v4's `Bounds3::IntersectP`) — without it a watertight triangle test can still leak
/// through boxes.
const SLAB_GROW: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// The ray's slab-test constants: origin, reciprocal direction, and for each axis which of
/// the node's bound rows is the near plane (`min` for a positive direction, `max` for a
/// negative one), so that near and far need no per-lane min/max of the two planes.
struct Slab<V> {
    org: [V; 3],
    inv: [V; 3],
    near_row: [usize; 3],
    far_row: [usize; 3],
}

impl<V: Lanes8> Slab<V> {
    #[inline(always)]
    fn new(ray: &Ray) -> Self {
        let d = ray.dir.to_array();
        // The sign bit, not `< 0`, picks the near plane: a −0 component has inverse −∞.
        let near_row = [0, 1, 2].map(|k| if d[k].is_sign_negative() { k + 3 } else { k });
        let o = ray.origin.to_array();
        Slab {
            org: splat3(o),
            inv: splat3([1.0 / d[0], 1.0 / d[1], 1.0 / d[2]]),
            near_row,
            far_row: near_row.map(|r| (r + 3) % 6),
        }
    }

    /// Entry distances of a node's eight boxes, and the mask of those the ray enters within
    /// `[0, t_max]`.
    ///
    /// A zero direction component has inverse ±∞: the slab then gives (−∞, +∞) when the
    /// origin is inside it, an empty interval when outside, and NaN (0·∞) when the origin is
    /// exactly on a bound — which `max`/`min` ignore (they return the non-NaN operand), so a
    /// ray running along a box face counts as inside (conservative).
    #[inline(always)]
    fn enter8(&self, n: &Node8, t_max: f32) -> (u32, [f32; WIDTH]) {
        let mut near = V::splat(0.0);
        let mut far = V::splat(f32::INFINITY);
        for k in 0..3 {
            let tn = (V::load(&n.bounds[self.near_row[k]]) - self.org[k]) * self.inv[k];
            let tf = (V::load(&n.bounds[self.far_row[k]]) - self.org[k]) * self.inv[k];
            near = near.max(tn);
            far = far.min(tf);
        }
        // far grown for rounding, then capped by t_max: a box entered after the current
        // closest hit is skipped
        let far = (far * V::splat(SLAB_GROW)).fast_min(V::splat(t_max));
        (near.le(far), near.to_array())
    }
}

/// The ray's shear for the 8-wide watertight test (see [`Shear`]); `KZ` is the dominant
/// axis.
#[derive(Clone, Copy)]
struct Shear8<V, const KZ: usize> {
    scalar: Shear<KZ>,
    org: [V; 3],
    s: [V; 3],
}

impl<V: Lanes8, const KZ: usize> Shear8<V, KZ> {
    const KX: usize = (KZ + 1) % 3;
    const KY: usize = (KZ + 2) % 3;

    #[inline(always)]
    fn new(org: Vec3, dir: Vec3) -> Self {
        let scalar = Shear::<KZ>::new(org, dir);
        Self::of(scalar, splat3(org.to_array()))
    }

    /// `scalar`'s test in lanes, `org` its origin in every lane.
    #[inline(always)]
    fn of(scalar: Shear<KZ>, org: [V; 3]) -> Self {
        Shear8 {
            org,
            s: splat3(scalar.coefficients()),
            scalar,
        }
    }

    /// Lanes of `b` hit with `0 < t ≤ t_max` (within `mask`), and their `t` (the other
    /// lanes' `t` is meaningless). Lane by lane the same arithmetic as
    /// [`Shear::intersect`]; a lane with an edge function exactly 0 is redone by the scalar
    /// test, which has the exact f64 fallback.
    #[inline(always)]
    fn intersect(&self, b: &LeafRef, t_max: f32, mask: u32) -> (u32, [f32; WIDTH]) {
        self.intersect_relative(&Relative::new(b, &self.org), b, t_max, mask)
    }

    /// [`Self::intersect`] with `b`'s corners already relative to this ray's origin.
    #[inline(always)]
    fn intersect_relative(
        &self,
        rel: &Relative<V>,
        b: &LeafRef,
        t_max: f32,
        mask: u32,
    ) -> (u32, [f32; WIDTH]) {
        let (kx, ky, kz) = (Self::KX, Self::KY, KZ);
        let [sx, sy, sz] = self.s;
        let p = |k: usize, axis: usize| rel.0[3 * k + axis];
        let (az, bz, cz) = (p(0, kz), p(1, kz), p(2, kz));
        let ax = p(0, kx) - sx * az;
        let ay = p(0, ky) - sy * az;
        let bx = p(1, kx) - sx * bz;
        let by = p(1, ky) - sy * bz;
        let cx = p(2, kx) - sx * cz;
        let cy = p(2, ky) - sy * cz;
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        let zero = V::splat(0.0);
        let neg = u.lt(zero) | v.lt(zero) | w.lt(zero);
        let pos = u.gt(zero) | v.gt(zero) | w.gt(zero);
        let det = u + v + w;
        let t = u * (sz * az) + v * (sz * bz) + w * (sz * cz);
        // depth test without division: compare t·sign(det) against 0 and t_max·|det|
        let t = t.negate_where_negative(det);
        let det = det.negate_where_negative(det);
        let ok = !(neg & pos) & det.ne(zero) & t.gt(zero) & t.le(V::splat(t_max) * det);
        let ties = (u.eq(zero) | v.eq(zero) | w.eq(zero)) & mask;
        let mut hits = ok & mask & !ties;
        if hits | ties == 0 {
            return (0, [0.0; WIDTH]); // the common case: skip the division
        }
        let mut out = (t / det).to_array();
        let mut rest = ties;
        while rest != 0 {
            let lane = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            let corner = |k: usize| b.corner(k, lane);
            if let Some(h) = self
                .scalar
                .intersect(corner(0), corner(1), corner(2), t_max)
            {
                hits |= 1 << lane;
                out[lane] = h.t;
            }
        }
        (hits, out)
    }
}

/// A leaf's corners relative to a ray origin, `p − o` (row `3k + axis`, as
/// [`LeafRef::row`]): computed once for the rays of a packet, which share their origin.
struct Relative<V>([V; 9]);

impl<V: Lanes8> Relative<V> {
    #[inline(always)]
    fn new(b: &LeafRef, org: &[V; 3]) -> Self {
        let p = |k: usize, axis: usize| V::load_unaligned(b.row(k, axis)) - org[axis];
        Relative([
            p(0, 0),
            p(0, 1),
            p(0, 2),
            p(1, 0),
            p(1, 1),
            p(1, 2),
            p(2, 0),
            p(2, 1),
            p(2, 2),
        ])
    }
}

impl<V: Lanes8, const KZ: usize> Shear8<V, KZ> {
    /// Tests block `b` and keeps the closest hit in `best` (ties at equal `t`: the smaller
    /// id, so that the answer does not depend on the order blocks are visited in),
    /// shrinking `t_max` to it.
    #[inline(always)]
    fn closest_in(&self, b: &LeafRef, t_max: &mut f32, best: &mut Option<Hit>) {
        self.closest_in_relative(&Relative::new(b, &self.org), b, t_max, best)
    }

    /// [`Self::closest_in`] with `b`'s corners relative to this ray's origin.
    #[inline(always)]
    fn closest_in_relative(
        &self,
        rel: &Relative<V>,
        b: &LeafRef,
        t_max: &mut f32,
        best: &mut Option<Hit>,
    ) {
        let (mut hits, t) = self.intersect_relative(rel, b, *t_max, b.valid());
        while hits != 0 {
            let lane = hits.trailing_zeros() as usize;
            hits &= hits - 1;
            let (t, id) = (t[lane], b.ids[lane]);
            let better = match best {
                Some(h) => t < h.t || (t == h.t && id < h.triangle),
                None => t <= *t_max,
            };
            if better {
                *best = Some(Hit {
                    triangle: id,
                    slot: b.first + lane as u32,
                    t,
                });
                *t_max = t;
            }
        }
    }
}

/// Entries a traversal stack holds in place; deeper trees use a vector.
const SMALL_STACK: usize = 128;

/// A traversal stack: the entries `slots[..len]`, the slots above left uninitialized (a
/// zeroed 128-entry array cost 6% of the packet traversal's samples, and 1 KB of stores per
/// single ray, for entries always written before they are read).
struct Stack<'a, E> {
    slots: &'a mut [MaybeUninit<E>],
    len: usize,
}

impl<'a, E: Copy> Stack<'a, E> {
    /// A stack holding `root`, with room for `size` entries: in `small` when they fit,
    /// else in `big`.
    #[inline(always)]
    fn new(
        small: &'a mut [MaybeUninit<E>; SMALL_STACK],
        big: &'a mut Vec<MaybeUninit<E>>,
        size: usize,
        root: E,
    ) -> Self {
        let slots: &mut [MaybeUninit<E>] = if size <= SMALL_STACK {
            small
        } else {
            big.resize(size, MaybeUninit::uninit());
            big
        };
        slots[0].write(root);
        Stack { slots, len: 1 }
    }

    #[inline(always)]
    fn len(&self) -> usize {
        self.len
    }

    /// The top entry, removed.
    #[inline(always)]
    fn pop(&mut self) -> Option<E> {
        self.len = self.len.checked_sub(1)?;
        // SAFETY: every slot below the old `len` was written (by `new` or a push)
        Some(unsafe { self.slots[self.len].assume_init() })
    }

    /// Pushes `e` into the entries from `base` up, kept in decreasing `key` (the smallest on
    /// top); among equal keys the one pushed last is on top.
    #[inline(always)]
    fn insert_nearest_last(&mut self, base: usize, e: E, key: impl Fn(&E) -> f32) {
        let k = key(&e);
        let mut j = self.len;
        // SAFETY: `base ≤ j - 1 < len`: a written slot
        while j > base && key(unsafe { self.slots[j - 1].assume_init_ref() }) < k {
            self.slots[j] = self.slots[j - 1];
            j -= 1;
        }
        self.slots[j].write(e);
        self.len += 1;
    }
}

/// The largest of 0 and `limit`'s values, as one 8-lane maximum and a fold of eight: what
/// `limit`'s fold with `f32::max` from 0 gives, since either every ray's limit is NaN (a
/// NaN `t_max`, which no hit replaces) or none is.
#[inline(always)]
fn farthest<V: Lanes8>(limit: &[f32; PACKET]) -> f32 {
    let [a, b] = halves::<V>(limit);
    a.fast_max(b)
        .to_array()
        .iter()
        .fold(0.0f32, |m, &x| m.max(x))
}

/// The slab test of a whole packet of rays from one origin whose direction components
/// have one sign per axis (and are non-zero). For a bound at signed offset `a = b − o`
/// (the same for every ray) the rays' entry distances `a·inv_r` lie between `a·inv_lo`
/// and `a·inv_hi`, the extremes of the rays' reciprocals; since rounding is monotone, the
/// smallest of the rays' *computed* near distances is exactly `fl(a·inv_lo)` (or `_hi`, by
/// the sign of `a`), and likewise the largest far distance. A box is entered by the beam
/// when `max near ≤ min far` over axes of those extremes — implied by any single ray
/// entering it, so no box a ray would visit is culled.
struct Beam<V> {
    org: [V; 3],
    inv_lo: [V; 3],
    inv_hi: [V; 3],
    near_row: [usize; 3],
    far_row: [usize; 3],
}

impl<V: Lanes8> Beam<V> {
    /// The beam of the packet `rays`: the extremes of its reciprocals per axis.
    #[inline(always)]
    fn new(rays: &RayLanes<V>) -> Self {
        let (mut lo, mut hi) = ([0.0; 3], [0.0; 3]);
        for k in 0..3 {
            // min and max of non-NaN values (the reciprocals of non-zero finite components)
            // do not depend on the order they are folded in; the lanes past the packet's
            // rays repeat its first ray
            let [a, b] = rays.inv[k];
            let (l, h) = (a.fast_min(b).to_array(), a.fast_max(b).to_array());
            lo[k] = l.iter().fold(f32::INFINITY, |m, &x| m.min(x));
            hi[k] = h.iter().fold(f32::NEG_INFINITY, |m, &x| m.max(x));
        }
        let near_row = [0, 1, 2].map(|k| if rays.negative[k] { k + 3 } else { k });
        Beam {
            org: splat3(rays.org),
            inv_lo: splat3(lo),
            inv_hi: splat3(hi),
            near_row,
            far_row: near_row.map(|r| (r + 3) % 6),
        }
    }

    /// As [`Slab::enter8`], for the beam: the mask of boxes some ray of the packet may enter
    /// within `[0, t_max]`, and the smallest entry distance over the rays.
    #[inline(always)]
    fn enter8(&self, n: &Node8, t_max: f32) -> (u32, [f32; WIDTH]) {
        let mut near = V::splat(0.0);
        let mut far = V::splat(f32::INFINITY);
        for k in 0..3 {
            // no NaN here: the reciprocals are finite and non-zero
            let a = V::load(&n.bounds[self.near_row[k]]) - self.org[k];
            let c = V::load(&n.bounds[self.far_row[k]]) - self.org[k];
            // a·inv is monotone in inv: its extremes over the rays are at lo and hi
            let (a_lo, a_hi) = (a * self.inv_lo[k], a * self.inv_hi[k]);
            let (c_lo, c_hi) = (c * self.inv_lo[k], c * self.inv_hi[k]);
            near = near.fast_max(a_lo.fast_min(a_hi));
            far = far.fast_min(c_lo.fast_max(c_hi));
        }
        let far = (far * V::splat(SLAB_GROW)).fast_min(V::splat(t_max));
        (near.le(far), near.to_array())
    }
}

/// The packet's rays one per lane, for the slab test of one box against every ray at once:
/// which rays of the packet a leaf's box admits. Sixteen lanes, as two halves of eight.
struct RayLanes<V> {
    org: [f32; 3],
    /// `1/d` per axis, per ray (lanes past the packet's rays repeat the first ray's and are
    /// masked off).
    inv: [[V; 2]; 3],
    /// Per axis, whether the rays' component is negative (one sign per packet).
    negative: [bool; 3],
    /// Bit r set for the packet's rays.
    all: u32,
}

/// Lanes `8h .. 8h + 8` of `x`.
#[inline(always)]
fn half(x: &[f32; PACKET], h: usize) -> Row {
    let mut row = Row([0.0; WIDTH]);
    row.0.copy_from_slice(&x[WIDTH * h..WIDTH * (h + 1)]);
    row
}

/// `x` as two halves of eight lanes.
#[inline(always)]
fn halves<V: Lanes8>(x: &[f32; PACKET]) -> [V; 2] {
    [V::load(&half(x, 0)), V::load(&half(x, 1))]
}

impl<V: Lanes8> RayLanes<V> {
    /// The packet `dirs` from `origin` in lanes, and each ray's watertight shear for
    /// dominant axis `KZ` into `sheared`: every division of the packet (the slab tests'
    /// `1/d`, the shears' `d_kx/d_kz`, `d_ky/d_kz`, `1/d_kz`) done eight lanes at once —
    /// the same IEEE divisions, so the same bits as ray by ray.
    #[inline(always)]
    fn new<const KZ: usize>(
        origin: Vec3,
        dirs: &[Vec3],
        sheared: &mut [Shear<KZ>; PACKET],
    ) -> Self {
        // lanes past the packet's rays repeat the first: finite, non-zero, never tested
        let mut d = [[0.0f32; PACKET]; 3];
        for k in 0..3 {
            d[k] = [dirs[0][k]; PACKET];
        }
        for (r, dir) in dirs.iter().enumerate() {
            for k in 0..3 {
                d[k][r] = dir[k];
            }
        }
        let d = [halves::<V>(&d[0]), halves::<V>(&d[1]), halves::<V>(&d[2])];
        let one = V::splat(1.0);
        // (no `map`: a closure holding intrinsics is compiled without the AVX2 copy's features)
        let inv = [
            [one / d[0][0], one / d[0][1]],
            [one / d[1][0], one / d[1][1]],
            [one / d[2][0], one / d[2][1]],
        ];
        let (kx, ky) = ((KZ + 1) % 3, (KZ + 2) % 3);
        let (mut sx, mut sy, mut sz) = ([0.0; PACKET], [0.0; PACKET], [0.0; PACKET]);
        for h in 0..2 {
            let at = WIDTH * h..WIDTH * (h + 1);
            sx[at.clone()].copy_from_slice(&(d[kx][h] / d[KZ][h]).to_array());
            sy[at.clone()].copy_from_slice(&(d[ky][h] / d[KZ][h]).to_array());
            sz[at].copy_from_slice(&inv[KZ][h].to_array());
        }
        for r in 0..dirs.len() {
            sheared[r] = Shear::from_coefficients(origin, [sx[r], sy[r], sz[r]]);
        }
        RayLanes {
            org: origin.to_array(),
            inv,
            negative: [0, 1, 2].map(|k| dirs[0][k] < 0.0),
            all: (1u32 << dirs.len()) - 1,
        }
    }

    /// The rays that enter the box `lane` of `n` within `[0, limit[r]]`: per ray,
    /// [`Slab::enter8`]'s test (the same operations), so it is as conservative — no ray is
    /// denied a box it touches.
    #[inline(always)]
    fn enter(&self, n: &Node8, lane: usize, limit: &[f32; PACKET]) -> u32 {
        let mut mask = 0;
        for h in 0..2 {
            let mut near = V::splat(0.0);
            let mut far = V::splat(f32::INFINITY);
            for k in 0..3 {
                let (near_row, far_row) = if self.negative[k] {
                    (k + 3, k)
                } else {
                    (k, k + 3)
                };
                let tn = V::splat(n.bounds[near_row].0[lane] - self.org[k]) * self.inv[k][h];
                let tf = V::splat(n.bounds[far_row].0[lane] - self.org[k]) * self.inv[k][h];
                near = near.max(tn);
                far = far.min(tf);
            }
            let far = (far * V::splat(SLAB_GROW)).fast_min(V::load(&half(limit, h)));
            mask |= near.le(far) << (WIDTH * h);
        }
        mask & self.all
    }
}
impl Accel {
    /// [`Accel::intersect`] in lanes `V`.
    #[inline(always)]
    pub(super) fn intersect_with<V: Lanes8>(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        match dominant_axis(ray.dir) {
            0 => self.closest(ray, t_max, Shear8::<V, 0>::new(ray.origin, ray.dir)),
            1 => self.closest(ray, t_max, Shear8::<V, 1>::new(ray.origin, ray.dir)),
            _ => self.closest(ray, t_max, Shear8::<V, 2>::new(ray.origin, ray.dir)),
        }
    }

    /// [`Accel::occluded`] in lanes `V`.
    #[inline(always)]
    pub(super) fn occluded_with<V: Lanes8>(&self, ray: &Ray, t_max: f32, ignore: u32) -> bool {
        match dominant_axis(ray.dir) {
            0 => self.any(ray, t_max, ignore, Shear8::<V, 0>::new(ray.origin, ray.dir)),
            1 => self.any(ray, t_max, ignore, Shear8::<V, 1>::new(ray.origin, ray.dir)),
            _ => self.any(ray, t_max, ignore, Shear8::<V, 2>::new(ray.origin, ray.dir)),
        }
    }

    #[inline(always)]
    fn closest<V: Lanes8, const K: usize>(
        &self,
        ray: &Ray,
        t_max: f32,
        sheared: Shear8<V, K>,
    ) -> Option<Hit> {
        let mut visit = Closest {
            sheared,
            best: None,
        };
        let mut t_max = t_max;
        self.traverse::<V, _>(ray, &mut t_max, &mut visit);
        visit.best
    }

    /// [`Accel::intersect_packet`] in lanes `V`.
    #[inline(always)]
    pub(super) fn intersect_packet_with<V: Lanes8>(
        &self,
        origin: Vec3,
        dirs: &[Vec3],
        t_max: f32,
    ) -> [Option<Hit>; PACKET] {
        assert!(dirs.len() <= PACKET, "at most {PACKET} rays per packet");
        let mut out = [None; PACKET];
        let Some(first) = dirs.first() else {
            return out;
        };
        let axis = dominant_axis(*first);
        let coherent = dirs.len() > 1
            && dirs.iter().all(|d| {
                dominant_axis(*d) == axis
                    && (0..3).all(|k| d[k] != 0.0 && (d[k] < 0.0) == (first[k] < 0.0))
            });
        if !coherent || self.nodes.is_empty() {
            for (o, d) in out.iter_mut().zip(dirs) {
                *o = self.intersect_with::<V>(&Ray { origin, dir: *d }, t_max);
            }
            return out;
        }
        match axis {
            0 => self.closest_packet::<V, 0>(origin, dirs, t_max),
            1 => self.closest_packet::<V, 1>(origin, dirs, t_max),
            _ => self.closest_packet::<V, 2>(origin, dirs, t_max),
        }
    }

    #[inline(always)]
    fn closest_packet<V: Lanes8, const K: usize>(
        &self,
        origin: Vec3,
        dirs: &[Vec3],
        t_max: f32,
    ) -> [Option<Hit>; PACKET] {
        let n = dirs.len();
        // each ray's shear (the entries past the packet's rays are never read)
        let mut sheared = [Shear::<K>::from_coefficients(origin, [0.0; 3]); PACKET];
        let rays = RayLanes::<V>::new(origin, dirs, &mut sheared);
        let beam = Beam::<V>::new(&rays);
        // the rays' shared origin in lanes; each ray's lanes are made where its test runs
        // (in registers: an array of 16 made in advance was 3.5 KB of stores per packet)
        let org = splat3::<V>(origin.to_array());
        let mut best: [Option<Hit>; PACKET] = [None; PACKET];
        // the rays' closest hits so far; 0 past the packet's rays (which no leaf admits), so
        // that the largest is the packet's bound
        let mut limit = [0.0; PACKET];
        limit[..n].fill(t_max);
        // the packet's bound: a box entered beyond every ray's current closest hit is skipped
        let mut t_bound = t_max;
        // (child entry, the beam's entry distance, parent node · WIDTH + slot)
        let (mut small, mut big) = ([MaybeUninit::uninit(); SMALL_STACK], Vec::new());
        let mut stack = Stack::new(&mut small, &mut big, self.stack_size, (0, 0.0, 0));
        while let Some((entry, t_enter, parent)) = stack.pop() {
            if t_enter > t_bound {
                continue;
            }
            if entry & LEAF != 0 {
                // only the rays that enter the leaf's own box test its triangles: the beam
                // enters many leaves that most of its rays pass by
                let node = &self.nodes[parent as usize / WIDTH];
                let mut admitted = rays.enter(node, parent as usize % WIDTH, &limit);
                if admitted == 0 {
                    continue;
                }
                let b = self.leaf(entry & !LEAF);
                // the corners less the rays' shared origin, once for all of them
                let rel = Relative::new(&b, &org);
                while admitted != 0 {
                    let r = admitted.trailing_zeros() as usize;
                    admitted &= admitted - 1;
                    Shear8::<V, K>::of(sheared[r], org).closest_in_relative(
                        &rel,
                        &b,
                        &mut limit[r],
                        &mut best[r],
                    );
                }
                t_bound = farthest::<V>(&limit);
                continue;
            }
            let node = &self.nodes[entry as usize];
            let (mut mask, t) = beam.enter8(node, t_bound);
            let base = stack.len();
            while mask != 0 {
                let i = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let e = (node.child[i], t[i], entry * WIDTH as u32 + i as u32);
                stack.insert_nearest_last(base, e, |e| e.1);
            }
        }
        best
    }

    #[inline(always)]
    fn any<V: Lanes8, const K: usize>(
        &self,
        ray: &Ray,
        t_max: f32,
        ignore: u32,
        sheared: Shear8<V, K>,
    ) -> bool {
        let mut limit = t_max;
        let mut visit = Any {
            sheared,
            ignore,
            hit: false,
        };
        self.traverse::<V, _>(ray, &mut limit, &mut visit);
        visit.hit
    }

    /// Visits every leaf block whose box the ray enters before `t_max` (nearest box first);
    /// the visitor may shrink `t_max` and returns `true` to stop.
    #[inline(always)]
    fn traverse<V: Lanes8, L: Leaf>(&self, ray: &Ray, t_max: &mut f32, leaf: &mut L) {
        if self.nodes.is_empty() || !enters(&self.root, ray, *t_max) {
            return;
        }

        let slab = Slab::<V>::new(ray);
        // (child entry, its entry distance); the nearest box is on top
        let (mut small, mut big) = ([MaybeUninit::uninit(); SMALL_STACK], Vec::new());
        let mut stack = Stack::new(&mut small, &mut big, self.stack_size, (0, 0.0));
        while let Some((entry, t_enter)) = stack.pop() {
            // the box was entered beyond a hit found since it was pushed
            if t_enter > *t_max {
                continue;
            }
            if entry & LEAF != 0 {
                let index = entry & !LEAF;
                if leaf.visit(&self.leaf(index), t_max) {
                    return;
                }
                continue;
            }
            let node = &self.nodes[entry as usize];
            let (mut mask, t) = slab.enter8(node, *t_max);
            let base = stack.len();
            while mask != 0 {
                let i = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                // this node's children sorted by entry distance, nearest on top (ties keep
                // slot order, so the visit order is a function of the ray alone)
                stack.insert_nearest_last(base, (node.child[i], t[i]), |e| e.1);
            }
        }
    }
}

/// What a traversal does at a leaf block. A trait rather than a closure: a closure's body is
/// compiled as a function of its own, which `#[inline(always)]` cannot reach, so it would
/// miss the AVX2 path of [`crate::simd::fast_path`] (measured: the leaf test then ran as
/// baseline code).
trait Leaf {
    /// Tests `block`, may shrink `t_max`; `true` stops the traversal.
    fn visit(&mut self, leaf: &LeafRef, t_max: &mut f32) -> bool;
}

/// The closest hit so far.
struct Closest<V, const K: usize> {
    sheared: Shear8<V, K>,
    best: Option<Hit>,
}

impl<V: Lanes8, const K: usize> Leaf for Closest<V, K> {
    #[inline(always)]
    fn visit(&mut self, b: &LeafRef, t_max: &mut f32) -> bool {
        self.sheared.closest_in(b, t_max, &mut self.best);
        false
    }
}

/// Whether any triangle but `ignore` is hit; stops at the first.
struct Any<V, const K: usize> {
    sheared: Shear8<V, K>,
    ignore: u32,
    hit: bool,
}

impl<V: Lanes8, const K: usize> Leaf for Any<V, K> {
    #[inline(always)]
    fn visit(&mut self, b: &LeafRef, t_max: &mut f32) -> bool {
        let mut mask = b.valid();
        for (lane, &id) in b.ids.iter().enumerate() {
            if id == self.ignore {
                mask &= !(1 << lane);
            }
        }
        self.hit = self.sheared.intersect(b, *t_max, mask).0 != 0;
        self.hit
    }
}

/// Whether the ray enters box `b` within `[0, t_max]` (the scalar slab test, conservative
/// as [`Slab::enter8`], with the same treatment of zero direction components).
fn enters(b: &Aabb, ray: &Ray, t_max: f32) -> bool {
    let (mut near, mut far) = (0.0f32, f32::INFINITY);
    for k in 0..3 {
        let inv = 1.0 / ray.dir[k];
        let t1 = (b.min[k] - ray.origin[k]) * inv;
        let t2 = (b.max[k] - ray.origin[k]) * inv;
        if t1.is_nan() || t2.is_nan() {
            continue; // origin on a bound, zero direction: no constraint from this axis
        }
        near = near.max(t1.min(t2));
        far = far.min(t1.max(t2));
    }
    near <= (far * SLAB_GROW).min(t_max)
}
