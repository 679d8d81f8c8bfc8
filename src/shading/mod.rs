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

use crate::math::{Real, Rgb, V3};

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

impl<T: Real> Terms<T> {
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
/// the rasterizer with `true`.
// always: so that the copies `crate::simd::fast_path` compiles with AVX2 (the raster's band)
// compile it too; left to the heuristics it was called out of line as baseline code
#[inline(always)]
pub fn illuminate<T: Real>(
    plan: &Plan,
    m: &Material<T>,
    point: &SurfacePoint<T>,
    ambient: Rgb<T>,
    lights: &[Light<T>],
    visible: &mut impl FnMut(&LightSample<T>) -> bool,
) -> Terms<T> {
    let mut out = Terms::zero();
    if plan.emissive {
        out.emissive = m.ke;
    }
    if plan.ambient {
        out.ambient = ambient.hadamard(m.ka);
    }
    let diffuse = plan.diffuse && !m.kd.is_zero();
    let specular = match plan.specular {
        Some(s) if !m.ks.is_zero() => Some(s),
        _ => None,
    };
    if !diffuse && specular.is_none() {
        return out;
    }
    let at = Lit {
        m,
        point,
        diffuse,
        specular,
    };
    for (li, light) in lights.iter().enumerate() {
        match &light.emitter {
            Emitter::Directional { direction } => {
                let s = LightSample {
                    light: li,
                    sample: 0,
                    l: -*direction,
                    distance: None,
                };
                at.add(&mut out, light, &s, T::ONE, light.intensity, visible)
            }
            Emitter::Point { position } => {
                if let Some(s) = towards(point.p, *position, li, 0) {
                    at.add(&mut out, light, &s, T::ONE, light.intensity, visible)
                }
            }
            Emitter::Spot {
                position,
                axis,
                cos_cutoff,
                exponent,
            } => {
                if let Some(s) = towards(point.p, *position, li, 0) {
                    let spot = terms::spot_factor(axis.dot(-s.l), *cos_cutoff, *exponent);
                    if spot > T::ZERO {
                        at.add(&mut out, light, &s, spot, light.intensity, visible)
                    }
                }
            }
            Emitter::Area { samples } => {
                let i_p = light.intensity * (T::ONE / T::from_f64(samples.len() as f64));
                for (si, q) in samples.iter().enumerate() {
                    if let Some(s) = towards(point.p, *q, li, si) {
                        at.add(&mut out, light, &s, T::ONE, i_p, visible)
                    }
                }
            }
        }
    }
    out
}

/// The sample of a positional light at `q` as seen from `p`: `L = (q − p)/|q − p|` and
/// `d = |q − p|`; `None` for a sample at the point itself, which has no direction (it
/// cannot be given a meaningful `N·L`).
#[inline(always)]
fn towards<T: Real>(p: V3<T>, q: V3<T>, light: usize, sample: usize) -> Option<LightSample<T>> {
    let to = q - p;
    let d = to.length();
    if d > T::ZERO && (T::ONE / d).is_finite() {
        Some(LightSample {
            light,
            sample,
            l: to * (T::ONE / d),
            distance: Some(d),
        })
    } else {
        None
    }
}

/// What one surface point's light samples are added with: its material, its `N` and `V`,
/// and which of the two sums the plan keeps.
struct Lit<'a, T> {
    m: &'a Material<T>,
    point: &'a SurfacePoint<T>,
    diffuse: bool,
    specular: Option<Specular>,
}

impl<T: Real> Lit<'_, T> {
    /// Adds light sample `s` (of `light`, weighted by `weight`, intensity `i_p`) to the
    /// diffuse and specular sums: `f_att·weight·I_p·[kd·max(0, N·L) + ks·spec]`, nothing
    /// where `N·L ≤ 0`, the weight vanishes, or `visible` says the sample is shadowed.
    // always: a function of its own, not a closure, so that the AVX2 copies compile it too
    #[inline(always)]
    fn add(
        &self,
        out: &mut Terms<T>,
        light: &Light<T>,
        s: &LightSample<T>,
        weight: T,
        i_p: Rgb<T>,
        visible: &mut impl FnMut(&LightSample<T>) -> bool,
    ) {
        let (m, n, v) = (self.m, self.point.n, self.point.v);
        let n_dot_l = n.dot(s.l);
        if !(n_dot_l > T::ZERO) {
            return; // a light behind the surface lights nothing
        }
        let f_att = match (light.attenuation, s.distance) {
            (Some(c), Some(d)) => terms::attenuation(c, d),
            _ => T::ONE,
        };
        let w = weight * f_att;
        if !(w > T::ZERO) {
            return;
        }
        if !visible(s) {
            return;
        }
        let i = i_p * w;
        if self.diffuse {
            out.diffuse += m.kd.hadamard(i) * terms::lambert(n_dot_l);
        }
        if let Some(kind) = self.specular {
            let (cos, delta) = match kind {
                Specular::Phong => terms::phong_cos(n, s.l, v, n_dot_l),
                Specular::Blinn => terms::blinn_cos(n, s.l, v),
            };
            let spec = terms::specular_power(cos, delta, m.shininess);
            if spec > T::ZERO {
                out.specular += m.ks.hadamard(i) * spec;
            }
        }
    }
}
