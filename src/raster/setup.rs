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

    /// Fixed-point screen position of a clip-space point with `w > 0`: `x_s = (x/w + 1)/2 ·
    /// width`, `y_s = (1 − y/w)/2 · height` (row 0 at the top, as the ray caster's pixel
    /// grid), rounded to the nearest 1/256 pixel.
    fn snap(&self, c: DVec4) -> [i64; 2] {
        self.to_screen(c).map(|v| (v * ONE as f64).round() as i64)
    }

    /// Screen position in pixels (unsnapped).
    fn to_screen(&self, c: DVec4) -> [f64; 2] {
        [
            (c.x / c.w + 1.0) * 0.5 * self.width as f64,
            (1.0 - c.y / c.w) * 0.5 * self.height as f64,
        ]
    }

    /// Clips triangle `clip` (clip-space corners) and appends its screen pieces to `out`.
    pub fn setup(&self, triangle: u32, clip: [DVec4; 3], out: &mut Vec<Setup>) -> SetupCounts {
        let mut counts = SetupCounts::default();
        let planes = self.planes();
        let dist = |p: &DVec4, c: &DVec4| p.dot(*c);
        let mut any_cut = false;
        for p in &planes {
            let d = clip.map(|c| dist(p, &c));
            if d.iter().all(|&x| x < 0.0) {
                counts.culled = 1;
                return counts;
            }
            if d.iter().any(|&x| x < 0.0) {
                any_cut = true;
            }
        }
        let id = [DVec3::X, DVec3::Y, DVec3::Z];
        let corner = |k: usize| ClipVertex {
            clip: clip[k],
            bary: id[k],
        };
        let before = out.len();
        if !any_cut {
            // the common case: inside every plane, drawn as it is
            let tri = [corner(0), corner(1), corner(2)];
            self.piece(triangle, tri, true, out);
            if out.len() == before {
                if self.snapped_area(&tri) == 0 {
                    counts.degenerate = 1;
                } else {
                    counts.culled = 1;
                }
            }
            return counts;
        }
        counts.clipped = 1;
        let mut poly: Vec<ClipVertex> = (0..3).map(corner).collect();
        for p in &planes {
            poly = clip_polygon(&poly, p);
            if poly.len() < 3 {
                counts.culled = 1;
                return counts;
            }
        }
        for k in 1..poly.len() - 1 {
            self.piece(triangle, [poly[0], poly[k], poly[k + 1]], false, out);
        }
        if out.len() == before {
            // nothing left: zero area on the grid, or no pixel centre in reach
            if self.snapped_area(&poly) == 0 {
                counts.degenerate = 1;
            } else {
                counts.culled = 1;
            }
        }
        counts
    }

    fn snapped_area(&self, poly: &[ClipVertex]) -> i64 {
        let s0 = self.snap(poly[0].clip);
        let mut a = 0i64;
        for k in 1..poly.len().saturating_sub(1) {
            a += edge(s0, self.snap(poly[k].clip), self.snap(poly[k + 1].clip)).abs();
        }
        a
    }

    fn piece(&self, triangle: u32, tri: [ClipVertex; 3], original: bool, out: &mut Vec<Setup>) {
        let mut v = tri.map(|c| self.snap(c.clip));
        let mut tri = tri;
        let mut area = edge(v[0], v[1], v[2]);
        if area == 0 {
            return;
        }
        let mut identity = original;
        if area < 0 {
            v.swap(1, 2);
            tri.swap(1, 2);
            area = -area;
            identity = false;
        }
        // pixels whose centre (x + ½) may lie inside: ceil((min − ½)) ..= floor((max − ½))
        let lo = |a: i64| ((a - ONE / 2) + ONE - 1).div_euclid(ONE);
        let hi = |a: i64| (a - ONE / 2).div_euclid(ONE);
        let (xs, ys) = (v.map(|p| p[0]), v.map(|p| p[1]));
        let x0 = lo(*xs.iter().min().unwrap()).max(0);
        let y0 = lo(*ys.iter().min().unwrap()).max(0);
        let x1 = hi(*xs.iter().max().unwrap()).min(self.width as i64 - 1);
        let y1 = hi(*ys.iter().max().unwrap()).min(self.height as i64 - 1);
        if x0 > x1 || y0 > y1 {
            return;
        }
        let exact = tri.map(|c| self.to_screen(c.clip));
        let exact_area = edge_f64(exact[0], exact[1], exact[2]);
        out.push(Setup {
            triangle,
            v,
            area,
            exact,
            inv_exact_area: if exact_area > 0.0 {
                1.0 / exact_area
            } else {
                0.0
            },
            inv_area: (1.0 / area as f64) as f32,
            inv_w: tri.map(|c| (1.0 / c.clip.w) as f32),
            bary: tri.map(|c| c.bary.to_array().map(|x| x as f32)),
            identity,
            bbox: [x0 as u32, y0 as u32, x1 as u32, y1 as u32],
        });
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
