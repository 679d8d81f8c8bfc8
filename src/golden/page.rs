//! `verify`'s `index.html`: failures first, each scene's key figures, what failed, and
//! thumbnails of the test, the reference and a FLIP heatmap. Self-contained (inline CSS),
//! with the report's self-check for headless browsers.

use std::fmt::Write;

use super::{Status, Verdict};
use crate::report::html::{SELF_CHECK, esc};

/// The figures shown per scene, by name.
const SHOWN: [&str; 6] = [
    "rmse",
    "flip",
    "ssim_loss",
    "mach_band",
    "mach_kink",
    "missed",
];

/// The page for `verdicts` (any order: shown failures first, then by name).
pub fn page(title: &str, verdicts: &[Verdict], extra: &[String]) -> String {
    let mut order: Vec<&Verdict> = verdicts.iter().collect();
    order.sort_by(|a, b| (a.status, &a.name).cmp(&(b.status, &b.name)));
    let count = |s: Status| verdicts.iter().filter(|v| v.status == s).count();
    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t}</title>\n<style>\n\
         body{{font:14px/1.4 system-ui,sans-serif;margin:1.5em;color:#222}}\n\
         table{{border-collapse:collapse}} td,th{{border:1px solid #ccc;padding:4px 8px;vertical-align:top}}\n\
         th{{background:#f3f3f3}} .pass{{color:#176}} .warn{{color:#a60;font-weight:600}} .fail,.missing,.error{{color:#b00;font-weight:600}}\n\
         img{{max-width:160px;height:auto}} td.num{{text-align:right;white-space:nowrap;font-variant-numeric:tabular-nums}}\n\
         </style></head><body>\n<h1>{t}</h1>\n<p>{} scenes: {} passed ({} with warnings), {} failed, {} missing, {} unreadable.</p>\n",
        verdicts.len(),
        count(Status::Pass) + count(Status::Warn),
        count(Status::Warn),
        count(Status::Fail),
        count(Status::Missing),
        count(Status::Error),
        t = esc(title),
    );
    if !extra.is_empty() {
        let _ = writeln!(
            h,
            "<p>Files of the renders folder no scene claims (not verified):<br>{}</p>",
            extra
                .iter()
                .map(|e| esc(e))
                .collect::<Vec<_>>()
                .join("<br>")
        );
    }
    h.push_str("<table>\n<tr><th>scene</th><th>status</th>");
    for s in SHOWN {
        let _ = write!(h, "<th>{s}</th>");
    }
    h.push_str("<th>what failed</th><th>test</th><th>reference</th><th>FLIP</th></tr>\n");
    for v in order {
        let status = format!("{:?}", v.status).to_lowercase();
        let _ = write!(
            h,
            "<tr id=\"{n}\"><td>{n}</td><td class=\"{status}\">{status}</td>",
            n = esc(&v.name)
        );
        for s in SHOWN {
            match v.figures.get(s) {
                Some(f) => {
                    let _ = write!(h, "<td class=\"num\">{f:.3e}</td>");
                }
                None => h.push_str("<td>—</td>"),
            }
        }
        let mut what = v.failures.iter().map(|f| esc(f)).collect::<Vec<_>>();
        what.extend(
            v.hints
                .iter()
                .map(|h| format!("<b>hint</b>: {}", esc(&h.message))),
        );
        what.extend(v.warnings.iter().map(|w| format!("warning: {}", esc(w))));
        if let Some(p) = &v.pixels {
            what.push(format!(
                "pixels above {}: {} (allowed {}) of {}",
                p.rule.channel, p.above, p.allowed, p.total
            ));
        }
        let _ = write!(h, "<td>{}</td>", what.join("<br>"));
        match &v.thumbnails {
            Some(t) => {
                for (src, alt) in t.iter().zip(["test", "reference", "FLIP heatmap"]) {
                    let _ = write!(h, "<td><img src=\"{}\" alt=\"{alt}\"></td>", esc(src));
                }
            }
            None => h.push_str("<td></td><td></td><td></td>"),
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    h.push_str(SELF_CHECK);
    h.push_str("</body></html>\n");
    h
}
