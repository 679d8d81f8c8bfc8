//! A case's page: the figures, the notes and the commands as HTML, the viewer's skeleton,
//! its data (JSON, planes as [`super::data`] encodes them) and its script, in one file.

use std::fmt::Write;

use super::data::{self, Storage};
use super::{Bound, Case, Colours, Level, Nav};
use crate::report::html::esc;

const SCRIPT: &str = include_str!("viewer.js");
const STYLE: &str = include_str!("viewer.css");

/// The viewer's controls (filled in by its script; the keys in brackets).
const TOOLBAR: &str = r#"<div class="toolbar">
<span><button id="mode-flip" title="one pane, A/B flip (1)">A/B</button><button id="mode-side" title="test, reference and a map side by side (2)">side by side</button><button id="mode-split" title="test left, reference right of a divider (3)">split</button></span>
<span>show <button data-show="test" title="a">test</button><button data-show="reference" title="b">reference</button><span id="shows"></span></span>
<span><button id="flip" title="f or space">flip A/B</button> <label><input type="checkbox" id="flicker"> flicker</label></span>
<span>third pane <select id="layer"></select></span>
<span id="split-box" hidden>divider <input type="range" id="split" min="0" max="1" step="0.001" value="0.5"></span>
</div>
<div class="toolbar">
<span>zoom <button id="zoom-out" title="-">−</button><span id="zoom"></span><button id="zoom-in" title="+">+</button><button id="one">1:1</button><button id="fit" title="0">fit</button> <label><input type="checkbox" id="grid" checked> pixel grid (g)</label></span>
<span>exposure <input type="range" id="ev" min="-10" max="10" step="0.25"> <span id="ev-text"></span> <button id="ev-reset">reset</button></span>
<span>transfer <select id="transfer"><option value="srgb">sRGB</option><option value="linear">linear</option></select></span>
<span>largest error <button id="previous" title="p">◀</button><button id="next" title="n">▶</button> <span id="jump-at"></span></span>
</div>
<div id="display"></div>
"#;

const KEYS: &str = "keys: f or space flip · a/b test/reference · 1/2/3 modes · n/p next/previous largest error · +/− zoom · 0 fit · [ ] exposure ∓½ EV · t transfer · g grid; drag to pan, wheel to zoom";

fn number(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if !v.is_finite() {
        format!("{v}")
    } else if (1e-3..1e5).contains(&v.abs()) {
        format!("{:.5}", v)
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    } else {
        format!("{v:.4e}")
    }
}

fn figures_table(case: &Case, h: &mut String) {
    h.push_str("<table id=\"figures\"><tr><th>figure</th><th>value</th><th>limit</th><th>margin</th><th></th></tr>\n");
    for f in &case.figures {
        let (limit, margin, verdict, class) = match f.limit {
            None => (String::new(), String::new(), String::new(), ""),
            Some(l) => {
                let op = match l.bound {
                    Bound::AtMost => "≤",
                    Bound::AtLeast => "≥",
                };
                let lvl = match l.level {
                    Level::Fail => "",
                    Level::Warn => " (warn)",
                };
                let m = f.margin().map_or(String::new(), |m| {
                    if l.value == 0.0 {
                        format!("{:+}", number(m))
                    } else {
                        format!("{:+.1}%", 100.0 * m)
                    }
                });
                let pass = f.passes();
                let verdict = match (pass, l.level) {
                    (true, _) => "pass",
                    (false, Level::Fail) => "over",
                    (false, Level::Warn) => "warning",
                };
                let class = match (pass, l.level) {
                    (true, _) => "",
                    (false, Level::Fail) => " class=\"over\"",
                    (false, Level::Warn) => " class=\"warned\"",
                };
                (
                    format!("{op} {}{lvl}", number(l.value)),
                    m,
                    verdict.to_string(),
                    class,
                )
            }
        };
        let _ = writeln!(
            h,
            "<tr{class} data-figure=\"{n}\"><td>{n}</td><td class=\"num\">{}</td><td class=\"num\">{limit}</td><td class=\"num\">{margin}</td><td>{verdict}</td></tr>",
            number(f.value),
            n = esc(&f.name),
        );
    }
    h.push_str("</table>\n");
}

fn commands(case: &Case, h: &mut String) {
    if case.commands.is_empty() {
        return;
    }
    h.push_str("<div id=\"commands\">\n");
    for (i, c) in case.commands.iter().enumerate() {
        let _ = writeln!(
            h,
            "<p><b>{}</b> <button class=\"copy\" data-for=\"cmd-{i}\">copy</button></p><pre class=\"cmd\" id=\"cmd-{i}\">{}</pre>",
            esc(&c.label),
            esc(&c.text)
        );
    }
    h.push_str("</div>\n");
}

/// The page's data as JSON (the images and maps as planes; no `</` inside, so it can sit in
/// a `<script>`).
pub fn data_json(case: &Case) -> String {
    let Some(im) = &case.images else {
        return "{\"width\":0,\"height\":0,\"layers\":[],\"largest\":[],\"exposure_ev\":0}".into();
    };
    let planar = |i: &crate::image::Image| -> Vec<f32> {
        (0..3)
            .flat_map(|k| i.pixels.iter().map(move |p| p[k]))
            .collect()
    };
    let plane = |values: &[f32], s: Storage| {
        let bytes = match s {
            Storage::F32 => data::f32_bytes(values),
            Storage::F16 => data::f16_bytes(values),
            Storage::U8 => values.iter().map(|&v| v as u8).collect(),
        };
        serde_json::json!({ "storage": s, "data": data::encode(&bytes, s) })
    };
    let (test, reference) = rayon::join(
        || plane(&planar(&im.test), Storage::F32),
        || plane(&planar(&im.reference), Storage::F32),
    );
    let layers: Vec<serde_json::Value> = {
        use rayon::prelude::*;
        im.layers
            .par_iter()
            .map(|l| {
                let mut v = plane(&l.values, l.storage);
                v["name"] = l.name.clone().into();
                v["title"] = l.title.clone().into();
                v["caption"] = l.caption.clone().into();
                v["colours"] = serde_json::to_value::<&Colours>(&l.colours).expect("serializable");
                v
            })
            .collect()
    };
    let j = serde_json::json!({
        "width": im.test.width,
        "height": im.test.height,
        "exposure_ev": (im.exposure as f64).log2(),
        "test": test,
        "reference": reference,
        "layers": layers,
        "largest": im.largest,
    });
    serde_json::to_string(&j)
        .expect("serializable")
        .replace("</", "<\\/")
}

/// The links of `nav` as the page's `<nav id="nav">` element.
fn nav_html(nav: &Nav) -> String {
    let mut h = String::from("<nav id=\"nav\">");
    for (label, link) in [
        ("← all cases", &nav.index),
        ("◀ previous", &nav.previous),
        ("next ▶", &nav.next),
    ] {
        if let Some(l) = link {
            let _ = write!(h, "<a href=\"{}\">{label}</a>", esc(l));
        }
    }
    h.push_str("</nav>");
    h
}

/// `page` (of [`case_page`]) with its links replaced by `nav`'s: a suite's pages are made
/// scene by scene, their order known only when every scene is judged.
pub fn with_nav(page: &str, nav: &Nav) -> String {
    let start = page
        .find("<nav id=\"nav\">")
        .expect("a case page has its nav");
    let end = start + page[start..].find("</nav>").expect("closed") + "</nav>".len();
    format!("{}{}{}", &page[..start], nav_html(nav), &page[end..])
}

/// The whole page of `case`.
pub fn case_page(case: &Case) -> String {
    let status = case
        .status
        .map(|s| serde_json::to_value(s).expect("serializable"));
    let status = status.as_ref().and_then(|s| s.as_str()).unwrap_or("none");
    let badge = match case.status {
        Some(_) => format!(" <span class=\"status {status}\">{status}</span>"),
        None => String::new(),
    };
    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width\"><title>{t}</title>\n<style>\n{STYLE}</style></head>\n<body data-viewer=\"loading\" data-status=\"{status}\">\n{}",
        nav_html(&case.nav),
        t = esc(&case.title)
    );
    let _ = writeln!(
        h,
        "\n<h1>{}{badge}</h1>\n<p class=\"about\">{}</p>",
        esc(&case.name),
        esc(&case.about)
    );
    if !case.notes.is_empty() {
        h.push_str("<ul class=\"notes\">\n");
        for n in &case.notes {
            let _ = writeln!(h, "<li>{}</li>", esc(n));
        }
        h.push_str("</ul>\n");
    }
    if case.images.is_some() {
        h.push_str("<section id=\"viewer\">\n");
        h.push_str(TOOLBAR);
        h.push_str("<div class=\"stage\"><div id=\"panes\"></div><aside><table id=\"readout\"></table></aside></div>\n");
        let _ = writeln!(h, "<p class=\"keys\">{KEYS}</p>\n</section>");
    } else {
        h.push_str("<p>No images to show.</p>\n");
    }
    h.push_str("<div class=\"cols\"><div>\n");
    figures_table(case, &mut h);
    h.push_str("</div><div style=\"flex:1 1 30em;min-width:0\">\n");
    commands(case, &mut h);
    h.push_str("</div></div>\n");
    let _ = write!(
        h,
        "<script type=\"application/json\" id=\"refshade-data\">{}</script>\n<script>\n{SCRIPT}</script>\n</body></html>\n",
        data_json(case)
    );
    h
}
