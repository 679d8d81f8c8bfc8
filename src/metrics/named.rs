//! The figures of a [`Comparison`] known by name: what `--fail-above`, `verify`'s
//! tolerance files and its reports read.

use super::Comparison;

/// What a figure needs besides the two images.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Needs {
    /// The two images alone.
    Images,
    /// An AOV folder (the test's or the reference's).
    AnyAov,
    /// The reference's AOV folder.
    RefAov,
}

/// Every named figure, what it is, and what it needs.
pub const METRICS: [(&str, &str, Needs); 13] = [
    ("rmse", "RMSE, linear", Needs::Images),
    ("mae", "mean |t - r|, linear", Needs::Images),
    ("max_abs", "max |t - r|, linear", Needs::Images),
    ("rel_mse", "relative MSE", Needs::Images),
    ("p95", "95th percentile of |t - r|", Needs::Images),
    ("p99", "99th percentile of |t - r|", Needs::Images),
    ("flip", "mean FLIP", Needs::Images),
    ("flip_p99", "99th percentile of FLIP", Needs::Images),
    ("ssim_loss", "1 - MSSIM", Needs::Images),
    (
        "mach_kink",
        "mean Mach kink excess, contrast per degree",
        Needs::AnyAov,
    ),
    (
        "mach_band",
        "mean Mach band response, delta L*",
        Needs::AnyAov,
    ),
    ("specular_rmse", "RMSE of the specular term", Needs::RefAov),
    ("missed", "highlights missed", Needs::RefAov),
];

/// What `name` needs, or None for an unknown name.
pub fn needs(name: &str) -> Option<Needs> {
    METRICS.iter().find(|m| m.0 == name).map(|m| m.2)
}

/// The figure `name` of `c` (None for an unknown name; a figure whose measure did not run,
/// for want of AOVs, is 0).
pub fn value(c: &Comparison, name: &str) -> Option<f64> {
    let mach = c.mach.as_ref();
    let spec = c.specular.as_ref();
    Some(match name {
        "rmse" => c.pixel.rmse,
        "mae" => c.pixel.mae,
        "max_abs" => c.pixel.max_abs,
        "rel_mse" => c.pixel.rel_mse,
        "p95" => c.pixel.abs_error.p95,
        "p99" => c.pixel.abs_error.p99,
        "flip" => c.flip.pooled.mean,
        "flip_p99" => c.flip.pooled.p99,
        "ssim_loss" => 1.0 - c.ssim.mssim,
        "mach_kink" => mach.map_or(0.0, |m| m.geometric.excess.mean),
        "mach_band" => mach.map_or(0.0, |m| m.perceptual.band.mean),
        "specular_rmse" => spec.map_or(0.0, |s| s.rmse),
        "missed" => spec.map_or(0.0, |s| s.missed as f64),
        _ => return None,
    })
}
/// One `METRIC=VALUE` threshold.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Limit {
    /// The figure's name (one of [`METRICS`]).
    pub metric: String,
    /// The largest value that passes.
    pub value: f64,
}

/// Parses `METRIC=VALUE` (`what` names the flag or file in messages); `have` is what the
/// comparison will have.
pub fn parse_limit(spec: &str, what: &str, have: Needs) -> Result<Limit, String> {
    let (name, value) = spec
        .split_once('=')
        .ok_or_else(|| format!("{what} {spec}: expected METRIC=VALUE"))?;
    let value: f64 = value
        .trim()
        .parse()
        .map_err(|_| format!("{what} {spec}: {value:?} is not a number"))?;
    limit(name.trim(), value, what, have)
}

/// A threshold on `name`, checked: a known metric, a number, available with `have`.
pub fn limit(name: &str, value: f64, what: &str, have: Needs) -> Result<Limit, String> {
    let Some(needs) = needs(name) else {
        let names: Vec<&str> = METRICS.iter().map(|m| m.0).collect();
        return Err(format!(
            "{what}: unknown metric {name:?} ({})",
            names.join(", ")
        ));
    };
    if value.is_nan() {
        return Err(format!("{what}: {name} = NaN is not a threshold"));
    }
    if needs > have {
        return Err(format!(
            "{what}: {name} needs {}",
            if needs == Needs::AnyAov {
                "--test-aov or --ref-aov"
            } else {
                "--ref-aov"
            }
        ));
    }
    Ok(Limit {
        metric: name.to_string(),
        value,
    })
}

/// The value of a checked metric name.
pub fn metric_value(c: &Comparison, name: &str) -> f64 {
    value(c, name).expect("names are checked when the limits are parsed")
}

/// The thresholds exceeded, as `metric = value > limit`.
pub fn failures(c: &Comparison, limits: &[Limit]) -> Vec<String> {
    limits
        .iter()
        .filter(|l| metric_value(c, &l.metric) > l.value)
        .map(|l| {
            format!(
                "{} = {:.6e} > {:e}",
                l.metric,
                metric_value(c, &l.metric),
                l.value
            )
        })
        .collect()
}
