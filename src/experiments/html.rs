//! `index.html` of `refshade experiments`: one section per claim (the claim, the seed's
//! words, the verdict and the checks behind it, the method, pictures, plot, table);
//! self-contained and offline, with the report's image self-check.

use std::fmt::Write;

use super::{Ctx, Outcome, Verdict};
use crate::report::html::{SELF_CHECK, esc};

/// The page. `files[i]` holds outcome `i`'s picture files with captions and its plot file.
pub fn page(outcomes: &[Outcome], files: &[super::OutcomeFiles], ctx: &Ctx) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>refshade experiments</title>
<style>
body {{ font: 14px/1.45 system-ui, sans-serif; margin: 24px; color: #222; max-width: 1300px; }}
h1 {{ font-size: 22px; }} h2 {{ font-size: 17px; margin-top: 32px; border-top: 1px solid #ddd; padding-top: 16px; }}
figure {{ margin: 8px 0; display: inline-block; vertical-align: top; }}
figure img {{ max-width: 100%; height: auto; image-rendering: pixelated; border: 1px solid #ddd; }}
figcaption {{ font-size: 12px; color: #555; max-width: 640px; }}
table {{ border-collapse: collapse; font-variant-numeric: tabular-nums; margin: 8px 0; }}
td, th {{ border: 1px solid #ccc; padding: 3px 8px; text-align: right; }} td:first-child, th:first-child {{ text-align: left; }}
.note {{ color: #555; }} .seed {{ font-style: italic; color: #444; }}
.v {{ font-weight: 600; padding: 1px 8px; border-radius: 4px; white-space: nowrap; }}
.supported {{ background: #d8f0d8; }} .not-supported {{ background: #f6d5d5; }} .inconclusive {{ background: #eee; }}
.pass {{ color: #1a7f37; }} .fail {{ color: #b42318; }} .undecided {{ color: #777; }}
</style></head>
<body data-status="loading">
<h1>What the seed claims, measured</h1>
<p class="note">Each claim of the lecture on illumination and shading, tested by renders of a scene from <code>scenes/experiments/</code>. Verdicts are computed from the checks listed under each claim (thresholds fixed in the code beside the claim, before the numbers were seen): supported when every check passes, not supported when one fails, inconclusive when a figure could not be measured. Images {w} px wide, {ppd} pixels per degree; refshade {version}. Every figure is in <a href="experiments.json">experiments.json</a>.</p>
<table><tr><th>experiment</th><th>claim</th><th>verdict</th></tr>
"#,
        w = ctx.width,
        ppd = ctx.ppd,
        version = env!("CARGO_PKG_VERSION"),
    );
    for o in outcomes {
        let _ = writeln!(
            s,
            "<tr><td><a href=\"#{n}\">{n}</a></td><td style=\"text-align:left\">{c}</td><td>{v}</td></tr>",
            n = o.name,
            c = esc(o.claim),
            v = badge(o.verdict)
        );
    }
    s.push_str("</table>\n");
    for (o, (pictures, plot)) in outcomes.iter().zip(files) {
        let _ = writeln!(
            s,
            "<h2 id=\"{n}\">{c}</h2>\n<p class=\"seed\">The seed: “{seed}”</p>\n<p>Verdict: {v} <span class=\"note\">({n}, {t:.1} s)</span></p>\n<ul>",
            n = o.name,
            c = esc(o.claim),
            seed = esc(o.seed),
            v = badge(o.verdict),
            t = o.seconds
        );
        for c in &o.checks {
            let (class, mark) = match c.passed {
                Some(true) => ("pass", "✓"),
                Some(false) => ("fail", "✗"),
                None => ("undecided", "?"),
            };
            let _ = writeln!(
                s,
                "<li class=\"{class}\">{mark} {} — measured {}</li>",
                esc(&c.what),
                esc(&super::g(c.value, 4))
            );
        }
        let _ = writeln!(s, "</ul>\n<p class=\"note\">{}</p>", esc(&o.method));
        for (file, caption) in pictures {
            let _ = writeln!(
                s,
                "<figure><img src=\"{file}\" alt=\"{c}\"><figcaption>{c}</figcaption></figure>",
                c = esc(caption)
            );
        }
        if let Some(p) = plot {
            let _ = writeln!(
                s,
                "<figure><img src=\"{p}\" alt=\"plot\" width=\"640\" height=\"360\"></figure>"
            );
        }
        s.push_str("<table><tr>");
        for c in &o.table.columns {
            let _ = write!(s, "<th>{}</th>", esc(c));
        }
        s.push_str("</tr>\n");
        for r in &o.table.rows {
            s.push_str("<tr>");
            for c in r {
                let _ = write!(s, "<td>{}</td>", esc(c));
            }
            s.push_str("</tr>\n");
        }
        s.push_str("</table>\n");
    }
    s.push_str(SELF_CHECK);
    s.push_str("</body></html>\n");
    s
}

fn badge(v: Verdict) -> String {
    let class = match v {
        Verdict::Supported => "supported",
        Verdict::NotSupported => "not-supported",
        Verdict::Inconclusive => "inconclusive",
    };
    format!("<span class=\"v {class}\">{}</span>", v.as_str())
}
