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

/// The heatmaps of `c`: signed luminance difference (red = test too bright, blue = too
/// dark), absolute error (max over channels), FLIP (0..1), and with AOVs the Mach kink excess
/// and band response (black = not near an interior edge). Scales run to the 99th percentile
/// of each map's non-zero magnitudes (FLIP: to 1).
pub fn heatmaps(c: &Comparison) -> Vec<Map> {
    let [w, h] = c.size;
    let mut out = vec![
        Map {
            name: "signed",
            caption: "Y_test - Y_ref (linear luminance); red: too bright, blue: too dark; scale to the p99 of |values|",
            picture: heatmap(
                &c.signed,
                w,
                h,
                Scale::Signed {
                    range: scale_top(&c.signed),
                },
            ),
        },
        Map {
            name: "absolute",
            caption: "max over R, G, B of |t - r| (linear); scale to p99",
            picture: heatmap(
                &c.absolute,
                w,
                h,
                Scale::Magnitude {
                    max: scale_top(&c.absolute),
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
                Scale::Magnitude { max: scale_top(&m.geometric.map) },
            ),
        });
        out.push(Map {
            name: "mach_band",
            caption: "Mach band response max_j |DoG_j * (L*_t - L*_r)| near interior edges, Delta L*",
            picture: heatmap(
                &m.perceptual.map,
                w,
                h,
                Scale::Magnitude { max: scale_top(&m.perceptual.map) },
            ),
        });
    }
    out
}
