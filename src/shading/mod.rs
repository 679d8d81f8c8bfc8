//! The illumination model — the one implementation every renderer calls.
//!
//! For one surface point, with unit vectors `N` (normal), `L_i` (towards light sample `i`),
//! `V` (towards the eye), `R_i = 2(L_i·N)N − L_i` and `H_i = (L_i + V)/|L_i + V|`, all in
//! one space (view space in both renderers, as the seed prescribes):
//!
//! ```text
//! I = ke + I_a·ka + Σ_i f_att,i · spot_i · I_p,i · [ kd·max(0, N·L_i) + ks·spec_i ]
//! spec_i = max(0, R_i·V)^n  (Phong)   or   max(0, N·H_i)^n  (Blinn-Phong);  0 where N·L_i ≤ 0
//! ```
//!
//! per colour channel. [`illuminate`] returns the four terms separately ([`Terms`]), so the
//! per-term images and the specular measures read them directly. Nothing else in the crate
//! computes `N·L`, `R·V` or a specular power.
//!
//! *Model only what the scene requires*: a [`Plan`] is compiled once per scene and switches
//! off every term no material or light can produce; inside [`illuminate`] a material whose
//! coefficients of a term are all zero skips that term as well.

pub mod light;
pub mod plan;
pub mod terms;

pub use light::{Attenuation, Emitter, Light, LightSample};
pub use plan::{Plan, Specular};

use crate::math::{Lane, LaneMask, Lanes, Real, Rgb, V3};

/// Which terms of the equation a scene evaluates (`render.model`): each level adds one.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum Model {
    /// `I = ke`.
    Emissive,
    /// `I = ke + I_a·ka`.
    Ambient,
    /// Adds the diffuse sum `Σ f_att·spot·I_p·kd·max(0, N·L)`.
    Lambert,
    /// Adds the specular term with `spec = max(0, R·V)^n`.
    Phong,
    /// Adds the specular term with `spec = max(0, N·H)^n`.
    BlinnPhong,
}

impl Model {
    /// The name as written in scene files.
    pub fn name(self) -> &'static str {
        match self {
            Model::Emissive => "emissive",
            Model::Ambient => "ambient",
            Model::Lambert => "lambert",
            Model::Phong => "phong",
            Model::BlinnPhong => "blinn-phong",
        }
    }
}

/// A surface's reflection coefficients (the scene's `[object.material]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material<T> {
    /// `k_i`/`ke`: emitted intensity.
    pub ke: Rgb<T>,
    /// `ka`: ambient reflection.
    pub ka: Rgb<T>,
    /// `kd`: diffuse reflection.
    pub kd: Rgb<T>,
    /// `ks`: specular reflection.
    pub ks: Rgb<T>,
    /// The specular exponent `n` (called `shininess` in code so it cannot be confused with
    /// the normal `N`).
    pub shininess: T,
}

impl Default for Material<f64> {
    /// The format's defaults: ke = 0, ka = 0.2, kd = 0.8, ks = 0, n = 1.
    fn default() -> Self {
        Material {
            ke: Rgb::zero(),
            ka: Rgb::splat(0.2),
            kd: Rgb::splat(0.8),
            ks: Rgb::zero(),
            shininess: 1.0,
        }
    }
}

impl Material<f64> {
    /// The same material in another precision.
    pub fn cast<T: Real>(&self) -> Material<T> {
        Material {
            ke: Rgb::from_array(self.ke.to_f64_array()),
            ka: Rgb::from_array(self.ka.to_f64_array()),
            kd: Rgb::from_array(self.kd.to_f64_array()),
            ks: Rgb::from_array(self.ks.to_f64_array()),
            shininess: T::from_f64(self.shininess),
        }
    }
}

/// The geometry the model needs at one surface point, all in one space.
#[derive(Clone, Copy, Debug)]
pub struct SurfacePoint<T> {
    /// Position `P`.
    pub p: V3<T>,
    /// Unit shading normal `N`, already oriented (see [`orient_normal`]).
    pub n: V3<T>,
    /// Unit vector towards the eye `V` (or the fixed viewer direction).
    pub v: V3<T>,
}

/// The four terms of the equation at one point; [`Terms::total`] is `I`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Terms<T> {
    /// `ke`.
    pub emissive: Rgb<T>,
    /// `I_a·ka`.
    pub ambient: Rgb<T>,
    /// `Σ f_att·spot·I_p·kd·max(0, N·L)`.
    pub diffuse: Rgb<T>,
    /// `Σ f_att·spot·I_p·ks·spec`.
    pub specular: Rgb<T>,
}

impl<T: Lane> Terms<T> {
    /// All four terms zero.
    pub fn zero() -> Self {
        Terms {
            emissive: Rgb::zero(),
            ambient: Rgb::zero(),
            diffuse: Rgb::zero(),
            specular: Rgb::zero(),
        }
    }
    /// `I = emissive + ambient + diffuse + specular`.
    #[inline(always)]
    pub fn total(&self) -> Rgb<T> {
        self.emissive + self.ambient + self.diffuse + self.specular
    }
    /// `self + o·w`, term by term (used to average samples and interpolate vertices).
    #[inline(always)]
    pub fn add_scaled(&mut self, o: &Terms<T>, w: T) {
        self.emissive += o.emissive * w;
        self.ambient += o.ambient * w;
        self.diffuse += o.diffuse * w;
        self.specular += o.specular * w;
    }
}

impl<T: Real, const N: usize> Terms<Lanes<T, N>> {
    /// Lane `j`'s terms.
    #[inline(always)]
    pub fn lane(&self, j: usize) -> Terms<T> {
        Terms {
            emissive: self.emissive.lane(j),
            ambient: self.ambient.lane(j),
            diffuse: self.diffuse.lane(j),
            specular: self.specular.lane(j),
        }
    }
}

impl<T: Real, const N: usize> Material<Lanes<T, N>> {
    /// `m` in every lane.
    #[inline(always)]
    pub fn splat(m: &Material<T>) -> Self {
        Material {
            ke: Rgb::splat_lanes(m.ke),
            ka: Rgb::splat_lanes(m.ka),
            kd: Rgb::splat_lanes(m.kd),
            ks: Rgb::splat_lanes(m.ks),
            shininess: Lanes::splat(m.shininess),
        }
    }
    /// Lane `j` from `m[j]`.
    #[inline(always)]
    pub fn from_lanes(m: &[&Material<T>; N]) -> Self {
        Material {
            ke: Rgb::from_lanes(&std::array::from_fn(|j| m[j].ke)),
            ka: Rgb::from_lanes(&std::array::from_fn(|j| m[j].ka)),
            kd: Rgb::from_lanes(&std::array::from_fn(|j| m[j].kd)),
            ks: Rgb::from_lanes(&std::array::from_fn(|j| m[j].ks)),
            shininess: Lanes(std::array::from_fn(|j| m[j].shininess)),
        }
    }
}

/// The normal to shade with: `N`, or `−N` when `two_sided` and the surface is seen from
/// behind (`front_facing = false`, decided by the renderer from the triangle's winding, as
/// OpenGL's two-sided lighting does).
#[inline(always)]
pub fn orient_normal<T: Real>(n: V3<T>, front_facing: bool, two_sided: bool) -> V3<T> {
    if two_sided && !front_facing { -n } else { n }
}

/// Evaluates the illumination equation (module docs) at one surface point.
///
/// `lights` and `ambient` must be in the same space as `point`. `visible` is asked once per
/// light sample that would contribute (in front of the surface, inside its spot cone) and
/// returns whether the sample reaches the point: the ray caster answers with a shadow ray,
/// the rasterizer with `true`. The one-lane case of [`illuminate_lanes`].
#[inline(always)]
pub fn illuminate<T: Real>(
    plan: &Plan,
    m: &Material<T>,
    point: &SurfacePoint<T>,
    ambient: Rgb<T>,
    lights: &[Light<T>],
    visible: &mut impl FnMut(&LightSample<T>) -> bool,
) -> Terms<T> {
    // (a scalar asks only for a live sample: `live` is always true here)
    illuminate_lanes(plan, m, point, ambient, lights, &mut |s, _live| visible(s))
}

/// Which lanes of a light sample reach their light unoccluded: `reaching(s, live)` is asked
/// for the lanes `live` of sample `s` and returns which of them reach it (lanes outside
/// `live` are ignored). Any closure of that signature is one ([`illuminate_lanes`] takes
/// those); a caller whose test holds vector operations implements it on a type of its own
/// instead, with an `#[inline(always)]` method, and calls [`illuminate_lanes_with`]: a closure's body is a function of its own, compiled without
/// the AVX2 of the copy it is called from ([`crate::simd::fast_path`]), so its intrinsics
/// would be calls.
pub trait Visibility<L: Lane> {
    /// The lanes of `live` whose sample `s` reaches its light.
    fn reaching(&mut self, s: &LightSample<L>, live: L::Mask) -> L::Mask;
}

impl<L: Lane, F: FnMut(&LightSample<L>, L::Mask) -> L::Mask> Visibility<L> for F {
    #[inline(always)]
    fn reaching(&mut self, s: &LightSample<L>, live: L::Mask) -> L::Mask {
        self(s, live)
    }
}

/// [`illuminate`] at the surface points of the lanes of `L` side by side (each lane its own
/// material, point and light sample positions): lane `j` of the result has the bits of
/// [`illuminate`] at point `j` (see [`crate::math::lanes`]).
///
/// `visible(s, live)` is asked for the lanes `live` of a sample that would contribute and
/// returns which of them it reaches (lanes outside `live` are ignored).
// always: so that the copies `crate::simd::fast_path` compiles with AVX2 (the raster's band)
// compile it too; left to the heuristics it was called out of line as baseline code
#[inline(always)]
pub fn illuminate_lanes<L: Lane>(
    plan: &Plan,
    m: &Material<L>,
    point: &SurfacePoint<L>,
    ambient: Rgb<L>,
    lights: &[Light<L>],
    visible: &mut impl FnMut(&LightSample<L>, L::Mask) -> L::Mask,
) -> Terms<L> {
    illuminate_lanes_with(plan, m, point, ambient, lights, visible)
}

/// [`illuminate_lanes`] with the visibility test a [`Visibility`] of the caller's own type.
#[inline(always)]
pub fn illuminate_lanes_with<L: Lane>(
    plan: &Plan,
    m: &Material<L>,
    point: &SurfacePoint<L>,
    ambient: Rgb<L>,
    lights: &[Light<L>],
    visible: &mut impl Visibility<L>,
) -> Terms<L> {
    let mut out = Terms::zero();
    if plan.emissive {
        out.emissive = m.ke;
    }
    if plan.ambient {
        out.ambient = ambient.hadamard(m.ka);
    }
    // per lane, a material whose coefficients of a sum are all zero skips it
    let diffuse = if plan.diffuse {
        m.kd.nonzero()
    } else {
        L::Mask::NONE
    };
    let specular = match plan.specular {
        Some(s) => Some((s, m.ks.nonzero())).filter(|(_, on)| on.any()),
        None => None,
    };
    if !diffuse.any() && specular.is_none() {
        return out;
    }
    // the lanes that keep some sum: only they are asked for shadow rays, as a scalar point
    // that keeps neither returns above without asking
    let shaded = match specular {
        Some((_, on)) => diffuse | on,
        None => diffuse,
    };
    let at = Lit {
        m,
        point,
        shaded,
        diffuse,
        specular,
    };
    let all = !L::Mask::NONE;
    for (li, light) in lights.iter().enumerate() {
        match &light.emitter {
            Emitter::Directional { direction } => {
                let s = LightSample {
                    light: li,
                    sample: 0,
                    l: -*direction,
                    distance: None,
                };
                at.add(&mut out, light, &s, all, L::ONE, light.intensity, visible)
            }
            Emitter::Point { position } => {
                let (s, ok) = towards(point.p, *position, li, 0);
                if ok.any() {
                    at.add(&mut out, light, &s, ok, L::ONE, light.intensity, visible)
                }
            }
            Emitter::Spot {
                position,
                axis,
                cos_cutoff,
                exponent,
            } => {
                let (s, ok) = towards(point.p, *position, li, 0);
                if ok.any() {
                    let cos = axis.dot(-s.l);
                    let spot = L::map3_where(ok, cos, *cos_cutoff, *exponent, terms::spot_factor);
                    let ok = ok & spot.gt(L::ZERO);
                    if ok.any() {
                        at.add(&mut out, light, &s, ok, spot, light.intensity, visible)
                    }
                }
            }
            Emitter::Area { samples } => {
                let share = L::Scalar::ONE / L::Scalar::from_f64(samples.len() as f64);
                let i_p = light.intensity * L::splat(share);
                for (si, q) in samples.iter().enumerate() {
                    let (s, ok) = towards(point.p, *q, li, si);
                    if ok.any() {
                        at.add(&mut out, light, &s, ok, L::ONE, i_p, visible)
                    }
                }
            }
        }
    }
    out
}

/// The sample of a positional light at `q` as seen from `p`: `L = (q − p)/|q − p|` and
/// `d = |q − p|`, and the lanes where it exists: not for a sample at the point itself, which
/// has no direction (it cannot be given a meaningful `N·L`).
#[inline(always)]
fn towards<L: Lane>(p: V3<L>, q: V3<L>, light: usize, sample: usize) -> (LightSample<L>, L::Mask) {
    let to = q - p;
    let d = to.length();
    let inv = L::ONE / d;
    let ok = d.gt(L::ZERO) & inv.is_finite();
    let s = LightSample {
        light,
        sample,
        l: to * inv,
        distance: Some(d),
    };
    (s, ok)
}

/// What one surface point's light samples are added with: its material, its `N` and `V`,
/// and the lanes of each of the two sums the plan and the material keep.
struct Lit<'a, L: Lane> {
    m: &'a Material<L>,
    point: &'a SurfacePoint<L>,
    /// The lanes of `diffuse` and of `specular`'s together.
    shaded: L::Mask,
    diffuse: L::Mask,
    specular: Option<(Specular, L::Mask)>,
}

impl<L: Lane> Lit<'_, L> {
    /// Adds light sample `s` (of `light`, weighted by `weight`, intensity `i_p`) to the
    /// diffuse and specular sums of lanes `live`: `f_att·weight·I_p·[kd·max(0, N·L) +
    /// ks·spec]`, nothing where `N·L ≤ 0`, the weight vanishes, or `visible` says the sample
    /// is shadowed.
    // always: a function of its own, not a closure, so that the AVX2 copies compile it too
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn add(
        &self,
        out: &mut Terms<L>,
        light: &Light<L>,
        s: &LightSample<L>,
        live: L::Mask,
        weight: L,
        i_p: Rgb<L>,
        visible: &mut impl Visibility<L>,
    ) {
        let (m, n, v) = (self.m, self.point.n, self.point.v);
        let n_dot_l = n.dot(s.l);
        // a light behind the surface lights nothing
        let live = live & self.shaded & n_dot_l.gt(L::ZERO);
        if !live.any() {
            return;
        }
        let f_att = match (light.attenuation, s.distance) {
            (Some(c), Some(d)) => terms::attenuation(c, d),
            _ => L::ONE,
        };
        let w = weight * f_att;
        let live = live & w.gt(L::ZERO);
        if !live.any() {
            return;
        }
        let live = live & visible.reaching(s, live);
        if !live.any() {
            return;
        }
        let i = i_p * w;
        let on = live & self.diffuse;
        if on.any() {
            let d = out.diffuse + m.kd.hadamard(i) * terms::lambert(n_dot_l);
            out.diffuse = Rgb::select(on, d, out.diffuse);
        }
        if let Some((kind, lanes)) = self.specular {
            let on = live & lanes;
            if !on.any() {
                return;
            }
            let (cos, delta) = match kind {
                Specular::Phong => terms::phong_cos(n, s.l, v, n_dot_l),
                Specular::Blinn => terms::blinn_cos(n, s.l, v),
            };
            let spec = terms::specular_power(cos, delta, m.shininess);
            let on = on & spec.gt(L::ZERO);
            if on.any() {
                let sp = out.specular + m.ks.hadamard(i) * spec;
                out.specular = Rgb::select(on, sp, out.specular);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{LaneBits, Mask};

    /// Every light kind, with and without attenuation.
    fn lights() -> Vec<Light<f64>> {
        vec![
            Light {
                intensity: Rgb::new(0.9, 0.8, 0.7),
                attenuation: Some([1.0, 0.2, 0.05]),
                emitter: Emitter::Point {
                    position: V3::new(0.3, 0.5, 0.6),
                },
            },
            Light {
                intensity: Rgb::splat(0.5),
                attenuation: None,
                emitter: Emitter::Directional {
                    direction: V3::new(0.0, -0.6, -0.8),
                },
            },
            Light {
                intensity: Rgb::splat(2.0),
                attenuation: Some([0.5, 0.0, 0.3]),
                emitter: Emitter::Spot {
                    position: V3::new(0.0, 0.0, 2.0),
                    axis: V3::new(0.0, 0.0, -1.0),
                    cos_cutoff: 0.9,
                    exponent: 8.0,
                },
            },
            Light::area(
                glam::DVec3::new(0.0, 1.0, 1.0),
                glam::DVec3::new(0.5, 0.0, 0.0),
                glam::DVec3::new(0.0, 0.0, 0.5),
                [2, 3],
                Rgb::splat(1.2),
                None,
            ),
        ]
    }

    /// Materials with every term, no kd, no ks, n = 0, and neither kd nor ks (emissive).
    fn materials() -> [Material<f64>; 5] {
        [
            Material {
                ke: Rgb::splat(0.05),
                ka: Rgb::splat(0.2),
                kd: Rgb::new(0.7, 0.6, 0.5),
                ks: Rgb::splat(0.5),
                shininess: 32.0,
            },
            Material {
                kd: Rgb::zero(),
                ks: Rgb::splat(1.0),
                shininess: 1000.0,
                ..Material::default()
            },
            Material {
                ks: Rgb::zero(),
                ..Material::default()
            },
            Material {
                ks: Rgb::splat(0.3),
                shininess: 0.0,
                ..Material::default()
            },
            Material {
                ke: Rgb::splat(0.4),
                kd: Rgb::zero(),
                ks: Rgb::zero(),
                ..Material::default()
            },
        ]
    }

    /// Every light kind (with and without attenuation), both specular formulas, materials
    /// with zero and non-zero terms, points facing towards and away from the lights, a light
    /// sample at the point itself, and a shadow that hides some lanes: lane `j` of
    /// `illuminate_lanes` has the bits of `illuminate` at point `j`, and is asked `visible`
    /// for the same samples (a shadow ray each in the ray caster).
    fn lanes_match_one_point_at_a_time<T: Real, const N: usize>() {
        let f = T::from_f64;
        let v3 = |x: f64, y: f64, z: f64| V3::new(f(x), f(y), f(z));
        let (lights, materials) = (lights(), materials());
        let scalar_lights: Vec<Light<T>> = lights.iter().map(|l| l.cast()).collect();
        let lane_lights: Vec<Light<Lanes<T, N>>> =
            scalar_lights.iter().map(|l| l.splat()).collect();
        // a shadow: sample 1 of the area light, and the directional light below y = 0
        let reaches = |s: &LightSample<T>, p: V3<T>| {
            !(s.light == 3 && s.sample == 1 || s.light == 1 && p.y < T::ZERO)
        };
        for model in [Model::Phong, Model::BlinnPhong, Model::Lambert] {
            let plan = Plan::new(model, &materials, Rgb::splat(0.3), &lights);
            for round in 0..16usize {
                let points: [SurfacePoint<T>; N] = std::array::from_fn(|j| {
                    let k = (round * N + j) as f64;
                    let (a, b) = ((k * 0.754_877_666).fract(), (k * 0.569_840_291).fract());
                    let n = glam::DVec3::new(a - 0.5, b - 0.5, 0.6 - a * b).normalize();
                    let p = if j == 1 {
                        v3(0.3, 0.5, 0.6) // at the point light: no direction to it
                    } else {
                        v3(a - 0.5, b - 0.5, 0.1 * a)
                    };
                    SurfacePoint {
                        p,
                        n: v3(n.x, n.y, n.z),
                        v: v3(0.0, 0.0, 1.0),
                    }
                });
                let mats: [Material<T>; N] =
                    std::array::from_fn(|j| materials[(round + j) % materials.len()].cast());
                let ambient = Rgb::splat(f(0.3));
                let mut wide_asked: Vec<Vec<(usize, usize)>> = vec![Vec::new(); N];
                let mut wide_visible = |s: &LightSample<Lanes<T, N>>, live: Mask<T::Bits, N>| {
                    let mut m = live;
                    for j in (0..N).filter(|&j| live.get(j)) {
                        wide_asked[j].push((s.light, s.sample));
                        let one = s.lane(j);
                        if !reaches(&one, points[j].p) {
                            m.0[j] = T::Bits::CLEAR;
                        }
                    }
                    m
                };
                let wide = illuminate_lanes(
                    &plan,
                    &Material::from_lanes(&std::array::from_fn(|j| &mats[j])),
                    &SurfacePoint {
                        p: V3::from_lanes(&points.map(|s| s.p)),
                        n: V3::from_lanes(&points.map(|s| s.n)),
                        v: V3::from_lanes(&points.map(|s| s.v)),
                    },
                    Rgb::splat_lanes(ambient),
                    &lane_lights,
                    &mut wide_visible,
                );
                for j in 0..N {
                    let mut asked = Vec::new();
                    let one = illuminate(
                        &plan,
                        &mats[j],
                        &points[j],
                        ambient,
                        &scalar_lights,
                        &mut |s| {
                            asked.push((s.light, s.sample));
                            reaches(s, points[j].p)
                        },
                    );
                    assert_eq!(
                        asked, wide_asked[j],
                        "{model:?} round {round} lane {j} asked"
                    );
                    let bits = |c: Rgb<T>| c.to_f64_array().map(f64::to_bits);
                    let lane = wide.lane(j);
                    for (a, b) in [
                        (one.emissive, lane.emissive),
                        (one.ambient, lane.ambient),
                        (one.diffuse, lane.diffuse),
                        (one.specular, lane.specular),
                    ] {
                        assert_eq!(bits(a), bits(b), "{model:?} round {round} lane {j}");
                    }
                }
            }
        }
    }

    #[test]
    fn lanes_have_the_bits_of_one_point_at_a_time() {
        lanes_match_one_point_at_a_time::<f32, 8>();
        lanes_match_one_point_at_a_time::<f64, 4>();
        lanes_match_one_point_at_a_time::<f32, 3>();
    }
}
