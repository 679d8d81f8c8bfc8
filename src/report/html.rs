//! The report's `index.html` and `report.md`. The page is self-contained (inline CSS, no
//! network), with the images beside it; a small script marks the page `data-status="ok"`
//! once every image has loaded at its own aspect ratio, or lists what failed, so a headless
//! browser can check it.

use std::fmt::Write;

use super::{Entry, Report};
use crate::metrics::FORMULAS;

/// The page's self-check: once every image has loaded, `body[data-status]` is `ok`, or
/// lists the images not loaded, the ones shown at a wrong aspect ratio, and script errors
/// (read by the headless-browser tests).
pub(crate) const SELF_CHECK: &str = r#"<script>
(function () {
  var errors = [];
  window.addEventListener('error', function (e) { errors.push(String(e.message || e.target && e.target.src)); }, true);
  function check() {
    var imgs = Array.prototype.slice.call(document.images);
    var pending = imgs.filter(function (i) { return !i.complete; });
    if (pending.length) { setTimeout(check, 50); return; }
    var broken = imgs.filter(function (i) { return !(i.naturalWidth > 0); }).map(function (i) { return 'not loaded: ' + i.getAttribute('src'); });
    // every picture shown at its own aspect ratio (a stretched image misleads)
    var distorted = imgs.filter(function (i) {
      return i.naturalWidth > 0 && i.height > 0 && Math.abs((i.width / i.height) / (i.naturalWidth / i.naturalHeight) - 1) > 0.02;
    }).map(function (i) { return 'distorted: ' + i.getAttribute('src'); });
    var problems = broken.concat(distorted, errors);
    document.body.setAttribute('data-images', String(imgs.length));
    document.body.setAttribute('data-status', problems.length ? 'error: ' + problems.join(', ') : 'ok');
  }
  window.addEventListener('load', check);
})();
</script>
"#;

/// `s` with the HTML special characters escaped.
pub(crate) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// One row of the metrics table, as cells (the same for HTML and Markdown).
fn cells(e: &Entry) -> Vec<String> {
    let f = |v: f64, p: usize| format!("{v:.p$}");
    let e3 = |v: f64| format!("{v:.3e}");
    let mut row = vec![
        e.label.clone(),
        f(e.render_s * 1e3, 1),
        e.evaluations.to_string(),
    ];
    match &e.comparison {
        None => row.extend(std::iter::repeat_n("—".to_string(), 8)),
        Some(c) => {
            row.push(e3(c.pixel.rmse));
            row.push(if c.pixel.psnr_db.is_finite() {
                f(c.pixel.psnr_db, 2)
            } else {
                "∞".into()
            });
            row.push(f(c.ssim.mssim, 4));
            row.push(f(c.flip.pooled.mean, 4));
            let m = c.mach.as_ref();
            row.push(m.map_or("—".into(), |m| f(m.geometric.excess.mean, 3)));
            row.push(m.map_or("—".into(), |m| f(m.perceptual.band.mean, 3)));
            let s = c.specular.as_ref();
            row.push(
                s.and_then(|s| s.energy_ratio)
                    .map_or("—".into(), |v| f(v, 3)),
            );
            row.push(s.map_or("—".into(), |s| {
                format!(
                    "{} / {} ({} spurious)",
                    s.missed,
                    s.highlights.len(),
                    s.spurious
                )
            }));
        }
    }
    row
}

const HEADER: [&str; 11] = [
    "path",
    "render ms",
    "evaluations",
    "RMSE",
    "PSNR dB",
    "SSIM",
    "FLIP",
    "Mach kink /deg",
    "Mach band ΔL*",
    "spec. energy",
    "highlights missed",
];

/// The metrics table in Markdown, with the settings above it.
pub fn markdown(r: &Report) -> String {
    let mut s = String::new();
    let [w, h] = r.image_size;
    let _ = writeln!(
        s,
        "Scene `{}`, {w}×{h}, {} ppd, display scale {}, {} threads; reference: f64 ray cast, spp 1, no shadows; render ms: the median of 3 runs without AOVs.\n",
        r.scene.path, r.options.ppd, r.display_scale, r.threads
    );
    let _ = writeln!(s, "| {} |", HEADER.join(" | "));
    let _ = writeln!(s, "|{}|", vec!["---"; HEADER.len()].join("|"));
    for e in &r.entries {
        let _ = writeln!(s, "| {} |", cells(e).join(" | "));
    }
    s
}

/// The HTML page; `maps` lists, per compared entry, its heatmaps (`name`, caption).
pub fn page(r: &Report, maps: &[(String, Vec<(&str, &str)>)]) -> String {
    let [w, h] = r.image_size;
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>refshade report: {scene}</title>
<style>
body {{ font: 14px/1.45 system-ui, sans-serif; margin: 24px; color: #222; max-width: 1800px; }}
h1 {{ font-size: 22px; margin-bottom: 4px; }} h2 {{ font-size: 17px; margin-top: 28px; }}
.grid {{ display: grid; grid-template-columns: repeat(auto-fill, minmax({cell}px, 1fr)); gap: 12px; }}
figure {{ margin: 0; }} figure img {{ width: 100%; height: auto; image-rendering: pixelated; border: 1px solid #ddd; }}
figcaption {{ font-size: 12px; color: #555; }}
table {{ border-collapse: collapse; font-variant-numeric: tabular-nums; }}
td, th {{ border: 1px solid #ccc; padding: 3px 8px; text-align: right; }} td:first-child, th:first-child {{ text-align: left; }}
.note {{ color: #555; }} code {{ background: #f4f4f4; padding: 0 3px; }}
</style></head>
<body data-status="loading">
<h1>refshade report</h1>
<p class="note">Scene <code>{scene}</code> (sha256 {sha}), {w}×{h} pixels, {objects} objects, {tris} triangles, {lights} lights.
Reference: f64 ray cast through a BVH, one sample at each pixel centre, no shadows (the rasterizer has neither spp nor shadows, so the report measures shading alone).
Rasterizer: f32, flat / Gouraud / Phong, perspective-correct and screen-linear (the scanline formula) interpolation.
Viewing condition {ppd} pixels per degree; display scale {scale} (the scene's tone, applied to every image); {threads} threads; refshade {version}.</p>
{gpu}"#,
        scene = esc(&r.scene.path),
        sha = &r.scene.sha256[..r.scene.sha256.len().min(12)],
        cell = w.clamp(160, 320),
        objects = r.objects.len(),
        tris = r.objects.iter().map(|o| o.triangles).sum::<usize>(),
        lights = r.lights,
        ppd = r.options.ppd,
        scale = r.display_scale,
        threads = r.threads,
        version = r.refshade_version,
        gpu = match &r.adapter {
            Some(a) => format!(
                "<p class=\"note\" id=\"adapter\">GPU (<code>gpu-*</code>): {} — the same models through the adapter's own pipeline (wgpu, f32, perspective-correct); render ms: the median of 3 draws after a warm-up, on the adapter's clock ({}).</p>\n",
                esc(&a.line()),
                if a.timestamp_query {
                    "timestamp queries"
                } else {
                    "wall time from submission to completion"
                }
            ),
            None => String::new(),
        },
    );
    s.push_str("<h2>Images, at the same scale</h2>\n<div class=\"grid\">\n");
    for e in &r.entries {
        let _ = writeln!(
            s,
            "<figure><img src=\"images/{l}.png\" width=\"{w}\" height=\"{h}\" alt=\"{l}\"><figcaption>{l}{v}</figcaption></figure>",
            l = esc(&e.label),
            v = if e.comparison.is_some() {
                format!(
                    " · <a href=\"view/{}.html\">in the viewer</a>",
                    esc(&e.label)
                )
            } else {
                String::new()
            }
        );
    }
    s.push_str("</div>\n");
    let p = &r.profile;
    let _ = writeln!(
        s,
        "<h2>Luminance along row {}</h2>\n<p class=\"note\">Columns {}–{}; grey ticks: the {} mesh edges the row crosses. Gouraud's slope changes at the ticks (the Mach band stimulus); Phong follows the reference.</p>\n<img src=\"profile.svg\" alt=\"luminance profile\" style=\"max-width:100%\">",
        p.row,
        p.x0,
        p.x1,
        p.edges.len()
    );
    s.push_str("<h2>Error and cost</h2>\n<table>\n<tr>");
    for c in HEADER {
        let _ = write!(s, "<th>{}</th>", esc(c));
    }
    s.push_str("</tr>\n");
    for e in &r.entries {
        s.push_str("<tr>");
        for c in cells(e) {
            let _ = write!(s, "<td>{}</td>", esc(&c));
        }
        s.push_str("</tr>\n");
    }
    s.push_str("</table>\n<ul class=\"note\">\n");
    for (k, v) in FORMULAS {
        let _ = writeln!(s, "<li><code>{}</code>: {}</li>", esc(k), esc(v));
    }
    s.push_str("</ul>\n<h2>Heatmaps</h2>\n");
    for (label, list) in maps {
        let _ = writeln!(
            s,
            "<h3>{l} <a href=\"view/{l}.html\" style=\"font-size:13px;font-weight:normal\">in the viewer: zoom, A/B, pixel values</a></h3>\n<div class=\"grid\">",
            l = esc(label)
        );
        for (name, caption) in list {
            let _ = writeln!(
                s,
                "<figure><img src=\"heatmaps/{l}-{n}.png\" alt=\"{l} {n}\"><figcaption>{c}</figcaption></figure>",
                l = esc(label),
                n = name,
                c = esc(caption)
            );
        }
        s.push_str("</div>\n");
    }
    s.push_str(
        r#"<p class="note">Every figure is in <a href="report.json">report.json</a> (schema refshade-report/1); the table is in <a href="report.md">report.md</a>.</p>
"#,
    );
    s.push_str(SELF_CHECK);
    s.push_str(
        r#"</body></html>
"#,
    );
    s
}
