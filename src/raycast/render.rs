//! Pixels → rays → hits → [`crate::shading::illuminate`].

use std::time::Instant;

use glam::{DMat4, DVec3, Vec3};
use rayon::prelude::*;

use super::accel::{Accel, Hit, PACKET, Ray};
use super::frame::Meshes;
use crate::cache::Slab;
use crate::image::{Aovs, FrameSlices, Image, frame_buffers_beside, split_frame};
use crate::math::{AsV3, Rgb, V3};
use crate::progress::Progress;
use crate::scene::{Scene, Viewer};
use crate::shading::{self, Emitter, Light, LightSample, Material, Plan, SurfacePoint, Terms};

mod refine;
use refine::{F4, HitLanes, Quad, SurfaceHit};

/// The space the reference evaluates in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Space {
    /// View coordinates, as the seed prescribes (the default).
    View,
    /// World coordinates (for checking that the choice of space does not matter: the view
    /// transform is rigid, so every dot product is the same up to rounding).
    World,
}

/// The precision the illumination model is evaluated in (`render --precision`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Precision {
    /// Double precision: the reference.
    F64,
    /// Single precision, as a GPU would: the normal's interpolation and orientation and the
    /// whole equation in f32. The hit point itself is still refined in f64, so that the
    /// difference from `f64` is that of the equation's arithmetic alone.
    F32,
}

/// Which surface the reference shades (`render --truth`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Truth {
    /// The triangles, with their interpolated normals (the reference of the mesh).
    #[default]
    Mesh,
    /// The procedural shapes' true surfaces with their exact normals (no tessellation).
    Analytic,
}

/// The triangle id written for a hit on a true surface (no triangle; `u32::MAX` is reserved
/// for "nothing hit").
pub const ANALYTIC_TRIANGLE: u32 = u32::MAX - 1;

/// Options of one ray-cast render.
#[derive(Clone, Copy, Debug)]
pub struct RayCastOptions {
    /// Also produce the per-term, id, depth and normal buffers.
    pub aovs: bool,
    /// The space to evaluate in.
    pub space: Space,
    /// Show a progress bar on stderr for long renders.
    pub progress: bool,
    /// The illumination model's precision.
    pub precision: Precision,
}

impl Default for RayCastOptions {
    fn default() -> Self {
        RayCastOptions {
            aovs: false,
            space: Space::View,
            progress: false,
            precision: Precision::F64,
        }
    }
}

/// What a render counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counts {
    /// Rays from the eye (spp² per pixel, plus one pixel-centre ray when spp is even and
    /// AOVs are written).
    pub primary_rays: u64,
    /// Rays towards light samples.
    pub shadow_rays: u64,
    /// Calls of the illumination model.
    pub illumination_evaluations: u64,
    /// Triangles in the scene.
    pub triangles: u64,
    /// Zero-area triangles, left out of the BVH (no path shades them).
    pub degenerate_triangles: u64,
    /// Pixels where at least one sample hit a surface.
    pub hit_pixels: u64,
}

impl std::ops::AddAssign for Counts {
    fn add_assign(&mut self, o: Counts) {
        self.primary_rays += o.primary_rays;
        self.shadow_rays += o.shadow_rays;
        self.illumination_evaluations += o.illumination_evaluations;
        self.hit_pixels += o.hit_pixels;
    }
}

/// The result of a render.
pub struct RenderOutput {
    /// `I` per pixel (linear, before tone mapping).
    pub image: Image,
    /// The extra buffers, if asked for.
    pub aovs: Option<Aovs>,
    /// What was counted.
    pub counts: Counts,
    /// The shading plan used.
    pub plan: Plan,
    /// Seconds spent building the BVH (including moving the geometry into the render space).
    pub build_s: f64,
    /// Seconds of `build_s` spent building the BVH itself ([`Accel::build`]).
    pub bvh_build_s: f64,
    /// Seconds spent casting rays and shading.
    pub render_s: f64,
}

/// The scene's geometry, lights and materials in the render space, and the BVH over it
/// (the geometry and BVH: [`FrameGeometry`], which says how they are laid out).
struct Prepared {
    /// Vertex positions, in first-use order of `triangles`.
    positions: Slab<DVec3>,
    /// Vertex normals, same order.
    normals: Slab<DVec3>,
    /// Per BVH slot: its corners, as indices into `positions` / `normals`.
    triangles: Slab<[u32; 3]>,
    /// Per BVH slot: index into `materials`.
    material_of: Slab<u32>,
    /// Triangles in the scene (including degenerate ones, which have no slot).
    triangle_count: usize,
    /// First triangle id of each object (and the total at the end).
    object_start: Vec<u32>,
    materials: Vec<Material<f64>>,
    lights: Vec<Light<f64>>,
    /// The same materials and lights in f32 (for `Precision::F32`).
    materials32: Vec<Material<f32>>,
    lights32: Vec<Light<f32>>,
    /// The lights in each lane of [`F4`] (for shading hits four at a time).
    lights4: Vec<Light<F4>>,
    /// The same in one AVX register a value, made by the first AVX2 shading (an AVX value
    /// cannot be made before the CPU is known to have AVX).
    #[cfg(target_arch = "x86_64")]
    lights_avx: std::sync::OnceLock<Vec<Light<crate::math::avx::D4>>>,
    accel: Accel,
    /// [`Accel::build`]'s own time.
    bvh_build: std::time::Duration,
    /// The true surfaces, with `--truth analytic` (then `accel` is not used).
    analytic: Option<super::analytic::AnalyticScene>,
    eye: DVec3,
    /// `frame_from_view` rotation (identity for view space).
    frame_from_view: DMat4,
    degenerate: u64,
}

fn prepare(
    scene: &Scene,
    space: Space,
    truth: Truth,
    meshes: Meshes,
) -> Result<Prepared, super::analytic::NoAnalyticSurface> {
    let view_from_world = scene.camera.view_from_world();
    let frame_from_world = match space {
        Space::View => view_from_world,
        Space::World => DMat4::IDENTITY,
    };
    let analytic = match truth {
        Truth::Analytic => {
            let mut material_base = Vec::with_capacity(scene.objects.len());
            let mut base = 0u32;
            for o in &scene.objects {
                material_base.push(base);
                base += o.materials.len() as u32;
            }
            Some(super::analytic::AnalyticScene::new(
                scene,
                &frame_from_world,
                &material_base,
            )?)
        }
        Truth::Mesh => None,
    };
    let g = super::frame::frame_geometry(scene, space, &frame_from_world, meshes);
    let materials = scene.all_materials();
    let lights: Vec<Light<f64>> = scene
        .lights
        .iter()
        .map(|l| l.transformed(&frame_from_world))
        .collect();
    Ok(Prepared {
        degenerate: (g.triangle_count - g.accel.len()) as u64,
        positions: g.positions,
        normals: g.normals,
        triangles: g.triangles,
        material_of: g.material_of,
        triangle_count: g.triangle_count,
        object_start: g.object_start,
        materials32: materials.iter().map(|m| m.cast()).collect(),
        lights32: lights.iter().map(|l| l.cast()).collect(),
        lights4: lights.iter().map(Light::splat).collect(),
        #[cfg(target_arch = "x86_64")]
        lights_avx: std::sync::OnceLock::new(),
        materials,
        lights,
        accel: g.accel,
        bvh_build: g.bvh_build,
        analytic,
        eye: frame_from_world.transform_point3(scene.camera.eye),
        frame_from_view: frame_from_world * view_from_world.inverse(),
    })
}

impl Prepared {
    fn object_of(&self, triangle: u32) -> u32 {
        (self.object_start.partition_point(|&s| s <= triangle) - 1) as u32
    }

    /// The closest surface along `eye + t·dir` (unit `dir`), refined to f64.
    #[inline]
    fn trace(&self, dir: DVec3) -> Option<SurfaceHit> {
        if let Some(a) = &self.analytic {
            let h = a.intersect(self.eye, dir, 0.0, f64::INFINITY)?;
            let p = self.eye + dir * h.t;
            return Some(SurfaceHit {
                triangle: ANALYTIC_TRIANGLE,
                object: h.object,
                material: h.material,
                t: h.t,
                p,
                ng: h.n,
                n: h.n,
                // f64 closed forms and a bisected torus: a few ulp of the coordinates
                p_err: p.abs() * (64.0 * f64::EPSILON) + DVec3::splat(f64::MIN_POSITIVE),
            });
        }
        let ray = Ray {
            origin: self.eye.as_vec3(),
            dir: dir.as_vec3(),
        };
        let hit = self.accel.intersect(&ray, f32::INFINITY)?;
        Some(self.refine(dir, hit))
    }

    /// The f64 version of an f32 light sample at point `p` (its light and sample index): the
    /// direction towards it and its distance. `None` for a sample at `p` itself.
    fn sample_f64(&self, s: &LightSample<f32>, p: DVec3) -> Option<LightSample<f64>> {
        let light = &self.lights[s.light];
        let towards = |q: V3<f64>| {
            let to = q.to_dvec3() - p;
            let d = to.length();
            (d > 0.0).then(|| (to / d, Some(d)))
        };
        let (l, distance) = match &light.emitter {
            Emitter::Directional { direction } => (-direction.to_dvec3(), None),
            Emitter::Point { position } | Emitter::Spot { position, .. } => towards(*position)?,
            Emitter::Area { samples } => towards(samples[s.sample])?,
        };
        Some(LightSample {
            light: s.light,
            sample: s.sample,
            l: l.v3(),
            distance,
        })
    }

    /// Whether light sample `s` reaches the hit (a shadow ray, offset off the surface).
    fn visible(&self, h: &SurfaceHit, s: &LightSample<f64>) -> bool {
        let l = DVec3::new(s.l.x, s.l.y, s.l.z);
        // Offset along the geometric normal, towards the light's side, by the rounding bound
        // of the point projected on the normal (pbrt-v4 OffsetRayOrigin). The bound scales
        // with the coordinates, so a scene moved far from the origin gets no acne.
        let d = h.ng.abs().dot(h.p_err);
        let side = if h.ng.dot(l) >= 0.0 { 1.0 } else { -1.0 };
        let origin = h.p + h.ng * (d * side);
        let t_max = match s.distance {
            Some(dist) => ((dist - d) * (1.0 - 1e-4)) as f32,
            None => f32::INFINITY,
        };
        if !(t_max > 0.0) {
            return true;
        }
        if let Some(a) = &self.analytic {
            return a.intersect(origin, l, 0.0, t_max as f64).is_none();
        }
        let ray = Ray {
            origin: origin.as_vec3(),
            dir: l.as_vec3(),
        };
        !self.accel.occluded(&ray, t_max, h.triangle)
    }
}

/// One ray's result: what it hit and the terms of the equation there, in f64.
#[derive(Clone, Copy, Debug, Default)]
pub struct Sample {
    /// Scene-global triangle id.
    pub triangle: u32,
    /// Object index.
    pub object: u32,
    /// Distance from the eye along the unit ray.
    pub t: f64,
    /// The hit point, in the render's space.
    pub p: DVec3,
    /// The oriented unit shading normal, in the render's space.
    pub n: DVec3,
    /// The four terms.
    pub terms: Terms<f64>,
}

/// The reference renderer for one scene: geometry moved to the render space, the BVH, the
/// shading plan. [`Reference::sample`] shades one ray; [`render`] shades every pixel.
pub struct Reference {
    /// The scene's `[render]` settings.
    render: crate::scene::RenderSettings,
    /// The scene's ambient light `I_a`.
    ambient: Rgb<f64>,
    prep: Prepared,
    plan: Plan,
    precision: Precision,
    v_infinite: DVec3,
    grid: crate::scene::camera::PixelGrid,
    /// Seconds spent in [`Reference::new`].
    pub build_s: f64,
}

impl Reference {
    /// Prepares `scene` for ray casting in `space`, shading in f64.
    pub fn new(scene: &Scene, space: Space) -> Self {
        Self::with_precision(scene, space, Precision::F64)
    }

    /// Prepares `scene` for ray casting in `space`, shading in `precision`.
    pub fn with_precision(scene: &Scene, space: Space, precision: Precision) -> Self {
        Self::with_truth(scene, space, precision, Truth::Mesh).expect("a mesh always exists")
    }

    /// [`Reference::with_precision`] on the surface `truth` (an error when a true surface
    /// is asked for a mesh file).
    pub fn with_truth(
        scene: &Scene,
        space: Space,
        precision: Precision,
        truth: Truth,
    ) -> Result<Self, super::analytic::NoAnalyticSurface> {
        Self::with_meshes(scene, space, precision, truth, Meshes::Scene)
    }

    /// [`Reference::with_truth`], the objects' meshes read from `meshes`.
    fn with_meshes(
        scene: &Scene,
        space: Space,
        precision: Precision,
        truth: Truth,
        meshes: Meshes,
    ) -> Result<Self, super::analytic::NoAnalyticSurface> {
        let t0 = Instant::now();
        let prep = prepare(scene, space, truth, meshes)?;
        let v_infinite = prep.frame_from_view.transform_vector3(DVec3::Z).normalize();
        let grid = scene
            .camera
            .pixel_grid(scene.render.width, scene.render.height);
        Ok(Reference {
            render: scene.render,
            ambient: scene.ambient,
            prep,
            plan: scene.plan(),
            precision,
            v_infinite,
            grid,
            build_s: t0.elapsed().as_secs_f64(),
        })
    }

    /// The shading plan in use.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The unit ray direction (render space) through image point `(px, py)` in pixels.
    pub fn ray_dir(&self, px: f64, py: f64) -> DVec3 {
        self.prep
            .frame_from_view
            .transform_vector3(self.grid.view_ray(px, py))
    }

    /// Traces the ray through image point `(px, py)` and shades what it hits; `None` on a
    /// miss. `counts` receives the rays and evaluations spent.
    pub fn sample(&self, px: f64, py: f64, counts: &mut Counts) -> Option<Sample> {
        let dir = self.ray_dir(px, py);
        counts.primary_rays += 1;
        let hit = self.prep.trace(dir)?;
        Some(self.shade(dir, &hit, counts))
    }

    /// [`Reference::sample`] for each image point of `points` (traced together as packets of
    /// neighbouring rays, [`Accel::intersect_packet`]; the results are the same as one by
    /// one), in order, into `out`.
    pub fn sample_many(
        &self,
        points: &[(f64, f64)],
        counts: &mut Counts,
        out: &mut Vec<Option<Sample>>,
    ) {
        out.clear();
        if self.prep.analytic.is_some() {
            // true surfaces are intersected one ray at a time
            out.extend(points.iter().map(|&(x, y)| self.sample(x, y, counts)));
            return;
        }
        let origin = self.prep.eye.as_vec3();
        let (mut dirs, mut f32_dirs) = ([DVec3::ZERO; PACKET], [Vec3::ZERO; PACKET]);
        for chunk in points.chunks(PACKET) {
            let dirs = &mut dirs[..chunk.len()];
            for ((d, f), &(x, y)) in dirs.iter_mut().zip(&mut f32_dirs).zip(chunk) {
                *d = self.ray_dir(x, y);
                *f = d.as_vec3();
            }
            let hits =
                self.prep
                    .accel
                    .intersect_packet(origin, &f32_dirs[..chunk.len()], f32::INFINITY);
            counts.primary_rays += chunk.len() as u64;
            self.shade_hits(dirs, &hits, counts, out);
        }
    }

    crate::simd::fast_path! {
        /// Traces the pixels `xs × ys` of the band `out` (`ys` from the band's first row)
        /// and writes each one as `pixels` says.
        fn tile(
            &self,
            xs: std::ops::Range<u32>,
            ys: std::ops::Range<u32>,
            pixels: &PixelRule,
            buf: &mut TileBuffers,
            out: &mut FrameSlices<'_>,
            counts: &mut Counts,
        ) -> () = tile_here, tile_avx2
    }

    /// [`Self::tile`], inlined into its two copies: the per-pixel loop runs in the AVX2
    /// copy too (no closures in it: a closure is compiled without the copy's features).
    #[inline(always)]
    fn tile_here(
        &self,
        xs: std::ops::Range<u32>,
        ys: std::ops::Range<u32>,
        pixels: &PixelRule,
        buf: &mut TileBuffers,
        out: &mut FrameSlices<'_>,
        counts: &mut Counts,
    ) {
        let n = pixels.spp;
        let (w, y0) = (self.render.width as usize, ys.start);
        tile_points(&mut buf.points, xs.clone(), ys.clone(), n);
        self.sample_many(&buf.points, counts, &mut buf.samples);
        let mut next = 0;
        for y in ys {
            for x in xs.clone() {
                let xi = (y - y0) as usize * w + x as usize;
                let cell = &buf.samples[next..next + (n * n) as usize];
                next += cell.len();
                self.resolve_pixel(x, y, cell, pixels, out, xi, counts);
            }
        }
    }

    /// Pixel `xi` of `out` (image pixel `(x, y)`) from its `spp × spp` samples `cell`, row by
    /// row: the terms' mean, misses counting as background; with AOVs, the centre sample's
    /// ids, depth and normal (an extra centre ray for an even `spp`).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn resolve_pixel(
        &self,
        x: u32,
        y: u32,
        cell: &[Option<Sample>],
        pixels: &PixelRule,
        out: &mut FrameSlices<'_>,
        xi: usize,
        counts: &mut Counts,
    ) {
        let n = pixels.spp;
        let mut terms = Terms::zero();
        let mut bg = Rgb::zero();
        let mut any_hit = false;
        for s in cell {
            match s {
                Some(s) => {
                    any_hit = true;
                    terms.add_scaled(&s.terms, pixels.weight);
                }
                None => bg += pixels.background * pixels.weight,
            }
        }
        if any_hit {
            counts.hit_pixels += 1;
        }
        out.beauty[xi] = to_f32(terms.total() + bg);
        if !pixels.aovs {
            return;
        }
        let centre = match pixels.centre_sample {
            Some((i, j)) => cell[(j * n + i) as usize],
            None => {
                // even spp: the ids, depth and normal come from one extra pixel-centre ray
                counts.primary_rays += 1;
                self.sample(x as f64 + 0.5, y as f64 + 0.5, &mut Counts::default())
            }
        };
        let parts = [
            terms.emissive,
            terms.ambient,
            terms.diffuse,
            terms.specular,
            bg,
        ];
        for (k, t) in parts.into_iter().enumerate() {
            out.terms[k][xi] = to_f32(t);
        }
        if let Some(s) = centre {
            out.id[xi] = s.triangle;
            out.obj[xi] = s.object;
            out.depth[xi] = s.t as f32;
            out.normal[xi] = [s.n.x as f32, s.n.y as f32, s.n.z as f32];
        }
    }

    crate::simd::fast_path! {
        /// Refines and shades each primary ray's hit of one packet, in order, into `out`.
        fn shade_hits(
            &self,
            dirs: &[DVec3],
            hits: &[Option<Hit>; PACKET],
            counts: &mut Counts,
            out: &mut Vec<Option<Sample>>,
        ) -> () = shade_hits_here::<F4, crate::math::avx::D4>, shade_hits_avx2
    }

    #[inline(always)]
    fn shade_hits_here<L: Quad>(
        &self,
        dirs: &[DVec3],
        hits: &[Option<Hit>; PACKET],
        counts: &mut Counts,
        out: &mut Vec<Option<Sample>>,
    ) {
        if self.precision != Precision::F64 {
            for (dir, hit) in dirs.iter().zip(hits) {
                out.push(hit.map(|h| self.shade(*dir, &self.prep.refine(*dir, h), counts)));
            }
            return;
        }
        // the hits four at a time, refined and shaded side by side, in the order they came
        let mut found = [0usize; PACKET];
        let mut k = 0;
        for (i, hit) in hits[..dirs.len()].iter().enumerate() {
            found[k] = i;
            k += hit.is_some() as usize;
        }
        // written in place: a packet's samples (16 × 184 bytes) are not copied again
        let base = out.len();
        out.resize(base + dirs.len(), None);
        let samples = &mut out[base..];
        let lights = L::lights(&self.prep);
        for group in found[..k].chunks(4) {
            // lanes past the group's end repeat its first hit (computed, then dropped)
            let ray: [usize; 4] =
                std::array::from_fn(|j| group[if j < group.len() { j } else { 0 }]);
            let ray_dirs = ray.map(|i| dirs[i]);
            let h = self
                .prep
                .refine_lanes(&ray_dirs, &ray.map(|i| hits[i].unwrap_or_default()));
            let shaded = self.shade_lanes(&ray_dirs, &h, group.len(), &lights, counts);
            for (j, &i) in group.iter().enumerate() {
                samples[i] = Some(shaded[j]);
            }
        }
    }

    /// Shades the first `live` of four refined hits `h` of the primary rays `dirs` side by
    /// side in f64 lanes: sample `j` has the bits [`Reference::shade`] gives hit `j` alone
    /// (lanes from `live` on are neither traced nor returned).
    #[inline(always)]
    fn shade_lanes<'a, L: Quad>(
        &self,
        dirs: &[DVec3; 4],
        h: &'a HitLanes<L>,
        live: usize,
        lights: &[Light<L>],
        counts: &mut Counts,
    ) -> [Sample; 4] {
        let rs = &self.render;
        let dir = refine::gather(dirs, &[0, 1, 2, 3]);
        // -n where the surface is seen from behind and lit on both sides
        let front = h.ng.dot(-dir).ge(L::ZERO);
        let n = if rs.two_sided {
            V3::select(front, h.n, -h.n)
        } else {
            h.n
        };
        let v = match rs.viewer {
            Viewer::Local => -dir,
            Viewer::Infinite => refine::splat(self.v_infinite),
        };
        let point = SurfacePoint { p: h.p, n, v };
        let materials = &self.prep.materials;
        let mi = h.material;
        let m: Material<L> = lane_material(&mi.map(|x| &materials[x as usize]));
        counts.illumination_evaluations += live as u64;
        let mut visible = ShadowLanes {
            prep: &self.prep,
            hits: h,
            live,
            shadows: rs.shadows,
            rays: 0,
        };
        let terms = shading::illuminate_lanes_with(
            &self.plan,
            &m,
            &point,
            Rgb::new(
                L::splat(self.ambient.r),
                L::splat(self.ambient.g),
                L::splat(self.ambient.b),
            ),
            lights,
            &mut visible,
        );
        counts.shadow_rays += visible.rays;
        let mut out = [Sample::default(); 4];
        let (t, p, nn) = (h.t.to_array(), refine::arrays(h.p), refine::arrays(n));
        // (calls, not `.map`: a closure or `array::map` would compile the stores without AVX)
        let (e, a) = (rgb_arrays(terms.emissive), rgb_arrays(terms.ambient));
        let (d, sp) = (rgb_arrays(terms.diffuse), rgb_arrays(terms.specular));
        for j in 0..live {
            out[j] = Sample {
                triangle: h.triangle[j],
                object: h.object[j],
                t: t[j],
                p: DVec3::new(p[0][j], p[1][j], p[2][j]),
                n: DVec3::new(nn[0][j], nn[1][j], nn[2][j]),
                terms: Terms {
                    emissive: Rgb::new(e[0][j], e[1][j], e[2][j]),
                    ambient: Rgb::new(a[0][j], a[1][j], a[2][j]),
                    diffuse: Rgb::new(d[0][j], d[1][j], d[2][j]),
                    specular: Rgb::new(sp[0][j], sp[1][j], sp[2][j]),
                },
            };
        }
        out
    }

    /// Shades the refined hit of the primary ray along `dir`.
    #[inline(always)]
    fn shade(&self, dir: DVec3, hit: &SurfaceHit, counts: &mut Counts) -> Sample {
        let rs = &self.render;
        let front = hit.ng.dot(-dir) >= 0.0;
        let n = shading::orient_normal(hit.n.v3(), front, rs.two_sided);
        let v = match rs.viewer {
            Viewer::Local => (-dir).v3(),
            Viewer::Infinite => self.v_infinite.v3(),
        };
        let point = SurfacePoint {
            p: hit.p.v3(),
            n,
            v,
        };
        let mi = hit.material as usize;
        counts.illumination_evaluations += 1;
        let mut shadow_rays = 0u64;
        let mut visible = |s: &LightSample<f64>| {
            if rs.shadows {
                shadow_rays += 1;
                self.prep.visible(hit, s)
            } else {
                true
            }
        };
        let (terms, n) = match self.precision {
            Precision::F64 => (
                shading::illuminate(
                    &self.plan,
                    &self.prep.materials[mi],
                    &point,
                    self.ambient,
                    &self.prep.lights,
                    &mut visible,
                ),
                n,
            ),
            Precision::F32 => {
                let v32 = |x: V3<f64>| V3::<f32>::from_f64(x.to_dvec3());
                // the interpolated normal renormalized in f32, as a GPU would
                let n32 = v32(hit.n.v3()).try_normalize().unwrap_or(v32(hit.ng.v3()));
                let point32 = SurfacePoint {
                    p: v32(point.p),
                    n: shading::orient_normal(n32, front, rs.two_sided),
                    v: v32(point.v),
                };
                let a = self.ambient;
                let t = shading::illuminate(
                    &self.plan,
                    &self.prep.materials32[mi],
                    &point32,
                    Rgb::new(a.r as f32, a.g as f32, a.b as f32),
                    &self.prep.lights32,
                    // shadow rays from the f64 sample: the same rays as the f64 reference, so
                    // shadows do not change with the equation's precision
                    &mut |s: &LightSample<f32>| match self.prep.sample_f64(s, hit.p) {
                        Some(s64) => visible(&s64),
                        None => true,
                    },
                );
                let up = |c: Rgb<f32>| Rgb::new(c.r as f64, c.g as f64, c.b as f64);
                let terms = Terms {
                    emissive: up(t.emissive),
                    ambient: up(t.ambient),
                    diffuse: up(t.diffuse),
                    specular: up(t.specular),
                };
                (terms, V3::from_f64(point32.n.to_dvec3()))
            }
        };
        counts.shadow_rays += shadow_rays;
        Sample {
            triangle: hit.triangle,
            object: hit.object,
            t: hit.t,
            p: hit.p,
            n: DVec3::new(n.x, n.y, n.z),
            terms,
        }
    }
}

/// The channels of `c` as arrays.
#[inline(always)]
fn rgb_arrays<L: Quad>(c: Rgb<L>) -> [[f64; 4]; 3] {
    [c.r.to_array(), c.g.to_array(), c.b.to_array()]
}

/// Lane `j` with material `ms[j]` (splatted when all are one).
#[inline(always)]
fn lane_material<L: Quad>(ms: &[&Material<f64>; 4]) -> Material<L> {
    let mut f = [[0.0; 4]; 13];
    for j in 0..4 {
        let m = ms[j];
        let v = [
            m.ke.r,
            m.ke.g,
            m.ke.b,
            m.ka.r,
            m.ka.g,
            m.ka.b,
            m.kd.r,
            m.kd.g,
            m.kd.b,
            m.ks.r,
            m.ks.g,
            m.ks.b,
            m.shininess,
        ];
        for k in 0..13 {
            f[k][j] = v[k];
        }
    }
    let l = [
        L::from_array(f[0]),
        L::from_array(f[1]),
        L::from_array(f[2]),
        L::from_array(f[3]),
        L::from_array(f[4]),
        L::from_array(f[5]),
        L::from_array(f[6]),
        L::from_array(f[7]),
        L::from_array(f[8]),
        L::from_array(f[9]),
        L::from_array(f[10]),
        L::from_array(f[11]),
        L::from_array(f[12]),
    ];
    Material {
        ke: Rgb::new(l[0], l[1], l[2]),
        ka: Rgb::new(l[3], l[4], l[5]),
        kd: Rgb::new(l[6], l[7], l[8]),
        ks: Rgb::new(l[9], l[10], l[11]),
        shininess: l[12],
    }
}

/// How [`Reference::tile`] makes a pixel of its samples.
struct PixelRule {
    /// Samples per pixel side.
    spp: u32,
    /// Each sample's weight, `1/spp²`.
    weight: f64,
    /// What a miss contributes (times `weight`).
    background: Rgb<f64>,
    /// The sample at the pixel's centre `(i, j)`, for an odd `spp`.
    centre_sample: Option<(u32, u32)>,
    /// The terms, ids, depth and normal are written too.
    aovs: bool,
}

/// A band's scratch space for [`Reference::tile`], reused from tile to tile.
#[derive(Default)]
struct TileBuffers {
    points: Vec<(f64, f64)>,
    samples: Vec<Option<Sample>>,
}

/// An f64 colour as the image's f32 (each channel rounded to nearest).
#[inline(always)]
fn to_f32(c: Rgb<f64>) -> [f32; 3] {
    [c.r as f32, c.g as f32, c.b as f32]
}

/// The sample points of the pixels `xs × ys`, row by row, pixel by pixel, each pixel's
/// `n × n` cell centres `(x + (i + ½)/n, y + (j + ½)/n)` row by row, into `points`.
fn tile_points(
    points: &mut Vec<(f64, f64)>,
    xs: std::ops::Range<u32>,
    ys: std::ops::Range<u32>,
    n: u32,
) {
    points.clear();
    for y in ys {
        for px in xs.clone() {
            for j in 0..n {
                for i in 0..n {
                    let sx = px as f64 + (i as f64 + 0.5) / n as f64;
                    let sy = y as f64 + (j as f64 + 0.5) / n as f64;
                    points.push((sx, sy));
                }
            }
        }
    }
}

/// Rows traced together by [`render`]: its packets are tiles `BAND` rows tall.
const BAND: u32 = 4;

/// Renders the reference image of `scene`: `spp × spp` samples per pixel at the cell
/// centres `(x + (i + ½)/spp, y + (j + ½)/spp)`, their terms averaged (misses count as
/// background). Every pixel is a pure function of its coordinates, so the result is
/// bit-identical for any number of threads.
pub fn render(scene: &Scene, opt: &RayCastOptions) -> RenderOutput {
    render_truth(scene, opt, Truth::Mesh).expect("a mesh always exists")
}

/// [`render`] on the surface `truth`: with [`Truth::Analytic`] every object must be a
/// procedural shape (the error names the first that is not). Triangle ids are
/// [`ANALYTIC_TRIANGLE`] on true surfaces.
pub fn render_truth(
    scene: &Scene,
    opt: &RayCastOptions,
    truth: Truth,
) -> Result<RenderOutput, super::analytic::NoAnalyticSurface> {
    let frame = prepare_frame(scene, opt, truth, Meshes::Scene)?;
    Ok(trace_frame(frame, opt))
}

/// [`render_truth`], releasing every object's mesh ([`Scene::release_meshes`]): they are
/// taken from the scene and dropped once the reference has its own copy of them, before the
/// BVH is built (where the memory peaks), so that from then on that copy is the only one
/// held. The scene keeps everything else (camera, lights, materials, settings, names).
pub fn render_truth_releasing_meshes(
    scene: &mut Scene,
    opt: &RayCastOptions,
    truth: Truth,
) -> Result<RenderOutput, super::analytic::NoAnalyticSurface> {
    // taken before the preparation, so that they are dropped before the BVH build
    let meshes = Meshes::Taken(scene.take_meshes());
    let frame = prepare_frame(scene, opt, truth, meshes)?;
    Ok(trace_frame(frame, opt))
}

/// A frame ready to trace: the reference and its (prefaulted) buffers.
struct PreparedFrame {
    reference: Reference,
    image: Image,
    aovs: Option<Aovs>,
    /// The preparation and the frame's buffers, whichever took longer.
    build_s: f64,
}

fn prepare_frame(
    scene: &Scene,
    opt: &RayCastOptions,
    truth: Truth,
    meshes: Meshes,
) -> Result<PreparedFrame, super::analytic::NoAnalyticSurface> {
    let t0 = Instant::now();
    let (w, h) = (scene.render.width, scene.render.height);
    let (reference, image, aovs) = frame_buffers_beside(w, h, opt.aovs, || {
        Reference::with_meshes(scene, opt.space, opt.precision, truth, meshes)
    });
    Ok(PreparedFrame {
        reference: reference?,
        image,
        aovs,
        build_s: t0.elapsed().as_secs_f64(),
    })
}

/// Traces and shades every pixel of a prepared frame.
fn trace_frame(frame: PreparedFrame, opt: &RayCastOptions) -> RenderOutput {
    let PreparedFrame {
        reference,
        mut image,
        mut aovs,
        build_s,
    } = frame;
    let rs = &reference.render;
    let (w, h) = (rs.width, rs.height);
    let t1 = Instant::now();
    let n = rs.spp;
    let inv_count = 1.0 / (n * n) as f64;
    let background = Rgb::<f64>::from_array(rs.background);
    let centre_sample = (n % 2 == 1).then_some(((n - 1) / 2, (n - 1) / 2));
    let progress = Progress::new(h as u64, "ray casting", opt.progress);

    // bands of BAND rows, so that a packet is a tile of neighbouring rays (BAND tall, `group`
    // pixels wide) rather than a strip along one row: a tile's rays part ways in the tree
    // later. Which rays share a packet changes no hit (ties go to the smaller id).
    let rows = split_frame(&mut image, aovs.as_mut(), (w * BAND) as usize);
    // pixel columns per packet tile: all their samples traced together (at least one)
    let group = (PACKET / (n * n * BAND) as usize).max(1) as u32;
    let pixels = PixelRule {
        spp: n,
        weight: inv_count,
        background,
        centre_sample,
        aovs: opt.aovs,
    };
    let band = |mut out: FrameSlices| -> Counts {
        let y0 = out.index as u32 * BAND;
        let band_rows = (out.beauty.len() / w as usize) as u32;
        let mut counts = Counts::default();
        let mut tile = TileBuffers::default();
        for x0 in (0..w).step_by(group as usize) {
            let xs = x0..(x0 + group).min(w);
            let ys = y0..y0 + band_rows;
            reference.tile(xs, ys, &pixels, &mut tile, &mut out, &mut counts);
        }
        progress.inc(band_rows as u64);
        counts
    };

    let mut counts = rows
        .into_par_iter()
        .map(band)
        .reduce(Counts::default, |mut a, b| {
            a += b;
            a
        });
    progress.finish();
    let prep = &reference.prep;
    counts.triangles = prep.triangle_count as u64;
    counts.degenerate_triangles = prep.degenerate;
    RenderOutput {
        image,
        aovs,
        counts,
        plan: reference.plan.clone(),
        build_s,
        bvh_build_s: prep.bvh_build.as_secs_f64(),
        render_s: t1.elapsed().as_secs_f64(),
    }
}

/// The shadow rays of four hits side by side ([`Reference::shade_lanes`]): a lane asked for
/// traces its own ray from its hit to the sample, as [`Reference::shade`] does for one hit
/// (lanes from `live` on are never traced). A type, not a closure, so that its lane reads
/// are compiled inside the AVX2 copy that calls it ([`shading::Visibility`],
/// [`shading::illuminate_lanes_with`]).
struct ShadowLanes<'a, L: Quad> {
    prep: &'a Prepared,
    hits: &'a HitLanes<L>,
    live: usize,
    shadows: bool,
    /// The shadow rays traced.
    rays: u64,
}

impl<L: Quad> shading::Visibility<L> for ShadowLanes<'_, L> {
    #[inline(always)]
    fn reaching(&mut self, s: &LightSample<L>, lanes: L::Mask) -> L::Mask {
        if !self.shadows {
            return lanes;
        }
        let (x, y, z) = (s.l.x.to_array(), s.l.y.to_array(), s.l.z.to_array());
        let distance = match s.distance {
            Some(d) => Some(d.to_array()),
            None => None,
        };
        let mut reach = [false; 4];
        for (j, r) in reach.iter_mut().enumerate().take(self.live) {
            if !L::mask_get(lanes, j) {
                continue;
            }
            self.rays += 1;
            let one = LightSample {
                light: s.light,
                sample: s.sample,
                l: V3::new(x[j], y[j], z[j]),
                distance: match distance {
                    Some(d) => Some(d[j]),
                    None => None,
                },
            };
            *r = self.prep.visible(&self.hits.lane(j), &one);
        }
        L::mask_from(reach)
    }
}
