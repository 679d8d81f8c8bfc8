//! The resolve's steps per run (the pixels of a row one piece won, up to [`LANES`]): how
//! long the run is, and its colours stored as the frame's RGB triples. [`Portable`]'s are
//! loops over the lanes; [`Avx2`]'s find the run by one compare of eight winners and store
//! eight colours as three interleaved registers. Both give the same lengths and the same
//! pixels.

use super::isa::Portable;
use super::{F8, LANES};
use crate::math::Rgb;

/// A run's length and its colours' store.
pub(super) trait RunLanes {
    /// How many pixels from `at` on, at most `left` (`1..=LANES`), have `winner[at]`'s
    /// winner. `winner` reaches at least [`LANES`] pixels past `at`.
    fn run_length(winner: &[u32], at: usize, left: usize) -> usize;

    /// Stores lane `j` of `c` as pixel `at + j` of `out`, for `j < n` (`n ≤ LANES`). The
    /// lanes past `n` may be stored too, as pixels up to `at + LANES` that exist: a caller
    /// that writes every pixel in order, each after the ones before it, overwrites them.
    fn store_rgb_ahead(out: &mut [[f32; 3]], at: usize, n: usize, c: &Rgb<F8>);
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
    fn store_rgb_ahead(out: &mut [[f32; 3]], at: usize, n: usize, c: &Rgb<F8>) {
        for (j, o) in out[at..at + n].iter_mut().enumerate() {
            *o = [c.r.0[j], c.g.0[j], c.b.0[j]];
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
        fn store_rgb_ahead(out: &mut [[f32; 3]], at: usize, n: usize, c: &Rgb<F8>) {
            if at + LANES > out.len() {
                return Portable::store_rgb_ahead(out, at, n, c);
            }
            let dst = &mut out[at..at + LANES];
            // SAFETY: as above; the stores are of the 24 f32 of `dst`
            unsafe {
                let r = _mm256_loadu_ps(c.r.0.as_ptr());
                let g = _mm256_loadu_ps(c.g.0.as_ptr());
                let b = _mm256_loadu_ps(c.b.0.as_ptr());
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
    use crate::math::Lanes;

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
        fn store(out: &mut [[f32; 3]], at: usize, n: usize, c: &Rgb<F8>) {
            Avx2::store_rgb_ahead(out, at, n, c)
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
        let c = Rgb::new(
            Lanes(std::array::from_fn(|j| j as f32 + 0.25)),
            Lanes(std::array::from_fn(|j| -(j as f32) - 0.5)),
            Lanes(std::array::from_fn(|j| 100.0 + j as f32)),
        );
        let row = 3 * LANES;
        for at in 0..row {
            for k in 1..=LANES.min(row - at) {
                let mut want = vec![[f32::NAN; 3]; row];
                let mut got = want.clone();
                Portable::store_rgb_ahead(&mut want, at, k, &c);
                // SAFETY: as above
                unsafe { store(&mut got, at, k, &c) };
                for (p, (g, w)) in got.iter().zip(&want).enumerate() {
                    let j = p.wrapping_sub(at);
                    if j < k {
                        assert_eq!(g, w, "pixel {p} of a run of {k} at {at}");
                    } else if j < LANES {
                        // stored ahead, or left
                        let l = c.lane(j);
                        assert!(g[0].is_nan() || *g == [l.r, l.g, l.b], "pixel {p}: {g:?}");
                    } else {
                        assert!(g.iter().all(|v| v.is_nan()), "pixel {p} outside the lanes");
                    }
                }
            }
        }
    }
}
