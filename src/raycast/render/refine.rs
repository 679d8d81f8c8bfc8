//! A primary ray's f32 hit refined to its f64 surface point: one hit at a time
//! ([`Prepared::refine`]) or four side by side ([`Prepared::refine_lanes`], lane `j` with the
//! bits of hit `j` refined alone).

use glam::DVec3;

use super::Prepared;
use crate::math::{Lane, Lanes, V3};
use crate::raycast::accel::Hit;
use crate::raycast::triangle::{barycentric_f64, barycentric_f64_lanes};

/// Four f64 lanes: the reference refines and shades a packet's hits four at a time.
pub(super) type F4 = Lanes<f64, 4>;

/// Geometry at a refined hit.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct SurfaceHit {
    /// Scene-global triangle id ([`super::ANALYTIC_TRIANGLE`] on a true surface).
    pub(super) triangle: u32,
    pub(super) object: u32,
    pub(super) material: u32,
    pub(super) t: f64,
    pub(super) p: DVec3,
    /// Unit geometric normal (from the winding).
    pub(super) ng: DVec3,
    /// Unit interpolated shading normal, before orientation.
    pub(super) n: DVec3,
    /// Per-component rounding bound on `p` as held by the f32 BVH (for shadow-ray offsets).
    pub(super) p_err: DVec3,
}

/// Four [`SurfaceHit`]s side by side, their vectors in lanes.
pub(super) struct HitLanes {
    pub(super) triangle: [u32; 4],
    pub(super) object: [u32; 4],
    pub(super) material: [u32; 4],
    pub(super) t: F4,
    pub(super) p: V3<F4>,
    pub(super) ng: V3<F4>,
    pub(super) n: V3<F4>,
    pub(super) p_err: V3<F4>,
}

impl HitLanes {
    /// Lane `j`'s hit.
    #[inline(always)]
    pub(super) fn lane(&self, j: usize) -> SurfaceHit {
        let d = |v: V3<F4>| v.lane(j).to_dvec3();
        SurfaceHit {
            triangle: self.triangle[j],
            object: self.object[j],
            material: self.material[j],
            t: self.t.lane(j),
            p: d(self.p),
            ng: d(self.ng),
            n: d(self.n),
            p_err: d(self.p_err),
        }
    }
}

/// The rounding bound of a coordinate held in f32, relative to its magnitude (16 ulp).
const P_ERR: f64 = 16.0 * f32::EPSILON as f64;

impl Prepared {
    /// The f64 surface point of an f32 hit along `eye + t·dir`.
    #[inline(always)]
    pub(super) fn refine(&self, dir: DVec3, hit: Hit) -> SurfaceHit {
        let [i0, i1, i2] = self.triangles[hit.slot as usize];
        let (a, b, c) = (
            self.positions[i0 as usize],
            self.positions[i1 as usize],
            self.positions[i2 as usize],
        );
        // f64 refinement on the same triangle; the f32 test chose it, the f64 one places the
        // point. Barycentrics are clamped to the triangle (a hit found in f32 right at an
        // edge may lie a rounding error outside it in f64) and renormalized.
        let (bary, t) = match barycentric_f64(self.eye, dir, a, b, c) {
            Some((w, t)) => {
                let w = w.map(|x| x.max(0.0));
                let s = w[0] + w[1] + w[2];
                (
                    if s > 0.0 {
                        let inv = 1.0 / s;
                        w.map(|x| x * inv)
                    } else {
                        [1.0 / 3.0; 3]
                    },
                    t,
                )
            }
            None => ([1.0 / 3.0; 3], hit.t as f64),
        };
        let p = a * bary[0] + b * bary[1] + c * bary[2];
        let ng = (b - a).cross(c - a).normalize_or_zero();
        let (n0, n1, n2) = (
            self.normals[i0 as usize],
            self.normals[i1 as usize],
            self.normals[i2 as usize],
        );
        // Equal corner normals (faceted shading, planes) are used as they are: interpolating
        // and renormalizing them would only add rounding, and a flat face must shade to
        // exactly one value.
        let n = if n0 == n1 && n1 == n2 && n0 != DVec3::ZERO {
            n0
        } else {
            // interpolated normals that cancel fall back to the geometric normal (pbrt-v4)
            (n0 * bary[0] + n1 * bary[1] + n2 * bary[2])
                .try_normalize()
                .unwrap_or(ng)
        };
        let p_err = a.abs().max(b.abs()).max(c.abs()) * P_ERR;
        SurfaceHit {
            triangle: hit.triangle,
            object: self.object_of(hit.triangle),
            material: self.material_of[hit.slot as usize],
            t,
            p,
            ng,
            n,
            p_err,
        }
    }

    /// [`Prepared::refine`] of four hits side by side: lane `j` has the bits of
    /// `refine(dirs[j], hits[j])` (the same operations in the same order; where the scalar
    /// branches, both sides are computed and each lane keeps its own). The divisions and
    /// square roots of four hits then go through the vector units together instead of one
    /// dependent chain after another.
    #[inline(always)]
    pub(super) fn refine_lanes(&self, dirs: &[DVec3; 4], hits: &[Hit; 4]) -> HitLanes {
        // (component by component from scalar loads: assembling whole structs on the stack
        // and reading them back as vectors stalls on store forwarding)
        let slot: [usize; 4] = std::array::from_fn(|j| hits[j].slot as usize);
        let corner = |k: usize| -> [usize; 4] {
            std::array::from_fn(|j| self.triangles[slot[j]][k] as usize)
        };
        let corners = [corner(0), corner(1), corner(2)];
        let gather = |of: &[DVec3], k: usize| {
            let c = &corners[k];
            V3::new(
                Lanes(std::array::from_fn(|j| of[c[j]].x)),
                Lanes(std::array::from_fn(|j| of[c[j]].y)),
                Lanes(std::array::from_fn(|j| of[c[j]].z)),
            )
        };
        let (a, b, c) = (
            gather(&self.positions, 0),
            gather(&self.positions, 1),
            gather(&self.positions, 2),
        );
        let dir = V3::new(
            Lanes(dirs.map(|d| d.x)),
            Lanes(dirs.map(|d| d.y)),
            Lanes(dirs.map(|d| d.z)),
        );
        let (w, t, hit) = barycentric_f64_lanes(splat(self.eye), dir, a, b, c);
        let w = w.map(|x| Lanes(x.0.map(|v| v.max(0.0))));
        let s = w[0] + w[1] + w[2];
        let kept = hit & s.gt(F4::ZERO);
        let inv = F4::ONE / s;
        let third = F4::splat(1.0 / 3.0);
        let bary = w.map(|x| F4::select(kept, x * inv, third));
        let t = F4::select(hit, t, Lanes(hits.map(|h| h.t as f64)));
        let p = a * bary[0] + b * bary[1] + c * bary[2];
        let ng = unit_or((b - a).cross(c - a), V3::zero());
        let (n0, n1, n2) = (
            gather(&self.normals, 0),
            gather(&self.normals, 1),
            gather(&self.normals, 2),
        );
        let flat = equal(n0, n1) & equal(n1, n2) & !equal(n0, V3::zero());
        let smooth = unit_or(n0 * bary[0] + n1 * bary[1] + n2 * bary[2], ng);
        let abs = |v: V3<F4>| {
            let a = |x: F4| Lanes(x.0.map(f64::abs));
            V3::new(a(v.x), a(v.y), a(v.z))
        };
        let p_err = max(max(abs(a), abs(b)), abs(c)) * F4::splat(P_ERR);
        HitLanes {
            triangle: hits.map(|h| h.triangle),
            object: hits.map(|h| self.object_of(h.triangle)),
            material: slot.map(|s| self.material_of[s]),
            t,
            p,
            ng,
            n: V3::select(flat, n0, smooth),
            p_err,
        }
    }
}

/// `v` in every lane.
#[inline(always)]
pub(super) fn splat(v: DVec3) -> V3<F4> {
    V3::new(F4::splat(v.x), F4::splat(v.y), F4::splat(v.z))
}

/// Lane by lane, `v·(1/|v|)`, or `fallback` where `1/|v|` is not finite and positive: glam's
/// `DVec3::try_normalize` (which [`Prepared::refine`] calls), operation for operation.
#[inline(always)]
fn unit_or(v: V3<F4>, fallback: V3<F4>) -> V3<F4> {
    let rcp = F4::ONE / v.length();
    let ok = rcp.is_finite() & rcp.gt(F4::ZERO);
    V3::select(ok, v * rcp, fallback)
}

/// Lanes where `a == b` component by component (glam's `DVec3 ==`).
#[inline(always)]
fn equal(a: V3<F4>, b: V3<F4>) -> <F4 as Lane>::Mask {
    a.x.equals(b.x) & a.y.equals(b.y) & a.z.equals(b.z)
}

/// Component by component `a` where `a > b`, else `b` (glam's `DVec3::max`).
#[inline(always)]
fn max(a: V3<F4>, b: V3<F4>) -> V3<F4> {
    let m = |a: F4, b: F4| F4::select(a.gt(b), a, b);
    V3::new(m(a.x, b.x), m(a.y, b.y), m(a.z, b.z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raycast::render::{Reference, Space};
    use crate::scene::Scene;

    /// Flat faces (a cube whose every edge is a crease: equal corner normals), smooth ones (an
    /// icosphere) and a plane, two materials, far from the origin in part (large `p_err`).
    const SCENE: &str = r#"
[render]
width = 64
height = 48
[camera]
eye = [0.5, 1.0, 4.0]
target = [0.0, 0.0, 0.0]
fov_y_deg = 40.0
[[light]]
kind = "point"
position = [3.0, 5.0, 4.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "cube"
normals = "smooth"
crease_deg = 30.0
transform = { translate = [-1.2, 0.0, 0.0] }
[[object]]
shape = "icosphere"
subdivisions = 2
transform = { translate = [1.2, 0.0, 0.0] }
material = { kd = [0.2, 0.3, 0.9] }
[[object]]
shape = "plane"
transform = { translate = [0.0, -1.0, -3.0e4], scale = [2.0, 2.0, 2.0] }
"#;

    /// Lane `j` of [`Prepared::refine_lanes`] has the bits of [`Prepared::refine`] of hit
    /// `j`: rays in every direction from the eye (every dominant axis), on every triangle of
    /// flat and smooth objects, rays lying in a triangle's plane (no f64 intersection: the
    /// fallback `t` and barycentrics), and lanes that repeat one hit.
    #[test]
    fn four_hits_refined_side_by_side_have_the_bits_of_one_at_a_time() {
        let scene = Scene::parse(SCENE, "refine-lanes", std::path::Path::new(".")).unwrap();
        let prep = &Reference::new(&scene, Space::View).prep;
        let slots = prep.triangles.len();
        let mut k = 0u64;
        let mut next = || {
            k += 1;
            (k as f64 * 0.618_033_988_749_894_9).fract()
        };
        let mut rays = Vec::new();
        for i in 0..4 * slots {
            let slot = i % slots;
            let dir = if i % 7 == 0 {
                // along an edge of the triangle: in its plane
                let [a, b, _] = prep.triangles[slot];
                (prep.positions[b as usize] - prep.positions[a as usize]).normalize()
            } else {
                let (u, v) = (next() * 2.0 - 1.0, next() * std::f64::consts::TAU);
                let r = (1.0 - u * u).sqrt();
                DVec3::new(r * v.cos(), r * v.sin(), u)
            };
            let hit = Hit {
                triangle: 7 * slot as u32 % slots as u32,
                slot: slot as u32,
                t: next() as f32 * 10.0,
            };
            // now and then the hit of the ray before (a lane repeated, as padding does)
            let hit = match rays.last() {
                Some(&(_, last)) if i % 11 == 3 => last,
                _ => hit,
            };
            rays.push((dir, hit));
        }
        let bits = |v: DVec3| v.to_array().map(f64::to_bits);
        for four in rays.chunks_exact(4) {
            let lanes = prep.refine_lanes(
                &std::array::from_fn(|j| four[j].0),
                &std::array::from_fn(|j| four[j].1),
            );
            for (j, &(dir, hit)) in four.iter().enumerate() {
                let (one, lane) = (prep.refine(dir, hit), lanes.lane(j));
                let what = format!("{dir} {hit:?}");
                assert_eq!(
                    (one.triangle, one.object, one.material),
                    (lane.triangle, lane.object, lane.material),
                    "{what}"
                );
                assert_eq!(one.t.to_bits(), lane.t.to_bits(), "t: {what}");
                assert_eq!(bits(one.p), bits(lane.p), "p: {what}");
                assert_eq!(bits(one.ng), bits(lane.ng), "ng: {what}");
                assert_eq!(bits(one.n), bits(lane.n), "n: {what}");
                assert_eq!(bits(one.p_err), bits(lane.p_err), "p_err: {what}");
            }
        }
    }
}
