//! The offline viewer: one self-contained HTML page per comparison (its JavaScript, CSS and
//! data inline, so it works from `file://` and from a copied CI artifact), the same for
//! `compare --html`, `verify -o` and `report -o`.
//!
//! A page shows the test, the reference and every map of the comparison at full resolution
//! (A/B flip, side by side, a split), with synchronized zoom and pan, nearest-pixel
//! magnification and a pixel grid; the pixel under the cursor with its linear float values
//! (from the data, [`data`]), an exposure control and the display transfer; the largest
//! errors in order; the figures against their limits; the commands to reproduce and accept.
//!
//! [`Case`] is what a page shows; [`page::case_page`] writes it.

pub mod data;
pub mod page;

use crate::golden::Status;
use crate::image::Image;
use crate::image::heatmap::Scale;
use data::Storage;

/// One figure and the limit it is held to.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Figure {
    /// Its name (`rmse`, `flip`, …, `psnr`, `pixels above`).
    pub name: String,
    /// What it measured.
    pub value: f64,
    /// The limit, if one applies.
    pub limit: Option<Limit>,
}

/// A limit on a figure.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Limit {
    /// Its value.
    pub value: f64,
    /// Which side of it passes.
    pub bound: Bound,
    /// What crossing it does.
    pub level: Level,
}

/// Which side of a limit passes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Bound {
    /// `value ≤ limit` passes (an error figure).
    AtMost,
    /// `value ≥ limit` passes (PSNR).
    AtLeast,
}

/// What crossing a limit does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// The case fails.
    Fail,
    /// The case passes with a warning.
    Warn,
}

impl Figure {
    /// A figure with no limit.
    pub fn plain(name: impl Into<String>, value: f64) -> Self {
        Figure {
            name: name.into(),
            value,
            limit: None,
        }
    }

    /// A figure with a limit.
    pub fn limited(
        name: impl Into<String>,
        value: f64,
        limit: f64,
        bound: Bound,
        level: Level,
    ) -> Self {
        Figure {
            name: name.into(),
            value,
            limit: Some(Limit {
                value: limit,
                bound,
                level,
            }),
        }
    }

    /// Whether it is on the passing side of its limit (true without one).
    pub fn passes(&self) -> bool {
        match self.limit {
            None => true,
            Some(l) => match l.bound {
                Bound::AtMost => self.value <= l.value,
                Bound::AtLeast => self.value >= l.value,
            },
        }
    }

    /// The margin to the limit, as a share of it: `(limit − value) / limit` for an upper
    /// limit, `(value − limit) / |limit|` for a lower one (positive: room to spare;
    /// negative: over by that share). A zero limit gives `−value` (the excess itself).
    pub fn margin(&self) -> Option<f64> {
        let l = self.limit?;
        let room = match l.bound {
            Bound::AtMost => l.value - self.value,
            Bound::AtLeast => self.value - l.value,
        };
        Some(if l.value == 0.0 {
            room
        } else {
            room / l.value.abs()
        })
    }
}

/// A shell command the page offers to copy.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Command {
    /// What it does.
    pub label: String,
    /// The command line, words quoted for a POSIX shell.
    pub text: String,
}

/// How a layer's numbers become colours in the browser.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Colours {
    /// A continuous scale: value `v` takes entry `floor((v − lo) / (hi − lo) · 256)` of the
    /// 256-entry table (clamped; NaN black), the table sampled from
    /// [`crate::image::heatmap::Scale::colour`] at the entries' centres.
    Scale {
        /// The value at the table's left end.
        lo: f32,
        /// The value at its right end.
        hi: f32,
        /// 256 RGB triples, flattened.
        table: Vec<u8>,
    },
    /// A label per pixel: value `k` takes entry `k` (the table's length / 3 entries).
    Index {
        /// RGB triples, flattened.
        table: Vec<u8>,
        /// What each label means.
        names: Vec<String>,
    },
}

impl Colours {
    /// The table of `scale`.
    pub fn of(scale: Scale) -> Self {
        let (lo, hi) = scale.ends();
        let table = (0..256)
            .flat_map(|i| scale.colour(lo + (i as f32 + 0.5) / 256.0 * (hi - lo)))
            .collect();
        Colours::Scale { lo, hi, table }
    }
}

/// One map of a comparison as the viewer shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct Layer {
    /// A short key (`signed`, `absolute`, `flip`, `mach_kink`, `mach_band`, `pixels`,
    /// `highlights`).
    pub name: String,
    /// Its title on screen.
    pub title: String,
    /// What it shows, in which unit.
    pub caption: String,
    /// One value per pixel, row-major.
    pub values: Vec<f32>,
    /// How they are stored in the page.
    pub storage: Storage,
    /// How they are coloured.
    pub colours: Colours,
}

/// The pictures of a case: the two images (linear, as read) and the maps.
#[derive(Clone, Debug, PartialEq)]
pub struct Images {
    /// The image under test.
    pub test: Image,
    /// The reference.
    pub reference: Image,
    /// Every map, in the order shown.
    pub layers: Vec<Layer>,
    /// The pixels of largest error, largest first ([`largest_errors`]).
    pub largest: Vec<[u32; 2]>,
    /// The display scale the figures were measured at (the page's initial exposure is
    /// its log2).
    pub exposure: f32,
}

/// How many of the largest errors a page lists.
pub const LARGEST: usize = 64;

/// The `k` pixels of largest `max_c |t_c − r_c|` (in f64, as `compare`'s `max_abs`),
/// largest first, ties in row-major order, pixels that differ only: so the first is
/// `compare --json`'s `max_at`.
pub fn largest_errors(test: &Image, reference: &Image, k: usize) -> Vec<[u32; 2]> {
    use rayon::prelude::*;
    let w = test.width as usize;
    let err: Vec<f64> = test
        .pixels
        .par_iter()
        .zip(&reference.pixels)
        .map(|(t, r)| {
            (0..3)
                .map(|c| (t[c] as f64 - r[c] as f64).abs())
                .fold(0.0, f64::max)
        })
        .collect();
    let mut idx: Vec<usize> = (0..err.len()).filter(|&i| err[i] > 0.0).collect();
    let order = |a: &usize, b: &usize| err[*b].total_cmp(&err[*a]).then(a.cmp(b));
    if idx.len() > k && k > 0 {
        idx.select_nth_unstable_by(k - 1, order);
        idx.truncate(k);
    }
    idx.sort_by(order);
    idx.truncate(k);
    idx.iter()
        .map(|&i| [(i % w) as u32, (i / w) as u32])
        .collect()
}

/// A mask as a layer: `true` drawn in `on`, `false` in a dark grey.
pub fn mask_layer(name: &str, title: &str, caption: &str, mask: &[bool], on: [u8; 3]) -> Layer {
    Layer {
        name: name.into(),
        title: title.into(),
        caption: caption.into(),
        values: mask.iter().map(|&m| m as u8 as f32).collect(),
        storage: Storage::U8,
        colours: Colours::Index {
            table: [[40, 40, 40], on].concat(),
            names: vec!["no".into(), "yes".into()],
        },
    }
}

/// The highlight regions of a comparison's specular measures as a layer: 0 outside, `k + 1`
/// in the region of highlight `k` (largest energy first; labels past 254 share 255), drawn
/// green where the test has the highlight and red where it missed it.
pub fn highlight_layer(s: &crate::metrics::specular::Specular) -> Option<Layer> {
    if s.highlights.is_empty() || s.regions.is_empty() {
        return None;
    }
    let label = |r: u32| if r == u32::MAX { 0 } else { (r + 1).min(255) };
    let mut table = vec![40u8, 40, 40];
    let mut names = vec!["outside every highlight".to_string()];
    for k in 0..254usize.min(s.highlights.len()) {
        let h = &s.highlights[k];
        table.extend(if h.missed {
            [230, 60, 50]
        } else {
            [70, 200, 90]
        });
        names.push(format!(
            "highlight {} ({}; energy ratio {:.3})",
            k + 1,
            if h.missed { "missed" } else { "found" },
            h.energy_ratio
        ));
    }
    Some(Layer {
        name: "highlights".into(),
        title: "highlight regions".into(),
        caption: format!(
            "the reference's specular highlights ({}); green: the test has it, red: missed (energy ratio < 0.1)",
            crate::metrics::FORMULAS
                .iter()
                .find(|f| f.0 == "specular")
                .map_or("", |f| f.1)
        ),
        values: s.regions.iter().map(|&r| label(r) as f32).collect(),
        storage: Storage::U8,
        colours: Colours::Index { table, names },
    })
}

impl Images {
    /// The pictures of a comparison `c` of `test` against `reference`: the maps of
    /// [`crate::report::heatmaps::maps`], the highlight regions, then `extra` (a rule's
    /// mask).
    pub fn new(
        test: &Image,
        reference: &Image,
        c: &crate::metrics::Comparison,
        extra: Vec<Layer>,
    ) -> Self {
        let mut layers: Vec<Layer> = crate::report::heatmaps::maps(c)
            .into_iter()
            .map(|m| Layer {
                name: m.name.into(),
                title: m.title.into(),
                caption: m.caption.into(),
                values: m.values.to_vec(),
                storage: Storage::F16,
                colours: Colours::of(m.scale),
            })
            .collect();
        layers.extend(c.specular.as_ref().and_then(highlight_layer));
        layers.extend(extra);
        Images {
            test: test.clone(),
            reference: reference.clone(),
            layers,
            largest: largest_errors(test, reference, LARGEST),
            exposure: c.display_scale,
        }
    }
}

/// Links from a case's page to its neighbours.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Nav {
    /// The index page, relative to the case's page.
    pub index: Option<String>,
    /// The case before, relative.
    pub previous: Option<String>,
    /// The case after, relative.
    pub next: Option<String>,
}

/// What a case's page shows.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// The case's name.
    pub name: String,
    /// How it fared (None: not judged, as a report's comparisons).
    pub status: Option<Status>,
    /// The page's title.
    pub title: String,
    /// The files compared, as a line.
    pub about: String,
    /// Its figures, with their limits.
    pub figures: Vec<Figure>,
    /// What failed, the hints, the warnings (text).
    pub notes: Vec<String>,
    /// Commands to reproduce and accept.
    pub commands: Vec<Command>,
    /// The pictures (None: nothing to show, e.g. a missing render).
    pub images: Option<Images>,
    /// Neighbours.
    pub nav: Nav,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: u32, h: u32, f: impl Fn(u32, u32) -> [f32; 3]) -> Image {
        Image {
            width: w,
            height: h,
            pixels: (0..w * h).map(|i| f(i % w, i / w)).collect(),
        }
    }

    /// The largest errors, checked against a brute-force sort; the first is the pixel
    /// `compare`'s statistics report as `max_at`, ties go to the earlier pixel.
    #[test]
    fn largest_errors_start_at_max_at_and_break_ties_in_row_order() {
        let r = image(37, 23, |x, y| [(x as f32) * 0.01, (y as f32) * 0.02, 0.5]);
        let t = image(37, 23, |x, y| {
            let k = (x * 7 + y * 13) % 17;
            [
                (x as f32) * 0.01 + k as f32 * 1e-3,
                (y as f32) * 0.02,
                0.5 - (k % 5) as f32 * 1e-3,
            ]
        });
        let got = largest_errors(&t, &r, 10);
        let mut all: Vec<(f64, usize)> = t
            .pixels
            .iter()
            .zip(&r.pixels)
            .enumerate()
            .map(|(i, (a, b))| {
                let e = (0..3)
                    .map(|c| (a[c] as f64 - b[c] as f64).abs())
                    .fold(0.0, f64::max);
                (e, i)
            })
            .filter(|e| e.0 > 0.0)
            .collect();
        all.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let want: Vec<[u32; 2]> = all[..10]
            .iter()
            .map(|&(_, i)| [i as u32 % 37, i as u32 / 37])
            .collect();
        assert_eq!(got, want);
        let s = crate::metrics::pixel_stats(&t, &r).unwrap();
        assert_eq!(got[0], s.max_at);
        // no difference, no list
        assert!(largest_errors(&r, &r, 10).is_empty());
    }

    /// Margins: the share of the limit left, negative when over; PSNR's lower bound.
    #[test]
    fn margins_are_the_share_of_the_limit_left() {
        let f = Figure::limited("flip", 0.03, 0.04, Bound::AtMost, Level::Fail);
        assert!(f.passes() && (f.margin().unwrap() - 0.25).abs() < 1e-12);
        let f = Figure::limited("flip", 0.05, 0.04, Bound::AtMost, Level::Fail);
        assert!(!f.passes() && (f.margin().unwrap() + 0.25).abs() < 1e-12);
        let p = Figure::limited("psnr", 33.0, 30.0, Bound::AtLeast, Level::Warn);
        assert!(p.passes() && (p.margin().unwrap() - 0.1).abs() < 1e-12);
        let z = Figure::limited("missed", 2.0, 0.0, Bound::AtMost, Level::Fail);
        assert_eq!(z.margin(), Some(-2.0));
        assert_eq!(Figure::plain("rmse", 1.0).margin(), None);
    }

    /// A scale's table is the heatmap's own colour at each entry's centre value.
    #[test]
    fn colour_tables_sample_the_heatmap_scale() {
        let s = Scale::Magnitude { max: 2.0 };
        let Colours::Scale { lo, hi, table } = Colours::of(s) else {
            panic!()
        };
        assert_eq!((lo, hi, table.len()), (0.0, 2.0, 768));
        for i in [0usize, 100, 255] {
            let v = (i as f32 + 0.5) / 256.0 * 2.0;
            assert_eq!(&table[3 * i..3 * i + 3], &s.colour(v));
        }
    }
}
