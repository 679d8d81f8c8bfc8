//! The rasterizer: flat, Gouraud and Phong shading (the seed's "Shading" to "Phong
//! shading"), rasterized as a GPU does it, through the same [`crate::shading::illuminate`] as
//! the reference, in `f32`.
//!
//! Pipeline: vertices to view space (`M = View·Model`, normals by the cofactor matrix, as in
//! the reference) and clip space (gluPerspective with `camera.near`/`far`); clipping and
//! fixed-point setup ([`setup`]); triangles binned into horizontal bands of [`BAND`] rows
//! (set up once to bin them, and again in each band they reach, so no piece is stored);
//! per band (in parallel) a visibility pass — edge functions with the top-left rule at pixel
//! centres, each row's covered run solved exactly in integers rather than tested pixel by
//! pixel ([`Spans`]), a less-than depth test on −1/w (a "w-buffer": unlike NDC z its f32
//! precision does not depend on the near plane) eight pixels at a time ([`depth_run`]) with
//! ties to the smaller triangle id — then
//! a resolve pass that shades each pixel's visible triangle once (deferred shading: no
//! evaluation is spent on hidden fragments). No back-face culling: `render.two_sided`
//! decides how back faces are lit, as in the reference.
//!
//! Every pixel depends only on the set of triangles covering it, never on the order they
//! arrive in or on the thread count: the image is bit-identical for any number of threads.

mod boxes;
mod isa;
mod runs;
pub mod setup;

use std::time::Instant;

use glam::DVec4;
use rayon::prelude::*;

use crate::image::{Aovs, FrameSlices, Image, frame_buffers_beside, split_frame};
use crate::math::{Lane, Lanes, Rgb, V3};
use crate::progress::Progress;
use crate::scene::{FlatAt, Interpolation, Scene, ShadingMode, Viewer};
use crate::shading::{self, Light, LightSample, Material, Plan, SurfacePoint, Terms};
use setup::{Screen, Setup, SetupCounts, edge, is_top_left};

/// Rows per band: the unit of binning and of parallel work (a band's depth and id buffers,
/// 1920 × 32 × 8 bytes, stay in the L2 cache).
pub const BAND: u32 = 32;

/// Pixels depth-tested, or given their interpolation weights, side by side (8 f32 lanes:
/// one AVX2 register).
const LANES: usize = 8;

/// How many triangles ahead a band's setup asks for their data (a memory latency, ~100 ns,
/// over a setup's ~30 ns).
const PREFETCH_AHEAD: usize = 8;

/// The resolve's prefetch step in pixels ([`BandContext::prefetch_ahead`]).
const RESOLVE_AHEAD: usize = 4;

/// The size past which the resolve's data are taken to miss the cache (a core's L2 is
/// 0.5–1 MiB on current x86 CPUs).
const FAR_BYTES: usize = 1 << 20;

/// The widest bounding box, in pixels, whose rows [`Spans`] test centre by centre.
const NARROW: usize = 8;

/// [`LANES`] f32 values side by side: Phong's per-pixel model is evaluated 8 pixels at a
/// time.
type F8 = Lanes<f32, LANES>;

/// Options of one rasterized frame.
#[derive(Clone, Copy, Debug)]
pub struct RasterOptions {
    /// Flat, Gouraud or Phong.
    pub shading: ShadingMode,
    /// Perspective-correct or screen-linear interpolation of every attribute.
    pub interpolation: Interpolation,
    /// Also produce the per-term, id, depth and normal buffers.
    pub aovs: bool,
    /// Show a progress bar on stderr for long frames.
    pub progress: bool,
}

impl RasterOptions {
    /// The scene's own `render.shading` and `render.interpolation`, no AOVs.
    pub fn of(scene: &Scene) -> Self {
        RasterOptions {
            shading: scene.render.shading,
            interpolation: scene.render.interpolation,
            aovs: false,
            progress: false,
        }
    }
}

/// What a frame counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RasterCounts {
    /// Triangles in the scene.
    pub triangles: u64,
    /// Triangles cut by the near, far or guard-band planes (drawn in pieces).
    pub clipped_triangles: u64,
    /// Triangles outside the view volume or off the pixel grid (nothing to draw).
    pub culled_triangles: u64,
    /// Triangles of zero area in 3D or on the sub-pixel grid (no path shades them).
    pub degenerate_triangles: u64,
    /// Screen pieces rasterized (one per drawn triangle, more for clipped ones).
    pub pieces: u64,
    /// Triangles drawn: those with at least one piece on the pixel grid (what flat shading
    /// evaluates).
    pub drawn_triangles: u64,
    /// Distinct vertices of the drawn triangles (what Gouraud shading evaluates, once per
    /// side needed).
    pub drawn_vertices: u64,
    /// Pixel centres inside a piece (before the depth test).
    pub fragments: u64,
    /// Pixels with a visible surface (each shaded once).
    pub covered_pixels: u64,
    /// Calls of the illumination model: flat, triangles shaded; Gouraud, vertices lit (a
    /// vertex of both front- and back-facing triangles with `two_sided` is lit twice);
    /// Phong, visible fragments.
    pub illumination_evaluations: u64,
}

/// The result of a frame (the same buffers as the reference's).
pub struct RasterOutput {
    /// `I` per pixel (linear, before tone mapping).
    pub image: Image,
    /// The extra buffers, if asked for.
    pub aovs: Option<Aovs>,
    /// What was counted.
    pub counts: RasterCounts,
    /// The shading plan used.
    pub plan: Plan,
    /// Seconds moving geometry to view and clip space.
    pub build_s: f64,
    /// Seconds lighting, setting up, rasterizing and shading.
    pub render_s: f64,
}

/// The scene in view space, f32 for shading, f64 clip coordinates for setup.
pub(crate) struct Prepared {
    /// View-space vertex positions.
    pub(crate) pos: Vec<V3<f32>>,
    /// View-space unit vertex normals.
    pub(crate) nrm: Vec<V3<f32>>,
    /// Clip-space vertex positions.
    pub(crate) clip: Vec<DVec4>,
    pub(crate) triangles: Vec<[u32; 3]>,
    /// Per triangle: index into `materials`.
    pub(crate) material_of: Vec<u32>,
    /// Per triangle: the unit geometric normal (view space, from the winding).
    pub(crate) face: Vec<V3<f32>>,
    /// Per triangle: seen from its front (winding counter-clockwise towards the eye).
    pub(crate) front: Vec<bool>,
    /// Per triangle: non-zero area in 3D.
    pub(crate) valid: Vec<bool>,
    pub(crate) object_start: Vec<u32>,
    pub(crate) materials: Vec<Material<f32>>,
    pub(crate) lights: Vec<Light<f32>>,
}

pub(crate) fn prepare(scene: &Scene) -> Prepared {
    let view = scene.camera.view_from_world();
    let aspect = scene.render.width as f64 / scene.render.height as f64;
    let proj = scene.camera.clip_from_view(aspect);
    let mut p = Prepared {
        pos: Vec::new(),
        nrm: Vec::new(),
        clip: Vec::new(),
        triangles: Vec::new(),
        material_of: Vec::new(),
        face: Vec::new(),
        front: Vec::new(),
        valid: Vec::new(),
        object_start: Vec::new(),
        materials: Vec::new(),
        lights: scene
            .lights
            .iter()
            .map(|l| l.transformed(&view).cast::<f32>())
            .collect(),
    };
    for o in &scene.objects {
        let m = o.mesh_in(&view);
        let base = p.pos.len() as u32;
        let mat_base = p.materials.len() as u32;
        p.object_start.push(p.triangles.len() as u32);
        p.pos.extend(m.positions.iter().map(|&x| V3::from_f64(x)));
        p.nrm.extend(m.normals.iter().map(|&x| V3::from_f64(x)));
        p.clip
            .extend(m.positions.iter().map(|&x| proj * x.extend(1.0)));
        for (t, tri) in m.triangles.iter().enumerate() {
            let [a, b, c] = m.corners(t);
            let ng = (b - a).cross(c - a);
            p.valid.push(ng.length_squared() > 0.0 && ng.is_finite());
            let unit = ng.normalize_or_zero();
            p.face.push(V3::from_f64(unit));
            // the eye is the origin: the side of the plane it is on
            p.front.push(unit.dot(-a) >= 0.0);
            p.triangles.push(tri.map(|i| i + base));
        }
        p.material_of
            .extend(m.material_ids.iter().map(|&i| i + mat_base));
        p.materials
            .extend(o.materials.iter().map(|m| m.cast::<f32>()));
    }
    p.object_start.push(p.triangles.len() as u32);
    p
}

impl Prepared {
    pub(crate) fn object_of(&self, triangle: u32) -> u32 {
        (self.object_start.partition_point(|&s| s <= triangle) - 1) as u32
    }
}

/// The per-frame shading context: one call of the illumination model at a view-space point.
struct Shader<'a> {
    plan: &'a Plan,
    ambient: Rgb<f32>,
    lights: &'a [Light<f32>],
    /// The same lights in every lane of [`F8`].
    lights8: &'a [Light<F8>],
    viewer: Viewer,
    two_sided: bool,
}

impl Shader<'_> {
    /// `illuminate` at `p` with normal `n` (oriented for the side seen), in f32.
    #[inline(always)]
    fn eval(&self, m: &Material<f32>, p: V3<f32>, n: V3<f32>) -> Terms<f32> {
        let v = match self.viewer {
            Viewer::Local => (-p).try_normalize().unwrap_or(V3::new(0.0, 0.0, 1.0)),
            Viewer::Infinite => V3::new(0.0, 0.0, 1.0),
        };
        let point = SurfacePoint { p, n, v };
        shading::illuminate(
            self.plan,
            m,
            &point,
            self.ambient,
            self.lights,
            &mut |_: &LightSample<f32>| true,
        )
    }

    /// [`Shader::eval`] at the [`LANES`] points of `p` and `n` side by side: lane `j` has the
    /// bits of `eval(m_j, p_j, n_j)`.
    #[inline(always)]
    fn eval_lanes(&self, m: &Material<F8>, p: V3<F8>, n: V3<F8>) -> Terms<F8> {
        let (zero, one) = (F8::ZERO, F8::ONE);
        let v = match self.viewer {
            Viewer::Local => (-p).normalize_or(V3::new(zero, zero, one)),
            Viewer::Infinite => V3::new(zero, zero, one),
        };
        let point = SurfacePoint { p, n, v };
        let ambient = Rgb::splat_lanes(self.ambient);
        let mut visible = |_: &LightSample<F8>, live| live;
        shading::illuminate_lanes(self.plan, m, &point, ambient, self.lights8, &mut visible)
    }

    fn orient(&self, n: V3<f32>, front: bool) -> V3<f32> {
        shading::orient_normal(n, front, self.two_sided)
    }
}

/// The materials `ids` of [`LANES`] lanes: one splat where they share one (most runs and
/// vertex groups, and the cheaper to build), else each lane's own.
#[inline(always)]
fn lane_materials(materials: &[Material<f32>], ids: &[u32; LANES]) -> Material<F8> {
    let m0 = ids[0];
    let mut one = true;
    for &m in &ids[1..] {
        one &= m == m0;
    }
    if one {
        Material::splat(&materials[m0 as usize])
    } else {
        Material::from_lanes(&ids.map(|m| &materials[m as usize]))
    }
}

/// Vertex colours `c` interpolated with weights `beta`: `(c_0·β_0 + c_1·β_1) + c_2·β_2`, in
/// f32, channel by channel (the order every path keeps, for the same bits).
#[inline(always)]
fn gouraud_mix(c: &[Rgb<f32>; 3], beta: [f32; 3]) -> Rgb<f32> {
    c[0] * beta[0] + c[1] * beta[1] + c[2] * beta[2]
}

/// Renders `scene` with the rasterizer.
pub fn render(scene: &Scene, opt: &RasterOptions) -> RasterOutput {
    let rs = &scene.render;
    let (w, h) = (rs.width, rs.height);
    let t0 = Instant::now();
    let (prep, mut image, mut aovs) = frame_buffers_beside(w, h, opt.aovs, || prepare(scene));
    // the preparation and the frame's buffers, whichever took longer
    let build_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let plan = scene.plan();
    let lights8: Vec<Light<F8>> = prep.lights.iter().map(Light::splat).collect();
    let shader = Shader {
        plan: &plan,
        lights8: &lights8,
        ambient: Rgb::new(
            scene.ambient.r as f32,
            scene.ambient.g as f32,
            scene.ambient.b as f32,
        ),
        lights: &prep.lights,
        viewer: rs.viewer,
        two_sided: rs.two_sided,
    };
    let mut counts = RasterCounts {
        triangles: prep.triangles.len() as u64,
        ..Default::default()
    };

    let screen = Screen::new(w, h);
    let binned = bin_triangles(&prep, &screen, &mut counts);
    count_drawn(&prep, &binned.drawn, &mut counts);
    let lit = Lit::compute(opt, rs.flat_at, &prep, &shader, &binned.drawn);
    counts.illumination_evaluations += lit.evaluations;
    let bands = binned.bins.len();

    let background = Rgb::new(
        rs.background[0] as f32,
        rs.background[1] as f32,
        rs.background[2] as f32,
    );
    let progress = Progress::new(bands as u64, "rasterizing", opt.progress);
    let ctx = BandContext {
        prep: &prep,
        screen: &screen,
        shader: &shader,
        lit: &lit,
        opt,
        width: w,
        background,
    };
    let band_len = (BAND * w) as usize;
    let outs = split_frame(&mut image, aovs.as_mut(), band_len);
    let band_counts: Vec<(u64, u64, u64)> = outs
        .into_par_iter()
        // one piece, key and id buffer per worker, reused band after band (allocating them
        // per band cost a page fault per 4 KiB each time)
        .map_init(BandBuffers::default, |buffers, out| {
            let b = out.index;
            let c = ctx.band(b as u32, &binned.bins[b], out, buffers);
            progress.inc(1);
            c
        })
        .collect();
    progress.finish();
    for (fragments, covered, evals) in band_counts {
        counts.fragments += fragments;
        counts.covered_pixels += covered;
        counts.illumination_evaluations += evals;
    }
    RasterOutput {
        image,
        aovs,
        counts,
        plan,
        build_s,
        render_s: t1.elapsed().as_secs_f64(),
    }
}

/// Triangles per chunk of [`bin_triangles`]' parallel loop.
const SETUP_CHUNK: usize = 4096;

/// The triangles of each band, in triangle order, and which triangles have a piece on the
/// pixel grid.
///
/// No piece is kept between binning and rasterizing: each band sets its triangles up again
/// into a buffer its worker reuses. Keeping every piece (≈ 190 bytes) cost 250 MB of fresh
/// memory on a 1.3M-triangle mesh, whose first touch took longer than the setup it saved.
struct Binned {
    bins: Vec<Vec<u32>>,
    drawn: Vec<bool>,
}

/// Bins every triangle into the bands its screen pieces (clipped, snapped) cover, setting
/// them up in parallel over chunks of triangles; counts clipped, culled and degenerate
/// triangles and the pieces.
fn bin_triangles(prep: &Prepared, screen: &Screen, counts: &mut RasterCounts) -> Binned {
    let n = prep.triangles.len();
    // per triangle, its first and last band (first > last: no piece)
    let mut span = vec![[1u32, 0u32]; n];
    let binner = Binner { prep, screen };
    let chunk_counts: Vec<(SetupCounts, u64)> = span
        .par_chunks_mut(SETUP_CHUNK)
        .enumerate()
        .map(|(ci, spans)| binner.chunk(ci * SETUP_CHUNK, spans))
        .collect();
    for (c, pieces) in chunk_counts {
        counts.clipped_triangles += c.clipped;
        counts.culled_triangles += c.culled;
        counts.degenerate_triangles += c.degenerate;
        counts.pieces += pieces;
    }
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); screen.height.div_ceil(BAND) as usize];
    let mut drawn = vec![false; n];
    for (t, &[b0, b1]) in span.iter().enumerate() {
        drawn[t] = b0 <= b1;
        for bin in &mut bins[b0 as usize..=b1 as usize] {
            bin.push(t as u32);
        }
    }
    Binned { bins, drawn }
}

/// The binning's per-frame inputs.
struct Binner<'a> {
    prep: &'a Prepared,
    screen: &'a Screen,
}

impl Binner<'_> {
    crate::simd::fast_path! {
        /// The bands of triangles `first..first + spans.len()` into `spans`; returns their
        /// setup counts and number of pieces.
        fn chunk(&self, first: usize, spans: &mut [[u32; 2]]) -> (SetupCounts, u64)
            = chunk_here, chunk_avx2
    }

    #[inline(always)]
    fn chunk_here(&self, first: usize, spans: &mut [[u32; 2]]) -> (SetupCounts, u64) {
        let prep = self.prep;
        let mut scratch = Vec::new();
        let mut c = SetupCounts::default();
        let mut total = 0u64;
        for (k, span) in spans.iter_mut().enumerate() {
            let t = first + k;
            if !prep.valid[t] {
                c.degenerate += 1;
                continue;
            }
            let tri = prep.triangles[t].map(|i| prep.clip[i as usize]);
            let (s, rows) = self.screen.rows(t as u32, tri, &mut scratch);
            c.clipped += s.clipped;
            c.culled += s.culled;
            c.degenerate += s.degenerate;
            if let Some([y0, y1]) = rows {
                // (a clipped triangle's pieces are counted in `scratch`; an unclipped one
                // is one piece)
                total += if s.clipped == 1 {
                    scratch.len() as u64
                } else {
                    1
                };
                *span = [y0 / BAND, y1 / BAND];
            }
        }
        (c, total)
    }
}

/// The drawn triangle and vertex counts.
fn count_drawn(prep: &Prepared, drawn: &[bool], counts: &mut RasterCounts) {
    let mut used = vec![false; prep.pos.len()];
    for (t, tri) in prep.triangles.iter().enumerate() {
        if drawn[t] {
            counts.drawn_triangles += 1;
            for &v in tri {
                used[v as usize] = true;
            }
        }
    }
    counts.drawn_vertices = used.iter().filter(|&&u| u).count() as u64;
}

/// Terms computed before rasterization.
struct Lit {
    /// Flat: per triangle. Gouraud with AOVs: per vertex, front side (without AOVs only the
    /// totals are kept).
    front: Vec<Terms<f32>>,
    /// Gouraud with `two_sided` and AOVs: per vertex, lit with the flipped normal (zero where
    /// no back-facing triangle uses the vertex; empty where none does).
    back: Vec<Terms<f32>>,
    /// Gouraud: `front` and `back` summed per vertex (`back_total` empty when no drawn
    /// triangle is seen from the back). The beauty image interpolates these
    /// (the sum of interpolated terms is the interpolated sum; one colour instead of four
    /// per corner), with or without AOVs, so the image does not depend on `--aov`.
    front_total: Vec<Rgb<f32>>,
    back_total: Vec<Rgb<f32>>,
    evaluations: u64,
}

impl Lit {
    fn compute(
        opt: &RasterOptions,
        flat_at: FlatAt,
        prep: &Prepared,
        shader: &Shader,
        drawn: &[bool],
    ) -> Lit {
        match opt.shading {
            ShadingMode::Phong => Lit {
                front: Vec::new(),
                back: Vec::new(),
                front_total: Vec::new(),
                back_total: Vec::new(),
                evaluations: 0,
            },
            ShadingMode::Flat => {
                // the seed's recipe: one evaluation with the face normal, L and V from one
                // point of the face
                let front: Vec<Terms<f32>> = (0..prep.triangles.len())
                    .into_par_iter()
                    .map(|t| {
                        if !drawn[t] {
                            return Terms::zero();
                        }
                        let [a, b, c] = prep.triangles[t].map(|i| prep.pos[i as usize]);
                        let p = match flat_at {
                            FlatAt::Centroid => (a + b + c) * (1.0 / 3.0),
                            FlatAt::FirstVertex => a,
                        };
                        let n = shader.orient(prep.face[t], prep.front[t]);
                        let m = &prep.materials[prep.material_of[t] as usize];
                        shader.eval(m, p, n)
                    })
                    .collect();
                let evaluations = drawn.iter().filter(|&&d| d).count() as u64;
                Lit {
                    front,
                    back: Vec::new(),
                    front_total: Vec::new(),
                    back_total: Vec::new(),
                    evaluations,
                }
            }
            ShadingMode::Gouraud => {
                // which sides of each vertex are needed, and its material
                let nv = prep.pos.len();
                let mut need = vec![0u8; nv]; // bit 0: front, bit 1: back
                let mut mat = vec![0u32; nv];
                for (t, tri) in prep.triangles.iter().enumerate() {
                    if !drawn[t] {
                        continue;
                    }
                    let side = if prep.front[t] || !shader.two_sided {
                        1
                    } else {
                        2
                    };
                    for &v in tri {
                        need[v as usize] |= side;
                        mat[v as usize] = prep.material_of[t];
                    }
                }
                let side = |bit: u8| {
                    // one side's terms of every vertex (zero where not needed); with no AOVs
                    // only their totals are kept, and a side no vertex needs is not made
                    let eval = |v: usize| {
                        if need[v] & bit == 0 {
                            return Terms::zero();
                        }
                        let m = &prep.materials[mat[v] as usize];
                        let n = if bit == 1 { prep.nrm[v] } else { -prep.nrm[v] };
                        shader.eval(m, prep.pos[v], n)
                    };
                    if !need.par_iter().any(|&n| n & bit != 0) {
                        (Vec::new(), Vec::new())
                    } else if opt.aovs {
                        // both arrays collected at once (a vector of pairs unzipped
                        // afterwards wrote every vertex's terms twice into fresh memory)
                        (0..nv)
                            .into_par_iter()
                            .map(|v| {
                                let t = eval(v);
                                (t, t.total())
                            })
                            .unzip()
                    } else {
                        // the totals alone: eight vertices side by side (the model's lanes)
                        let vertices = VertexLighting {
                            prep,
                            shader,
                            need: &need,
                            material: &mat,
                            bit,
                        };
                        let mut totals = vec![Rgb::new(0.0, 0.0, 0.0); nv];
                        totals
                            .par_chunks_mut(SETUP_CHUNK)
                            .enumerate()
                            .for_each(|(ci, out)| vertices.totals(ci * SETUP_CHUNK, out));
                        (Vec::new(), totals)
                    }
                };
                let (front, front_total) = side(1);
                let (back, back_total) = side(2);
                let evaluations = need.iter().map(|&n| n.count_ones() as u64).sum();
                Lit {
                    front_total,
                    back_total,
                    front,
                    back,
                    evaluations,
                }
            }
        }
    }
}

/// Gouraud's vertices of one side, lit without AOVs: only their totals are kept.
struct VertexLighting<'a> {
    prep: &'a Prepared,
    shader: &'a Shader<'a>,
    /// Per vertex: bit 0, its front side is seen; bit 1, its back.
    need: &'a [u8],
    material: &'a [u32],
    /// The side lit (1: front, with the vertex normal; 2: back, with its negation).
    bit: u8,
}

impl VertexLighting<'_> {
    crate::simd::fast_path! {
        /// The totals of vertices `first..first + out.len()` into `out`: the model's terms
        /// summed, lane `j` of eight the bits of [`Shader::eval`] at vertex `j` (zero where
        /// the side is not needed).
        fn totals(&self, first: usize, out: &mut [Rgb<f32>]) -> ()
            = totals_here, totals_avx2
    }

    #[inline(always)]
    fn totals_here(&self, first: usize, out: &mut [Rgb<f32>]) {
        let prep = self.prep;
        let unused = Terms::<f32>::zero().total();
        for (g, chunk) in out.chunks_mut(LANES).enumerate() {
            let v0 = first + g * LANES;
            // lanes past the chunk repeat its first vertex and are not written
            let at = |j: usize| if j < chunk.len() { v0 + j } else { v0 };
            let (mut p, mut n) = (V3::<F8>::zero(), V3::<F8>::zero());
            for j in 0..LANES {
                let v = at(j);
                let nv = if self.bit == 1 {
                    prep.nrm[v]
                } else {
                    -prep.nrm[v]
                };
                (p.x.0[j], p.y.0[j], p.z.0[j]) = (prep.pos[v].x, prep.pos[v].y, prep.pos[v].z);
                (n.x.0[j], n.y.0[j], n.z.0[j]) = (nv.x, nv.y, nv.z);
            }
            let ids = std::array::from_fn(|j| self.material[at(j)]);
            let m = lane_materials(&prep.materials, &ids);
            let total = self.shader.eval_lanes(&m, p, n).total();
            for (j, c) in chunk.iter_mut().enumerate() {
                *c = if self.need[v0 + j] & self.bit != 0 {
                    total.lane(j)
                } else {
                    unused
                };
            }
        }
    }
}

struct BandContext<'a> {
    prep: &'a Prepared,
    screen: &'a Screen,
    shader: &'a Shader<'a>,
    lit: &'a Lit,
    opt: &'a RasterOptions,
    width: u32,
    background: Rgb<f32>,
}

#[inline(always)]
fn rgb(c: Rgb<f32>) -> [f32; 3] {
    [c.r, c.g, c.b]
}

/// [`weights_lanes`] at one pixel.
#[cfg(test)]
fn weights(s: &Setup, x: u32, y: u32, interpolation: Interpolation) -> [f32; 3] {
    weights_lanes::<1>(s, x, y, interpolation).map(|[w]| w)
}

/// The interpolation weights of the original triangle's vertices at the `N` pixels
/// `(x + j, y)`, `j < N`, as three rows of `N` lanes: the piece's screen-space barycentrics
/// from its unsnapped vertices (a snapped piece whose exact area is 0 or negative falls
/// back to the snapped ones), 1/w-corrected for perspective, mapped through the clipped
/// vertices' own barycentrics.
///
/// Coverage is decided on the snapped vertices, so a covered pixel centre can lie up to the
/// snap (1/512 px) outside the unsnapped triangle, where its barycentrics are slightly
/// negative: they are clamped at 0 and renormalized, so the weights are a convex combination
/// (each ≥ 0, summing to 1 to f32 rounding) and an interpolated value never leaves the range
/// of the vertex values (Gouraud's terms would otherwise dip below zero at grazing light).
///
/// Every lane takes the same operations in the same order, so the bits are those of one
/// pixel at a time; written lane by lane so the compiler keeps each step in vector
/// registers. Lanes past the pixels a caller uses are computed and ignored.
#[inline(always)]
fn weights_lanes<const N: usize>(
    s: &Setup,
    x: u32,
    y: u32,
    interpolation: Interpolation,
) -> [[f32; N]; 3] {
    let mut l = [[0.0f32; N]; 3];
    if s.inv_exact_area > 0.0 {
        let [v0, v1, v2] = s.exact;
        let cy = y as f64 + 0.5;
        for j in 0..N {
            let c = [(x + j as u32) as f64 + 0.5, cy];
            let l1 = setup::edge_f64(v2, v0, c) * s.inv_exact_area;
            let l2 = setup::edge_f64(v0, v1, c) * s.inv_exact_area;
            l[0][j] = (1.0 - l1 - l2) as f32;
            l[1][j] = l1 as f32;
            l[2][j] = l2 as f32;
        }
    } else {
        for j in 0..N {
            let e = edges_at(s, x + j as u32, y);
            for k in 0..3 {
                l[k][j] = e[k] as f32 * s.inv_area;
            }
        }
    }
    for row in &mut l {
        for v in row.iter_mut() {
            *v = v.max(0.0);
        }
    }
    if interpolation == Interpolation::Perspective {
        for (k, row) in l.iter_mut().enumerate() {
            for v in row.iter_mut() {
                *v *= s.inv_w[k];
            }
        }
    }
    for j in 0..N {
        let sum = l[0][j] + l[1][j] + l[2][j];
        // (a covered centre has a weight > 0: the snapped and unsnapped triangles overlap
        // there up to the snap; an all-zero sum would mean a centre outside both)
        let inv = if sum > 0.0 { 1.0 / sum } else { 0.0 };
        for row in &mut l {
            row[j] *= inv;
        }
    }
    if s.identity {
        return l;
    }
    // barycentrics in the original triangle (convex combinations of convex ones)
    let mut b = [[0.0f32; N]; 3];
    for j in 0..N {
        for k in 0..3 {
            for (i, bi) in b.iter_mut().enumerate() {
                bi[j] += l[k][j] * s.bary[k][i];
            }
        }
    }
    b
}

/// The edge functions of a piece at pixel centre `(x + ½, y + ½)`, for `λ_0, λ_1, λ_2`.
#[inline(always)]
fn edges_at(s: &Setup, x: u32, y: u32) -> [i64; 3] {
    let p = [
        x as i64 * setup::ONE + setup::ONE / 2,
        y as i64 * setup::ONE + setup::ONE / 2,
    ];
    let [v0, v1, v2] = s.v;
    [edge(v1, v2, p), edge(v2, v0, p), edge(v0, v1, p)]
}

/// The depth test along one covered run of piece `pi`: at the run's pixel `j`, the piece
/// takes `depth[j]` and `winner[j]` where its depth is smaller; `e` are the edge functions
/// `E_1, E_2` at the run's first pixel and `step` their increments per pixel.
///
/// The depth is `q = 1/w` interpolated with the screen-space barycentrics
/// `λ_k = E_k · (1/area)`: 1/w is affine in screen space (exact to interpolate linearly)
/// and keeps f32's relative precision at every distance; larger is nearer, so `−q` (as
/// [`ordered`] bits) is the depth that sorts. The band's pieces come in triangle order, so
/// an equal depth keeps the earlier piece: the smaller triangle id, whatever order the
/// pieces are drawn in.
///
/// [`LANES`] pixels at a time: `E + j·s` is formed in f64, exact while every term is an
/// integer below 2⁵³ (checked per run; a run past it takes the i64 loop), so each lane's
/// `E as f32` and the f32 arithmetic after it are those of one pixel at a time.
#[inline(always)]
fn depth_run(
    s: &Setup,
    pi: u32,
    depth: &mut [u32],
    winner: &mut [u32],
    e: [i64; 2],
    step: [i64; 2],
) {
    let d1 = s.inv_w[1] - s.inv_w[0];
    let d2 = s.inv_w[2] - s.inv_w[0];
    let n = depth.len();
    let at = |e1: f32, e2: f32| {
        let l1 = e1 * s.inv_area;
        let l2 = e2 * s.inv_area;
        ordered(-(s.inv_w[0] + l1 * d1 + l2 * d2))
    };
    // the initial u32::MAX loses to an equal depth only while no piece has won
    let take = |d: u32, old: u32, w: u32| d < old || (d == old && w == u32::MAX);
    const EXACT: i64 = 1 << 52;
    let fits = |e: i64, st: i64| e.abs() < EXACT && st.abs() * (n as i64) < EXACT;
    let mut j0 = 0;
    if fits(e[0], step[0]) && fits(e[1], step[1]) {
        let (e1, e2) = (e[0] as f64, e[1] as f64);
        let (s1, s2) = (step[0] as f64, step[1] as f64);
        while j0 + LANES <= n {
            let mut d = [0u32; LANES];
            for (k, dk) in d.iter_mut().enumerate() {
                let j = (j0 + k) as f64;
                *dk = at((e1 + j * s1) as f32, (e2 + j * s2) as f32);
            }
            let (dep, win) = (&mut depth[j0..j0 + LANES], &mut winner[j0..j0 + LANES]);
            for k in 0..LANES {
                let t = take(d[k], dep[k], win[k]);
                dep[k] = if t { d[k] } else { dep[k] };
                win[k] = if t { pi } else { win[k] };
            }
            j0 += LANES;
        }
    }
    let (mut e1, mut e2) = (e[0] + j0 as i64 * step[0], e[1] + j0 as i64 * step[1]);
    for j in j0..n {
        let d = at(e1 as f32, e2 as f32);
        if take(d, depth[j], winner[j]) {
            depth[j] = d;
            winner[j] = pi;
        }
        e1 += step[0];
        e2 += step[1];
    }
}

/// The bits of a (non-NaN) f32 as a u32 that sorts in the same order (−0 taken as +0).
#[inline(always)]
fn ordered(z: f32) -> u32 {
    let b = (z + 0.0).to_bits();
    if b & 0x8000_0000 != 0 {
        !b
    } else {
        b | 0x8000_0000
    }
}

/// Calls `f(x, y, edges)` for every pixel of rows `y0..=y1` whose centre the piece covers
/// (the top-left rule on its edges), with the three edge functions there.
#[inline(always)]
fn for_each_fragment(s: &Setup, y0: u32, y1: u32, mut f: impl FnMut(u32, u32, [i64; 3])) {
    for sp in spans(s, y0, y1) {
        let mut e = sp.e;
        for x in sp.x0..=sp.x1 {
            f(x, sp.y, e);
            for k in 0..3 {
                e[k] += sp.step[k];
            }
        }
    }
}

/// One row's covered run of a piece: pixels `x0..=x1` of row `y`, the edge functions at
/// `x0` and their increments per pixel in x.
#[derive(Clone, Copy)]
struct Span {
    y: u32,
    x0: u32,
    x1: u32,
    e: [i64; 3],
    step: [i64; 3],
}

/// The rows of `y0..=y1` that have covered pixel centres, each with its covered run (a row
/// of a triangle covers one run: the set where three affine functions are ≥ 0 is convex).
///
/// With `e = E − bias` an edge's value at the bounding box's first column (`bias` 1 for an
/// edge that is not top-left: a centre exactly on it is not covered) and `s` its step per
/// pixel in x, pixel `j` of the row is inside the edge iff `e + j·s ≥ 0`: `j ≥ −⌊e/s⌋` for
/// `s > 0`, `j ≤ ⌊e/(−s)⌋` for `s < 0`. The floor is stepped from row to row exactly in
/// integers (`e` grows by the edge's y step, whose quotient and remainder are taken once),
/// so a piece costs three divisions, not three a row; a box at most [`NARROW`] pixels wide
/// takes none, its rows' centres tested side by side. The pixels are those of testing
/// every centre of the bounding box (a test holds the two to each other). An iterator, not
/// a callback, so that its loop body is compiled into the caller's AVX2 copy (a closure is
/// compiled on its own, without).
struct Spans {
    y: u32,
    y_end: u32,
    xa: u32,
    last: i64,
    /// Per edge: `e = E − bias` at the current row's first column.
    e: [i64; 3],
    bias: [i64; 3],
    step_x: [i64; 3],
    step_y: [i64; 3],
    /// Per edge: `⌊e/|s|⌋` and `e mod |s|` at the current row (unused where `s = 0`),
    /// and the y step's quotient and remainder by `|s|`.
    q: [i64; 3],
    r: [i64; 3],
    dq: [i64; 3],
    dr: [i64; 3],
}

/// Piece `s`'s edge functions (edge `k` opposite vertex `k`): their increments per pixel
/// step in x and in y, and the top-left rule's bias (1 for an edge that is not top-left: a
/// centre exactly on it is not covered).
#[inline(always)]
fn edge_steps(s: &Setup) -> ([i64; 3], [i64; 3], [i64; 3]) {
    let [v0, v1, v2] = s.v;
    let ends = [(v1, v2), (v2, v0), (v0, v1)];
    let step_x = ends.map(|(a, b)| -(b[1] - a[1]) * setup::ONE);
    let step_y = ends.map(|(a, b)| (b[0] - a[0]) * setup::ONE);
    let bias = ends.map(|(a, b)| i64::from(!is_top_left(a, b)));
    (step_x, step_y, bias)
}

#[inline(always)]
fn spans(s: &Setup, y0: u32, y1: u32) -> Spans {
    let ya = s.bbox[1].max(y0);
    let yb = s.bbox[3].min(y1);
    let (xa, xb) = (s.bbox[0], s.bbox[2]);
    let (step_x, step_y, bias) = edge_steps(s);
    let mut sp = Spans {
        y: ya,
        y_end: yb,
        xa,
        last: xb as i64 - xa as i64,
        e: [0; 3],
        bias,
        step_x,
        step_y,
        q: [0; 3],
        r: [0; 3],
        dq: [0; 3],
        dr: [0; 3],
    };
    if ya > yb {
        return sp;
    }
    let e0 = edges_at(s, xa, ya);
    for k in 0..3 {
        sp.e[k] = e0[k] - bias[k];
        let d = step_x[k].abs();
        if d != 0 && !sp.narrow() {
            (sp.q[k], sp.r[k]) = (sp.e[k].div_euclid(d), sp.e[k].rem_euclid(d));
            (sp.dq[k], sp.dr[k]) = (step_y[k].div_euclid(d), step_y[k].rem_euclid(d));
        }
    }
    sp
}

impl Spans {
    /// Whether the bounding box is at most [`NARROW`] pixels wide: then each row's centres
    /// are tested side by side instead (no division; most pieces of a big mesh are a pixel
    /// or two).
    #[inline(always)]
    fn narrow(&self) -> bool {
        self.last < NARROW as i64
    }

    /// The covered run of the current row of a narrow box: the centres `j ≤ last` where
    /// every `e_k + j·s_k ≥ 0`, as a mask (one run: a row of a triangle is convex).
    #[inline(always)]
    fn narrow_run(&self) -> Option<(i64, i64)> {
        let mut mask = 0u32;
        for j in 0..NARROW as i64 {
            let mut inside = j <= self.last;
            for k in 0..3 {
                inside &= self.e[k] + j * self.step_x[k] >= 0;
            }
            mask |= u32::from(inside) << j;
        }
        (mask != 0).then(|| {
            (
                i64::from(mask.trailing_zeros()),
                i64::from(31 - mask.leading_zeros()),
            )
        })
    }
}

impl Iterator for Spans {
    type Item = Span;
    #[inline(always)]
    fn next(&mut self) -> Option<Span> {
        if self.narrow() {
            while self.y <= self.y_end {
                let (y, e) = (self.y, self.e);
                let run = self.narrow_run();
                self.y += 1;
                for k in 0..3 {
                    self.e[k] += self.step_y[k];
                }
                if let Some((lo, hi)) = run {
                    return Some(self.span(y, e, lo, hi));
                }
            }
            return None;
        }
        while self.y <= self.y_end {
            let y = self.y;
            let (e, q) = (self.e, self.q);
            self.y += 1;
            let (mut lo, mut hi) = (0i64, self.last);
            for k in 0..3 {
                let st = self.step_x[k];
                if st > 0 {
                    lo = lo.max(-q[k]);
                } else if st < 0 {
                    hi = hi.min(q[k]);
                } else if e[k] < 0 {
                    hi = -1;
                }
                // the next row: e += step_y, its floor and remainder stepped alike
                self.e[k] += self.step_y[k];
                self.q[k] += self.dq[k];
                self.r[k] += self.dr[k];
                if self.r[k] >= st.abs() && st != 0 {
                    self.r[k] -= st.abs();
                    self.q[k] += 1;
                }
            }
            if lo <= hi {
                return Some(self.span(y, e, lo, hi));
            }
        }
        None
    }
}

impl Spans {
    /// Row `y`'s run `lo..=hi` (from the box's first column), where `e` were the row's
    /// values at that column.
    #[inline(always)]
    fn span(&self, y: u32, e: [i64; 3], lo: i64, hi: i64) -> Span {
        Span {
            y,
            x0: self.xa + lo as u32,
            x1: self.xa + hi as u32,
            // the edge values themselves (bias added back) at the run's first pixel
            e: [0, 1, 2].map(|k| e[k] + self.bias[k] + lo * self.step_x[k]),
            step: self.step_x,
        }
    }
}

/// The overdraw map: for every pixel, how many triangle pieces cover its centre, with no
/// depth test (row-major). With the top-left rule a mesh that covers a region without
/// overlapping itself counts exactly 1 there, and a closed mesh an even number
/// everywhere: the check that coverage has no cracks and no double hits.
pub fn coverage(scene: &Scene) -> Vec<u32> {
    let prep = prepare(scene);
    let (w, h) = (scene.render.width, scene.render.height);
    let screen = Screen::new(w, h);
    let mut pieces = Vec::new();
    for (t, tri) in prep.triangles.iter().enumerate() {
        if prep.valid[t] {
            screen.setup(t as u32, tri.map(|i| prep.clip[i as usize]), &mut pieces);
        }
    }
    let mut count = vec![0u32; w as usize * h as usize];
    for s in &pieces {
        for_each_fragment(s, 0, h - 1, |x, y, _| {
            count[y as usize * w as usize + x as usize] += 1
        });
    }
    count
}

/// A worker's buffers, reused band after band.
#[derive(Default)]
struct BandBuffers {
    /// The band's pieces, in triangle order.
    pieces: Vec<Setup>,
    /// Per pixel: the nearest depth so far, as [`ordered`] bits of `−1/w`.
    depth: Vec<u32>,
    /// Per pixel: the visible piece, or `u32::MAX`.
    winner: Vec<u32>,
}

/// Pixels waiting for Phong's model: the band's pixel index, the interpolated view-space
/// position and oriented normal (stored lane by lane, as the model takes them), and the
/// material.
struct PhongQueue {
    len: usize,
    pixel: [usize; LANES],
    p: V3<F8>,
    n: V3<F8>,
    material: [u32; LANES],
}

impl Default for PhongQueue {
    fn default() -> Self {
        PhongQueue {
            len: 0,
            pixel: [0; LANES],
            p: V3::zero(),
            n: V3::zero(),
            material: [0; LANES],
        }
    }
}

impl PhongQueue {
    /// Queues one pixel; true when the queue is then full.
    #[inline(always)]
    fn push(&mut self, pixel: usize, p: V3<f32>, n: V3<f32>, material: u32) -> bool {
        let k = self.len;
        self.pixel[k] = pixel;
        self.set(k, p, n, material);
        self.len = k + 1;
        self.len == LANES
    }

    /// Lane `k`'s inputs.
    #[inline(always)]
    fn set(&mut self, k: usize, p: V3<f32>, n: V3<f32>, material: u32) {
        (self.p.x.0[k], self.p.y.0[k], self.p.z.0[k]) = (p.x, p.y, p.z);
        (self.n.x.0[k], self.n.y.0[k], self.n.z.0[k]) = (n.x, n.y, n.z);
        self.material[k] = material;
    }
}

impl BandContext<'_> {
    crate::simd::fast_path! {
        /// Visibility then shading of band `b` (its triangles `bin`, in triangle order);
        /// returns (fragments, covered pixels, evaluations).
        fn band(&self, b: u32, bin: &[u32], out: FrameSlices, buf: &mut BandBuffers) -> (u64, u64, u64)
            = band_here::<isa::Portable, isa::Avx2>, band_avx2
    }

    /// [`Self::band`], inlined into its two copies with [`Self::resolve`].
    #[inline(always)]
    fn band_here<B: boxes::BoxTest + runs::RunLanes>(
        &self,
        b: u32,
        bin: &[u32],
        out: FrameSlices,
        buf: &mut BandBuffers,
    ) -> (u64, u64, u64) {
        let w = self.width as usize;
        let y_base = b * BAND;
        let rows = out.beauty.len() / w;
        let n = rows * w;
        let prep = self.prep;
        buf.pieces.clear();
        for (k, &t) in bin.iter().enumerate() {
            // a band's triangles are a sparse subset of the scene's, their indices and
            // corners cache misses on a big mesh: asked for ahead, in two steps (a
            // triangle's indices, then its corners once the indices are near)
            if let Some(&ta) = bin.get(k + 2 * PREFETCH_AHEAD) {
                crate::simd::prefetch(&prep.triangles[ta as usize]);
            }
            if let Some(&tb) = bin.get(k + PREFETCH_AHEAD) {
                for &v in &prep.triangles[tb as usize] {
                    crate::simd::prefetch(&prep.clip[v as usize]);
                }
            }
            let tri = prep.triangles[t as usize].map(|i| prep.clip[i as usize]);
            self.screen.setup(t, tri, &mut buf.pieces);
        }
        // (a box's last lanes may reach past the band's last pixel)
        buf.depth.clear();
        buf.depth.resize(n + LANES, u32::MAX);
        buf.winner.clear();
        buf.winner.resize(n + LANES, u32::MAX);
        let mut fragments = 0u64;
        let y_end = y_base + rows as u32 - 1;
        for (pi, s) in buf.pieces.iter().enumerate() {
            let (depth, winner) = (&mut buf.depth, &mut buf.winner);
            if let Some(f) = B::depth_box(s, pi as u32, depth, winner, w, y_base, y_end) {
                // a small piece's whole box at once (AVX2)
                fragments += f;
                continue;
            }
            for sp in spans(s, y_base, y_end) {
                fragments += u64::from(sp.x1 - sp.x0 + 1);
                let run = (sp.y - y_base) as usize * w + sp.x0 as usize
                    ..=(sp.y - y_base) as usize * w + sp.x1 as usize;
                depth_run(
                    s,
                    pi as u32,
                    &mut buf.depth[run.clone()],
                    &mut buf.winner[run],
                    [sp.e[1], sp.e[2]],
                    [sp.step[1], sp.step[2]],
                );
            }
        }
        let (covered, evals) = self.resolve::<B>(y_base, &buf.pieces, &buf.winner, out);
        (fragments, covered, evals)
    }

    /// Shades every pixel of the band once, from its visible piece, in row order: each run
    /// of up to [`LANES`] pixels of a row won by one piece has its interpolation weights
    /// computed side by side from that piece's constants ([`weights_lanes`]). `winner` is
    /// the band's winners and [`LANES`] more.
    #[inline(always)]
    fn resolve<R: runs::RunLanes>(
        &self,
        y_base: u32,
        pieces: &[Setup],
        winner: &[u32],
        mut out: FrameSlices,
    ) -> (u64, u64) {
        let w = self.width as usize;
        let rows = out.beauty.len() / w;
        let background = rgb(self.background);
        let flat_only = self.opt.shading == ShadingMode::Flat && !self.opt.aovs;
        let (mut covered, mut evals) = (0u64, 0u64);
        let mut queue = PhongQueue::default();
        // whether the band's pieces and the scene's vertices outgrow the cache, so that
        // asking for them ahead pays (below, it is instructions for nothing)
        let far = pieces.len() * std::mem::size_of::<Setup>() > FAR_BYTES
            || self.prep.pos.len() * std::mem::size_of::<V3<f32>>() > FAR_BYTES;
        for r in 0..rows {
            let row = &winner[r * w..(r + 1) * w];
            let y = y_base + r as u32;
            let mut x = 0;
            while x < w {
                if far {
                    self.prefetch_ahead(pieces, row, x);
                }
                let pi = row[x];
                let i = r * w + x;
                if pi == u32::MAX {
                    out.beauty[i] = background;
                    if self.opt.aovs {
                        out.terms[4][i] = background;
                    }
                    x += 1;
                    continue;
                }
                let s = &pieces[pi as usize];
                if flat_only {
                    // one colour per triangle: no interpolation needed
                    out.beauty[i] = rgb(self.lit.front[s.triangle as usize].total());
                    covered += 1;
                    x += 1;
                    continue;
                }
                let n = R::run_length(winner, i, (w - x).min(LANES));
                let beta = weights_lanes::<LANES>(s, x as u32, y, self.opt.interpolation);
                if self.opt.shading == ShadingMode::Phong && !self.opt.aovs {
                    // the run's positions and normals from one read of its triangle's
                    // vertices, queued: the model runs on 8 pixels at a time, across runs
                    let t = s.triangle as usize;
                    let (p, nrm) = self.phong_inputs_lanes(t, &beta);
                    let m = self.prep.material_of[t];
                    if n == LANES {
                        // a full run is shaded as it is (each lane's model is its own: the
                        // queued pixels wait for the next partial runs)
                        let material = Material::splat(&self.prep.materials[m as usize]);
                        let total = self.shader.eval_lanes(&material, p, nrm).total();
                        for j in 0..LANES {
                            out.beauty[i + j] = rgb(total.lane(j));
                        }
                    } else {
                        for j in 0..n {
                            if queue.push(i + j, p.lane(j), nrm.lane(j), m) {
                                self.shade_queue(&mut queue, &mut out);
                            }
                        }
                    }
                    evals += n as u64;
                } else if self.opt.shading == ShadingMode::Gouraud && !self.opt.aovs {
                    // (the lanes past the run are stored too, and overwritten by the
                    // pixels after it)
                    let c = self.gouraud_vertices(s.triangle as usize);
                    R::gouraud_ahead(out.beauty, i, n, &c, &beta);
                } else {
                    for j in 0..n {
                        let b = [beta[0][j], beta[1][j], beta[2][j]];
                        evals += self.shade(s, i + j, b, &mut out);
                    }
                }
                covered += n as u64;
                x += n;
            }
        }
        self.shade_queue(&mut queue, &mut out);
        (covered, evals)
    }

    /// Asks for what [`Self::resolve`] reads a few pixels ahead of pixel `x` of `row`, in
    /// three steps that each read what the one before asked for: the piece that wins the
    /// pixel [`RESOLVE_AHEAD`]·3 ahead, that piece's triangle entries at ·2, and that
    /// triangle's vertex data at ·1. On a big mesh each is a cache miss otherwise: a
    /// band's pieces and the scene's triangles far outgrow the cache, and runs are a pixel
    /// or two long.
    #[inline(always)]
    fn prefetch_ahead(&self, pieces: &[Setup], row: &[u32], x: usize) {
        use crate::simd::{prefetch, prefetch_all};
        let prep = self.prep;
        let piece = |d: usize| {
            row.get(x + d * RESOLVE_AHEAD)
                .filter(|&&p| p != u32::MAX)
                .map(|&p| &pieces[p as usize])
        };
        let phong = self.opt.shading == ShadingMode::Phong || self.opt.aovs;
        if let Some(s) = piece(3) {
            prefetch_all(s);
        }
        if let Some(s) = piece(2) {
            let t = s.triangle as usize;
            prefetch(&prep.triangles[t]);
            prefetch(&prep.front[t]);
            if phong {
                prefetch(&prep.material_of[t]);
                prefetch(&prep.face[t]);
            }
        }
        if let Some(s) = piece(1) {
            let t = s.triangle as usize;
            let gouraud = if prep.front[t] || !self.shader.two_sided {
                &self.lit.front_total
            } else {
                &self.lit.back_total
            };
            for &v in &prep.triangles[t] {
                let v = v as usize;
                if let Some(c) = gouraud.get(v) {
                    prefetch(c);
                }
                if phong {
                    prefetch(&prep.pos[v]);
                    prefetch(&prep.nrm[v]);
                }
            }
        }
    }

    /// Phong's model at the queued pixels, [`LANES`] side by side (lanes past the queue's
    /// length repeat its first pixel and are not written); empties the queue.
    #[inline(always)]
    fn shade_queue(&self, q: &mut PhongQueue, out: &mut FrameSlices) {
        let k = q.len;
        if k == 0 {
            return;
        }
        for j in k..LANES {
            let (p, n, m) = (q.p.lane(0), q.n.lane(0), q.material[0]);
            q.set(j, p, n, m);
        }
        let m = lane_materials(&self.prep.materials, &q.material);
        let total = self.shader.eval_lanes(&m, q.p, q.n).total();
        for j in 0..k {
            out.beauty[q.pixel[j]] = rgb(total.lane(j));
        }
        q.len = 0;
    }

    /// The lit totals of triangle `t`'s vertices, of the side seen.
    #[inline(always)]
    fn gouraud_vertices(&self, t: usize) -> [Rgb<f32>; 3] {
        let prep = self.prep;
        let back = !prep.front[t] && self.shader.two_sided;
        let total = if back {
            &self.lit.back_total
        } else {
            &self.lit.front_total
        };
        prep.triangles[t].map(|v| total[v as usize])
    }

    /// Gouraud's colour at a pixel of triangle `t` with interpolation weights `beta`: the
    /// lit vertices' totals interpolated ([`gouraud_mix`]).
    #[inline(always)]
    fn gouraud_colour(&self, t: usize, beta: [f32; 3]) -> Rgb<f32> {
        gouraud_mix(&self.gouraud_vertices(t), beta)
    }

    /// Phong's inputs at `N` pixels of triangle `t` with interpolation weights `beta` (three
    /// rows of lanes): the interpolated view-space position `P`, and the interpolated normal
    /// normalized and oriented for the side seen (one that cancels falls back to the face
    /// normal, as in the reference).
    #[inline(always)]
    fn phong_inputs<const N: usize>(
        &self,
        t: usize,
        beta: &[[f32; N]; 3],
    ) -> ([V3<f32>; N], [V3<f32>; N]) {
        let prep = self.prep;
        let [i0, i1, i2] = prep.triangles[t].map(|v| v as usize);
        let (pa, pb, pc) = (prep.pos[i0], prep.pos[i1], prep.pos[i2]);
        let (na, nb, nc) = (prep.nrm[i0], prep.nrm[i1], prep.nrm[i2]);
        let (face, front) = (prep.face[t], prep.front[t]);
        let mut p = [V3::zero(); N];
        let mut n = [V3::zero(); N];
        for j in 0..N {
            let b = [beta[0][j], beta[1][j], beta[2][j]];
            p[j] = pa * b[0] + pb * b[1] + pc * b[2];
            let m = (na * b[0] + nb * b[1] + nc * b[2]).try_normalize();
            n[j] = self.shader.orient(m.unwrap_or(face), front);
        }
        (p, n)
    }

    /// [`Self::phong_inputs`] at [`LANES`] pixels side by side: lane `j` has the bits of
    /// pixel `j`'s (the same operations lane by lane: `P = (P_a·β_0 + P_b·β_1) + P_c·β_2`, the
    /// normal likewise, `n·(1/|n|)` where `|n|` is finite and positive, else the face normal).
    #[inline(always)]
    fn phong_inputs_lanes(&self, t: usize, beta: &[[f32; LANES]; 3]) -> (V3<F8>, V3<F8>) {
        let prep = self.prep;
        let [i0, i1, i2] = prep.triangles[t].map(|v| v as usize);
        let s = V3::<F8>::splat_lanes;
        let b = [Lanes(beta[0]), Lanes(beta[1]), Lanes(beta[2])];
        let p = s(prep.pos[i0]) * b[0] + s(prep.pos[i1]) * b[1] + s(prep.pos[i2]) * b[2];
        let n = s(prep.nrm[i0]) * b[0] + s(prep.nrm[i1]) * b[1] + s(prep.nrm[i2]) * b[2];
        let n = n.normalize_or(s(prep.face[t]));
        let n = if self.shader.two_sided && !prep.front[t] {
            -n
        } else {
            n
        };
        (p, n)
    }

    /// Shades pixel `i` of the band, covered by piece `s` with interpolation weights
    /// `beta`; returns the illumination evaluations made (0 or 1).
    #[inline(always)]
    fn shade(&self, s: &Setup, i: usize, beta: [f32; 3], out: &mut FrameSlices) -> u64 {
        let prep = self.prep;
        let t = s.triangle as usize;
        let [i0, i1, i2] = prep.triangles[t].map(|v| v as usize);
        let aovs = self.opt.aovs;
        let front = prep.front[t];
        let mut evals = 0;
        // the interpolated position and normal (the position for Phong's model and the depth
        // AOV, the normal for Phong's model and the normal AOV)
        let one = beta.map(|b| [b]);
        let (terms, n, p) = match self.opt.shading {
            ShadingMode::Flat => {
                let p = prep.pos[i0] * beta[0] + prep.pos[i1] * beta[1] + prep.pos[i2] * beta[2];
                (
                    self.lit.front[t],
                    self.shader.orient(prep.face[t], front),
                    p,
                )
            }
            ShadingMode::Gouraud => {
                out.beauty[i] = rgb(self.gouraud_colour(t, beta));
                if !aovs {
                    return 0;
                }
                let side = if !front && self.shader.two_sided {
                    &self.lit.back
                } else {
                    &self.lit.front
                };
                let mut terms = Terms::zero();
                terms.add_scaled(&side[i0], beta[0]);
                terms.add_scaled(&side[i1], beta[1]);
                terms.add_scaled(&side[i2], beta[2]);
                let ([p], [n]) = self.phong_inputs(t, &one);
                (terms, n, p)
            }
            ShadingMode::Phong => {
                let ([p], [n]) = self.phong_inputs(t, &one);
                let m = &prep.materials[prep.material_of[t] as usize];
                evals = 1;
                (self.shader.eval(m, p, n), n, p)
            }
        };
        if self.opt.shading != ShadingMode::Gouraud {
            out.beauty[i] = rgb(terms.total());
        }
        if aovs {
            out.terms[0][i] = rgb(terms.emissive);
            out.terms[1][i] = rgb(terms.ambient);
            out.terms[2][i] = rgb(terms.diffuse);
            out.terms[3][i] = rgb(terms.specular);
            out.terms[4][i] = [0.0; 3];
            out.id[i] = s.triangle;
            out.obj[i] = prep.object_of(s.triangle);
            out.depth[i] = p.length();
            out.normal[i] = [n.x, n.y, n.z];
        }
        evals
    }
}

#[cfg(test)]
mod tests {
    use super::ordered;
    use super::{Interpolation, LANES, depth_run, edges_at, is_top_left, setup, spans};
    use super::{weights, weights_lanes};
    use glam::DVec4;

    /// Random slivers, tiny and huge triangles, some cut by the near plane: at every pixel
    /// centre the snapped coverage takes (edge functions ≥ 0), the weights are a convex
    /// combination, so an interpolated value stays in the range of the vertex values.
    /// Random pieces: triangles from slivers to ones far past the screen (clipped to the
    /// guard band, where the edge functions pass 2⁵³), in both windings, some with a
    /// horizontal or vertical edge.
    fn random_pieces(screen: &setup::Screen, n: u32) -> Vec<setup::Setup> {
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut pieces = Vec::new();
        for t in 0..n {
            let scale = [0.01, 0.1, 1.0, 40.0, 3e4][t as usize % 5];
            let mut p = [[0.0f64; 2]; 3];
            for v in &mut p {
                *v = [(rnd() - 0.5) * 2.0 * scale, (rnd() - 0.5) * 2.0 * scale];
            }
            if t % 5 == 0 {
                p[1][1] = p[0][1]; // a horizontal edge
            } else if t % 5 == 1 {
                p[2][0] = p[1][0]; // a vertical edge
            }
            let clip = p.map(|[x, y]| {
                let w = 0.5 + 2.0 * rnd();
                DVec4::new(x * w, y * w, 0.1 * w, w)
            });
            screen.setup(t, clip, &mut pieces);
        }
        pieces
    }

    /// The covered runs the spans solve for are exactly the bounding box's centres that pass
    /// the three edge tests with the top-left rule, with the edge values there.
    #[test]
    fn spans_are_the_centres_the_edge_tests_take() {
        let screen = setup::Screen::new(97, 61);
        let pieces = random_pieces(&screen, 3000);
        let mut pixels = 0u64;
        for s in &pieces {
            let [v0, v1, v2] = s.v;
            let ends = [(v1, v2), (v2, v0), (v0, v1)];
            let bias = ends.map(|(a, b)| if is_top_left(a, b) { 0 } else { 1 });
            let mut want = Vec::new();
            for y in s.bbox[1]..=s.bbox[3] {
                for x in s.bbox[0]..=s.bbox[2] {
                    let e = edges_at(s, x, y);
                    if (0..3).all(|k| e[k] >= bias[k]) {
                        want.push((x, y, e));
                    }
                }
            }
            let mut got = Vec::new();
            // a band's rows only: the spans start mid-piece too
            for (y0, y1) in [(0, 60), (7, 38)] {
                got.clear();
                for sp in spans(s, y0, y1) {
                    let mut e = sp.e;
                    for x in sp.x0..=sp.x1 {
                        got.push((x, sp.y, e));
                        for k in 0..3 {
                            e[k] += sp.step[k];
                        }
                    }
                }
                let band: Vec<_> = want
                    .iter()
                    .copied()
                    .filter(|p| p.1 >= y0 && p.1 <= y1)
                    .collect();
                assert_eq!(got, band, "piece {s:?}, rows {y0}..={y1}");
            }
            pixels += want.len() as u64;
        }
        assert!(pixels > 10_000, "{pixels}");
    }

    /// The weights of a row's pixels side by side are bit for bit those of each pixel on its
    /// own, for clipped pieces (mapped through their barycentrics) and unclipped ones alike.
    #[test]
    fn weight_lanes_are_the_single_pixel_bits() {
        let screen = setup::Screen::new(97, 61);
        let pieces = random_pieces(&screen, 1500);
        let (mut lanes, mut clipped) = (0u64, 0u64);
        for s in &pieces {
            clipped += u64::from(!s.identity);
            for sp in spans(s, 0, 60) {
                for mode in [Interpolation::Perspective, Interpolation::Screen] {
                    let b = weights_lanes::<LANES>(s, sp.x0, sp.y, mode);
                    for j in 0..LANES.min((sp.x1 - sp.x0 + 1) as usize) {
                        let one = weights(s, sp.x0 + j as u32, sp.y, mode);
                        let got = [b[0][j], b[1][j], b[2][j]];
                        assert_eq!(got.map(f32::to_bits), one.map(f32::to_bits), "{s:?}");
                        lanes += 1;
                    }
                }
            }
        }
        assert!(
            lanes > 10_000 && clipped > 10,
            "{lanes} lanes, {clipped} clipped"
        );
    }

    /// The depth test's lanes give each pixel the key of the per-pixel formula (the piece
    /// with the smallest `(ordered(−q), piece)`), on runs both short and long, with edge
    /// values both inside f64's exact integers and past them.
    #[test]
    fn depth_lanes_give_the_per_pixel_minimum() {
        let screen = setup::Screen::new(97, 61);
        let pieces = random_pieces(&screen, 1500);
        let (w, h) = (97usize, 61usize);
        let mut depth = vec![u32::MAX; w * h];
        let mut winner = vec![u32::MAX; w * h];
        let mut key = vec![u64::MAX; w * h];
        let (mut long, mut past) = (0, 0);
        for (pi, s) in pieces.iter().enumerate() {
            for sp in spans(s, 0, h as u32 - 1) {
                let row = sp.y as usize * w;
                let run = row + sp.x0 as usize..=row + sp.x1 as usize;
                long += usize::from(run.clone().count() >= LANES);
                past += usize::from(sp.e[1].abs().max(sp.e[2].abs()) >= 1 << 52);
                depth_run(
                    s,
                    pi as u32,
                    &mut depth[run.clone()],
                    &mut winner[run],
                    [sp.e[1], sp.e[2]],
                    [sp.step[1], sp.step[2]],
                );
                let mut e = sp.e;
                for x in sp.x0..=sp.x1 {
                    let l1 = e[1] as f32 * s.inv_area;
                    let l2 = e[2] as f32 * s.inv_area;
                    let q = s.inv_w[0]
                        + l1 * (s.inv_w[1] - s.inv_w[0])
                        + l2 * (s.inv_w[2] - s.inv_w[0]);
                    let k = (ordered(-q) as u64) << 32 | pi as u64;
                    let i = row + x as usize;
                    key[i] = key[i].min(k);
                    for j in 0..3 {
                        e[j] += sp.step[j];
                    }
                }
            }
        }
        for i in 0..w * h {
            let want = (key[i] >> 32) as u32;
            if key[i] == u64::MAX {
                assert_eq!(winner[i], u32::MAX);
            } else {
                assert_eq!((depth[i], winner[i]), (want, key[i] as u32), "pixel {i}");
            }
        }
        assert!(long > 100 && past > 0, "{long} long runs, {past} past 2^52");
    }

    /// The AVX2 box test gives, at every pixel, the depth and winner and, per piece, the
    /// fragment count of walking the piece's runs, on random pieces (slivers, which it
    /// declines, to triangles past the guard band, whose edge values leave i32), drawn
    /// into one buffer in order so that ties and overdraw are exercised.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn box_test_lanes_are_the_runs_bits() {
        use super::boxes::BoxTest;
        use super::isa::Avx2;
        if !crate::simd::wide() {
            eprintln!("no AVX2 here: the box test is not taken, nothing to compare");
            return;
        }
        #[target_feature(enable = "avx,avx2,fma")]
        fn boxed(
            s: &setup::Setup,
            pi: u32,
            depth: &mut [u32],
            winner: &mut [u32],
            w: usize,
            y1: u32,
        ) -> Option<u64> {
            Avx2::depth_box(s, pi, depth, winner, w, 0, y1)
        }
        let screen = setup::Screen::new(97, 61);
        let pieces = random_pieces(&screen, 3000);
        let (w, h) = (97usize, 61usize);
        let mut runs = (vec![u32::MAX; w * h + LANES], vec![u32::MAX; w * h + LANES]);
        let mut boxes = runs.clone();
        let (mut taken, mut declined) = (0, 0);
        for (pi, s) in pieces.iter().enumerate() {
            let mut want = 0u64;
            for sp in spans(s, 0, h as u32 - 1) {
                let start = sp.y as usize * w + sp.x0 as usize;
                let run = start..=start + (sp.x1 - sp.x0) as usize;
                want += run.clone().count() as u64;
                let (depth, winner) = (&mut runs.0[run.clone()], &mut runs.1[run]);
                depth_run(
                    s,
                    pi as u32,
                    depth,
                    winner,
                    [sp.e[1], sp.e[2]],
                    [sp.step[1], sp.step[2]],
                );
            }
            // SAFETY: `wide()` found AVX2 and FMA
            let got = unsafe { boxed(s, pi as u32, &mut boxes.0, &mut boxes.1, w, h as u32 - 1) };
            match got {
                Some(f) => {
                    taken += 1;
                    assert_eq!(f, want, "piece {pi}: fragments");
                }
                None => {
                    declined += 1;
                    for sp in spans(s, 0, h as u32 - 1) {
                        let start = sp.y as usize * w + sp.x0 as usize;
                        let run = start..=start + (sp.x1 - sp.x0) as usize;
                        let (depth, winner) = (&mut boxes.0[run.clone()], &mut boxes.1[run]);
                        let (e, st) = ([sp.e[1], sp.e[2]], [sp.step[1], sp.step[2]]);
                        depth_run(s, pi as u32, depth, winner, e, st);
                    }
                }
            }
            assert!(runs == boxes, "piece {pi}: depth or winner");
        }
        assert!(
            taken > 500 && declined > 100,
            "{taken} taken, {declined} declined"
        );
    }

    #[test]
    fn interpolation_weights_are_convex_wherever_coverage_is_taken() {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let screen = setup::Screen::new(64, 48);
        let (mut pixels, mut outside) = (0u64, 0u64);
        for t in 0..4000u32 {
            // a sliver: two corners close together, the third anywhere
            let a = [rnd() * 2.4 - 1.2, rnd() * 2.4 - 1.2];
            let thin = 10f64.powf(-1.0 - 4.0 * rnd());
            let corner = |dx: f64, dy: f64, w: f64, z: f64| {
                DVec4::new((a[0] + dx) * w, (a[1] + dy) * w, z * w, w)
            };
            let w = [0.3 + 3.0 * rnd(), 0.3 + 3.0 * rnd(), 0.3 + 3.0 * rnd()];
            let z = |r: f64| {
                if t % 7 == 0 {
                    r * 2.4 - 1.4
                } else {
                    r * 1.8 - 0.9
                }
            };
            let clip = [
                corner(0.0, 0.0, w[0], z(rnd())),
                corner(
                    thin * (rnd() - 0.5),
                    thin * (rnd() - 0.5) + thin,
                    w[1],
                    z(rnd()),
                ),
                corner(rnd() - 0.5, rnd() - 0.5, w[2], z(rnd())),
            ];
            let mut pieces = Vec::new();
            screen.setup(t, clip, &mut pieces);
            for s in &pieces {
                let [x0, y0, x1, y1] = s.bbox;
                for py in y0..=y1 {
                    for px in x0..=x1 {
                        if edges_at(s, px, py).iter().any(|&e| e < 0) {
                            continue;
                        }
                        pixels += 1;
                        if s.inv_exact_area > 0.0 {
                            let c = [px as f64 + 0.5, py as f64 + 0.5];
                            let [v0, v1, v2] = s.exact;
                            let l1 = setup::edge_f64(v2, v0, c);
                            let l2 = setup::edge_f64(v0, v1, c);
                            let l0 = setup::edge_f64(v1, v2, c);
                            outside += (l0 < 0.0 || l1 < 0.0 || l2 < 0.0) as u64;
                        }
                        for mode in [Interpolation::Perspective, Interpolation::Screen] {
                            let b = weights(s, px, py, mode);
                            assert!(b.iter().all(|&v| v >= 0.0), "{b:?}");
                            // 3 products and 2 sums of the renormalization and the clip
                            // mapping: within 8 f32 ulps of 1
                            let sum = b[0] + b[1] + b[2];
                            assert!((sum - 1.0).abs() <= 8.0 * f32::EPSILON, "{b:?}: {sum}");
                            // so the values they interpolate stay within their range
                            for v in [
                                [0.0f32, 1e-21, 1.0],
                                [1e30, 1e30, 1e30],
                                [0.0, 0.0, 9.8e-15],
                            ] {
                                let i = b[0] * v[0] + b[1] * v[1] + b[2] * v[2];
                                let hi = v.iter().copied().fold(0.0, f32::max);
                                assert!(
                                    i >= 0.0 && i <= hi * (1.0 + 8.0 * f32::EPSILON),
                                    "{i} of {v:?}"
                                );
                            }
                        }
                    }
                }
            }
        }
        // the test reaches the case it is about: covered centres outside the unsnapped
        // triangle
        assert!(
            pixels > 1000 && outside > 0,
            "{pixels} pixels, {outside} outside"
        );
    }

    #[test]
    fn ordered_bits_sort_like_the_floats() {
        let v = [
            -f32::INFINITY,
            -1.0,
            -0.5,
            -1e-30,
            -0.0,
            0.0,
            1e-30,
            0.25,
            1.0,
            f32::INFINITY,
        ];
        for w in v.windows(2) {
            if w[0] == w[1] {
                assert_eq!(ordered(w[0]), ordered(w[1]), "−0 and +0 are one depth");
            } else {
                assert!(ordered(w[0]) < ordered(w[1]), "{} < {}", w[0], w[1]);
            }
        }
    }
}
