//! The watertight ray/triangle test of Woop, Benthin & Wald (JCGT 2(1), 2013).
//!
//! The ray is sheared so that it becomes the +z axis; the triangle's 2D edge functions
//! `U, V, W` about the origin then decide the hit. An edge shared by two triangles gives
//! the two the same edge function with opposite sign, so a ray through the edge hits at
//! least one of them: no cracks. When an edge function is exactly 0 it is recomputed from
//! `f64` products (the paper's fallback), so the sign of a tie is itself exact.

use glam::{DVec3, Vec3};

use crate::math::{Lane, V3};

/// The dominant axis of a direction (the largest |component|), the paper's `kz`.
#[inline(always)]
pub fn dominant_axis(dir: Vec3) -> usize {
    let a = dir.abs();
    if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    }
}

/// Per-ray precomputation for a ray whose dominant axis is `KZ` (a const, so that the
/// permuted component accesses compile to fixed lanes; see [`dominant_axis`]).
#[derive(Clone, Copy, Debug)]
pub struct Shear<const KZ: usize> {
    org: Vec3,
    s: [f32; 3],
}

/// A hit of the f32 test: the distance along the (unnormalized) direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriHit {
    /// `t` such that the hit is `origin + t·direction`.
    pub t: f32,
}

impl<const KZ: usize> Shear<KZ> {
    const KX: usize = (KZ + 1) % 3;
    const KY: usize = (KZ + 2) % 3;

    /// Prepares a ray; `dir[KZ]` must be non-zero (and should be the largest component).
    #[inline(always)]
    pub fn new(org: Vec3, dir: Vec3) -> Self {
        let dz = dir[KZ];
        Shear {
            org,
            s: [dir[Self::KX] / dz, dir[Self::KY] / dz, 1.0 / dz],
        }
    }

    /// The ray from `org` whose shear coefficients [`Shear::new`] computed as `s` (for
    /// callers that divide many rays' components at once).
    #[inline(always)]
    pub fn from_coefficients(org: Vec3, s: [f32; 3]) -> Self {
        Shear { org, s }
    }

    /// The shear coefficients `(d_kx/d_kz, d_ky/d_kz, 1/d_kz)`.
    pub fn coefficients(&self) -> [f32; 3] {
        self.s
    }

    /// Intersects triangle `(a, b, c)`; a hit needs `0 < t ≤ t_max`.
    #[inline(always)]
    pub fn intersect(&self, a: Vec3, b: Vec3, c: Vec3, t_max: f32) -> Option<TriHit> {
        let (kx, ky, kz) = (Self::KX, Self::KY, KZ);
        let [sx, sy, sz] = self.s;
        let a = a - self.org;
        let b = b - self.org;
        let c = c - self.org;
        let (az, bz, cz) = (a[kz], b[kz], c[kz]);
        let ax = a[kx] - sx * az;
        let ay = a[ky] - sy * az;
        let bx = b[kx] - sx * bz;
        let by = b[ky] - sy * bz;
        let cx = c[kx] - sx * cz;
        let cy = c[ky] - sy * cz;
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        if u == 0.0 || v == 0.0 || w == 0.0 {
            u = (cx as f64 * by as f64 - cy as f64 * bx as f64) as f32;
            v = (ax as f64 * cy as f64 - ay as f64 * cx as f64) as f32;
            w = (bx as f64 * ay as f64 - by as f64 * ax as f64) as f32;
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let t = u * (sz * az) + v * (sz * bz) + w * (sz * cz);
        // depth test without division: compare t·sign(det) against 0 and t_max·|det|
        let (t, det) = if det < 0.0 { (-t, -det) } else { (t, det) };
        if t <= 0.0 || t > t_max * det {
            return None;
        }
        Some(TriHit { t: t / det })
    }
}

/// The watertight test for a ray of any direction (dispatches on the dominant axis).
#[derive(Clone, Copy, Debug)]
pub enum ShearedRay {
    /// Dominant axis x.
    X(Shear<0>),
    /// Dominant axis y.
    Y(Shear<1>),
    /// Dominant axis z.
    Z(Shear<2>),
}

impl ShearedRay {
    /// Prepares a ray (any non-zero direction).
    pub fn new(org: Vec3, dir: Vec3) -> Self {
        match dominant_axis(dir) {
            0 => ShearedRay::X(Shear::new(org, dir)),
            1 => ShearedRay::Y(Shear::new(org, dir)),
            _ => ShearedRay::Z(Shear::new(org, dir)),
        }
    }

    /// Intersects triangle `(a, b, c)`; a hit needs `0 < t ≤ t_max`.
    pub fn intersect(&self, a: Vec3, b: Vec3, c: Vec3, t_max: f32) -> Option<TriHit> {
        match self {
            ShearedRay::X(s) => s.intersect(a, b, c, t_max),
            ShearedRay::Y(s) => s.intersect(a, b, c, t_max),
            ShearedRay::Z(s) => s.intersect(a, b, c, t_max),
        }
    }
}

/// The same test in `f64`, without rejection: barycentrics `(b0, b1, b2)` of the point where
/// the line `org + t·dir` meets the triangle's plane, and `t`. Used to refine a hit found in
/// `f32` to full precision. `None` if the triangle is degenerate as seen along the ray.
#[inline(always)]
pub fn barycentric_f64(
    org: DVec3,
    dir: DVec3,
    a: DVec3,
    b: DVec3,
    c: DVec3,
) -> Option<([f64; 3], f64)> {
    let d = dir.abs();
    if d.x >= d.y && d.x >= d.z {
        barycentric_along::<0>(org, dir, a, b, c)
    } else if d.y >= d.z {
        barycentric_along::<1>(org, dir, a, b, c)
    } else {
        barycentric_along::<2>(org, dir, a, b, c)
    }
}

/// [`barycentric_f64`] with the dominant axis `KZ` fixed (so every component index is a
/// constant).
#[inline(always)]
fn barycentric_along<const KZ: usize>(
    org: DVec3,
    dir: DVec3,
    a: DVec3,
    b: DVec3,
    c: DVec3,
) -> Option<([f64; 3], f64)> {
    let kz = KZ;
    let kx = (kz + 1) % 3;
    let ky = (kx + 1) % 3;
    // two divisions instead of seven: the shear by 1/d_kz and the normalization by 1/det
    // (each a product with a correctly rounded reciprocal: about one ulp more than
    // dividing, far below the f32 hit this refines)
    let sz = 1.0 / dir[kz];
    let (sx, sy) = (dir[kx] * sz, dir[ky] * sz);
    let (a, b, c) = (a - org, b - org, c - org);
    let (ax, ay) = (a[kx] - sx * a[kz], a[ky] - sy * a[kz]);
    let (bx, by) = (b[kx] - sx * b[kz], b[ky] - sy * b[kz]);
    let (cx, cy) = (c[kx] - sx * c[kz], c[ky] - sy * c[kz]);
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    let det = u + v + w;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let t = (u * a[kz] + v * b[kz] + w * c[kz]) * sz * inv;
    Some(([u * inv, v * inv, w * inv], t))
}

/// `(v[kx], v[ky], v[kz])` for each lane's `kz` (0 where `z0`, 1 where `z1`, else 2).
#[inline(always)]
fn rotate<L: Lane>(z0: L::Mask, z1: L::Mask, v: V3<L>) -> (L, L, L) {
    (
        L::select(z0, v.y, L::select(z1, v.z, v.x)),
        L::select(z0, v.z, L::select(z1, v.x, v.y)),
        L::select(z0, v.x, L::select(z1, v.y, v.z)),
    )
}

/// [`barycentric_f64`] for the rays and triangles of the lanes of `L` side by side: lane `j`
/// has the bits of `barycentric_f64(org, dir[j], a[j], b[j], c[j])` (the same operations in
/// the same order; each lane's dominant axis chosen by selects), and the mask says where
/// that is `Some` (elsewhere the lane's values are meaningless).
#[inline(always)]
pub fn barycentric_f64_lanes<L: Lane<Scalar = f64>>(
    org: V3<L>,
    dir: V3<L>,
    a: V3<L>,
    b: V3<L>,
    c: V3<L>,
) -> ([L; 3], L, L::Mask) {
    let (dx, dy, dz) = (dir.x.abs_lanes(), dir.y.abs_lanes(), dir.z.abs_lanes());
    // the scalar's branches: kz = 0 (x dominant), 1, else 2; the axes then (kx, ky, kz)
    let z0 = dx.ge(dy) & dx.ge(dz);
    let z1 = !z0 & dy.ge(dz);

    let (dkx, dky, dkz) = rotate(z0, z1, dir);
    let sz = L::ONE / dkz;
    let (sx, sy) = (dkx * sz, dky * sz);
    let ((ax, ay, az), (bx, by, bz), (cx, cy, cz)) = (
        rotate(z0, z1, a - org),
        rotate(z0, z1, b - org),
        rotate(z0, z1, c - org),
    );
    let (ax, ay) = (ax - sx * az, ay - sy * az);
    let (bx, by) = (bx - sx * bz, by - sy * bz);
    let (cx, cy) = (cx - sx * cz, cy - sy * cz);
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    let det = u + v + w;
    let ok = !det.equals(L::ZERO) & det.is_finite();
    let inv = L::ONE / det;
    let t = (u * az + v * bz + w * cz) * sz * inv;
    ([u * inv, v * inv, w * inv], t, ok)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_inside_and_misses_outside() {
        let r = ShearedRay::new(Vec3::new(0.25, 0.25, 1.0), Vec3::NEG_Z);
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        assert_eq!(r.intersect(a, b, c, f32::INFINITY), Some(TriHit { t: 1.0 }));
        assert_eq!(
            r.intersect(a, c, b, f32::INFINITY),
            Some(TriHit { t: 1.0 }),
            "both windings"
        );
        let miss = ShearedRay::new(Vec3::new(0.75, 0.75, 1.0), Vec3::NEG_Z);
        assert_eq!(miss.intersect(a, b, c, f32::INFINITY), None);
        assert_eq!(r.intersect(a, b, c, 0.5), None, "beyond t_max");
    }

    #[test]
    fn a_ray_through_a_shared_edge_hits_one_of_the_two_triangles() {
        // Two triangles sharing the diagonal of the unit square; rays exactly on it.
        let (p0, p1, p2, p3) = (Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y);
        for i in 1..100 {
            let s = i as f32 / 100.0;
            let d = Vec3::new(0.013, -0.007, -1.0);
            let r = ShearedRay::new(Vec3::new(s, s, 0.0) - d * 2.0, d);
            let h1 = r.intersect(p0, p1, p2, f32::INFINITY);
            let h2 = r.intersect(p0, p2, p3, f32::INFINITY);
            assert!(h1.is_some() || h2.is_some(), "crack at s = {s}");
        }
    }

    /// Lane `j` of [`barycentric_f64_lanes`] has the bits of [`barycentric_f64`] on ray and
    /// triangle `j`: directions with every dominant axis (and ties between axes), triangles
    /// seen edge-on (no hit: `None`) and degenerate ones.
    #[test]
    fn f64_barycentric_lanes_have_the_bits_of_one_ray_at_a_time() {
        let mut k = 0u64;
        let mut next = || {
            // a Weyl sequence: deterministic, spread over (-1, 1)
            k += 1;
            (k as f64 * 0.618_033_988_749_894_9).fract() * 2.0 - 1.0
        };
        let org = DVec3::new(0.1, -0.2, 0.3);
        let mut cases = Vec::new();
        for i in 0..400 {
            let mut dir = DVec3::new(next(), next(), next());
            match i % 8 {
                0 => dir.y = dir.x,             // a tie between x and y
                1 => dir.z = -dir.y,            // between y and z
                2 => dir = DVec3::splat(dir.x), // all three
                _ => {}
            }
            let a = DVec3::new(next(), next(), next()) * 3.0;
            let mut b = DVec3::new(next(), next(), next()) * 3.0;
            let c = match i % 5 {
                0 => a + (b - a) * 0.5, // degenerate: c on the edge ab
                1 => {
                    // the ray parallel to the triangle's plane
                    b = a + dir;
                    a + dir.cross(DVec3::Z) + (a - org)
                }
                _ => DVec3::new(next(), next(), next()) * 3.0,
            };
            cases.push((dir, a, b, c));
        }
        let mut nones = 0;
        for chunk in cases.chunks_exact(4) {
            let lanes = |f: &dyn Fn(&(DVec3, DVec3, DVec3, DVec3)) -> DVec3| {
                V3::from_lanes(&std::array::from_fn(|j| {
                    let v = f(&chunk[j]);
                    V3::new(v.x, v.y, v.z)
                }))
            };
            let o = V3::from_lanes(&[V3::new(org.x, org.y, org.z); 4]);
            let (w, t, ok) = barycentric_f64_lanes(
                o,
                lanes(&|c| c.0),
                lanes(&|c| c.1),
                lanes(&|c| c.2),
                lanes(&|c| c.3),
            );
            for (j, &(dir, a, b, c)) in chunk.iter().enumerate() {
                match barycentric_f64(org, dir, a, b, c) {
                    Some((ws, ts)) => {
                        assert!(ok.get(j), "case {j}: a hit in one, none in lanes");
                        let bits = w.map(|x| x.lane(j).to_bits());
                        assert_eq!(bits, ws.map(f64::to_bits), "{dir} {a} {b} {c}");
                        assert_eq!(t.lane(j).to_bits(), ts.to_bits());
                    }
                    None => {
                        nones += 1;
                        assert!(!ok.get(j), "case {j}: none in one, a hit in lanes");
                    }
                }
            }
        }
        assert!(nones > 0, "no case without a hit was tried");
    }

    #[test]
    fn f64_barycentrics_reconstruct_the_hit_point() {
        let (a, b, c) = (
            DVec3::new(0.1, 0.2, -3.0),
            DVec3::new(2.0, 0.1, -3.5),
            DVec3::new(0.3, 1.7, -2.5),
        );
        let want = [0.2, 0.5, 0.3];
        let p = a * want[0] + b * want[1] + c * want[2];
        let dir = p.normalize();
        let (bary, t) = barycentric_f64(DVec3::ZERO, dir, a, b, c).unwrap();
        for k in 0..3 {
            assert!((bary[k] - want[k]).abs() < 1e-14, "{bary:?}");
        }
        assert!((t - p.length()).abs() < 1e-14);
    }
}
