//! A primary ray's f32 hit refined to its f64 surface point: one hit at a time
//! ([`Prepared::refine`]) or four side by side ([`Prepared::refine_lanes`], lane `j` with the
//! bits of hit `j` refined alone).

use glam::DVec3;

use super::Prepared;
use crate::math::{Lane, Lanes, V3};
use crate::raycast::accel::Hit;
use crate::raycast::triangle::{barycentric_f64, barycentric_f64_lanes};
use crate::shading::Light;

/// Four f64 lanes: the reference refines and shades a packet's hits four at a time.
pub(super) type F4 = Lanes<f64, 4>;

/// Four f64 lanes: [`F4`] (arrays, the baseline build) or, in the AVX2 copy of the
/// reference's shading, [`crate::math::avx::D4`] (one AVX register), with the same bits.
pub(super) trait Quad: Lane<Scalar = f64> {
    /// Lane `j` from `a[j]`.
    fn from_array(a: [f64; 4]) -> Self;
    /// The lanes.
    fn to_array(self) -> [f64; 4];
    /// Whether lane `j` of `m` is set.
    fn mask_get(m: Self::Mask, j: usize) -> bool;
    /// The mask with lane `j` set where `b[j]`.
    fn mask_from(b: [bool; 4]) -> Self::Mask;
    /// `f64::max(x, 0)` lane by lane, as the scalar refinement clamps barycentrics.
    fn max0(self) -> Self;
    /// The scene's lights in this lane type.
    fn lights(prep: &Prepared) -> &[Light<Self>];
}

impl Quad for F4 {
    #[inline(always)]
    fn from_array(a: [f64; 4]) -> Self {
        Lanes(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        self.0
    }
    #[inline(always)]
    fn mask_get(m: Self::Mask, j: usize) -> bool {
        m.get(j)
    }
    #[inline(always)]
    fn mask_from(b: [bool; 4]) -> Self::Mask {
        crate::math::Mask(b.map(|x| if x { !0 } else { 0 }))
    }
    #[inline(always)]
    fn max0(self) -> Self {
        Lanes(self.0.map(|v| v.max(0.0)))
    }
    #[inline(always)]
    fn lights(prep: &Prepared) -> &[Light<Self>] {
        &prep.lights4
    }
}

#[cfg(target_arch = "x86_64")]
impl Quad for crate::math::avx::D4 {
    #[inline(always)]
    fn from_array(a: [f64; 4]) -> Self {
        Self::from_array(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        Self::to_array(self)
    }
    #[inline(always)]
    fn mask_get(m: Self::Mask, j: usize) -> bool {
        m.bits() >> j & 1 != 0
    }
    #[inline(always)]
    fn mask_from(b: [bool; 4]) -> Self::Mask {
        crate::math::avx::D4Mask::from_bools(b)
    }
    #[inline(always)]
    fn max0(self) -> Self {
        // f64::max(x, 0) as x86-64 computes it (LLVM's maxnum there: `x ≥ 0 ? x : 0`, so
        // −0 stays −0 and NaN gives 0): `Lane::max`, the same selection
        self.max(Self::ZERO)
    }
    #[inline(always)]
    fn lights(prep: &Prepared) -> &[Light<Self>] {
        prep.lights_avx
            .get_or_init(|| prep.lights.iter().map(Light::splat_lane).collect())
    }
}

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
pub(super) struct HitLanes<L> {
    pub(super) triangle: [u32; 4],
    pub(super) object: [u32; 4],
    pub(super) material: [u32; 4],
    pub(super) t: L,
    pub(super) p: V3<L>,
    pub(super) ng: V3<L>,
    pub(super) n: V3<L>,
    pub(super) p_err: V3<L>,
}

/// Lane `j` of `v`.
#[inline(always)]
pub(super) fn lane3<L: Quad>(v: V3<L>, j: usize) -> DVec3 {
    DVec3::new(v.x.to_array()[j], v.y.to_array()[j], v.z.to_array()[j])
}

impl<L: Quad> HitLanes<L> {
    /// The four hits.
    #[cfg(test)]
    fn to_hits(&self) -> [SurfaceHit; 4] {
        std::array::from_fn(|j| self.lane(j))
    }

    /// Lane `j`'s hit.
    #[inline(always)]
    pub(super) fn lane(&self, j: usize) -> SurfaceHit {
        SurfaceHit {
            triangle: self.triangle[j],
            object: self.object[j],
            material: self.material[j],
            t: self.t.to_array()[j],
            p: lane3(self.p, j),
            ng: lane3(self.ng, j),
            n: lane3(self.n, j),
            p_err: lane3(self.p_err, j),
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
    pub(super) fn refine_lanes<L: Quad>(&self, dirs: &[DVec3; 4], hits: &[Hit; 4]) -> HitLanes<L> {
        // (component by component from scalar loads: assembling whole structs on the stack
        // and reading them back as vectors stalls on store forwarding)
        let slot: [usize; 4] = std::array::from_fn(|j| hits[j].slot as usize);
        let corner = |k: usize| -> [usize; 4] {
            std::array::from_fn(|j| self.triangles[slot[j]][k] as usize)
        };
        let corners = [corner(0), corner(1), corner(2)];
        let (a, b, c) = (
            gather::<L>(&self.positions, &corners[0]),
            gather(&self.positions, &corners[1]),
            gather(&self.positions, &corners[2]),
        );
        let dir = gather(dirs, &[0, 1, 2, 3]);
        let (w, t, hit) = barycentric_f64_lanes(splat(self.eye), dir, a, b, c);
        let w = [w[0].max0(), w[1].max0(), w[2].max0()];
        let s = w[0] + w[1] + w[2];
        let kept = hit & s.gt(L::ZERO);
        let inv = L::ONE / s;
        let third = L::splat(1.0 / 3.0);
        let bary = [
            L::select(kept, w[0] * inv, third),
            L::select(kept, w[1] * inv, third),
            L::select(kept, w[2] * inv, third),
        ];
        let t = L::select(hit, t, L::from_array(hits.map(|h| h.t as f64)));
        let p = a * bary[0] + b * bary[1] + c * bary[2];
        let ng = unit_or((b - a).cross(c - a), V3::zero());
        let (n0, n1, n2) = (
            gather(&self.normals, &corners[0]),
            gather(&self.normals, &corners[1]),
            gather(&self.normals, &corners[2]),
        );
        let flat = equal(n0, n1) & equal(n1, n2) & !equal(n0, V3::<L>::zero());
        let smooth = unit_or(n0 * bary[0] + n1 * bary[1] + n2 * bary[2], ng);
        let p_err = max(max(abs(a), abs(b)), abs(c)) * L::splat(P_ERR);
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

/// `of[c[j]]` in lane `j`.
#[inline(always)]
pub(super) fn gather<L: Quad>(of: &[DVec3], c: &[usize; 4]) -> V3<L> {
    let (mut x, mut y, mut z) = ([0.0; 4], [0.0; 4], [0.0; 4]);
    for j in 0..4 {
        let v = of[c[j]];
        (x[j], y[j], z[j]) = (v.x, v.y, v.z);
    }
    V3::new(L::from_array(x), L::from_array(y), L::from_array(z))
}

/// The components of `v` as arrays.
#[inline(always)]
pub(super) fn arrays<L: Quad>(v: V3<L>) -> [[f64; 4]; 3] {
    [v.x.to_array(), v.y.to_array(), v.z.to_array()]
}

/// |v| component by component.
#[inline(always)]
fn abs<L: Lane>(v: V3<L>) -> V3<L> {
    V3::new(v.x.abs_lanes(), v.y.abs_lanes(), v.z.abs_lanes())
}

/// `v` in every lane.
#[inline(always)]
pub(super) fn splat<L: Lane<Scalar = f64>>(v: DVec3) -> V3<L> {
    V3::new(L::splat(v.x), L::splat(v.y), L::splat(v.z))
}

/// Lane by lane, `v·(1/|v|)`, or `fallback` where `1/|v|` is not finite and positive: glam's
/// `DVec3::try_normalize` (which [`Prepared::refine`] calls), operation for operation.
#[inline(always)]
fn unit_or<L: Lane>(v: V3<L>, fallback: V3<L>) -> V3<L> {
    let rcp = L::ONE / v.length();
    let ok = rcp.is_finite() & rcp.gt(L::ZERO);
    V3::select(ok, v * rcp, fallback)
}

/// Lanes where `a == b` component by component (glam's `DVec3 ==`).
#[inline(always)]
fn equal<L: Lane>(a: V3<L>, b: V3<L>) -> L::Mask {
    a.x.equals(b.x) & a.y.equals(b.y) & a.z.equals(b.z)
}

/// Component by component `a` where `a > b`, else `b` (glam's `DVec3::max`).
#[inline(always)]
fn max<L: Lane>(a: V3<L>, b: V3<L>) -> V3<L> {
    V3::new(
        L::select(a.x.gt(b.x), a.x, b.x),
        L::select(a.y.gt(b.y), a.y, b.y),
        L::select(a.z.gt(b.z), a.z, b.z),
    )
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
        // the arrays (the baseline path) and, where the CPU has AVX, one register a vector
        #[cfg(target_arch = "x86_64")]
        let avx = std::arch::is_x86_feature_detected!("avx");
        for four in rays.chunks_exact(4) {
            let dirs = std::array::from_fn(|j| four[j].0);
            let hits = std::array::from_fn(|j| four[j].1);
            let mut refined = vec![prep.refine_lanes::<F4>(&dirs, &hits).to_hits()];
            #[cfg(target_arch = "x86_64")]
            if avx {
                refined.push(
                    prep.refine_lanes::<crate::math::avx::D4>(&dirs, &hits)
                        .to_hits(),
                );
            }
            for (r, (j, &(dir, hit))) in refined
                .iter()
                .flat_map(|r| four.iter().enumerate().map(move |x| (r, x)))
            {
                let (one, lane) = (prep.refine(dir, hit), r[j]);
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
