//! Light sources as the illumination model sees them: positions and directions in one space.
//!
//! The scene holds its lights in world space as `Light<f64>`; each renderer moves them to
//! view space ([`Light::transformed`]) and to its own precision ([`Light::cast`]) once per
//! render, never per pixel.

use glam::DMat4;

use crate::math::{Lane, Lanes, Real, Rgb, V3};

/// The empirical attenuation coefficients `(c1, c2, c3)`:
/// `f_att = min(1, 1/(c1 + c2·d + c3·d²))`.
pub type Attenuation<T> = [T; 3];

/// One light of the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Light<T> {
    /// `I_p`: the light's intensity (an area light spreads it over its samples).
    pub intensity: Rgb<T>,
    /// `None`: `f_att = 1` (always `None` for directional lights).
    pub attenuation: Option<Attenuation<T>>,
    /// Where the light is and how it emits.
    pub emitter: Emitter<T>,
}

/// The geometric part of a light.
#[derive(Clone, Debug, PartialEq)]
pub enum Emitter<T> {
    /// An isotropic point at `position`.
    Point {
        /// Position.
        position: V3<T>,
    },
    /// A light at infinity; `direction` (unit) is the way the light travels, so `L = −direction`.
    Directional {
        /// Unit direction of travel.
        direction: V3<T>,
    },
    /// A point emitting into a cone around `axis` (unit, the way the light travels).
    Spot {
        /// Position.
        position: V3<T>,
        /// Unit cone axis.
        axis: V3<T>,
        /// `cos(cutoff)`: directions with `axis·(−L)` below it get nothing.
        cos_cutoff: T,
        /// Falloff exponent inside the cone (0 = hard edge).
        exponent: T,
    },
    /// A rectangle `centre + s·u + t·v`, `s, t ∈ [−½, ½]`, approximated by a fixed grid of
    /// isotropic point samples at the cell centres, each carrying `intensity / count`.
    Area {
        /// Sample positions, row by row (`t` outer, `s` inner).
        samples: Vec<V3<T>>,
    },
}

/// One point-like sample of a light, as seen from a surface point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample<T> {
    /// Index of the light in the scene's list.
    pub light: usize,
    /// Index of the sample within the light (0 for all but area lights).
    pub sample: usize,
    /// Unit vector from the surface point towards the sample.
    pub l: V3<T>,
    /// Distance to the sample; `None` for a directional light.
    pub distance: Option<T>,
}

impl<T: Real, const N: usize> LightSample<Lanes<T, N>> {
    /// Lane `j`'s sample.
    #[inline(always)]
    pub fn lane(&self, j: usize) -> LightSample<T> {
        LightSample {
            light: self.light,
            sample: self.sample,
            l: self.l.lane(j),
            distance: self.distance.map(|d| d.lane(j)),
        }
    }
}

impl Light<f64> {
    /// A rectangular area light from its centre, full edge vectors and sample grid.
    ///
    /// Sample `(i, j)` sits at `centre + ((i + ½)/nu − ½)·u + ((j + ½)/nv − ½)·v`.
    pub fn area(
        centre: glam::DVec3,
        u: glam::DVec3,
        v: glam::DVec3,
        grid: [u32; 2],
        intensity: Rgb<f64>,
        attenuation: Option<Attenuation<f64>>,
    ) -> Self {
        let [nu, nv] = grid;
        let mut samples = Vec::with_capacity((nu * nv) as usize);
        for j in 0..nv {
            for i in 0..nu {
                let s = (i as f64 + 0.5) / nu as f64 - 0.5;
                let t = (j as f64 + 0.5) / nv as f64 - 0.5;
                samples.push(V3::from_f64(centre + u * s + v * t));
            }
        }
        Light {
            intensity,
            attenuation,
            emitter: Emitter::Area { samples },
        }
    }

    /// The same light with positions mapped by the affine `m` and directions by its linear
    /// part (renormalized). Used with the rigid `view_from_world`.
    pub fn transformed(&self, m: &DMat4) -> Self {
        self.map(
            |x| V3::from_f64(m.transform_point3(x.to_dvec3())),
            |x| V3::from_f64(m.transform_vector3(x.to_dvec3()).normalize_or_zero()),
            |x| x,
        )
    }

    /// The same light in another precision.
    pub fn cast<T: Real>(&self) -> Light<T> {
        let v = |x: V3<f64>| V3::<T>::from_f64(x.to_dvec3());
        self.map(v, v, T::from_f64)
    }
}

impl<T: Copy> Light<T> {
    /// Every position through `pos`, every direction through `dir`, every scalar through
    /// `scalar` (the one walk over the variants that [`Light::transformed`] and
    /// [`Light::cast`] share).
    fn map<U>(
        &self,
        pos: impl Fn(V3<T>) -> V3<U>,
        dir: impl Fn(V3<T>) -> V3<U>,
        scalar: impl Fn(T) -> U,
    ) -> Light<U> {
        let emitter = match &self.emitter {
            Emitter::Point { position } => Emitter::Point {
                position: pos(*position),
            },
            Emitter::Directional { direction } => Emitter::Directional {
                direction: dir(*direction),
            },
            Emitter::Spot {
                position,
                axis,
                cos_cutoff,
                exponent,
            } => Emitter::Spot {
                position: pos(*position),
                axis: dir(*axis),
                cos_cutoff: scalar(*cos_cutoff),
                exponent: scalar(*exponent),
            },
            Emitter::Area { samples } => Emitter::Area {
                samples: samples.iter().map(|s| pos(*s)).collect(),
            },
        };
        let i = self.intensity;
        Light {
            intensity: Rgb {
                r: scalar(i.r),
                g: scalar(i.g),
                b: scalar(i.b),
            },
            attenuation: self.attenuation.map(|c| c.map(&scalar)),
            emitter,
        }
    }
}

impl<T: Real> Light<T> {
    /// The same light in every lane of `N` (for [`super::illuminate_lanes`]).
    pub fn splat<const N: usize>(&self) -> Light<Lanes<T, N>> {
        self.splat_lane()
    }
    /// The same light in every lane of `L` (any lane type of `T`).
    pub fn splat_lane<L: Lane<Scalar = T>>(&self) -> Light<L> {
        let v = |x: V3<T>| V3::new(L::splat(x.x), L::splat(x.y), L::splat(x.z));
        self.map(v, v, L::splat)
    }
}

impl<T> Light<T> {
    /// Number of point-like samples (1 except for area lights).
    pub fn sample_count(&self) -> usize {
        match &self.emitter {
            Emitter::Area { samples } => samples.len(),
            _ => 1,
        }
    }

    /// The light's kind, as spelled in the scene file.
    pub fn kind_name(&self) -> &'static str {
        match self.emitter {
            Emitter::Point { .. } => "point",
            Emitter::Directional { .. } => "directional",
            Emitter::Spot { .. } => "spot",
            Emitter::Area { .. } => "area",
        }
    }

    /// True for lights with a position (all but directional): they need the distance `d`.
    pub fn is_positional(&self) -> bool {
        !matches!(self.emitter, Emitter::Directional { .. })
    }
}
