//! The heatmaps of a comparison, the same for `refshade compare --heatmap` and the report.

use crate::image::heatmap::{Picture, Scale, heatmap};
use crate::metrics::Comparison;

/// The largest finite value of a map (0 when there is none).
fn finite_max(v: &[f32]) -> f32 {
    v.iter()
        .filter(|x| x.is_finite())
        .fold(0.0f32, |m, &x| m.max(x.abs()))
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

/// The heatmaps of `c`: signed luminance difference (red = test too bright, blue = too
/// dark, scale ±max), absolute error (max over channels), FLIP (0..1), and with AOVs the Mach
/// kink excess and band response (black = not near an interior edge).
pub fn heatmaps(c: &Comparison) -> Vec<Map> {
    let [w, h] = c.size;
    let mut out = vec![
        Map {
            name: "signed",
            caption: "Y_test - Y_ref (linear luminance); red: too bright, blue: too dark",
            picture: heatmap(
                &c.signed,
                w,
                h,
                Scale::Signed {
                    range: finite_max(&c.signed),
                },
            ),
        },
        Map {
            name: "absolute",
            caption: "max over R, G, B of |t - r| (linear)",
            picture: heatmap(
                &c.absolute,
                w,
                h,
                Scale::Magnitude {
                    max: finite_max(&c.absolute),
                },
            ),
        },
        Map {
            name: "flip",
            caption: "FLIP per pixel (0 = no visible difference, 1 = largest)",
            picture: heatmap(&c.flip.map, w, h, Scale::Flip { max: 1.0 }),
        },
    ];
    if let Some(m) = &c.mach {
        out.push(Map {
            name: "mach_kink",
            caption: "Mach kink excess max(|kappa_t| - |kappa_r|, 0) at interior edges, contrast per degree",
            picture: heatmap(
                &m.geometric.map,
                w,
                h,
                Scale::Magnitude { max: finite_max(&m.geometric.map) },
            ),
        });
        out.push(Map {
            name: "mach_band",
            caption: "Mach band response max_j |DoG_j * (L*_t - L*_r)| near interior edges, Delta L*",
            picture: heatmap(
                &m.perceptual.map,
                w,
                h,
                Scale::Magnitude { max: finite_max(&m.perceptual.map) },
            ),
        });
    }
    out
}
