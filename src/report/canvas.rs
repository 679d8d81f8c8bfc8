//! A pixel canvas for plotters charts, so every plot can also be written as PNG without a
//! system font: shapes go through plotters' own pixel rasterization, text through the
//! public-domain 8×8 bitmap font of the `font8x8` crate (ASCII; other characters print as
//! `?`), scaled by whole pixels.
//!
//! The same drawing code runs on plotters' `SVGBackend` and on [`Canvas`], so the SVG and the
//! PNG of a plot show the same chart.

use std::convert::Infallible;

use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendTextStyle, DrawingBackend, DrawingErrorKind,
};

/// An RGB8 image that plotters draws on (alpha-blended), borrowed like plotters' own
/// `BitMapBackend::with_buffer`, so the pixels outlive the drawing area.
pub struct Canvas<'a> {
    width: u32,
    height: u32,
    rgb: &'a mut [[u8; 3]],
}

impl<'a> Canvas<'a> {
    /// A canvas over `rgb` (row-major, `width × height` pixels).
    pub fn new(width: u32, height: u32, rgb: &'a mut [[u8; 3]]) -> Canvas<'a> {
        assert_eq!(rgb.len(), width as usize * height as usize, "buffer size");
        Canvas { width, height, rgb }
    }
}

/// Draws with `f` on a white `width × height` canvas and returns the PNG bytes.
pub fn png<E>(
    width: u32,
    height: u32,
    f: impl FnOnce(&plotters::drawing::DrawingArea<Canvas<'_>, plotters::coord::Shift>) -> Result<(), E>,
) -> Result<Vec<u8>, E> {
    use plotters::drawing::IntoDrawingArea;
    let mut rgb = vec![[255u8; 3]; width as usize * height as usize];
    {
        let root = Canvas::new(width, height, &mut rgb).into_drawing_area();
        f(&root)?;
    }
    Ok(crate::image::io::encode_png(width, height, &rgb))
}

/// Glyph pixels per font pixel for a plotters font size (points ≈ pixels): 8-px glyphs up to
/// size 14, 16-px above, and so on.
fn glyph_scale(size: f64) -> i32 {
    ((size / 11.0).round() as i32).max(1)
}

/// The 8×8 glyph of `c` (row-major, bit 0 = leftmost pixel).
fn glyph(c: char) -> [u8; 8] {
    let i = if c.is_ascii() {
        c as usize
    } else {
        '?' as usize
    };
    font8x8::legacy::BASIC_LEGACY[i]
}

impl DrawingBackend for Canvas<'_> {
    type ErrorType = Infallible;

    fn get_size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Infallible>> {
        Ok(())
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Infallible>> {
        Ok(())
    }

    fn draw_pixel(
        &mut self,
        (x, y): BackendCoord,
        c: BackendColor,
    ) -> Result<(), DrawingErrorKind<Infallible>> {
        if x < 0 || y < 0 || x >= self.width as i32 || y >= self.height as i32 {
            return Ok(());
        }
        let a = c.alpha.clamp(0.0, 1.0);
        let p = &mut self.rgb[y as usize * self.width as usize + x as usize];
        for (old, v) in p.iter_mut().zip([c.rgb.0, c.rgb.1, c.rgb.2]) {
            *old = (*old as f64 + (v as f64 - *old as f64) * a).round() as u8;
        }
        Ok(())
    }

    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Infallible>> {
        let colour = style.color();
        if colour.alpha == 0.0 {
            return Ok(());
        }
        let s = glyph_scale(style.size());
        let (w, h) = (8 * s * text.chars().count() as i32, 8 * s);
        // the anchor, in the text's own (unrotated) frame
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Center => -w / 2,
            HPos::Right => -w,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -h / 2,
            VPos::Bottom => -h,
        };
        let rotate = style.transform();
        for (n, c) in text.chars().enumerate() {
            for (row, bits) in glyph(c).into_iter().enumerate() {
                for col in 0..8 {
                    if bits >> col & 1 == 0 {
                        continue;
                    }
                    for sy in 0..s {
                        for sx in 0..s {
                            let x = dx + (n as i32 * 8 + col) * s + sx;
                            let y = dy + row as i32 * s + sy;
                            let (x, y) = rotate.transform(x, y);
                            self.draw_pixel((pos.0 + x, pos.1 + y), colour)?;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<Infallible>> {
        let s = glyph_scale(style.size()) as u32;
        Ok((8 * s * text.chars().count() as u32, 8 * s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;

    #[test]
    fn text_lands_at_its_anchor_and_scales() {
        let mut buf = vec![[255; 3]; 64 * 32];
        let mut c = Canvas::new(64, 32, &mut buf);
        let style = TextStyle::from(("sans-serif", 10).into_font()).color(&BLACK);
        c.draw_text("I", &style, (10, 5)).unwrap();
        // 'I' of font8x8: rows 0..6 set, columns 1..4; row 7 empty
        let size = c.estimate_text_size("abc", &style).unwrap();
        assert_eq!(size, (24, 8));
        let big = TextStyle::from(("sans-serif", 22).into_font());
        assert_eq!(c.estimate_text_size("abc", &big).unwrap(), (48, 16));
        let dark = |x: usize, y: usize| buf[y * 64 + x][0] < 128;
        let ink: Vec<(usize, usize)> = (0..32)
            .flat_map(|y| (0..64).map(move |x| (x, y)))
            .filter(|&(x, y)| dark(x, y))
            .collect();
        assert!(!ink.is_empty());
        assert!(
            ink.iter()
                .all(|&(x, y)| (10..18).contains(&x) && (5..13).contains(&y))
        );
    }

    #[test]
    fn alpha_blends_towards_the_colour() {
        let mut buf = vec![[255; 3]; 2];
        let mut c = Canvas::new(2, 1, &mut buf);
        c.draw_pixel(
            (1, 0),
            BackendColor {
                alpha: 0.5,
                rgb: (0, 0, 0),
            },
        )
        .unwrap();
        // off the canvas: ignored
        c.draw_pixel(
            (5, 5),
            BackendColor {
                alpha: 1.0,
                rgb: (0, 0, 0),
            },
        )
        .unwrap();
        assert_eq!(buf, vec![[255; 3], [128; 3]]);
    }
}
