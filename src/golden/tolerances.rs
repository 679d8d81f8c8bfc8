//! `verify`'s thresholds: the named figures of `compare` (`--fail-above`), and the form
//! golden-image tests use elsewhere, a per-channel difference with a number or a fraction
//! of pixels allowed above it; for every scene and per scene, from a TOML file:
//!
//! ```toml
//! [all]                      # every scene (over --fail-above)
//! flip = 0.05
//! pixels = { channel = 0.02, fraction = 0.001 }
//!
//! [scenes.teapot]            # one scene (over [all])
//! flip = 0.1
//! pixels = { channel = 4, space = "srgb8", count = 50 }
//! ```
//!
//! `min_psnr = 40` fails a scene whose PSNR (dB, of the displayed images) is below 40;
//! `warn = { flip = 0.02, min_psnr = 45 }` is a warning level (idiff's `-warn`): a figure
//! past it is reported (stdout, JSON, JUnit) and the scene still passes. A scene with no
//! fail threshold at all gets the default gate ([`super::gate`]).
//!
//! `pixels`: a pixel is *above* when `max_c |t_c − r_c| > channel`, in linear units
//! (`space = "linear"`, the default) or in 8-bit codes of the displayed sRGB images
//! (`"srgb8"`: `round(255·OETF(clamp(exposure·I, 0, 1)))`, what an 8-bit golden image
//! holds); it passes when at most `count` pixels, or at most `fraction` of them, are above.

use std::collections::BTreeMap;

use crate::image::Image;
use crate::metrics::named;

/// Where the per-channel difference is taken.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DiffSpace {
    /// Linear values.
    #[default]
    Linear,
    /// 8-bit codes of the displayed sRGB image.
    Srgb8,
}

impl DiffSpace {
    /// The tolerance file's word for it.
    pub fn word(self) -> &'static str {
        match self {
            DiffSpace::Linear => "linear",
            DiffSpace::Srgb8 => "srgb8",
        }
    }
}

/// The golden-image rule: how many pixels may differ by more than `channel`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PixelRule {
    /// The largest per-channel difference that does not count.
    pub channel: f64,
    /// Linear or 8-bit sRGB codes.
    #[serde(default)]
    pub space: DiffSpace,
    /// At most this many pixels above.
    pub count: Option<u64>,
    /// At most this fraction of the pixels above.
    pub fraction: Option<f64>,
}

/// The thresholds of one scene (each: fail when the figure is above it).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct Thresholds {
    pub rmse: Option<f64>,
    pub mae: Option<f64>,
    pub max_abs: Option<f64>,
    pub rel_mse: Option<f64>,
    pub p95: Option<f64>,
    pub p99: Option<f64>,
    pub flip: Option<f64>,
    pub flip_p99: Option<f64>,
    pub ssim_loss: Option<f64>,
    pub mach_kink: Option<f64>,
    pub mach_band: Option<f64>,
    pub specular_rmse: Option<f64>,
    pub missed: Option<f64>,
    /// The golden-image rule.
    pub pixels: Option<PixelRule>,
    /// Fail below this PSNR (dB, of the displayed images: `compare`'s `psnr_db`).
    pub min_psnr: Option<f64>,
    /// The warning level: the same names (and `min_psnr`), reported, not failed.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub warn: BTreeMap<String, f64>,
}

/// A tolerance file.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerances {
    /// For every scene.
    #[serde(default)]
    pub all: Thresholds,
    /// Per scene, by name.
    #[serde(default)]
    pub scenes: BTreeMap<String, Thresholds>,
}

impl Thresholds {
    fn slots(&mut self) -> [(&'static str, &mut Option<f64>); 13] {
        [
            ("rmse", &mut self.rmse),
            ("mae", &mut self.mae),
            ("max_abs", &mut self.max_abs),
            ("rel_mse", &mut self.rel_mse),
            ("p95", &mut self.p95),
            ("p99", &mut self.p99),
            ("flip", &mut self.flip),
            ("flip_p99", &mut self.flip_p99),
            ("ssim_loss", &mut self.ssim_loss),
            ("mach_kink", &mut self.mach_kink),
            ("mach_band", &mut self.mach_band),
            ("specular_rmse", &mut self.specular_rmse),
            ("missed", &mut self.missed),
        ]
    }

    /// The named thresholds set, as `(metric, value)`.
    pub fn metrics(&self) -> Vec<(&'static str, f64)> {
        let mut me = self.clone();
        me.slots()
            .into_iter()
            .filter_map(|(n, v)| v.map(|v| (n, v)))
            .collect()
    }

    /// Sets metric `name` (a name of [`named::METRICS`]); false for an unknown name.
    pub fn set(&mut self, name: &str, value: f64) -> bool {
        match self.slots().into_iter().find(|(n, _)| *n == name) {
            Some((_, slot)) => {
                *slot = Some(value);
                true
            }
            None => false,
        }
    }

    /// `self` with every threshold `over` sets replaced by its.
    pub fn overlay(&self, over: &Thresholds) -> Thresholds {
        let mut out = self.clone();
        for (n, v) in over.metrics() {
            out.set(n, v);
        }
        if over.pixels.is_some() {
            out.pixels = over.pixels;
        }
        if over.min_psnr.is_some() {
            out.min_psnr = over.min_psnr;
        }
        out.warn
            .extend(over.warn.iter().map(|(k, v)| (k.clone(), *v)));
        out
    }

    /// Whether any fail threshold is set (a named figure, `min_psnr` or the pixel rule);
    /// without one, `verify` applies its default gate.
    pub fn any_fail(&self) -> bool {
        !self.metrics().is_empty() || self.pixels.is_some() || self.min_psnr.is_some()
    }

    /// The warnings `figures` (by name, and `psnr`) give: `metric = value > level`.
    pub fn warnings(&self, figures: &BTreeMap<&'static str, f64>, psnr: f64) -> Vec<String> {
        let mut out = Vec::new();
        for (n, &level) in &self.warn {
            if n == "min_psnr" {
                if psnr < level {
                    out.push(format!("psnr = {psnr:.3} dB < {level} (warning level)"));
                }
            } else if let Some(&f) = figures.get(n.as_str())
                && f > level
            {
                out.push(format!("{n} = {f:.6e} > {level:e} (warning level)"));
            }
        }
        out
    }

    /// Checks the values: finite numbers ≥ 0 (as `what` in messages), and a pixel rule
    /// with exactly one of `count` and `fraction`.
    pub fn validate(&self, what: &str) -> Result<(), String> {
        for (n, v) in self.metrics() {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{what}: {n} = {v}: a threshold is a number >= 0"));
            }
        }
        if let Some(v) = self.min_psnr
            && !v.is_finite()
        {
            return Err(format!("{what}: min_psnr = {v}: a finite number of dB"));
        }
        for (n, &v) in &self.warn {
            if n != "min_psnr" && named::needs(n).is_none() {
                return Err(format!(
                    "{what}: warn.{n}: not a figure (min_psnr, or one of {})",
                    named::METRICS.map(|m| m.0).join(", ")
                ));
            }
            if !v.is_finite() || (n != "min_psnr" && v < 0.0) {
                return Err(format!(
                    "{what}: warn.{n} = {v}: a finite number (>= 0 but for min_psnr)"
                ));
            }
        }
        if let Some(p) = &self.pixels {
            if !(p.channel.is_finite() && p.channel >= 0.0) {
                return Err(format!(
                    "{what}: pixels.channel = {}: a number >= 0",
                    p.channel
                ));
            }
            match (p.count, p.fraction) {
                (Some(_), None) => {}
                (None, Some(f)) if (0.0..=1.0).contains(&f) => {}
                (None, Some(f)) => {
                    return Err(format!("{what}: pixels.fraction = {f}: between 0 and 1"));
                }
                _ => {
                    return Err(format!(
                        "{what}: pixels needs exactly one of count and fraction"
                    ));
                }
            }
        }
        Ok(())
    }
}

impl Tolerances {
    /// Parses a tolerance file's text (`file` names it in messages, which give the line).
    pub fn parse(text: &str, file: &str) -> Result<Tolerances, String> {
        let t: Tolerances = toml::from_str(text).map_err(|e| format!("{file}: {e}"))?;
        t.all.validate(&format!("{file}: [all]"))?;
        for (name, s) in &t.scenes {
            s.validate(&format!("{file}: [scenes.{name}]"))?;
        }
        Ok(t)
    }

    /// The thresholds of scene `name`: `base` (the command line), then `[all]`, then
    /// `[scenes.NAME]`.
    pub fn for_scene(&self, name: &str, base: &Thresholds) -> Thresholds {
        let t = base.overlay(&self.all);
        match self.scenes.get(name) {
            Some(s) => t.overlay(s),
            None => t,
        }
    }
}

/// What the pixel rule found.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PixelVerdict {
    /// The rule.
    pub rule: PixelRule,
    /// Pixels above `channel`.
    pub above: u64,
    /// Pixels allowed above.
    pub allowed: u64,
    /// Pixels in the image.
    pub total: u64,
    /// `above ≤ allowed`.
    pub pass: bool,
}

/// Whether pixel `t` breaks `rule` against reference pixel `r`: some channel's difference
/// (linear, or in sRGB codes at `exposure`) above `rule.channel`.
fn breaks(rule: &PixelRule, t: &[f32; 3], r: &[f32; 3], exposure: f32) -> bool {
    let code = |v: f32| {
        (crate::metrics::flip::srgb_encode((v * exposure).clamp(0.0, 1.0)) * 255.0).round() as f64
    };
    (0..3).any(|k| {
        let d = match rule.space {
            DiffSpace::Linear => (t[k] as f64 - r[k] as f64).abs(),
            DiffSpace::Srgb8 => (code(t[k]) - code(r[k])).abs(),
        };
        d > rule.channel
    })
}

/// The pixel rule applied to `test` against `reference` (one size), at `exposure` for
/// the `srgb8` space.
pub fn pixel_rule(
    rule: &PixelRule,
    test: &Image,
    reference: &Image,
    exposure: f32,
) -> PixelVerdict {
    use rayon::prelude::*;
    let above = test
        .pixels
        .par_iter()
        .zip(&reference.pixels)
        .filter(|(t, r)| breaks(rule, t, r, exposure))
        .count() as u64;
    let total = test.pixels.len() as u64;
    let allowed = match (rule.count, rule.fraction) {
        (Some(c), _) => c,
        (None, Some(f)) => (f * total as f64).floor() as u64,
        (None, None) => 0,
    };
    PixelVerdict {
        rule: *rule,
        above,
        allowed,
        total,
        pass: above <= allowed,
    }
}

/// The pixels [`pixel_rule`] counts, as a mask (row-major, true = above the rule): the
/// same predicate, for the viewer's map.
pub fn pixel_rule_mask(
    rule: &PixelRule,
    test: &Image,
    reference: &Image,
    exposure: f32,
) -> Vec<bool> {
    use rayon::prelude::*;
    test.pixels
        .par_iter()
        .zip(&reference.pixels)
        .map(|(t, r)| breaks(rule, t, r, exposure))
        .collect()
}

/// `v` rounded up to three significant digits (so that a limit written from a figure is
/// never below it).
fn up3(v: f64) -> f64 {
    if v <= 0.0 || !v.is_finite() {
        return v.max(0.0);
    }
    // the double nearest the 3-digit decimal k·10^e (so the file shows `0.0141`, not
    // `0.014100000000000001`), k raised until it is not below v
    let e = v.log10().floor() as i32 - 2;
    let mut k = (v / 10f64.powi(e)).ceil();
    loop {
        let d: f64 = format!("{k}e{e}").parse().expect("a number");
        if d >= v {
            return d;
        }
        k += 1.0;
    }
}

/// A tolerance file that the verdicts' figures pass with `margin` to spare (`verify
/// --write-tolerances`: a team's ratchet): per scene judged, each figure `f` as the limit
/// `f·(1 + margin)` rounded up to three digits (`missed`, a count, as it is; the highlight
/// figures left out where the estimate is unreliable), and `min_psnr = psnr − 20·log10(1 +
/// margin)` (the PSNR of an RMSE `1 + margin` times larger). Scenes missing or unreadable
/// get a comment instead.
pub fn ratchet(verdicts: &[super::Verdict], margin: f64, source: &str) -> String {
    use std::fmt::Write as _;
    let mut t = format!(
        "# written by refshade verify --write-tolerances from {source}\n\
         # every figure as a limit, {:.0}% above what this run measured\n",
        margin * 100.0
    );
    for v in verdicts {
        let key = toml_key(&v.name);
        let Some(limits) = limits_of(v, margin) else {
            let status = serde_json::to_value(v.status).expect("serializable");
            let _ = writeln!(
                t,
                "\n# [scenes.{key}]: {}, no figures",
                status.as_str().unwrap_or("?")
            );
            continue;
        };
        let _ = writeln!(t, "\n[scenes.{key}]");
        for (n, limit) in limits.figures {
            let _ = writeln!(t, "{n} = {limit:e}");
        }
        if let Some(floor) = limits.min_psnr {
            let _ = writeln!(t, "min_psnr = {floor}");
        }
    }
    t
}

/// The limits a scene's figures pass with a margin to spare.
struct Limits {
    figures: Vec<(&'static str, f64)>,
    min_psnr: Option<f64>,
}

/// [`ratchet`]'s limits for one verdict (None: no figures, a missing or unreadable render).
fn limits_of(v: &super::Verdict, margin: f64) -> Option<Limits> {
    let c = v.comparison.as_ref()?;
    let unreliable = c.specular.as_ref().is_some_and(|s| s.unreliable.is_some());
    let mut figures = Vec::new();
    for (n, _, needs) in named::METRICS {
        let skip = match needs {
            named::Needs::Images => false,
            named::Needs::AnyAov => c.mach.is_none(),
            named::Needs::RefAov => c.specular.is_none() || unreliable,
        };
        let Some(&f) = v.figures.get(n) else { continue };
        if skip || !f.is_finite() {
            continue;
        }
        let limit = if n == "missed" {
            f
        } else {
            up3(f * (1.0 + margin))
        };
        figures.push((n, limit));
    }
    let psnr = c.pixel.psnr_db;
    let min_psnr = psnr
        .is_finite()
        .then(|| ((psnr - 20.0 * (1.0 + margin).log10()) * 1000.0).floor() / 1000.0);
    Some(Limits { figures, min_psnr })
}

/// The tolerance file `text` (`file` names it; empty: a new file) with scene `v`'s table
/// `[scenes.NAME]` replaced by limits its figures pass with `margin` to spare (`verify
/// --accept NAME`): [`ratchet`]'s, and besides them every fail threshold the scene has
/// (from the command line, `[all]` or its own table) raised to its figure·(1 + margin), and
/// a pixel rule it breaks given the count it measured. The rest of the file, its comments
/// and order, is kept. The result is checked as a tolerance file.
pub fn accept(text: &str, file: &str, v: &super::Verdict, margin: f64) -> Result<String, String> {
    use toml_edit::{DocumentMut, InlineTable, Item, Table, value};
    let limits = limits_of(v, margin).ok_or_else(|| {
        format!(
            "scene {}: no figures to accept ({}): only a render that was read and measured can be",
            v.name,
            v.failures.first().map_or("not judged", |f| f.as_str())
        )
    })?;
    let mut doc: DocumentMut = text.parse().map_err(|e| format!("{file}: {e}"))?;
    let mut t = Table::new();
    for (n, l) in &limits.figures {
        t.insert(n, value(*l));
    }
    // a threshold the ratchet leaves out (an unreliable estimate's) still holds the scene
    for (n, l) in v.thresholds.metrics() {
        let f = v.figures.get(n).copied().unwrap_or(0.0);
        if !t.contains_key(n) && f > l {
            t.insert(n, value(up3(f * (1.0 + margin))));
        }
    }
    if let Some(m) = limits.min_psnr {
        t.insert("min_psnr", value(m));
    }
    if let Some(p) = &v.pixels
        && !p.pass
    {
        let mut r = InlineTable::new();
        r.insert("channel", p.rule.channel.into());
        r.insert("space", p.rule.space.word().into());
        r.insert("count", (p.above as i64).into());
        t.insert("pixels", value(r));
    }
    if !doc.contains_key("scenes") {
        let mut s = Table::new();
        s.set_implicit(true);
        doc.insert("scenes", Item::Table(s));
    }
    let scenes = doc["scenes"]
        .as_table_mut()
        .ok_or_else(|| format!("{file}: scenes is not a table"))?;
    // the scene's own warning levels stay (they do not fail it)
    if let Some(w) = scenes.get(&v.name).and_then(|s| s.get("warn")).cloned() {
        t.insert("warn", w);
    }
    t.decor_mut().set_prefix(format!(
        "\n# accepted by refshade verify --accept from this run's figures, {:.0}% above them\n",
        margin * 100.0
    ));
    scenes.insert(&v.name, Item::Table(t));
    let out = doc.to_string();
    Tolerances::parse(&out, file)?;
    Ok(out)
}

/// A scene name as a TOML key (quoted unless bare-key characters only).
fn toml_key(name: &str) -> String {
    if !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        name.to_string()
    } else {
        format!("\"{}\"", name.replace('\\', "\\\\").replace('"', "\\\""))
    }
}

/// Every figure name a threshold file takes is a named figure of `compare`.
pub fn names_agree() -> bool {
    let mut t = Thresholds::default();
    let mine: Vec<&str> = t.slots().iter().map(|s| s.0).collect();
    let theirs: Vec<&str> = named::METRICS.iter().map(|m| m.0).collect();
    mine == theirs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_round_up_and_keys_quote() {
        assert_eq!(up3(0.0), 0.0);
        assert!((up3(1.2345e-3) - 1.24e-3).abs() < 1e-15);
        assert!(up3(0.1) >= 0.1 && up3(0.1) < 0.1001);
        for v in [1e-9, 3.3333e-5, 0.5, 7.77777, 12345.6] {
            let u = up3(v);
            assert!(u >= v && u <= v * 1.01, "{v} -> {u}");
        }
        assert_eq!(toml_key("spot"), "spot");
        assert_eq!(toml_key("lights/spot"), "\"lights/spot\"");
    }

    #[test]
    fn the_file_names_the_figures_of_compare() {
        assert!(names_agree());
    }

    #[test]
    fn scenes_override_all_which_overrides_the_command_line() {
        let t = Tolerances::parse(
            "[all]\nflip = 0.05\nrmse = 0.1\n[scenes.teapot]\nflip = 0.2\npixels = { channel = 4, space = \"srgb8\", count = 3 }\n",
            "t.toml",
        )
        .unwrap();
        let mut base = Thresholds::default();
        base.set("rmse", 1.0);
        base.set("missed", 0.0);
        let a = t.for_scene("bunny", &base);
        assert_eq!(
            a.metrics(),
            vec![("rmse", 0.1), ("flip", 0.05), ("missed", 0.0)]
        );
        let b = t.for_scene("teapot", &base);
        assert_eq!(b.flip, Some(0.2));
        assert_eq!(b.pixels.unwrap().space, DiffSpace::Srgb8);
        assert!(a.any_fail() && !Thresholds::default().any_fail());
    }

    #[test]
    fn warnings_and_the_psnr_floor_are_read_and_merged() {
        let t = Tolerances::parse(
            "[all]\nwarn = { flip = 0.02, min_psnr = 45 }\n[scenes.a]\nmin_psnr = 30\nwarn = { flip = 0.03 }\n",
            "t.toml",
        )
        .unwrap();
        let a = t.for_scene("a", &Thresholds::default());
        assert_eq!(a.min_psnr, Some(30.0));
        assert_eq!(a.warn["flip"], 0.03);
        assert_eq!(a.warn["min_psnr"], 45.0);
        let b = t.for_scene("b", &Thresholds::default());
        // a warning level alone is no gate: the default gate still judges b
        assert!(!b.any_fail());
        let mut f = BTreeMap::new();
        f.insert("flip", 0.025);
        let w = a.warnings(&f, 40.0);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].starts_with("psnr = 40.000 dB < 45"), "{w:?}");
        assert_eq!(b.warnings(&f, 50.0).len(), 1);
        let e = Tolerances::parse("[all]\nwarn = { flp = 1 }\n", "t.toml").unwrap_err();
        assert!(e.contains("warn.flp"), "{e}");
    }

    #[test]
    fn bad_files_name_the_file_the_line_and_the_field() {
        let e = Tolerances::parse("[all]\nflip = 0.1\nflp = 2\n", "t.toml").unwrap_err();
        assert!(
            e.contains("t.toml") && e.contains("line 3") && e.contains("flp"),
            "{e}"
        );
        let e = Tolerances::parse("[scenes.a]\nflip = -1\n", "t.toml").unwrap_err();
        assert!(e.contains("[scenes.a]") && e.contains("flip"), "{e}");
        let e = Tolerances::parse("[all]\npixels = { channel = 1 }\n", "t.toml").unwrap_err();
        assert!(e.contains("exactly one of count and fraction"), "{e}");
        let e = Tolerances::parse("[all]\npixels = { channel = 1, fraction = 2 }\n", "t.toml")
            .unwrap_err();
        assert!(e.contains("fraction"), "{e}");
    }

    #[test]
    fn the_pixel_rule_counts_pixels_with_any_channel_above() {
        let im = |v: Vec<[f32; 3]>| Image {
            width: v.len() as u32,
            height: 1,
            pixels: v,
        };
        let r = im(vec![[0.5; 3]; 4]);
        let t = im(vec![
            [0.5; 3],
            [0.5, 0.53, 0.5],
            [0.52, 0.5, 0.5],
            [0.5, 0.5, 0.45],
        ]);
        let rule = |channel, count, fraction| PixelRule {
            channel,
            space: DiffSpace::Linear,
            count,
            fraction,
        };
        // above 0.025: pixels 1 and 3 (0.03, 0.05); 2 (0.02) is within
        let v = pixel_rule(&rule(0.025, Some(2), None), &t, &r, 1.0);
        assert_eq!((v.above, v.allowed, v.pass), (2, 2, true));
        let v = pixel_rule(&rule(0.025, None, Some(0.25)), &t, &r, 1.0);
        assert_eq!((v.above, v.allowed, v.pass), (2, 1, false));
        // in 8-bit sRGB codes: 0.5 → 188, 0.53 → 192, 0.52 → 191, 0.45 → 179: above 3.5,
        // pixels 1 and 3
        let s = PixelRule {
            space: DiffSpace::Srgb8,
            ..rule(3.5, Some(0), None)
        };
        assert_eq!(pixel_rule(&s, &t, &r, 1.0).above, 2);
        // the viewer's mask marks the pixels counted
        assert_eq!(pixel_rule_mask(&s, &t, &r, 1.0), [false, true, false, true]);
        assert_eq!(
            pixel_rule_mask(&rule(0.025, Some(2), None), &t, &r, 1.0),
            [false, true, false, true]
        );
    }
}
