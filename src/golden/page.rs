//! `verify`'s `index.html`: failures first (with a filter), each scene's key figures, what
//! failed, thumbnails of the test, the reference and a FLIP heatmap, and a link to the
//! scene's viewer page (`cases/NAME.html`, [`super::view`]). Self-contained (inline CSS
//! and script), with the report's self-check for headless browsers.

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

/// The filter over the table's rows: a name's substring, and failures only.
const FILTER: &str = r#"<p>filter <input id="filter" placeholder="scene name"> <label><input type="checkbox" id="failing"> failures only</label> <span id="shown"></span>; a scene's name opens its viewer</p>
<script>
(function () {
  function apply() {
    var q = document.getElementById('filter').value.toLowerCase(), f = document.getElementById('failing').checked, n = 0, all = 0;
    Array.prototype.forEach.call(document.querySelectorAll('#scenes tr[data-status]'), function (tr) {
      var s = tr.getAttribute('data-status');
      var show = tr.id.toLowerCase().indexOf(q) >= 0 && (!f || (s !== 'pass' && s !== 'warn'));
      tr.hidden = !show; all++; if (show) n++;
    });
    document.getElementById('shown').textContent = n + ' of ' + all + ' shown';
  }
  document.addEventListener('DOMContentLoaded', function () {
    document.getElementById('filter').oninput = apply;
    document.getElementById('failing').onchange = apply;
    apply();
  });
})();
</script>
"#;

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
         img{{max-width:96px;height:auto}} td.num{{text-align:right;white-space:nowrap;font-variant-numeric:tabular-nums}}\n\
         td.what{{min-width:14em;max-width:32em;overflow-wrap:anywhere;font-size:.9em}} td a{{font-weight:600}}\n\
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
    h.push_str(FILTER);
    h.push_str("<table id=\"scenes\">\n<tr><th>scene</th><th>status</th>");
    for s in SHOWN {
        let _ = write!(h, "<th>{s}</th>");
    }
    h.push_str("<th>what failed</th><th>test</th><th>reference</th><th>FLIP</th></tr>\n");
    for v in order {
        let status = format!("{:?}", v.status).to_lowercase();
        let name = match &v.thumbnails {
            // the scene's viewer page is written with its thumbnails
            Some(_) => format!(
                "<a href=\"{}\">{}</a>",
                esc(&super::view::case_file(&v.name)),
                esc(&v.name)
            ),
            None => esc(&v.name),
        };
        let _ = write!(
            h,
            "<tr id=\"{n}\" data-status=\"{status}\"><td>{name}</td><td class=\"{status}\">{status}</td>",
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
        let _ = write!(h, "<td class=\"what\">{}</td>", what.join("<br>"));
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
