//! The luminance profile along one scanline: the picture that shows a Mach band (Gouraud's
//! kinks at the mesh edges against the reference's smooth curve).

use plotters::prelude::*;
use serde::Serialize;

use super::Entry;
use crate::metrics::filter::LUMINANCE;

/// The profile: which row, which columns, where the mesh edges are, and every entry's
/// displayed luminance there.
#[derive(Clone, Debug, Serialize)]
pub struct Profile {
    /// The row (0 = top).
    pub row: u32,
    /// First column shown.
    pub x0: u32,
    /// One past the last column shown.
    pub x1: u32,
    /// Columns `x` where the triangle under `x` differs from the one under `x − 1` (Gouraud's
    /// ids), i.e. the mesh edges the row crosses.
    pub edges: Vec<u32>,
    /// `(label, Y·scale)` per entry, for the columns `x0..x1`.
    pub series: Vec<(String, Vec<f32>)>,
    /// Why this row: the one with the largest summed Gouraud kink excess, or the middle.
    pub chosen_by: &'static str,
}

impl Profile {
    /// Picks the row with the largest summed Mach kink excess of `gouraud-perspective`
    /// (the row through the strongest bands), else the row covering most surface.
    pub fn choose(entries: &[Entry], scale: f32) -> Profile {
        let r = &entries[0];
        let (w, h) = (r.image.width as usize, r.image.height as usize);
        let gouraud = entries.iter().find(|e| e.label == "gouraud-perspective");
        let kink_row = gouraud
            .and_then(|g| g.comparison.as_ref())
            .and_then(|c| c.mach.as_ref())
            .and_then(|m| {
                let sums: Vec<f64> = (0..h)
                    .map(|y| {
                        m.geometric.map[y * w..(y + 1) * w]
                            .iter()
                            .filter(|v| v.is_finite())
                            .map(|&v| v as f64)
                            .sum()
                    })
                    .collect();
                let (best, s) = sums
                    .iter()
                    .enumerate()
                    .fold((0, 0.0), |b, (i, &s)| if s > b.1 { (i, s) } else { b });
                (s > 0.0).then_some(best)
            });
        let covered = |y: usize| {
            r.aovs.triangle_id[y * w..(y + 1) * w]
                .iter()
                .filter(|&&t| t != u32::MAX)
                .count()
        };
        let (row, chosen_by) = match kink_row {
            Some(y) => (y, "largest summed Gouraud kink excess"),
            None => (
                (0..h)
                    .max_by_key(|&y| (covered(y), usize::MAX - y))
                    .unwrap_or(0),
                "most covered pixels (no kink measured)",
            ),
        };
        let ids = &r.aovs.triangle_id[row * w..(row + 1) * w];
        let first = ids.iter().position(|&t| t != u32::MAX).unwrap_or(0);
        let last = ids
            .iter()
            .rposition(|&t| t != u32::MAX)
            .map_or(w, |l| l + 1);
        let (x0, x1) = (first.saturating_sub(5), (last + 5).min(w));
        let gids = gouraud.map_or(ids, |g| &g.aovs.triangle_id[row * w..(row + 1) * w]);
        let edges = (x0.max(1)..x1)
            .filter(|&x| gids[x] != gids[x - 1] && gids[x] != u32::MAX && gids[x - 1] != u32::MAX)
            .map(|x| x as u32)
            .collect();
        let series = entries
            .iter()
            .map(|e| {
                let px = &e.image.pixels[row * w + x0..row * w + x1];
                let y = px
                    .iter()
                    .map(|p| scale * (0..3).map(|k| LUMINANCE[k] * p[k]).sum::<f32>())
                    .collect();
                (e.label.clone(), y)
            })
            .collect();
        Profile {
            row: row as u32,
            x0: x0 as u32,
            x1: x1 as u32,
            edges,
            series,
            chosen_by,
        }
    }

    /// The plot as SVG: displayed luminance against the column, the reference in black and
    /// the perspective-correct flat, Gouraud and Phong in colour (screen-linear in lighter
    /// shades), mesh edges as grey ticks.
    pub fn svg(&self) -> String {
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (1100, 420)).into_drawing_area();
            root.fill(&WHITE).ok();
            let ymax = self
                .series
                .iter()
                .flat_map(|s| s.1.iter())
                .fold(0.0f32, |m, &v| m.max(v))
                .max(1e-6)
                * 1.4; // head room for the legend
            let mut chart = ChartBuilder::on(&root)
                .caption(
                    format!("Luminance along row {} ({})", self.row, self.chosen_by),
                    ("sans-serif", 18),
                )
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(56)
                .build_cartesian_2d(self.x0 as f32..self.x1 as f32, 0f32..ymax)
                .expect("valid ranges");
            chart
                .configure_mesh()
                .x_desc("column (px)")
                .y_desc("displayed luminance Y")
                .x_label_formatter(&|x| format!("{x:.0}"))
                .light_line_style(WHITE.mix(0.0))
                .draw()
                .ok();
            for &x in &self.edges {
                let x = x as f32;
                chart
                    .draw_series(LineSeries::new(
                        [(x, 0.0), (x, ymax * 0.04)],
                        RGBColor(150, 150, 150).stroke_width(1),
                    ))
                    .ok();
            }
            let colour = |label: &str| match label {
                "reference" => (RGBColor(0, 0, 0), 2),
                "flat-perspective" => (RGBColor(230, 120, 20), 1),
                "flat-screen" => (RGBColor(245, 190, 140), 1),
                "gouraud-perspective" => (RGBColor(30, 90, 220), 1),
                "gouraud-screen" => (RGBColor(150, 180, 240), 1),
                "phong-perspective" => (RGBColor(20, 160, 60), 1),
                _ => (RGBColor(150, 215, 160), 1),
            };
            // screen-linear first, so the perspective curves and the reference lie on top
            let mut order: Vec<&(String, Vec<f32>)> = self.series.iter().collect();
            order.sort_by_key(|s| match s.0.as_str() {
                "reference" => 3,
                l if l.ends_with("-perspective") => 2,
                _ => 1,
            });
            for (label, ys) in order {
                let (c, width) = colour(label);
                let pts = ys
                    .iter()
                    .enumerate()
                    .map(|(i, &y)| (self.x0 as f32 + i as f32 + 0.5, y));
                chart
                    .draw_series(LineSeries::new(pts, c.stroke_width(width)))
                    .ok()
                    .map(|s| {
                        s.label(label.as_str()).legend(move |(x, y)| {
                            PathElement::new([(x, y), (x + 18, y)], c.stroke_width(2))
                        })
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(200, 200, 200))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .ok();
            root.present().ok();
        }
        text
    }
}
