//! `sweep.csv`: one line per finished configuration, written as soon as it is finished (so
//! an interrupted sweep leaves a valid file of the rows done).
//!
//! Numbers are written with Rust's shortest round-trip formatting (reading them back gives
//! the same f64); `NaN` marks a figure that is undefined for the row (a specular ratio when
//! the truth has no highlight). Names and labels never contain a comma or a quote
//! (labels that would are quoted).

use super::Row;

type Cell = fn(&Row) -> String;

fn f(v: f64) -> String {
    format!("{v}")
}

fn opt(v: Option<f64>) -> String {
    f(v.unwrap_or(f64::NAN))
}

/// A CSV field: quoted when it holds a comma, a quote or a line break.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The columns of `sweep.csv`: name, meaning, value.
pub const COLUMNS: &[(&str, &str, Cell)] = &[
    ("width", "image width, px", |r| r.width.to_string()),
    ("height", "image height, px", |r| r.height.to_string()),
    (
        "level",
        "tessellation level (subdivisions, or mesh index)",
        |r| r.level.to_string(),
    ),
    (
        "level_label",
        "the level's label (s, or the mesh file)",
        |r| field(&r.level_label),
    ),
    ("triangles", "triangles in the scene", |r| {
        r.triangles.to_string()
    }),
    ("vertices", "vertices in the scene", |r| {
        r.vertices.to_string()
    }),
    (
        "triangles_drawn",
        "triangles drawn (raster: with a piece on the pixel grid; per-pixel: in the BVH)",
        |r| r.triangles_drawn.to_string(),
    ),
    (
        "vertices_drawn",
        "vertices of the drawn triangles (per-pixel: all)",
        |r| r.vertices_drawn.to_string(),
    ),
    (
        "method",
        "per-pixel | flat | gouraud | phong | gpu-flat | gpu-gouraud | gpu-phong",
        |r| r.method.name().to_string(),
    ),
    (
        "interpolation",
        "perspective | screen (none for per-pixel)",
        |r| match r.interpolation {
            None => "none".into(),
            Some(crate::scene::Interpolation::Perspective) => "perspective".into(),
            Some(crate::scene::Interpolation::Screen) => "screen".into(),
        },
    ),
    ("repeat", "timed runs after the warm-up", |r| {
        r.repeat.to_string()
    }),
    ("time_median_s", "median of build + render, s", |r| {
        f(r.time_median_s)
    }),
    ("time_min_s", "fastest run, s", |r| f(r.time_min_s)),
    ("time_max_s", "slowest run, s", |r| f(r.time_max_s)),
    (
        "build_median_s",
        "median set-up (BVH / vertex transform), s",
        |r| f(r.build_median_s),
    ),
    ("render_median_s", "median drawing time, s", |r| {
        f(r.render_median_s)
    }),
    ("evaluations", "illumination-model evaluations", |r| {
        r.evaluations.to_string()
    }),
    ("fragments", "fragments (per-pixel: primary rays)", |r| {
        r.fragments.to_string()
    }),
    ("covered_pixels", "pixels with a visible surface", |r| {
        r.covered_pixels.to_string()
    }),
    ("rmse", "RMSE against the truth, linear", |r| {
        f(r.comparison.pixel.rmse)
    }),
    ("mae", "mean absolute error, linear", |r| {
        f(r.comparison.pixel.mae)
    }),
    (
        "psnr_db",
        "PSNR of the displayed images, dB (inf if equal)",
        |r| f(r.comparison.pixel.psnr_db),
    ),
    ("flip_mean", "mean LDR-FLIP", |r| {
        f(r.comparison.flip.pooled.mean)
    }),
    ("flip_p99", "99th percentile of LDR-FLIP", |r| {
        f(r.comparison.flip.pooled.p99)
    }),
    ("ssim", "mean SSIM of displayed luminance", |r| {
        f(r.comparison.ssim.mssim)
    }),
    (
        "mach_kink_mean",
        "Mach kink excess, edge-length-weighted mean, contrast/deg",
        |r| opt(r.comparison.mach.as_ref().map(|m| m.geometric.excess.mean)),
    ),
    (
        "mach_kink_p95",
        "Mach kink excess, p95, contrast/deg",
        |r| opt(r.comparison.mach.as_ref().map(|m| m.geometric.excess.p95)),
    ),
    (
        "mach_band_mean",
        "Mach band (DoG of L*), mean, delta L*",
        |r| opt(r.comparison.mach.as_ref().map(|m| m.perceptual.band.mean)),
    ),
    ("mach_band_p95", "Mach band, p95, delta L*", |r| {
        opt(r.comparison.mach.as_ref().map(|m| m.perceptual.band.p95))
    }),
    ("mach_edge_deg", "interior edge length measured, deg", |r| {
        opt(r
            .comparison
            .mach
            .as_ref()
            .map(|m| m.geometric.edge_length_deg))
    }),
    ("specular_rmse", "RMSE of the specular term", |r| {
        opt(r.comparison.specular.as_ref().map(|s| s.rmse))
    }),
    (
        "specular_energy_ratio",
        "specular energy, test / truth, in the highlights",
        |r| opt(r.comparison.specular.as_ref().and_then(|s| s.energy_ratio)),
    ),
    ("highlights", "highlights of the truth", |r| {
        opt(r
            .comparison
            .specular
            .as_ref()
            .map(|s| s.highlights.len() as f64))
    }),
    (
        "highlights_missed",
        "truth highlights the test barely lights",
        |r| opt(r.comparison.specular.as_ref().map(|s| s.missed as f64)),
    ),
    (
        "highlights_spurious",
        "test highlights the truth lacks",
        |r| opt(r.comparison.specular.as_ref().map(|s| s.spurious as f64)),
    ),
];

/// The header line (with its line break).
pub fn csv_header() -> String {
    let names: Vec<&str> = COLUMNS.iter().map(|c| c.0).collect();
    format!("{}\n", names.join(","))
}

/// One row's line (with its line break).
pub fn csv_row(r: &Row) -> String {
    let cells: Vec<String> = COLUMNS.iter().map(|c| (c.2)(r)).collect();
    format!("{}\n", cells.join(","))
}
