//! A pixel canvas for plotters charts, so every plot can also be written as PNG without a
//! system font: shapes go through plotters' own pixel rasterization, text through an
//! antialiased outline font embedded in the binary — Hack Regular (Source Foundry: MIT
//! License, with the Bitstream Vera License for the Vera glyphs it derives from), as the
//! `epaint_default_fonts` crate ships it — rasterized by `ab_glyph` (coverage as alpha).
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
    Ok(crate::image::io::encode_png(
        width,
        height,
        &rgb,
        crate::image::io::PngEncoding::Srgb,
    ))
}

/// The embedded face.
fn face() -> &'static ab_glyph::FontRef<'static> {
    static FACE: std::sync::OnceLock<ab_glyph::FontRef<'static>> = std::sync::OnceLock::new();
    FACE.get_or_init(|| {
        ab_glyph::FontRef::try_from_slice(epaint_default_fonts::HACK_REGULAR)
            .expect("the embedded font parses")
    })
}

/// A line of text laid out at a plotters font size (points taken as pixels: the glyphs'
/// ascent-to-descent height): each glyph's outline placed on the baseline `y = ascent`,
/// its pen advanced by the face's advances and kerning.
struct Line {
    glyphs: Vec<ab_glyph::OutlinedGlyph>,
    width: f32,
    height: f32,
}

fn layout(text: &str, size: f64) -> Line {
    use ab_glyph::{Font, ScaleFont};
    let font = face().as_scaled(ab_glyph::PxScale::from(size.max(1.0) as f32));
    let (ascent, height) = (font.ascent(), font.ascent() - font.descent());
    let (mut x, mut prev) = (0.0f32, None);
    let mut glyphs = Vec::new();
    for c in text.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = prev {
            x += font.kern(p, id);
        }
        let g = id.with_scale_and_position(font.scale(), ab_glyph::point(x, ascent));
        x += font.h_advance(id);
        prev = Some(id);
        if let Some(o) = face().outline_glyph(g) {
            glyphs.push(o);
        }
    }
    Line {
        glyphs,
        width: x,
        height,
    }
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
        let line = layout(text, style.size());
        let (w, h) = (line.width.round() as i32, line.height.round() as i32);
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
        for g in &line.glyphs {
            let b = g.px_bounds();
            let (x0, y0) = (b.min.x.floor() as i32, b.min.y.floor() as i32);
            let mut result = Ok(());
            g.draw(|gx, gy, coverage| {
                if coverage <= 0.0 || result.is_err() {
                    return;
                }
                let (x, y) = rotate.transform(dx + x0 + gx as i32, dy + y0 + gy as i32);
                let c = BackendColor {
                    alpha: colour.alpha * coverage.min(1.0) as f64,
                    rgb: colour.rgb,
                };
                result = self.draw_pixel((pos.0 + x, pos.1 + y), c);
            });
            result?;
        }
        Ok(())
    }

    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<Infallible>> {
        let line = layout(text, style.size());
        Ok((line.width.ceil() as u32, line.height.ceil() as u32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;

    #[test]
    fn text_lands_inside_its_box_antialiased_and_scales() {
        let (w, h) = (120usize, 40usize);
        let mut buf = vec![[255; 3]; w * h];
        let mut c = Canvas::new(w as u32, h as u32, &mut buf);
        let style = TextStyle::from(("sans-serif", 14).into_font()).color(&BLACK);
        let (tw, th) = c.estimate_text_size("Error", &style).unwrap();
        c.draw_text("Error", &style, (10, 5)).unwrap();
        // Hack is monospaced: 5 advances of 0.6 em; the box is ascent to descent
        assert!(
            (34..=46).contains(&tw) && (13..=18).contains(&th),
            "{tw}×{th}"
        );
        let big = TextStyle::from(("sans-serif", 28).into_font());
        let (bw, bh) = c.estimate_text_size("Error", &big).unwrap();
        assert!(
            bw.abs_diff(2 * tw) <= 2 && bh.abs_diff(2 * th) <= 2,
            "{bw}×{bh}"
        );
        let ink: Vec<(usize, usize, u8)> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| (x, y, buf[y * w + x][0]))
            .filter(|p| p.2 < 255)
            .collect();
        assert!(ink.len() > 50);
        // every inked pixel in the box the layout reported, at the anchor (top left)
        assert!(
            ink.iter()
                .all(|&(x, y, _)| (10..10 + tw as usize).contains(&x)
                    && (5..5 + th as usize).contains(&y))
        );
        // antialiased: grey edges beside full ink
        assert!(ink.iter().any(|p| p.2 < 40) && ink.iter().any(|p| (60..200).contains(&p.2)));
        // rotated by 90°: the same ink, taller than wide
        let mut rot = vec![[255; 3]; 60 * 120];
        let mut c = Canvas::new(60, 120, &mut rot);
        let up = style.transform(FontTransform::Rotate90);
        c.draw_text("Error", &up, (30, 10)).unwrap();
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for (i, p) in rot.iter().enumerate() {
            if p[0] < 128 {
                xs.push(i % 60);
                ys.push(i / 60);
            }
        }
        let span = |v: &[usize]| v.iter().max().unwrap() - v.iter().min().unwrap();
        assert!(span(&ys) > 2 * span(&xs), "{} × {}", span(&xs), span(&ys));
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
