//! The resolve's steps per run (the pixels of a row one piece won, up to [`LANES`]): how
//! long the run is, and its colours stored as the frame's RGB triples. [`Portable`]'s are
//! loops over the lanes; [`Avx2`]'s find the run by one compare of eight winners and store
//! eight colours as three interleaved registers. Both give the same lengths and the same
//! pixels.

use super::isa::Portable;
use super::{LANES, gouraud_mix};
use crate::math::Rgb;

/// A run's length and its colours' store.
pub(super) trait RunLanes {
    /// How many pixels from `at` on, at most `left` (`1..=LANES`), have `winner[at]`'s
    /// winner. `winner` reaches at least [`LANES`] pixels past `at`.
    fn run_length(winner: &[u32], at: usize, left: usize) -> usize;

    /// Gouraud's colours of a run: pixel `at + j` of `out`, for `j < n` (`n ≤ LANES`), is
    /// the vertex colours `c` interpolated with lane `j` of the weights `beta`
    /// ([`gouraud_mix`]: `(c_0·β_0 + c_1·β_1) + c_2·β_2` in every channel, in f32). The lanes past `n` may
    /// be stored too, as pixels up to `at + LANES` that exist: a caller that writes every
    /// pixel in order, each after the ones before it, overwrites them.
    fn gouraud_ahead(
        out: &mut [[f32; 3]],
        at: usize,
        n: usize,
        c: &[Rgb<f32>; 3],
        beta: &[[f32; LANES]; 3],
    );
}

impl RunLanes for Portable {
    #[inline(always)]
    fn run_length(winner: &[u32], at: usize, left: usize) -> usize {
        let pi = winner[at];
        winner[at..at + left]
            .iter()
            .take_while(|&&p| p == pi)
            .count()
    }

    #[inline(always)]
    fn gouraud_ahead(
        out: &mut [[f32; 3]],
        at: usize,
        n: usize,
        c: &[Rgb<f32>; 3],
        beta: &[[f32; LANES]; 3],
    ) {
        for (j, o) in out[at..at + n].iter_mut().enumerate() {
            let v = gouraud_mix(c, [beta[0][j], beta[1][j], beta[2][j]]);
            *o = [v.r, v.g, v.b];
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use crate::raster::isa::Avx2;
    use core::arch::x86_64::*;

    impl RunLanes for Avx2 {
        #[inline(always)]
        fn run_length(winner: &[u32], at: usize, left: usize) -> usize {
            let lanes = &winner[at..at + LANES];
            // SAFETY: only compiled into code with AVX2 enabled, run where the CPU has it
            // (see `Avx2`); the load is of the eight u32 of `lanes`
            let same = unsafe {
                let v = _mm256_loadu_si256(lanes.as_ptr().cast());
                let eq = _mm256_cmpeq_epi32(v, _mm256_set1_epi32(lanes[0] as i32));
                _mm256_movemask_ps(_mm256_castsi256_ps(eq)) as u32
            };
            // lane 0 is always set: the run is the trailing ones
            ((!same).trailing_zeros() as usize).min(left)
        }

        #[inline(always)]
        fn gouraud_ahead(
            out: &mut [[f32; 3]],
            at: usize,
            n: usize,
            c: &[Rgb<f32>; 3],
            beta: &[[f32; LANES]; 3],
        ) {
            if at + LANES > out.len() {
                return Portable::gouraud_ahead(out, at, n, c, beta);
            }
            let dst = &mut out[at..at + LANES];
            // SAFETY: as above; the loads are of `beta`'s rows, the stores of the 24 f32 of
            // `dst`
            unsafe {
                let b = [
                    _mm256_loadu_ps(beta[0].as_ptr()),
                    _mm256_loadu_ps(beta[1].as_ptr()),
                    _mm256_loadu_ps(beta[2].as_ptr()),
                ];
                // one channel: (c_0·β_0 + c_1·β_1) + c_2·β_2, the scalar order
                let ch = [
                    [c[0].r, c[1].r, c[2].r],
                    [c[0].g, c[1].g, c[2].g],
                    [c[0].b, c[1].b, c[2].b],
                ];
                let mut v = [_mm256_setzero_ps(); 3];
                for (vk, k) in v.iter_mut().zip(ch) {
                    *vk = _mm256_add_ps(
                        _mm256_add_ps(
                            _mm256_mul_ps(_mm256_set1_ps(k[0]), b[0]),
                            _mm256_mul_ps(_mm256_set1_ps(k[1]), b[1]),
                        ),
                        _mm256_mul_ps(_mm256_set1_ps(k[2]), b[2]),
                    );
                }
                let [r, g, b] = v;
                // the 24 values r0 g0 b0 r1 … b7 as three registers: register k's lane l is
                // pixel (8k + l) / 3's channel (8k + l) % 3. Each channel is spread by one
                // index per register (the pixel of each lane), and the three are blended by
                // each lane's channel
                let p0 = _mm256_setr_epi32(0, 0, 0, 1, 1, 1, 2, 2);
                let p1 = _mm256_setr_epi32(2, 3, 3, 3, 4, 4, 4, 5);
                let p2 = _mm256_setr_epi32(5, 5, 6, 6, 6, 7, 7, 7);
                // (the lanes of g and b; r takes the rest)
                let o0 = _mm256_blend_ps::<0b0010_0100>(
                    _mm256_blend_ps::<0b1001_0010>(
                        _mm256_permutevar8x32_ps(r, p0),
                        _mm256_permutevar8x32_ps(g, p0),
                    ),
                    _mm256_permutevar8x32_ps(b, p0),
                );
                let o1 = _mm256_blend_ps::<0b0100_1001>(
                    _mm256_blend_ps::<0b0010_0100>(
                        _mm256_permutevar8x32_ps(r, p1),
                        _mm256_permutevar8x32_ps(g, p1),
                    ),
                    _mm256_permutevar8x32_ps(b, p1),
                );
                let o2 = _mm256_blend_ps::<0b1001_0010>(
                    _mm256_blend_ps::<0b0100_1001>(
                        _mm256_permutevar8x32_ps(r, p2),
                        _mm256_permutevar8x32_ps(g, p2),
                    ),
                    _mm256_permutevar8x32_ps(b, p2),
                );
                let f = dst.as_mut_ptr().cast::<f32>();
                _mm256_storeu_ps(f, o0);
                _mm256_storeu_ps(f.add(8), o1);
                _mm256_storeu_ps(f.add(16), o2);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Avx2's run lengths and stores are Portable's: every start and limit over winners
    /// with runs of every length, and every run length stored into a row at every offset
    /// (the last lanes' ahead-stores checked to stay inside `at..at + LANES` and the row).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_runs_are_the_portable_runs() {
        use crate::raster::isa::Avx2;
        if !crate::simd::wide() {
            eprintln!("no AVX2 here: the AVX2 runs are not taken, nothing to compare");
            return;
        }
        #[target_feature(enable = "avx,avx2,fma")]
        fn length(winner: &[u32], at: usize, left: usize) -> usize {
            Avx2::run_length(winner, at, left)
        }
        #[target_feature(enable = "avx,avx2,fma")]
        fn gouraud(
            out: &mut [[f32; 3]],
            at: usize,
            n: usize,
            c: &[Rgb<f32>; 3],
            beta: &[[f32; LANES]; 3],
        ) {
            Avx2::gouraud_ahead(out, at, n, c, beta)
        }
        // runs of 1 to 11 of ids that repeat (a run may be followed by the same id later)
        let mut winner = Vec::new();
        let mut x = 0x2545_f491_4f6c_dd1du64;
        while winner.len() < 4000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let (id, len) = ((x % 5) as u32, 1 + (x >> 8) % 11);
            winner.extend(std::iter::repeat_n(id, len as usize));
        }
        let n = winner.len() - LANES;
        let mut longest = 0;
        for at in 0..n {
            for left in 1..=LANES {
                // SAFETY: `wide()` found AVX2 and FMA
                let got = unsafe { length(&winner, at, left) };
                assert_eq!(
                    got,
                    Portable::run_length(&winner, at, left),
                    "at {at}, left {left}"
                );
                longest = longest.max(got);
            }
        }
        assert_eq!(longest, LANES);
        // colours and weights whose products and sums round (the order is what is tested)
        let c = [
            Rgb::new(0.3f32, 1.7, 1e-3),
            Rgb::new(2.9, 0.1, 7.3),
            Rgb::new(1e4, 0.37, 0.011),
        ];
        let beta: [[f32; LANES]; 3] = std::array::from_fn(|k| {
            std::array::from_fn(|j| ((k * LANES + j) as f32).sin().abs() / 3.0)
        });
        let want_lane = |j: usize| {
            let v = c[0] * beta[0][j] + c[1] * beta[1][j] + c[2] * beta[2][j];
            [v.r, v.g, v.b]
        };
        let row = 3 * LANES;
        for at in 0..row {
            for k in 1..=LANES.min(row - at) {
                let mut want = vec![[f32::NAN; 3]; row];
                let mut got = want.clone();
                Portable::gouraud_ahead(&mut want, at, k, &c, &beta);
                // SAFETY: as above
                unsafe { gouraud(&mut got, at, k, &c, &beta) };
                for (p, (g, w)) in got.iter().zip(&want).enumerate() {
                    let j = p.wrapping_sub(at);
                    if j < k {
                        assert_eq!(g, w, "pixel {p} of a run of {k} at {at}");
                        assert_eq!(*g, want_lane(j));
                    } else if j < LANES {
                        // stored ahead, or left
                        assert!(g[0].is_nan() || *g == want_lane(j), "pixel {p}: {g:?}");
                    } else {
                        assert!(g.iter().all(|v| v.is_nan()), "pixel {p} outside the lanes");
                    }
                }
            }
        }
    }
}
