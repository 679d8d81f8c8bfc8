//! Heatmaps: a per-pixel scalar map drawn with a colour map, with a colour bar and its scale
//! (the numbers at its ends and middle) printed under the image.
//!
//! Signed maps use a diverging map (red = the test is too bright, blue = too dark, white =
//! 0), magnitudes a perceptually uniform one (viridis for absolute error, magma for FLIP, as
//! FLIP's own tool). The scale is always symmetric for signed maps: `[−R, R]`.

/// An 8-bit RGB picture.
#[derive(Clone, Debug, PartialEq)]
pub struct Picture {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major pixels.
    pub pixels: Vec<[u8; 3]>,
}

/// How a map's values become colours.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scale {
    /// Values in `[−range, range]`, diverging (red positive, blue negative).
    Signed {
        /// Half-width of the scale (values beyond it are clamped).
        range: f32,
    },
    /// Values in `[0, max]` with viridis.
    Magnitude {
        /// Top of the scale.
        max: f32,
    },
    /// Values in `[0, max]` with magma (FLIP's map).
    Flip {
        /// Top of the scale (1 for FLIP).
        max: f32,
    },
}

const BAR: u32 = 12;
const GAP: u32 = 3;
const GLYPH_W: u32 = 5;
const GLYPH_H: u32 = 7;
const MIN_WIDTH: u32 = 200;

impl Scale {
    /// The colour of value `v` (NaN is drawn black: no data).
    pub fn colour(self, v: f32) -> [u8; 3] {
        if v.is_nan() {
            return [0, 0, 0];
        }
        let c = match self {
            Scale::Signed { range } => {
                let t = if range > 0.0 { v / range } else { 0.0 };
                // RED_BLUE runs red (0) → white (0.5) → blue (1)
                colorous::RED_BLUE.eval_continuous((0.5 - 0.5 * t.clamp(-1.0, 1.0)) as f64)
            }
            Scale::Magnitude { max } => colorous::VIRIDIS.eval_continuous(unit(v, max)),
            Scale::Flip { max } => colorous::MAGMA.eval_continuous(unit(v, max)),
        };
        [c.r, c.g, c.b]
    }

    /// The values at the two ends of the scale.
    pub fn ends(self) -> (f32, f32) {
        match self {
            Scale::Signed { range } => (-range, range),
            Scale::Magnitude { max } | Scale::Flip { max } => (0.0, max),
        }
    }
}

fn unit(v: f32, max: f32) -> f64 {
    if max > 0.0 {
        (v / max).clamp(0.0, 1.0) as f64
    } else {
        0.0
    }
}

/// Draws `values` (`width·height`, row-major) with `scale`, and under it the colour bar with
/// the values at its left end, middle and right end printed in a 5×7 pixel font.
pub fn heatmap(values: &[f32], width: u32, height: u32, scale: Scale) -> Picture {
    let cw = width.max(MIN_WIDTH);
    let ch = height + GAP + BAR + GAP + GLYPH_H + GAP;
    let mut p = Picture {
        width: cw,
        height: ch,
        pixels: vec![[255, 255, 255]; (cw * ch) as usize],
    };
    for y in 0..height {
        for x in 0..width {
            p.pixels[(y * cw + x) as usize] = scale.colour(values[(y * width + x) as usize]);
        }
    }
    let (lo, hi) = scale.ends();
    let y0 = height + GAP;
    for x in 0..cw {
        let t = x as f32 / (cw - 1).max(1) as f32;
        let c = scale.colour(lo + t * (hi - lo));
        for y in y0..y0 + BAR {
            p.pixels[(y * cw + x) as usize] = c;
        }
    }
    let ty = y0 + BAR + GAP;
    let labels = [
        (label(lo), 0.0f32),
        (label(0.5 * (lo + hi)), 0.5),
        (label(hi), 1.0),
    ];
    for (text, at) in labels {
        let tw = text.len() as u32 * (GLYPH_W + 1);
        let x =
            ((at * cw as f32) as i64 - (at * tw as f32) as i64).clamp(0, (cw - tw.min(cw)) as i64);
        draw_text(&mut p, x as u32, ty, &text);
    }
    p
}

/// Puts pictures side by side, top-aligned, 8 white pixels apart.
pub fn side_by_side(pictures: &[Picture]) -> Picture {
    let gap = 8;
    let w = pictures.iter().map(|p| p.width).sum::<u32>()
        + gap * pictures.len().saturating_sub(1) as u32;
    let h = pictures.iter().map(|p| p.height).max().unwrap_or(0);
    let mut out = Picture {
        width: w,
        height: h,
        pixels: vec![[255, 255, 255]; (w * h) as usize],
    };
    let mut x0 = 0;
    for p in pictures {
        for y in 0..p.height {
            let src = &p.pixels[(y * p.width) as usize..((y + 1) * p.width) as usize];
            let d = (y * w + x0) as usize;
            out.pixels[d..d + p.width as usize].copy_from_slice(src);
        }
        x0 += p.width + gap;
    }
    out
}

/// A scale value as printed: 3 significant digits, `0` for zero.
pub fn label(v: f32) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (0.01..1000.0).contains(&a) {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.2e}")
    }
}

/// 5×7 glyphs, one byte per row, bit 4 = leftmost column.
fn glyph(c: char) -> [u8; 7] {
    match c {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C],
        '-' => [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00],
        '+' => [0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00],
        'e' => [0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E],
        _ => [0; 7],
    }
}

fn draw_text(p: &mut Picture, x: u32, y: u32, text: &str) {
    for (i, c) in text.chars().enumerate() {
        let g = glyph(c);
        let gx = x + i as u32 * (GLYPH_W + 1);
        for (row, bits) in g.iter().enumerate() {
            for col in 0..GLYPH_W {
                if bits & (0x10 >> col) != 0 {
                    let (px, py) = (gx + col, y + row as u32);
                    if px < p.width && py < p.height {
                        p.pixels[(py * p.width + px) as usize] = [0, 0, 0];
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_maps_put_red_above_and_blue_below_zero() {
        let s = Scale::Signed { range: 1.0 };
        let (hot, zero, cold) = (s.colour(1.0), s.colour(0.0), s.colour(-1.0));
        assert!(hot[0] > hot[2] + 50, "{hot:?}");
        assert!(cold[2] > cold[0] + 50, "{cold:?}");
        assert!(zero.iter().all(|&c| c > 230), "{zero:?}");
    }

    #[test]
    fn the_bar_spans_the_scale_and_the_labels_are_drawn() {
        let v: Vec<f32> = (0..50 * 20).map(|i| (i % 50) as f32 / 49.0).collect();
        let p = heatmap(&v, 50, 20, Scale::Magnitude { max: 1.0 });
        assert_eq!(p.width, MIN_WIDTH);
        let bar_y = 20 + GAP + BAR / 2;
        let left = p.pixels[(bar_y * p.width) as usize];
        let right = p.pixels[(bar_y * p.width + p.width - 1) as usize];
        let v0 = colorous::VIRIDIS.eval_continuous(0.0);
        let v1 = colorous::VIRIDIS.eval_continuous(1.0);
        assert_eq!(left, [v0.r, v0.g, v0.b]);
        assert_eq!(right, [v1.r, v1.g, v1.b]);
        // the label row holds black text pixels
        let ty = 20 + GAP + BAR + GAP;
        let black = (ty..ty + GLYPH_H)
            .flat_map(|y| (0..p.width).map(move |x| (x, y)))
            .filter(|&(x, y)| p.pixels[(y * p.width + x) as usize] == [0, 0, 0])
            .count();
        assert!(black > 20, "{black}");
        assert_eq!(label(0.5), "0.500");
        assert_eq!(label(-0.0123), "-0.0123");
        assert_eq!(label(1.5e-5), "1.50e-5");
    }
}
