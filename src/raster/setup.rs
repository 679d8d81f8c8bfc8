//! Geometry to screen: clip-space clipping and fixed-point triangle setup.
//!
//! A triangle is clipped in homogeneous clip space against the near and far planes and a
//! guard band (Sutherland–Hodgman), each clipped vertex carrying its barycentric
//! coordinates in the *original* triangle, so that every attribute is later interpolated
//! from the original three vertices. The pieces are fan-triangulated, divided by `w`, and
//! their vertices snapped to 1/256 pixel (8 sub-pixel bits), where the edge functions are
//! exact in 64-bit integers.

use glam::{DVec3, DVec4};

/// Sub-pixel bits of the fixed-point screen coordinates.
pub const SUBPIXEL_BITS: u32 = 8;
/// One pixel in fixed point.
pub const ONE: i64 = 1 << SUBPIXEL_BITS;

/// The guard band: clipped screen coordinates stay within ±2²¹ pixels, so fixed-point
/// coordinates fit in 30 bits and every edge-function product (two differences of at most
/// 2³⁰) fits in an i64 with room to spare.
pub const GUARD_PIXELS: f64 = (1u64 << 21) as f64;

/// A vertex during clipping: clip-space position and barycentrics in the original triangle.
#[derive(Clone, Copy, Debug)]
struct ClipVertex {
    clip: DVec4,
    bary: DVec3,
}

/// One screen-space piece of a triangle, ready to rasterize.
#[derive(Clone, Copy, Debug)]
pub struct Setup {
    /// Scene-global id of the original triangle.
    pub triangle: u32,
    /// Vertices in fixed point (x right, y down), ordered so that `area > 0`.
    pub v: [[i64; 2]; 3],
    /// Twice the signed area in fixed point squared, `E_2(v_2)`: positive.
    pub area: i64,
    /// The same vertices before snapping, in pixels (f64): attributes are interpolated
    /// from these, so that the 1/256-pixel snap that makes coverage exact does not also
    /// perturb normals and positions (it would, by up to 1/512 pixel over the triangle's
    /// size: 1e-3 of the barycentrics of a triangle a few pixels wide).
    pub exact: [[f64; 2]; 3],
    /// `1 / edge(exact)`: the unsnapped doubled area's reciprocal.
    pub inv_exact_area: f64,
    /// `1/area` (f32), turning edge functions into screen-space barycentrics.
    pub inv_area: f32,
    /// `1/w` at the vertices: perspective-correct interpolation, and the depth test (it is
    /// affine in screen space).
    pub inv_w: [f32; 3],
    /// Barycentrics of each vertex in the original triangle (identity when not clipped).
    pub bary: [[f32; 3]; 3],
    /// Whether the sub-triangle's vertices are the original ones in order (no clipping, no
    /// reordering): then `bary` is the identity and is skipped.
    pub identity: bool,
    /// Covered pixel range, inclusive: `[x0, y0, x1, y1]`.
    pub bbox: [u32; 4],
}

/// What happened to one triangle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SetupCounts {
    /// Triangles cut by a clip plane (near, far or guard band).
    pub clipped: u64,
    /// Triangles entirely outside the view volume or covering no pixel centre's bounding box.
    pub culled: u64,
    /// Triangles of zero area (in 3D or once snapped to the sub-pixel grid).
    pub degenerate: u64,
}

/// The per-frame constants of the setup.
pub struct Screen {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Guard band in NDC units, per axis.
    guard: [f64; 2],
}

impl Screen {
    /// The screen of a `width × height` image.
    pub fn new(width: u32, height: u32) -> Self {
        Screen {
            width,
            height,
            guard: [
                GUARD_PIXELS * 2.0 / width as f64,
                GUARD_PIXELS * 2.0 / height as f64,
            ],
        }
    }

    /// The clip planes as `plane · clip ≥ 0`: near (`z ≥ −w`), far (`z ≤ w`), and the guard
    /// band `|x| ≤ g_x·w`, `|y| ≤ g_y·w`.
    #[inline(always)]
    fn planes(&self) -> [DVec4; 6] {
        let [gx, gy] = self.guard;
        [
            DVec4::new(0.0, 0.0, 1.0, 1.0),
            DVec4::new(0.0, 0.0, -1.0, 1.0),
            DVec4::new(1.0, 0.0, 0.0, gx),
            DVec4::new(-1.0, 0.0, 0.0, gx),
            DVec4::new(0.0, 1.0, 0.0, gy),
            DVec4::new(0.0, -1.0, 0.0, gy),
        ]
    }

    /// Screen position in pixels (unsnapped) of a clip-space point with `w > 0`: `x_s =
    /// (x/w + 1)/2 · width`, `y_s = (1 − y/w)/2 · height` (row 0 at the top, as the ray
    /// caster's pixel grid).
    #[inline(always)]
    fn to_screen(&self, c: DVec4) -> [f64; 2] {
        [
            (c.x / c.w + 1.0) * 0.5 * self.width as f64,
            (1.0 - c.y / c.w) * 0.5 * self.height as f64,
        ]
    }

    /// Which side of the clip planes triangle `clip` lies on.
    #[inline(always)]
    fn side(&self, clip: &[DVec4; 3]) -> Side {
        let mut side = Side::Inside;
        for p in &self.planes() {
            let d = clip.map(|c| p.dot(c));
            if d.iter().all(|&x| x < 0.0) {
                return Side::Outside;
            }
            if d.iter().any(|&x| x < 0.0) {
                side = Side::Cut;
            }
        }
        side
    }

    /// Clips triangle `clip` (clip-space corners) and appends its screen pieces to `out`.
    #[inline(always)]
    pub fn setup(&self, triangle: u32, clip: [DVec4; 3], out: &mut Vec<Setup>) -> SetupCounts {
        match self.side(&clip) {
            Side::Outside => SetupCounts::CULLED,
            // the common case: inside every plane, drawn as it is
            Side::Inside => {
                let screen = clip.map(|c| self.to_screen(c));
                match footprint(screen, self.width, self.height) {
                    Ok(f) => {
                        out.push(piece(triangle, corners(clip), screen, f, true));
                        SetupCounts::default()
                    }
                    Err(empty) => empty.counts(),
                }
            }
            Side::Cut => self.setup_cut(triangle, clip, out),
        }
    }

    /// The rows `[y0, y1]` that [`Self::setup`]'s pieces of triangle `clip` cover (`None`:
    /// no piece), with its counts; for binning. An unclipped triangle's footprint is all it
    /// takes; a clipped one is set up into `scratch`.
    #[inline(always)]
    pub fn rows(
        &self,
        triangle: u32,
        clip: [DVec4; 3],
        scratch: &mut Vec<Setup>,
    ) -> (SetupCounts, Option<[u32; 2]>) {
        match self.side(&clip) {
            Side::Outside => (SetupCounts::CULLED, None),
            Side::Inside => {
                let screen = clip.map(|c| self.to_screen(c));
                match footprint(screen, self.width, self.height) {
                    Ok(f) => (SetupCounts::default(), Some([f.bbox[1], f.bbox[3]])),
                    Err(empty) => (empty.counts(), None),
                }
            }
            Side::Cut => {
                scratch.clear();
                let counts = self.setup_cut(triangle, clip, scratch);
                let y0 = scratch.iter().map(|p| p.bbox[1]).min();
                let y1 = scratch.iter().map(|p| p.bbox[3]).max();
                (counts, y0.zip(y1).map(|(a, b)| [a, b]))
            }
        }
    }

    /// [`Self::setup`] of a triangle cut by a clip plane: Sutherland–Hodgman, then a fan of
    /// pieces. Rare, so kept out of line.
    #[inline(never)]
    fn setup_cut(&self, triangle: u32, clip: [DVec4; 3], out: &mut Vec<Setup>) -> SetupCounts {
        let mut counts = SetupCounts {
            clipped: 1,
            ..Default::default()
        };
        let mut poly: Vec<ClipVertex> = corners(clip).to_vec();
        for p in &self.planes() {
            poly = clip_polygon(&poly, p);
            if poly.len() < 3 {
                counts.culled = 1;
                return counts;
            }
        }
        let before = out.len();
        let mut area = 0i64;
        for k in 1..poly.len() - 1 {
            let tri = [poly[0], poly[k], poly[k + 1]];
            let screen = tri.map(|c| self.to_screen(c.clip));
            match footprint(screen, self.width, self.height) {
                Ok(f) => {
                    area += f.area;
                    out.push(piece(triangle, tri, screen, f, false));
                }
                Err(Empty::NoCentre(a)) => area += a,
                Err(Empty::Degenerate) => {}
            }
        }
        if out.len() == before {
            // nothing left: zero area on the grid, or no pixel centre in reach
            if area == 0 {
                counts.degenerate = 1;
            } else {
                counts.culled = 1;
            }
        }
        counts
    }
}

/// Where a triangle lies against the clip planes.
enum Side {
    /// Entirely outside one plane.
    Outside,
    /// Inside every plane.
    Inside,
    /// Cut by at least one plane.
    Cut,
}

/// Why a piece has no footprint.
enum Empty {
    /// Zero area once snapped.
    Degenerate,
    /// No pixel centre in its bounding box (with the snapped area's magnitude).
    NoCentre(i64),
}

impl Empty {
    fn counts(self) -> SetupCounts {
        match self {
            Empty::Degenerate => SetupCounts {
                degenerate: 1,
                ..Default::default()
            },
            Empty::NoCentre(_) => SetupCounts::CULLED,
        }
    }
}

impl SetupCounts {
    const CULLED: SetupCounts = SetupCounts {
        clipped: 0,
        culled: 1,
        degenerate: 0,
    };
}

/// A piece's place on the pixel grid: its vertices snapped to 1/256 pixel and ordered so
/// that `area > 0` (`swapped`: the second and third exchanged), and the pixels whose
/// centres its bounding box holds.
struct Footprint {
    v: [[i64; 2]; 3],
    area: i64,
    swapped: bool,
    bbox: [u32; 4],
}

/// The [`Footprint`] of the piece with screen positions `screen` (pixels) on a `width ×
/// height` grid: each coordinate rounded to the nearest 1/256 pixel.
#[inline(always)]
fn footprint(screen: [[f64; 2]; 3], width: u32, height: u32) -> Result<Footprint, Empty> {
    let mut v = screen.map(|p| p.map(|x| (x * ONE as f64).round() as i64));
    let mut area = edge(v[0], v[1], v[2]);
    if area == 0 {
        return Err(Empty::Degenerate);
    }
    let swapped = area < 0;
    if swapped {
        v.swap(1, 2);
        area = -area;
    }
    // pixels whose centre (x + ½) may lie inside: ceil((min − ½)) ..= floor((max − ½))
    let lo = |a: i64| ((a - ONE / 2) + ONE - 1).div_euclid(ONE);
    let hi = |a: i64| (a - ONE / 2).div_euclid(ONE);
    let (xs, ys) = (v.map(|p| p[0]), v.map(|p| p[1]));
    let x0 = lo(xs[0].min(xs[1]).min(xs[2])).max(0);
    let y0 = lo(ys[0].min(ys[1]).min(ys[2])).max(0);
    let x1 = hi(xs[0].max(xs[1]).max(xs[2])).min(width as i64 - 1);
    let y1 = hi(ys[0].max(ys[1]).max(ys[2])).min(height as i64 - 1);
    if x0 > x1 || y0 > y1 {
        return Err(Empty::NoCentre(area));
    }
    Ok(Footprint {
        v,
        area,
        swapped,
        bbox: [x0 as u32, y0 as u32, x1 as u32, y1 as u32],
    })
}

/// An unclipped triangle's corners as clip vertices (barycentrics the identity).
#[inline(always)]
fn corners(clip: [DVec4; 3]) -> [ClipVertex; 3] {
    let id = [DVec3::X, DVec3::Y, DVec3::Z];
    [0, 1, 2].map(|k| ClipVertex {
        clip: clip[k],
        bary: id[k],
    })
}

/// The piece of triangle `triangle` with clip vertices `tri`, screen positions `screen`
/// and footprint `f` (`original`: `tri` are the triangle's own corners, in order).
#[inline(always)]
fn piece(
    triangle: u32,
    mut tri: [ClipVertex; 3],
    mut exact: [[f64; 2]; 3],
    f: Footprint,
    original: bool,
) -> Setup {
    if f.swapped {
        tri.swap(1, 2);
        exact.swap(1, 2);
    }
    let exact_area = edge_f64(exact[0], exact[1], exact[2]);
    Setup {
        triangle,
        v: f.v,
        area: f.area,
        exact,
        inv_exact_area: if exact_area > 0.0 {
            1.0 / exact_area
        } else {
            0.0
        },
        inv_area: (1.0 / f.area as f64) as f32,
        inv_w: tri.map(|c| (1.0 / c.clip.w) as f32),
        bary: tri.map(|c| c.bary.to_array().map(|x| x as f32)),
        identity: original && !f.swapped,
        bbox: f.bbox,
    }
}

/// The edge function of the directed edge `a → b` at `p`:
/// `(b.x − a.x)(p.y − a.y) − (b.y − a.y)(p.x − a.x)`, exact. With y pointing down it is
/// positive for points on the interior side of a triangle whose `edge(v0, v1, v2) > 0`.
#[inline(always)]
pub fn edge(a: [i64; 2], b: [i64; 2], p: [i64; 2]) -> i64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// [`edge`] in f64 pixels (for interpolation weights, not coverage).
#[inline(always)]
pub fn edge_f64(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// The top-left fill rule for the directed edge `a → b` of a triangle with positive area
/// (y down): a pixel centre exactly on the edge belongs to the triangle iff the edge is a
/// *top* edge (horizontal, going right: interior below) or a *left* edge (going up). The
/// same edge seen from the neighbouring triangle runs the other way and is neither, so a
/// shared edge's pixels are drawn exactly once.
#[inline(always)]
pub fn is_top_left(a: [i64; 2], b: [i64; 2]) -> bool {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    dy < 0 || (dy == 0 && dx > 0)
}

/// Sutherland–Hodgman against one plane (`plane · clip ≥ 0` is kept).
fn clip_polygon(poly: &[ClipVertex], plane: &DVec4) -> Vec<ClipVertex> {
    let mut out = Vec::with_capacity(poly.len() + 1);
    for i in 0..poly.len() {
        let a = poly[i];
        let b = poly[(i + 1) % poly.len()];
        let (da, db) = (plane.dot(a.clip), plane.dot(b.clip));
        if da >= 0.0 {
            out.push(a);
        }
        if (da >= 0.0) != (db >= 0.0) {
            // the crossing point, always computed from the inside vertex towards the outside
            // one, so that both triangles sharing the edge get the very same point
            let (p, q, dp, dq) = if da >= 0.0 {
                (a, b, da, db)
            } else {
                (b, a, db, da)
            };
            let t = dp / (dp - dq);
            out.push(ClipVertex {
                clip: p.clip + (q.clip - p.clip) * t,
                bary: p.bary + (q.bary - p.bary) * t,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn top_left_rule_takes_each_shared_edge_once() {
        // every direction: exactly one of a→b and b→a is top-left
        for (dx, dy) in [
            (1, 0),
            (-1, 0),
            (0, 1),
            (0, -1),
            (3, 5),
            (-3, 5),
            (3, -5),
            (-3, -5),
        ] {
            let (a, b) = ([0, 0], [dx, dy]);
            assert_ne!(is_top_left(a, b), is_top_left(b, a), "({dx}, {dy})");
        }
        // the axis-aligned right triangle (0,0), (10,0), (0,10) (y down) has a top edge and a
        // left edge
        let (v0, v1, v2) = ([0, 0], [10, 0], [0, 10]);
        assert!(edge(v0, v1, v2) > 0);
        assert!(is_top_left(v0, v1), "top");
        assert!(is_top_left(v2, v0), "left");
        assert!(!is_top_left(v1, v2), "the hypotenuse is bottom-right");
    }

    /// Binning's [`Screen::rows`] gives the rows and counts of [`Screen::setup`]'s pieces,
    /// on triangles from sub-pixel slivers (degenerate once snapped, or between centres) to
    /// ones past the guard band and through the near plane.
    #[test]
    fn binning_rows_are_the_pieces_rows() {
        let screen = Screen::new(97, 61);
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut pieces, mut scratch) = (Vec::new(), Vec::new());
        let mut seen = [0u32; 5]; // pieces, clipped, culled, degenerate, several pieces
        for t in 0..20_000u32 {
            let scale = [2e-5, 0.02, 1.0, 30.0, 3e6][t as usize % 5];
            let clip: [DVec4; 3] = std::array::from_fn(|_| {
                let w = if rnd() < 0.1 {
                    rnd() - 0.5
                } else {
                    0.2 + 2.0 * rnd()
                };
                let z = (rnd() - 0.3) * 2.0 * w.abs();
                DVec4::new((rnd() - 0.5) * scale * w, (rnd() - 0.5) * scale * w, z, w)
            });
            pieces.clear();
            let want = screen.setup(t, clip, &mut pieces);
            let (got, rows) = screen.rows(t, clip, &mut scratch);
            assert_eq!(got, want, "triangle {t}: counts");
            let y0 = pieces.iter().map(|p| p.bbox[1]).min();
            let y1 = pieces.iter().map(|p| p.bbox[3]).max();
            assert_eq!(rows, y0.zip(y1).map(|(a, b)| [a, b]), "triangle {t}: rows");
            seen[0] += u32::from(!pieces.is_empty());
            seen[1] += want.clipped as u32;
            seen[2] += want.culled as u32;
            seen[3] += want.degenerate as u32;
            seen[4] += u32::from(pieces.len() > 1);
        }
        // every case was met, often enough to count
        assert!(seen.iter().all(|&n| n > 100), "{seen:?}");
    }

    #[test]
    fn clipping_keeps_barycentrics_consistent() {
        // a triangle crossing the near plane: every clipped vertex's clip position is the
        // barycentric combination of the originals
        let s = Screen::new(64, 64);
        let c = [
            DVec4::new(0.0, 0.0, -2.0, 0.5),
            DVec4::new(1.0, 0.0, 3.0, 4.0),
            DVec4::new(0.0, 1.0, 3.0, 4.0),
        ];
        let mut poly: Vec<ClipVertex> = (0..3)
            .map(|k| ClipVertex {
                clip: c[k],
                bary: [DVec3::X, DVec3::Y, DVec3::Z][k],
            })
            .collect();
        for p in &s.planes() {
            poly = clip_polygon(&poly, p);
        }
        assert!(poly.len() >= 3);
        for v in &poly {
            let want = c[0] * v.bary.x + c[1] * v.bary.y + c[2] * v.bary.z;
            assert!((want - v.clip).abs().max_element() < 1e-12);
            assert!(v.clip.z >= -v.clip.w - 1e-12, "inside the near plane");
            assert!((v.bary.x + v.bary.y + v.bary.z - 1.0).abs() < 1e-12);
        }
    }
}
