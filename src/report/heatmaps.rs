//! The heatmaps of a comparison, the same for `refshade compare --heatmap` and the report.

use crate::image::heatmap::{Picture, Scale, heatmap};
use crate::metrics::Comparison;

/// The top of a map's scale: the 99th percentile of its finite non-zero magnitudes (one
/// silhouette pixel would otherwise wash out the rest), or their maximum when that is 0.
/// Values above it are drawn at the end of the bar.
fn scale_top(v: &[f32]) -> f32 {
    let mut m: Vec<f32> = v
        .iter()
        .filter(|x| x.is_finite() && **x != 0.0)
        .map(|x| x.abs())
        .collect();
    if m.is_empty() {
        return 0.0;
    }
    let k = ((0.99 * m.len() as f64).ceil() as usize).clamp(1, m.len()) - 1;
    let (_, p99, _) = m.select_nth_unstable_by(k, f32::total_cmp);
    let p99 = *p99;
    if p99 > 0.0 {
        p99
    } else {
        m.iter().copied().fold(0.0, f32::max)
    }
}

/// One heatmap and what it shows.
pub struct Map {
    /// File-name stem: `signed`, `absolute`, `flip`, `mach_kink`, `mach_band`.
    pub name: &'static str,
    /// What it shows and in which unit.
    pub caption: &'static str,
    /// The picture, colour bar and scale included.
    pub picture: Picture,
}

/// Height of the title line over a panel of [`titled`].
const TITLE_H: u32 = 20;

impl Map {
    /// The panel's title, as a person reads it.
    pub fn title(&self) -> &'static str {
        title_of(self.name)
    }
}

/// The title of map `name`.
fn title_of(name: &'static str) -> &'static str {
    TITLES.iter().find(|t| t.0 == name).map_or(name, |t| t.1)
}

/// Each map's title, by name.
const TITLES: [(&str, &str); 5] = [
    ("signed", "signed: Y test - Y ref"),
    ("absolute", "absolute: max |test - ref|"),
    ("flip", "FLIP"),
    ("mach_kink", "Mach kink excess"),
    ("mach_band", "Mach band response"),
];

/// The map's picture under a line with its [`Map::title`] (Hack, 14 px, through
/// [`crate::report::canvas`]): what `compare --heatmap` puts side by side, so each panel
/// says what it is.
pub fn titled(m: &Map) -> Picture {
    use plotters::prelude::*;
    let w = m.picture.width;
    let mut strip = vec![[255u8; 3]; (w * TITLE_H) as usize];
    {
        let root = crate::report::canvas::Canvas::new(w, TITLE_H, &mut strip).into_drawing_area();
        let style = TextStyle::from(("sans-serif", 14).into_font()).color(&BLACK);
        root.draw_text(m.title(), &style, (2, 3))
            .expect("drawing on a pixel buffer cannot fail");
    }
    strip.extend_from_slice(&m.picture.pixels);
    Picture {
        width: w,
        height: TITLE_H + m.picture.height,
        pixels: strip,
    }
}

/// The picture `compare --heatmap` writes (and Python's `refshade.heatmap` returns): every
/// map of [`heatmaps`], [`titled`], side by side.
pub fn panels(c: &Comparison) -> Picture {
    let pics: Vec<Picture> = heatmaps(c).iter().map(titled).collect();
    crate::image::heatmap::side_by_side(&pics)
}

/// A map of a comparison, before it is drawn: its values and scale.
pub struct MapData<'a> {
    /// File-name stem: `signed`, `absolute`, `flip`, `mach_kink`, `mach_band`.
    pub name: &'static str,
    /// Its title, as a person reads it.
    pub title: &'static str,
    /// What it shows and in which unit.
    pub caption: &'static str,
    /// One value per pixel, row-major.
    pub values: &'a [f32],
    /// How the values become colours.
    pub scale: Scale,
}

/// The maps of `c`: signed luminance difference (red = test too bright, blue = too dark),
/// absolute error (max over channels), FLIP (0..1), and with AOVs the Mach kink excess and
/// band response (0 = not near an interior edge). Scales run to the 99th percentile of each
/// map's non-zero magnitudes (FLIP: to 1). What [`heatmaps`] draws and the viewer shows.
pub fn maps(c: &Comparison) -> Vec<MapData<'_>> {
    let mut out = vec![
        MapData {
            name: "signed",
            title: title_of("signed"),
            caption: "Y_test - Y_ref (linear luminance); red: too bright, blue: too dark; scale to the p99 of |values|",
            values: &c.signed,
            scale: Scale::Signed {
                range: scale_top(&c.signed),
            },
        },
        MapData {
            name: "absolute",
            title: title_of("absolute"),
            caption: "max over R, G, B of |t - r| (linear); scale to p99",
            values: &c.absolute,
            scale: Scale::Magnitude {
                max: scale_top(&c.absolute),
            },
        },
        MapData {
            name: "flip",
            title: title_of("flip"),
            caption: "FLIP per pixel (0 = no visible difference, 1 = largest)",
            values: &c.flip.map,
            scale: Scale::Flip { max: 1.0 },
        },
    ];
    if let Some(m) = &c.mach {
        out.push(MapData {
            name: "mach_kink",
            title: title_of("mach_kink"),
            caption: "Mach kink excess max(|kappa_t| - |kappa_r|, 0) at interior edges, contrast per degree",
            values: &m.geometric.map,
            scale: Scale::Magnitude {
                max: scale_top(&m.geometric.map),
            },
        });
        out.push(MapData {
            name: "mach_band",
            title: title_of("mach_band"),
            caption: "Mach band response max_j |DoG_j * (L*_t - L*_r)| near interior edges, Delta L*",
            values: &m.perceptual.map,
            scale: Scale::Magnitude {
                max: scale_top(&m.perceptual.map),
            },
        });
    }
    out
}

/// The heatmaps of `c`: every map of [`maps`] drawn with its colour bar and scale.
pub fn heatmaps(c: &Comparison) -> Vec<Map> {
    let [w, h] = c.size;
    maps(c)
        .into_iter()
        .map(|m| Map {
            name: m.name,
            caption: m.caption,
            picture: heatmap(m.values, w, h, m.scale),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A titled panel is the map's picture, unchanged, under a 20-px line whose dark pixels
    /// (the antialiased text) lie at its left, about as wide as the title's 0.6-em advances.
    #[test]
    fn a_titled_panel_keeps_the_map_under_its_title() {
        let values: Vec<f32> = (0..60 * 40).map(|i| (i % 60) as f32 / 60.0).collect();
        let m = Map {
            name: "flip",
            caption: "",
            picture: heatmap(&values, 60, 40, Scale::Flip { max: 1.0 }),
        };
        let t = titled(&m);
        assert_eq!(
            (t.width, t.height),
            (m.picture.width, m.picture.height + TITLE_H)
        );
        assert_eq!(
            &t.pixels[(t.width * TITLE_H) as usize..],
            &m.picture.pixels[..]
        );
        let dark: Vec<u32> = (0..t.width * TITLE_H)
            .filter(|&i| t.pixels[i as usize][0] < 128)
            .map(|i| i % t.width)
            .collect();
        assert!(!dark.is_empty(), "the title is drawn");
        let right = *dark.iter().max().unwrap();
        // "FLIP": 4 advances of 0.6 × 14 px ≈ 34 px from x = 2
        assert!((20..=45).contains(&right), "text ends at x = {right}");
    }
}
