//! The sweep's plots, each drawn once by generic plotters code and written as SVG and as PNG
//! ([`crate::report::canvas::Canvas`]):
//! - `error-vs-time`: error against frame time, log–log, one series per method (levels
//!   joined in order), the Pareto frontier dashed and ringed; one panel per size and error
//!   measure (RMSE, mean FLIP) — the picture of the trade;
//! - `vs-triangles`: error and time against the scene's triangles, log–log;
//! - `mach-vs-level`: the Mach kink and band measures against the level for Gouraud and Phong.
//!
//! Log axes cannot show zero: a point whose value is ≤ 0 (an exact match) is left out of
//! that panel, and the panel's title says how many were.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{ERRORS, Method, Row, Sweep, pareto};
use crate::scene::Interpolation;

const PANEL: (u32, u32) = (540, 380);

/// A series: one method with one interpolation.
#[derive(Clone, Copy, PartialEq, Eq)]
struct Key {
    method: Method,
    interpolation: Option<Interpolation>,
}

impl Key {
    fn of(r: &Row) -> Key {
        Key {
            method: r.method,
            interpolation: r.interpolation,
        }
    }

    fn label(self) -> String {
        match self.interpolation {
            Some(Interpolation::Screen) => format!("{} (screen)", self.method.name()),
            _ => self.method.name().to_string(),
        }
    }

    /// Per-pixel black, flat orange, Gouraud blue, Phong green; on the GPU brown, purple,
    /// teal; screen-linear lighter.
    fn colour(self) -> RGBColor {
        let c = match self.method {
            Method::PerPixel => RGBColor(0, 0, 0),
            Method::Flat => RGBColor(220, 110, 10),
            Method::Gouraud => RGBColor(30, 90, 220),
            Method::Phong => RGBColor(20, 150, 60),
            Method::GpuFlat => RGBColor(150, 60, 20),
            Method::GpuGouraud => RGBColor(130, 40, 170),
            Method::GpuPhong => RGBColor(0, 140, 150),
        };
        if self.interpolation == Some(Interpolation::Screen) {
            let light = |v: u8| ((v as u16 + 255) / 2) as u8;
            RGBColor(light(c.0), light(c.1), light(c.2))
        } else {
            c
        }
    }
}

fn keys(rows: &[&Row]) -> Vec<Key> {
    let mut v: Vec<Key> = Vec::new();
    for r in rows {
        if !v.contains(&Key::of(r)) {
            v.push(Key::of(r));
        }
    }
    v
}

/// A compact tick label: `1e-3`, `0.05`, `12`, `3e4`.
fn tick(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".into()
    } else if !(0.01..10_000.0).contains(&a) {
        let e = a.log10().floor() as i32;
        let m = v / 10f64.powi(e);
        if (m.round() - m).abs() < 1e-6 {
            format!("{}e{e}", m.round())
        } else {
            format!("{m:.1}e{e}")
        }
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// A log axis label only at 1, 2 and 5 times a power of ten (plotters offers a key at
/// every 1…9, which crowds the axis).
pub fn log_tick(v: f64) -> String {
    let m = v / 10f64.powf(v.log10().floor());
    if [1.0, 2.0, 5.0, 10.0]
        .iter()
        .any(|k| (m - k).abs() < 1e-6 * k)
    {
        tick(v)
    } else {
        String::new()
    }
}

/// A log range around the positive values, padded by a quarter decade on each side.
fn log_range(values: impl Iterator<Item = f64>) -> Option<std::ops::Range<f64>> {
    let (lo, hi) = values
        .filter(|v| *v > 0.0 && v.is_finite())
        .fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    (lo.is_finite() && hi > 0.0).then(|| {
        let pad = 10f64.powf(0.25);
        let hi = if hi > lo { hi } else { lo * 10.0 };
        lo / pad..hi * pad
    })
}

type Panel<'a, DB> = DrawingArea<DB, Shift>;

/// One log–log panel: series per key (points joined in `x` order), optionally a frontier.
#[allow(clippy::too_many_arguments)]
fn loglog<DB: DrawingBackend>(
    area: &Panel<'_, DB>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    rows: &[&Row],
    x: fn(&Row) -> f64,
    y: &dyn Fn(&Row) -> f64,
    frontier: Option<&[usize]>,
    legend: SeriesLabelPosition,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let usable: Vec<&Row> = rows
        .iter()
        .copied()
        .filter(|r| x(r) > 0.0 && y(r) > 0.0 && x(r).is_finite() && y(r).is_finite())
        .collect();
    let dropped = rows.len() - usable.len();
    let title = if dropped > 0 {
        format!("{title} ({dropped} at 0 not shown)")
    } else {
        title.to_string()
    };
    let (Some(xr), Some(yr)) = (
        log_range(usable.iter().map(|r| x(r))),
        log_range(usable.iter().map(|r| y(r))),
    ) else {
        area.titled(&format!("{title}: no data"), ("sans-serif", 15))
            .map_err(err)?;
        return Ok(());
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 15))
        .margin(8)
        .x_label_area_size(34)
        .y_label_area_size(58)
        .build_cartesian_2d(xr.log_scale(), yr.log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&|v| log_tick(*v))
        .y_label_formatter(&|v| log_tick(*v))
        .label_style(("sans-serif", 11))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    for key in keys(&usable) {
        let c = key.colour();
        // joined in level order: the path a method takes as the mesh is refined
        let mut series: Vec<&Row> = usable
            .iter()
            .copied()
            .filter(|r| Key::of(r) == key)
            .collect();
        series.sort_by_key(|r| r.level);
        let pts: Vec<(f64, f64)> = series.iter().map(|r| (x(r), y(r))).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
            .map_err(err)?
            .label(key.label())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], c.stroke_width(2)));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
            .map_err(err)?;
    }
    if let Some(f) = frontier {
        let pts: Vec<(f64, f64)> = f
            .iter()
            .map(|&i| rows[i])
            .filter(|r| x(r) > 0.0 && y(r) > 0.0)
            .map(|r| (x(r), y(r)))
            .collect();
        // the frontier as a staircase: each point holds until a faster-and-better one
        let mut stairs = Vec::new();
        for (k, &p) in pts.iter().enumerate() {
            if k > 0 {
                stairs.push((p.0, pts[k - 1].1));
            }
            stairs.push(p);
        }
        chart
            .draw_series(DashedLineSeries::new(stairs, 6, 4, BLACK.stroke_width(1)))
            .map_err(err)?
            .label("Pareto frontier")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], BLACK.stroke_width(1)));
        chart
            .draw_series(
                pts.iter()
                    .map(|&p| Circle::new(p, 6, BLACK.stroke_width(1))),
            )
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 11))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(200, 200, 200))
        .position(legend)
        .draw()
        .map_err(err)?;
    Ok(())
}

fn rows_of_size(sweep: &Sweep, size: [u32; 2]) -> Vec<&Row> {
    sweep
        .rows
        .iter()
        .filter(|r| [r.width, r.height] == size)
        .collect()
}

fn size_label([w, h]: [u32; 2]) -> String {
    format!("{w}x{h}")
}

fn error_vs_time<DB: DrawingBackend>(root: &Panel<'_, DB>, sweep: &Sweep) -> Result<(), String> {
    let sizes = &sweep.options.sizes;
    let panels = root.split_evenly((ERRORS.len(), sizes.len()));
    for (e, (name, f)) in ERRORS.iter().enumerate() {
        for (s, &size) in sizes.iter().enumerate() {
            let rows = rows_of_size(sweep, size);
            let front = pareto(&rows, f);
            loglog(
                &panels[e * sizes.len() + s],
                &format!("{} vs time, {}", name.to_uppercase(), size_label(size)),
                "frame time (s)",
                name,
                &rows,
                |r| r.time_median_s,
                f,
                Some(&front),
                // fast and exact at once: the corner no configuration reaches
                SeriesLabelPosition::LowerLeft,
            )?;
        }
    }
    Ok(())
}

fn vs_triangles<DB: DrawingBackend>(root: &Panel<'_, DB>, sweep: &Sweep) -> Result<(), String> {
    let sizes = &sweep.options.sizes;
    let panels = root.split_evenly((2, sizes.len()));
    for (s, &size) in sizes.iter().enumerate() {
        let rows = rows_of_size(sweep, size);
        loglog(
            &panels[s],
            &format!("RMSE vs triangles, {}", size_label(size)),
            "triangles",
            "rmse",
            &rows,
            |r| r.triangles as f64,
            &|r| r.comparison.pixel.rmse,
            None,
            SeriesLabelPosition::LowerLeft,
        )?;
        loglog(
            &panels[sizes.len() + s],
            &format!("time vs triangles, {}", size_label(size)),
            "triangles",
            "frame time (s)",
            &rows,
            |r| r.triangles as f64,
            &|r| r.time_median_s,
            None,
            SeriesLabelPosition::UpperLeft,
        )?;
    }
    Ok(())
}

fn mach_vs_level<DB: DrawingBackend>(root: &Panel<'_, DB>, sweep: &Sweep) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    type Measure = fn(&Row) -> Option<f64>;
    let measures: [(&str, &str, Measure); 2] = [
        ("Mach kink excess vs level", "contrast / deg", |r| {
            r.comparison.mach.as_ref().map(|m| m.geometric.excess.mean)
        }),
        ("Mach band vs level", "delta L*", |r| {
            r.comparison.mach.as_ref().map(|m| m.perceptual.band.mean)
        }),
    ];
    let rows: Vec<&Row> = sweep
        .rows
        .iter()
        .filter(|r| {
            matches!(
                r.method,
                Method::Gouraud | Method::Phong | Method::GpuGouraud | Method::GpuPhong
            )
        })
        .collect();
    let panels = root.split_evenly((1, 2));
    let sizes = &sweep.options.sizes;
    for (panel, (title, unit, f)) in panels.iter().zip(measures) {
        let value = |r: &Row| f(r).unwrap_or(f64::NAN);
        let usable: Vec<&Row> = rows
            .iter()
            .copied()
            .filter(|r| value(r) > 0.0 && value(r).is_finite())
            .collect();
        let dropped = rows.len() - usable.len();
        let title = if dropped > 0 {
            format!("{title} ({dropped} at 0 not shown)")
        } else {
            title.to_string()
        };
        let Some(yr) = log_range(usable.iter().map(|r| value(r))) else {
            panel
                .titled(&format!("{title}: no data"), ("sans-serif", 15))
                .map_err(err)?;
            continue;
        };
        let lmax = sweep.levels.iter().map(|l| l.0).max().unwrap_or(0) as f64;
        let lmin = sweep.levels.iter().map(|l| l.0).min().unwrap_or(0) as f64;
        let mut chart = ChartBuilder::on(panel)
            .caption(title, ("sans-serif", 15))
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(58)
            .build_cartesian_2d(lmin - 0.3..lmax + 0.3, yr.log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("level")
            .y_desc(unit)
            .x_labels((lmax - lmin) as usize + 1)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| log_tick(*v))
            .label_style(("sans-serif", 11))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        for key in keys(&usable) {
            for (k, &size) in sizes.iter().enumerate() {
                // larger images darker
                let t = if sizes.len() > 1 {
                    0.45 + 0.55 * k as f64 / (sizes.len() - 1) as f64
                } else {
                    1.0
                };
                let c = key.colour().mix(t);
                let mut pts: Vec<(f64, f64)> = usable
                    .iter()
                    .filter(|r| Key::of(r) == key && [r.width, r.height] == size)
                    .map(|r| (r.level as f64, value(r)))
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                chart
                    .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                    .map_err(err)?
                    .label(format!("{} {}", key.label(), size_label(size)))
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 16, y)], c.stroke_width(2))
                    });
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
                    .map_err(err)?;
            }
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 11))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(200, 200, 200))
            .position(SeriesLabelPosition::LowerLeft)
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// The plots, by file name.
#[derive(Clone, Copy)]
enum Chart {
    ErrorVsTime,
    VsTriangles,
    MachVsLevel,
}

impl Chart {
    const ALL: [Chart; 3] = [Chart::ErrorVsTime, Chart::VsTriangles, Chart::MachVsLevel];

    fn name(self) -> &'static str {
        match self {
            Chart::ErrorVsTime => "error-vs-time",
            Chart::VsTriangles => "vs-triangles",
            Chart::MachVsLevel => "mach-vs-level",
        }
    }

    /// Panels: (rows, columns).
    fn grid(self, sweep: &Sweep) -> (u32, u32) {
        let sizes = sweep.options.sizes.len() as u32;
        match self {
            Chart::ErrorVsTime => (ERRORS.len() as u32, sizes),
            Chart::VsTriangles => (2, sizes),
            Chart::MachVsLevel => (1, 2),
        }
    }

    fn draw<DB: DrawingBackend>(self, root: &Panel<'_, DB>, sweep: &Sweep) -> Result<(), String> {
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        match self {
            Chart::ErrorVsTime => error_vs_time(root, sweep)?,
            Chart::VsTriangles => vs_triangles(root, sweep)?,
            Chart::MachVsLevel => mach_vs_level(root, sweep)?,
        }
        root.present().map_err(|e| e.to_string())
    }
}

/// Every plot as `(file name, bytes)`: `NAME.svg` and `NAME.png` for each.
pub fn files(sweep: &Sweep) -> Result<Vec<(String, Vec<u8>)>, String> {
    let mut out = Vec::new();
    for chart in Chart::ALL {
        let (rows, cols) = chart.grid(sweep);
        let size = (PANEL.0 * cols.max(1), PANEL.1 * rows.max(1));
        let mut text = String::new();
        chart.draw(
            &SVGBackend::with_string(&mut text, size).into_drawing_area(),
            sweep,
        )?;
        out.push((format!("{}.svg", chart.name()), text.into_bytes()));
        let png = crate::report::canvas::png(size.0, size.1, |root| chart.draw(root, sweep))?;
        out.push((format!("{}.png", chart.name()), png));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_short_and_exact() {
        assert_eq!(tick(0.001), "1e-3");
        assert_eq!(tick(0.05), "0.05");
        assert_eq!(tick(12.0), "12");
        assert_eq!(tick(30000.0), "3e4");
        assert_eq!(tick(0.0025), "2.5e-3");
        assert_eq!(log_tick(0.02), "0.02");
        assert_eq!(log_tick(0.03), "");
        assert_eq!(log_tick(5000.0), "5000");
    }

    #[test]
    fn log_ranges_pad_and_skip_zeros() {
        let r = log_range([0.0, 1.0, 100.0, f64::NAN].into_iter()).unwrap();
        assert!((r.start - 10f64.powf(-0.25)).abs() < 1e-12);
        assert!((r.end - 100.0 * 10f64.powf(0.25)).abs() < 1e-9);
        assert!(log_range([0.0, -1.0].into_iter()).is_none());
        // one value: a decade above it
        let r = log_range([2.0].into_iter()).unwrap();
        assert!(r.end > 20.0);
    }
}
