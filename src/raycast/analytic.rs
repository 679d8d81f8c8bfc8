//! The true surfaces of the procedural shapes, for `render --truth analytic`: the exact
//! sphere, torus, plane, cube and cylinder, intersected in closed form (the torus by
//! bracketing and bisection of its quartic) in f64 and shaded with their exact normals, so
//! that *tessellation* error and *shading* error can be told apart.
//!
//! Rays are moved into object space by `M⁻¹` without renormalizing the direction, so the
//! ray parameter `t` is the same in both spaces; normals come back by the cofactor matrix
//! of `M`'s linear part (∝ (M⁻¹)ᵀ), then are renormalized.

use glam::{DMat3, DMat4, DVec3};

use crate::geometry::Shape;
use crate::geometry::mesh::cofactor;
use crate::scene::{ObjectSource, Scene};

/// One object's true surface in the render frame.
struct Surface {
    shape: Shape,
    object_from_frame: DMat4,
    normal_from_object: DMat3,
    object: u32,
    material: u32,
}

/// A hit on a true surface.
#[derive(Clone, Copy, Debug)]
pub struct AnalyticHit {
    /// Ray parameter (the distance for a unit direction).
    pub t: f64,
    /// Object index.
    pub object: u32,
    /// Material index (into the scene's materials, in object order).
    pub material: u32,
    /// Unit outward normal in the render frame.
    pub n: DVec3,
}

/// The scene's true surfaces.
pub struct AnalyticScene {
    surfaces: Vec<Surface>,
}

/// Why a scene has no analytic truth.
#[derive(Debug, thiserror::Error)]
#[error(
    "--truth analytic: object {index} ({name}) is a mesh from a file, which has no analytic surface"
)]
pub struct NoAnalyticSurface {
    /// The object's index in file order.
    pub index: usize,
    /// Its name.
    pub name: String,
}

impl AnalyticScene {
    /// The true surfaces of every object of `scene` in the frame `frame_from_world`; an
    /// error naming the first object that is a mesh file. `material_base[i]` is the index
    /// of object `i`'s first material in the render's material list.
    pub fn new(
        scene: &Scene,
        frame_from_world: &DMat4,
        material_base: &[u32],
    ) -> Result<Self, NoAnalyticSurface> {
        let mut surfaces = Vec::new();
        for (i, o) in scene.objects.iter().enumerate() {
            let ObjectSource::Shape(shape) = o.source else {
                return Err(NoAnalyticSurface {
                    index: i,
                    name: o.name.clone(),
                });
            };
            let m = *frame_from_world * o.world_from_object;
            surfaces.push(Surface {
                shape,
                object_from_frame: m.inverse(),
                normal_from_object: cofactor(DMat3::from_mat4(m)),
                object: i as u32,
                material: material_base[i],
            });
        }
        Ok(AnalyticScene { surfaces })
    }

    /// The closest hit along `o + t·d` with `t_min < t < t_max`.
    pub fn intersect(&self, o: DVec3, d: DVec3, t_min: f64, t_max: f64) -> Option<AnalyticHit> {
        let mut best: Option<AnalyticHit> = None;
        for s in &self.surfaces {
            let oo = s.object_from_frame.transform_point3(o);
            let od = s.object_from_frame.transform_vector3(d);
            let limit = best.map_or(t_max, |b| b.t);
            if let Some((t, p)) = intersect_shape(&s.shape, oo, od, t_min, limit) {
                let n = (s.normal_from_object * s.shape.exact_normal(p)).normalize_or_zero();
                best = Some(AnalyticHit {
                    t,
                    object: s.object,
                    material: s.material,
                    n,
                });
            }
        }
        best
    }
}

/// The smallest root `t ∈ (t_min, t_max)` of `|o + t·d|² = r²` (the stable quadratic).
fn sphere(o: DVec3, d: DVec3, r: f64, t_min: f64, t_max: f64) -> Option<f64> {
    let a = d.dot(d);
    let b = o.dot(d);
    let c = o.dot(o) - r * r;
    let disc = b * b - a * c;
    if !(disc >= 0.0) || a == 0.0 {
        return None;
    }
    let q = -(b + b.signum() * disc.sqrt());
    let (t0, t1) = if q == 0.0 { (0.0, 0.0) } else { (q / a, c / q) };
    let (t0, t1) = (t0.min(t1), t0.max(t1));
    [t0, t1].into_iter().find(|&t| t > t_min && t < t_max)
}

/// The ray's parameter interval inside the box `[-h, h]` (slabs, zero components handled).
fn slab(o: DVec3, d: DVec3, h: DVec3) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for k in 0..3 {
        if d[k] == 0.0 {
            if o[k].abs() > h[k] {
                return None;
            }
            continue;
        }
        let (a, b) = ((-h[k] - o[k]) / d[k], (h[k] - o[k]) / d[k]);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 <= t1).then_some((t0, t1))
}

/// The exact surface of `shape` along `o + t·d` (object space): the smallest `t` in
/// `(t_min, t_max)` and the point.
pub fn intersect_shape(
    shape: &Shape,
    o: DVec3,
    d: DVec3,
    t_min: f64,
    t_max: f64,
) -> Option<(f64, DVec3)> {
    let at = |t: f64| (t, o + d * t);
    match *shape {
        Shape::Icosphere { radius, .. } | Shape::UvSphere { radius, .. } => {
            sphere(o, d, radius, t_min, t_max).map(at)
        }
        Shape::Plane { size, .. } => {
            if d.y == 0.0 {
                return None;
            }
            let t = -o.y / d.y;
            let p = o + d * t;
            let h = size / 2.0;
            (t > t_min && t < t_max && p.x.abs() <= h && p.z.abs() <= h)
                .then(|| (t, DVec3::new(p.x, 0.0, p.z)))
        }
        Shape::Cube { size, .. } => {
            let (t0, t1) = slab(o, d, DVec3::splat(size / 2.0))?;
            [t0, t1]
                .into_iter()
                .find(|&t| t > t_min && t < t_max)
                .map(at)
        }
        Shape::Cylinder { radius, height, .. } => {
            let h = height / 2.0;
            let mut best: Option<f64> = None;
            let mut take = |t: f64| {
                if t > t_min && t < t_max && best.is_none_or(|b| t < b) {
                    best = Some(t);
                }
            };
            // the side: x² + z² = r², |y| ≤ h
            let (a, b, c) = (
                d.x * d.x + d.z * d.z,
                o.x * d.x + o.z * d.z,
                o.x * o.x + o.z * o.z - radius * radius,
            );
            let disc = b * b - a * c;
            if a > 0.0 && disc >= 0.0 {
                let q = -(b + b.signum() * disc.sqrt());
                for t in [q / a, if q != 0.0 { c / q } else { q / a }] {
                    if (o.y + d.y * t).abs() <= h {
                        take(t);
                    }
                }
            }
            // the caps: y = ±h, x² + z² ≤ r²
            if d.y != 0.0 {
                for y in [-h, h] {
                    let t = (y - o.y) / d.y;
                    let p = o + d * t;
                    if p.x * p.x + p.z * p.z <= radius * radius {
                        take(t);
                    }
                }
            }
            best.map(|t| {
                let p = o + d * t;
                // put cap points exactly on the cap so that exact_normal picks ±y
                let p = if (p.y.abs() - h).abs() <= 1e-9 * height {
                    DVec3::new(p.x, h.copysign(p.y), p.z)
                } else {
                    p
                };
                (t, p)
            })
        }
        Shape::Torus {
            major_radius,
            minor_radius,
            ..
        } => torus(o, d, major_radius, minor_radius, t_min, t_max).map(at),
    }
}

/// The first root of the torus `(|p|² + R² − r²)² − 4R²(x² + z²) = 0` (axis y) along the
/// ray in `(t_min, t_max)`: the ray is clipped to the bounding box, `f` is sampled at steps
/// of `r/16` (a chord shorter than that is a ray grazing the tube within `r/500` of
/// tangency) and the first sign change is bisected to f64 resolution.
fn torus(o: DVec3, d: DVec3, big: f64, small: f64, t_min: f64, t_max: f64) -> Option<f64> {
    let ext = DVec3::new(big + small, small, big + small) * (1.0 + 1e-9);
    let (a, b) = slab(o, d, ext)?;
    let (a, b) = (a.max(t_min), b.min(t_max));
    if !(a < b) {
        return None;
    }
    let f = |t: f64| {
        let p = o + d * t;
        let s = p.dot(p) + big * big - small * small;
        s * s - 4.0 * big * big * (p.x * p.x + p.z * p.z)
    };
    let len = d.length();
    let steps = (((b - a) * len) / (small / 16.0)).ceil().clamp(1.0, 1e6) as usize;
    let dt = (b - a) / steps as f64;
    // (f(a) < 0 only when the ray starts inside the tube: its first sign change is the exit)
    let (mut t0, mut f0) = (a, f(a));
    for i in 1..=steps {
        let t1 = if i == steps { b } else { a + dt * i as f64 };
        let f1 = f(t1);
        if (f0 > 0.0) != (f1 > 0.0) {
            let (mut lo, mut hi, flo) = (t0, t1, f0 > 0.0);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                if (f(mid) > 0.0) == flo {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let t = 0.5 * (lo + hi);
            if t > t_min && t < t_max {
                return Some(t);
            }
        }
        (t0, f0) = (t1, f1);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_shape_is_hit_where_its_equation_says() {
        let o = DVec3::new(0.0, 0.0, 5.0);
        let d = DVec3::new(0.0, 0.0, -1.0);
        let sph = Shape::Icosphere {
            radius: 1.5,
            subdivisions: 0,
        };
        assert_eq!(intersect_shape(&sph, o, d, 0.0, 1e9).unwrap().0, 3.5);
        let cube = Shape::Cube {
            size: 2.0,
            subdivisions: 0,
        };
        assert_eq!(intersect_shape(&cube, o, d, 0.0, 1e9).unwrap().0, 4.0);
        // from inside the cube: the exit
        assert_eq!(
            intersect_shape(&cube, DVec3::ZERO, d, 0.0, 1e9).unwrap().0,
            1.0
        );
        let cyl = Shape::Cylinder {
            radius: 0.5,
            height: 2.0,
            segments: 8,
        };
        assert_eq!(intersect_shape(&cyl, o, d, 0.0, 1e9).unwrap().0, 4.5);
        // down the axis: the cap at y = 1
        let (t, p) = intersect_shape(
            &cyl,
            DVec3::new(0.1, 3.0, 0.0),
            DVec3::new(0.0, -1.0, 0.0),
            0.0,
            1e9,
        )
        .unwrap();
        assert_eq!((t, p.y), (2.0, 1.0));
        assert_eq!(cyl.exact_normal(p), DVec3::Y);
        let plane = Shape::Plane {
            size: 2.0,
            subdivisions: 0,
        };
        let (t, p) = intersect_shape(
            &plane,
            DVec3::new(0.5, 2.0, 0.5),
            DVec3::new(0.0, -1.0, 0.0),
            0.0,
            1e9,
        )
        .unwrap();
        assert_eq!((t, p), (2.0, DVec3::new(0.5, 0.0, 0.5)));
        assert!(
            intersect_shape(
                &plane,
                DVec3::new(1.5, 2.0, 0.0),
                DVec3::new(0.0, -1.0, 0.0),
                0.0,
                1e9
            )
            .is_none()
        );
        // the torus along x through its tube: R − r = 0.7 from the centre, at x = 5 − 1.3
        let tor = Shape::Torus {
            major_radius: 1.0,
            minor_radius: 0.3,
            segments: 8,
            rings: 8,
        };
        let (t, _) = intersect_shape(
            &tor,
            DVec3::new(5.0, 0.0, 0.0),
            DVec3::new(-1.0, 0.0, 0.0),
            0.0,
            1e9,
        )
        .unwrap();
        assert!((t - 3.7).abs() < 1e-12, "{t}");
        // through the hole along y: nothing
        assert!(
            intersect_shape(
                &tor,
                DVec3::new(0.0, 5.0, 0.0),
                DVec3::new(0.0, -1.0, 0.0),
                0.0,
                1e9
            )
            .is_none()
        );
        // a scaled direction keeps t consistent: |d| = 2 halves t
        let (t2, _) = intersect_shape(
            &tor,
            DVec3::new(5.0, 0.0, 0.0),
            DVec3::new(-2.0, 0.0, 0.0),
            0.0,
            1e9,
        )
        .unwrap();
        assert!((t2 - 1.85).abs() < 1e-12);
    }

    #[test]
    fn torus_hits_lie_on_the_torus_and_agree_with_the_sampled_distance() {
        // random rays at the torus: every hit satisfies the equation to rounding
        let (big, small) = (1.0, 0.35);
        let tor = Shape::Torus {
            major_radius: big,
            minor_radius: small,
            segments: 8,
            rings: 8,
        };
        let mut hits = 0;
        for i in 0..2000 {
            let a = i as f64 * 0.618_034;
            let b = i as f64 * 0.414_214;
            let o = DVec3::new(4.0 * a.cos(), 2.0 * b.sin(), 4.0 * a.sin());
            let target = DVec3::new(
                1.2 * (a * 3.1).sin(),
                0.3 * (b * 1.7).cos(),
                1.2 * (a * 2.3).cos(),
            );
            let d = (target - o).normalize();
            if let Some((_, p)) = intersect_shape(&tor, o, d, 0.0, 1e9) {
                hits += 1;
                let q = DVec3::new(p.x, 0.0, p.z).length() - big;
                let dist = (q * q + p.y * p.y).sqrt() - small;
                assert!(dist.abs() < 1e-9, "{dist}");
            }
        }
        assert!(hits > 500, "{hits}");
    }
}
