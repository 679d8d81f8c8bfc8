//! `verify`'s viewer pages: each scene's verdict as a [`crate::viewer::Case`] (its figures
//! against the scene's thresholds, what failed, the commands to reproduce and accept it,
//! the maps and the mask of the rule that judged it), one page per scene below `cases/`.

use super::verify::Job;
use super::{Verdict, shell_word, suite};
use crate::metrics::named;
use crate::metrics::pair::Pair;
use crate::viewer::{Bound, Case, Command, Figure, Images, Level, Nav, mask_layer};

/// The page of scene `name` below the output folder: `cases/NAME.html`, a name's `/` as
/// `__` (one folder, so the pages' links to each other are plain file names).
pub fn case_file(name: &str) -> String {
    format!("cases/{}", case_link(name))
}

/// The page's file name within `cases/`.
pub fn case_link(name: &str) -> String {
    format!("{}.html", name.replace('/', "__"))
}

/// Every figure of `v` with the limit its thresholds put on it (fail level first, then the
/// warning level), PSNR against `min_psnr`, and the pixel counts of the rule that applied.
pub fn figures(v: &Verdict) -> Vec<Figure> {
    let mut out = Vec::new();
    let t = &v.thresholds;
    let fail: Vec<(&str, f64)> = t.metrics();
    let have = |needs: named::Needs| match (&v.comparison, needs) {
        (None, _) => false,
        (Some(_), named::Needs::Images) => true,
        (Some(c), named::Needs::AnyAov) => c.mach.is_some(),
        (Some(c), named::Needs::RefAov) => c.specular.is_some(),
    };
    for (name, _, needs) in named::METRICS {
        let Some(&value) = v.figures.get(name) else {
            continue;
        };
        if !have(needs) {
            continue;
        }
        let f = match (fail.iter().find(|f| f.0 == name), t.warn.get(name)) {
            (Some(&(_, l)), _) => Figure::limited(name, value, l, Bound::AtMost, Level::Fail),
            (None, Some(&l)) => Figure::limited(name, value, l, Bound::AtMost, Level::Warn),
            (None, None) => Figure::plain(name, value),
        };
        out.push(f);
    }
    if let Some(c) = &v.comparison {
        let psnr = c.pixel.psnr_db;
        out.push(match (t.min_psnr, t.warn.get("min_psnr")) {
            (Some(l), _) => Figure::limited("psnr_db", psnr, l, Bound::AtLeast, Level::Fail),
            (None, Some(&l)) => Figure::limited("psnr_db", psnr, l, Bound::AtLeast, Level::Warn),
            (None, None) => Figure::plain("psnr_db", psnr),
        });
    }
    if let Some(p) = &v.pixels {
        out.push(Figure::limited(
            format!("pixels above {} ({:?})", p.rule.channel, p.rule.space).to_lowercase(),
            p.above as f64,
            p.allowed as f64,
            Bound::AtMost,
            Level::Fail,
        ));
    }
    if let Some(g) = &v.default_gate {
        out.push(Figure::limited(
            format!("pixels beyond {} precision (default gate)", g.storage),
            g.above as f64,
            0.0,
            Bound::AtMost,
            Level::Fail,
        ));
    }
    out
}

impl Job {
    /// The `refshade compare` command that measures scene `name`'s render `file` (below the
    /// renders folder) as this verification did, with its fail thresholds, writing the
    /// JSON, the heatmaps and the viewer page beside the current folder.
    pub fn reproduce_command(&self, name: &str, file: &str, v: &Verdict) -> String {
        let o = &self.options;
        let disp = |p: &std::path::Path| shell_word(&suite::for_display(p));
        let refs = suite::resolve(&o.references, name);
        let mut w = vec![
            "refshade".to_string(),
            "compare".into(),
            disp(&suite::resolve(&o.renders, file)),
            disp(&refs.join("reference.exr")),
            "--ref-aov".into(),
            disp(&refs.join("aov")),
        ];
        w.extend(o.reading.words().iter().map(|s| shell_word(s)));
        w.extend(o.measures.words().iter().map(|s| shell_word(s)));
        for (m, l) in v.thresholds.metrics() {
            w.extend(["--fail-above".into(), format!("{m}={l:e}")]);
        }
        let flat = name.replace('/', "__");
        w.extend([
            "--json".into(),
            shell_word(&format!("{flat}.json")),
            "--heatmap".into(),
            shell_word(&format!("{flat}-heatmap.png")),
            "--html".into(),
            shell_word(&format!("{flat}.html")),
        ]);
        w.join(" ")
    }

    /// The `refshade verify` command that accepts scene `name` as this run measured it:
    /// this run's options, its tolerance file (`tolerances.toml` if it had none, which the
    /// command makes) and `--accept NAME`. After it, `verify` with that file passes the scene.
    pub fn accept_tolerance_command(&self, name: &str) -> String {
        let o = &self.options;
        let disp = |p: &std::path::Path| shell_word(&suite::for_display(p));
        let mut w = vec![
            "refshade".to_string(),
            "verify".into(),
            disp(&o.renders),
            disp(&o.references),
        ];
        if o.pattern != super::renders::Pattern::default() {
            w.extend([
                "--render-pattern".into(),
                shell_word(&o.pattern.to_string()),
            ]);
        }
        let t = &o.thresholds;
        for (m, l) in t.metrics() {
            w.extend(["--fail-above".into(), format!("{m}={l:e}")]);
        }
        if let Some(p) = t.min_psnr {
            w.extend(["--min-psnr".into(), format!("{p:?}")]);
        }
        for (m, l) in &t.warn {
            w.extend(["--warn-above".into(), shell_word(&format!("{m}={l:e}"))]);
        }
        if let Some(b) = &o.baseline {
            w.extend(["--baseline".into(), disp(b)]);
        }
        w.extend(o.reading.words().iter().map(|s| shell_word(s)));
        w.extend(o.measures.words().iter().map(|s| shell_word(s)));
        let file = o
            .tolerances
            .clone()
            .unwrap_or_else(|| std::path::PathBuf::from("tolerances.toml"));
        w.extend([
            "--tolerances".into(),
            disp(&file),
            "--accept".into(),
            shell_word(name),
        ]);
        w.join(" ")
    }

    /// Scene `v`'s page (its links to its neighbours left for [`with_nav`]): the figures,
    /// the notes, the commands and, when the render was read, the pictures with the
    /// judging rule's mask.
    pub fn case(&self, v: &Verdict, pair: Option<&Pair>, warnings: &[String]) -> Case {
        let o = &self.options;
        let mut notes: Vec<String> = v.failures.iter().map(|f| format!("fail: {f}")).collect();
        notes.extend(v.hints.iter().map(|h| format!("hint: {}", h.message)));
        notes.extend(v.warnings.iter().map(|w| format!("warning: {w}")));
        notes.extend(warnings.iter().map(|w| format!("reading: {w}")));
        let mut commands = Vec::new();
        if let Some(file) = &v.render {
            commands.push(Command {
                label: "reproduce (one scene, with its thresholds)".into(),
                text: self.reproduce_command(&v.name, file, v),
            });
        }
        if v.status == super::Status::Fail && v.comparison.is_some() {
            let label = match &o.tolerances {
                Some(_) => "accept: write this scene's limits into the tolerance file".to_string(),
                None => "accept: make tolerances.toml with this scene's limits (then verify with --tolerances tolerances.toml)".to_string(),
            };
            commands.push(Command {
                label,
                text: self.accept_tolerance_command(&v.name),
            });
        }
        if let Some(b) = &v.baseline {
            commands.push(Command {
                label: "accept this render as the baseline".into(),
                text: b.accept.clone(),
            });
        }
        let images = match (pair, &v.comparison) {
            (Some(p), Some(c)) => {
                let (test, reference) = (&p.test.image, &p.reference.image);
                let mut extra = Vec::new();
                if let Some(pv) = &v.pixels {
                    let mask = super::tolerances::pixel_rule_mask(
                        &pv.rule,
                        test,
                        reference,
                        o.measures.exposure,
                    );
                    extra.push(mask_layer(
                        "pixel_rule",
                        "pixels breaking the rule",
                        &format!(
                            "pixels where a channel differs by more than {} ({:?}); the rule allows {} of {}",
                            pv.rule.channel, pv.rule.space, pv.allowed, pv.total
                        ),
                        &mask,
                        [255, 80, 60],
                    ));
                }
                if v.default_gate.is_some() {
                    let storage = super::gate::Storage::of(&p.test.info);
                    let mask = super::gate::default_gate_mask(test, reference, storage);
                    extra.push(mask_layer(
                        "storage",
                        "beyond storage precision",
                        &format!(
                            "the default gate: pixels where a channel differs from the reference by more than {} storage holds",
                            storage.describe()
                        ),
                        &mask,
                        [255, 80, 60],
                    ));
                }
                Some(Images::new(test, reference, c, extra))
            }
            _ => None,
        };
        let about = match (&v.render, &v.comparison) {
            (Some(r), Some(c)) => format!(
                "{} against {}, {}×{}",
                suite::for_display(&suite::resolve(&o.renders, r)),
                suite::for_display(&suite::resolve(&o.references, &v.name).join("reference.exr")),
                c.size[0],
                c.size[1]
            ),
            (Some(r), None) => suite::for_display(&suite::resolve(&o.renders, r)),
            (None, _) => "no render".into(),
        };
        Case {
            name: v.name.clone(),
            status: Some(v.status),
            title: format!("refshade verify: {}", v.name),
            about,
            figures: figures(v),
            notes,
            commands,
            images,
            nav: Nav::default(),
        }
    }
}

/// `page` (a case's page) with its links to the index and to the scenes before and after
/// `name` in `order` (the index's order).
pub fn with_nav(page: &str, name: &str, order: &[&str]) -> String {
    let at = order.iter().position(|n| *n == name);
    let nav = Nav {
        index: Some("../index.html".into()),
        previous: at
            .and_then(|i| i.checked_sub(1))
            .map(|i| case_link(order[i])),
        next: at.and_then(|i| order.get(i + 1)).map(|n| case_link(n)),
    };
    crate::viewer::page::with_nav(page, &nav)
}
