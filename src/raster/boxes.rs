//! The depth test of a small piece over its whole bounding box, eight pixels of a row at a
//! time in AVX2 integer lanes: the visibility of a mesh whose triangles are a few pixels
//! to a few dozen wide, where walking each row's run (two floor steps, a scalar tail) costs
//! more per pixel than testing every centre of the box side by side.
//!
//! Two implementations of one trait, as the traversal's lanes: [`Portable`]'s (the
//! baseline: no box test, every piece walks its rows' runs) and [`Avx2`]'s, taken in the
//! band's AVX2 copy. Both give the same depth and winner at every pixel, and the same fragment count:
//! the covered centres are those the edge functions with the top-left rule's bias take,
//! and each lane's depth is [`super::depth_run`]'s, operation for operation.

use super::isa::Portable;
use super::setup::{self, Setup};

/// A piece's box test, or none.
pub(super) trait BoxTest {
    /// The depth test of piece `pi` over its bounding box, on rows `y_base..=y1` of a band
    /// buffer whose rows are `w` pixels (and which reaches [`super::LANES`] pixels past its
    /// last row): `Some(fragments)` when done, `None` when the piece takes the runs' path.
    fn depth_box(
        s: &Setup,
        pi: u32,
        depth: &mut [u32],
        winner: &mut [u32],
        w: usize,
        y_base: u32,
        y1: u32,
    ) -> Option<u64>;
}

/// No box test: every piece walks its rows' runs.
impl BoxTest for Portable {
    #[inline(always)]
    fn depth_box(
        _: &Setup,
        _: u32,
        _: &mut [u32],
        _: &mut [u32],
        _: usize,
        _: u32,
        _: u32,
    ) -> Option<u64> {
        None
    }
}

/// What a box test needs of a piece: its box's first row `ya` and last `yb` within the
/// band, its width and number of eight-pixel groups, and each edge function's value at
/// the box's first centre, its steps per pixel in x and y, and its top-left bias — or
/// `None` when the piece is better walked by runs (a box it fills less than about a
/// quarter of, as a sliver's) or its edge values leave i32 over the padded box.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(super) struct BoxPlan {
    pub ya: u32,
    pub yb: u32,
    pub width: usize,
    pub groups: usize,
    pub e0: [i64; 3],
    pub step_x: [i64; 3],
    pub step_y: [i64; 3],
    pub bias: [i32; 3],
}

/// The [`BoxPlan`] of piece `s` on rows `y_base..=y1` (`Some(None)`: no row of it there).
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
#[inline(always)]
pub(super) fn plan(s: &Setup, y_base: u32, y1: u32) -> Option<Option<BoxPlan>> {
    const LANES: usize = super::LANES;
    let [bx0, by0, bx1, by1] = s.bbox;
    let width = (bx1 - bx0 + 1) as usize;
    let groups = width.div_ceil(LANES);
    let box_px = (groups * LANES) as i64 * i64::from(by1 - by0 + 1);
    // twice the triangle's area in pixels is `area / ONE²`: the padded box at most ~4× the
    // triangle (a right triangle filling its box is ½ of it), or small anyway
    let one2 = setup::ONE * setup::ONE;
    if box_px * one2 > 2 * s.area + 64 * one2 {
        return None;
    }
    let (ya, yb) = (by0.max(y_base), by1.min(y1));
    if ya > yb {
        return Some(None);
    }
    let (step_x, step_y, bias) = super::edge_steps(s);
    let bias = bias.map(|b| b as i32);
    let e0 = super::edges_at(s, bx0, ya);
    // an affine function's extremes over the padded box are at its corners
    let (last_x, last_y) = ((groups * LANES - 1) as i64, i64::from(yb - ya));
    for k in 0..3 {
        for (i, j) in [(0, 0), (last_x, 0), (0, last_y), (last_x, last_y)] {
            if (e0[k] + i * step_x[k] + j * step_y[k]).abs() >= i64::from(i32::MAX) {
                return None;
            }
        }
    }
    Some(Some(BoxPlan {
        ya,
        yb,
        width,
        groups,
        e0,
        step_x,
        step_y,
        bias,
    }))
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use crate::raster::isa::Avx2;
    use core::arch::x86_64::*;

    /// The box test in AVX2 lanes.
    impl BoxTest for Avx2 {
        #[inline(always)]
        fn depth_box(
            s: &Setup,
            pi: u32,
            depth: &mut [u32],
            winner: &mut [u32],
            w: usize,
            y_base: u32,
            y1: u32,
        ) -> Option<u64> {
            let p = match plan(s, y_base, y1)? {
                Some(p) => p,
                None => return Some(0),
            };
            // SAFETY: only reached from code compiled with AVX2 and run where the CPU has
            // it (see the type's doc); every load and store is of eight u32 inside
            // `depth`/`winner`, checked by the slicing
            Some(unsafe { run(s, pi, depth, winner, w, y_base, &p) })
        }
    }

    /// Lane `j` of the group at the box's first column, for edge `k`: `e0 + j·step_x`.
    #[inline(always)]
    unsafe fn first_lanes(e0: i64, step_x: i64) -> __m256i {
        let mut l = [0i32; 8];
        for (j, v) in l.iter_mut().enumerate() {
            *v = (e0 + j as i64 * step_x) as i32;
        }
        unsafe { _mm256_loadu_si256(l.as_ptr().cast()) }
    }

    #[inline(always)]
    unsafe fn run(
        s: &Setup,
        pi: u32,
        depth: &mut [u32],
        winner: &mut [u32],
        w: usize,
        y_base: u32,
        p: &BoxPlan,
    ) -> u64 {
        const LANES: usize = super::super::LANES;
        unsafe {
            // (no closures here: a closure is compiled without AVX, and its intrinsics
            // would be calls)
            let (e0, sx, sy, bias) = (p.e0, p.step_x, p.step_y, p.bias);
            let mut row = [
                first_lanes(e0[0], sx[0]),
                first_lanes(e0[1], sx[1]),
                first_lanes(e0[2], sx[2]),
            ];
            // (wrapping steps: one is taken past the last group and row, whose values are
            // not used; every value used is the exact one, inside i32)
            let lanes = LANES as i64;
            let group_step = [
                _mm256_set1_epi32((sx[0] * lanes) as i32),
                _mm256_set1_epi32((sx[1] * lanes) as i32),
                _mm256_set1_epi32((sx[2] * lanes) as i32),
            ];
            let row_step = [
                _mm256_set1_epi32(sy[0] as i32),
                _mm256_set1_epi32(sy[1] as i32),
                _mm256_set1_epi32(sy[2] as i32),
            ];
            // e ≥ bias ⇔ e > bias − 1
            let floor = [
                _mm256_set1_epi32(bias[0] - 1),
                _mm256_set1_epi32(bias[1] - 1),
                _mm256_set1_epi32(bias[2] - 1),
            ];
            let index = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
            let width = _mm256_set1_epi32(p.width as i32);
            let inv_area = _mm256_set1_ps(s.inv_area);
            let q0 = _mm256_set1_ps(s.inv_w[0]);
            let d1 = _mm256_set1_ps(s.inv_w[1] - s.inv_w[0]);
            let d2 = _mm256_set1_ps(s.inv_w[2] - s.inv_w[0]);
            let sign = _mm256_set1_epi32(i32::MIN);
            let none = _mm256_set1_epi32(-1);
            let piece = _mm256_set1_epi32(pi as i32);
            let bx0 = s.bbox[0] as usize;
            let mut fragments = 0u64;
            for y in p.ya..=p.yb {
                let base = (y - y_base) as usize * w + bx0;
                let mut e = row;
                let mut column = index;
                for g in 0..p.groups {
                    let at = base + g * LANES;
                    let dep = &mut depth[at..at + LANES];
                    let win = &mut winner[at..at + LANES];
                    let covered = _mm256_and_si256(
                        _mm256_and_si256(
                            _mm256_cmpgt_epi32(e[0], floor[0]),
                            _mm256_cmpgt_epi32(e[1], floor[1]),
                        ),
                        _mm256_and_si256(
                            _mm256_cmpgt_epi32(e[2], floor[2]),
                            _mm256_cmpgt_epi32(width, column),
                        ),
                    );
                    // depth_run's `−(q_0 + λ_1·(q_1 − q_0) + λ_2·(q_2 − q_0))`, λ_k = E_k·(1/area),
                    // then `+ 0` (−0 as +0) and `ordered`'s bits
                    let l1 = _mm256_mul_ps(_mm256_cvtepi32_ps(e[1]), inv_area);
                    let l2 = _mm256_mul_ps(_mm256_cvtepi32_ps(e[2]), inv_area);
                    let q = _mm256_add_ps(
                        _mm256_add_ps(q0, _mm256_mul_ps(l1, d1)),
                        _mm256_mul_ps(l2, d2),
                    );
                    let z = _mm256_add_ps(
                        _mm256_xor_ps(q, _mm256_castsi256_ps(sign)),
                        _mm256_setzero_ps(),
                    );
                    let b = _mm256_castps_si256(z);
                    let d = _mm256_xor_si256(b, _mm256_or_si256(_mm256_srai_epi32(b, 31), sign));
                    let old = _mm256_loadu_si256(dep.as_ptr().cast());
                    let old_win = _mm256_loadu_si256(win.as_ptr().cast());
                    // unsigned d < old, or equal where no piece has won yet
                    let less =
                        _mm256_cmpgt_epi32(_mm256_xor_si256(old, sign), _mm256_xor_si256(d, sign));
                    let tie = _mm256_and_si256(
                        _mm256_cmpeq_epi32(d, old),
                        _mm256_cmpeq_epi32(old_win, none),
                    );
                    let take = _mm256_and_si256(covered, _mm256_or_si256(less, tie));
                    _mm256_storeu_si256(dep.as_mut_ptr().cast(), _mm256_blendv_epi8(old, d, take));
                    _mm256_storeu_si256(
                        win.as_mut_ptr().cast(),
                        _mm256_blendv_epi8(old_win, piece, take),
                    );
                    let mask = _mm256_movemask_ps(_mm256_castsi256_ps(covered)) as u32;
                    fragments += u64::from(mask.count_ones());
                    for k in 0..3 {
                        e[k] = _mm256_add_epi32(e[k], group_step[k]);
                    }
                    column = _mm256_add_epi32(column, _mm256_set1_epi32(LANES as i32));
                }
                for k in 0..3 {
                    row[k] = _mm256_add_epi32(row[k], row_step[k]);
                }
            }
            fragments
        }
    }
}
