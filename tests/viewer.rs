//! The offline viewer (`compare --html`, `verify -o`) in a real browser: headless Chromium
//! driven through the DevTools protocol, as a user drives it (keys, the mouse), the page's
//! readout and pixels checked against the EXR files and `compare --json`.

use std::path::Path;

use refshade::image::Image;
use serde_json::Value;

use crate::common::cdp::Browser;
use crate::common::refshade;

fn ok(o: &std::process::Output) {
    assert!(
        o.status.success() || o.status.code() == Some(1),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn exr(p: &Path) -> Image {
    use refshade::image::input::{AlphaMode, Encoding, ReadOptions, read};
    read(
        p,
        &ReadOptions {
            encoding: Encoding::Linear,
            alpha: AlphaMode::Over,
            background: [0.0; 3],
            flip_y: false,
        },
    )
    .unwrap()
    .image
}

/// Where the screenshots go: `$REFSHADE_SCREENSHOTS` (docs/images, to update the docs'), or
/// nowhere.
fn keep(name: &str, png: &[u8]) {
    if let Some(d) = std::env::var_os("REFSHADE_SCREENSHOTS") {
        std::fs::write(Path::new(&d).join(name), png).unwrap();
    }
}

/// The readout's row `label` as numbers (the test, reference and difference rows hold three).
fn row(b: &mut Browser, label: &str) -> Vec<f64> {
    let js = format!(
        "(function(){{var r=document.querySelector('#readout tr[data-row=\"{label}\"] td');return r?r.textContent:null}})()"
    );
    let text = b.eval(&js);
    let text = text
        .as_str()
        .unwrap_or_else(|| panic!("no readout row {label}"));
    text.split_whitespace()
        .map(|w| w.parse().unwrap_or_else(|_| panic!("{label}: {text:?}")))
        .collect()
}

/// The viewport position of image pixel `(x, y)`'s centre in pane 0.
fn screen_of(b: &mut Browser, x: u32, y: u32) -> (f64, f64) {
    let v = b.eval(&format!(
        "(function(){{var c=document.querySelector('canvas.pane'),r=c.getBoundingClientRect(),s=refshadeViewer.state;\
         return [r.left+(s.ox+s.scale*({x}+0.5))*r.width/c.width, r.top+(s.oy+s.scale*({y}+0.5))*r.height/c.height]}})()"
    ));
    (v[0].as_f64().unwrap(), v[1].as_f64().unwrap())
}

/// A value shown to 7 significant digits is the stored f32 to within half a unit of the
/// 7th digit.
fn shown_as(shown: &[f64], stored: [f32; 3], what: &str) {
    assert_eq!(shown.len(), 3, "{what}: {shown:?}");
    for k in 0..3 {
        let v = stored[k] as f64;
        let tol = 5e-7 * v.abs() + 1e-300;
        assert!(
            (shown[k] - v).abs() <= tol,
            "{what}[{k}]: shown {} stored {v}",
            shown[k]
        );
    }
}

/// `compare --html` of a Gouraud render against the reference, driven like a user: the flip
/// key swaps the panes' image, the readout at a zoomed pixel shows the EXRs' floats, the
/// exposure control scales the shown codes by 2^E, and "next largest error" lands on
/// `compare --json`'s `max_at`.
#[test]
fn a_compare_page_flips_reads_out_the_exr_values_and_jumps_to_max_at() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    std::fs::write(
        dir.join("s.toml"),
        crate::common::icosphere_scene(160, 120, 2, 0.5, [0.05, 0.05, 0.1]),
    )
    .unwrap();
    ok(&refshade(
        dir,
        &[
            "render", "s.toml", "--exr", "ref.exr", "--aov", "ref-aov", "-o", "ref.png",
        ],
    ));
    ok(&refshade(
        dir,
        &[
            "raster",
            "s.toml",
            "--shading",
            "gouraud",
            "--exr",
            "g.exr",
            "-o",
            "g.png",
        ],
    ));
    ok(&refshade(
        dir,
        &[
            "compare",
            "g.exr",
            "ref.exr",
            "--ref-aov",
            "ref-aov",
            "--html",
            "g.html",
            "--json",
            "g.json",
            "--fail-above",
            "flip=0.01",
        ],
    ));
    let j: Value = serde_json::from_slice(&std::fs::read(dir.join("g.json")).unwrap()).unwrap();
    let max_at = &j["comparison"]["pixel"]["max_at"];
    let (t, r) = (exr(&dir.join("g.exr")), exr(&dir.join("ref.exr")));
    let mut b = Browser::start(dir, 1280, 900);
    b.open(
        &dir.join("g.html"),
        "document.body.getAttribute('data-viewer')!=='loading'",
    );
    assert_eq!(b.eval("document.body.getAttribute('data-viewer')"), "ready");
    assert_eq!(b.eval("document.body.getAttribute('data-status')"), "fail");
    keep("viewer-compare.png", &b.screenshot());
    // A/B: the flip key shows the reference, again the test
    assert_eq!(
        b.eval("refshadeViewer.panes()"),
        serde_json::json!(["test"])
    );
    b.key("f");
    assert_eq!(
        b.eval("refshadeViewer.panes()"),
        serde_json::json!(["reference"])
    );
    b.key("f");
    assert_eq!(
        b.eval("refshadeViewer.panes()"),
        serde_json::json!(["test"])
    );
    // zoom to a lit pixel of the sphere, 32 screen pixels per pixel; hover it
    let (x, y) = (70u32, 50u32);
    b.eval(&format!("refshadeViewer.zoomTo({x},{y},32)"));
    let (sx, sy) = screen_of(&mut b, x, y);
    b.mouse_to(sx, sy);
    assert_eq!(
        b.eval("refshadeViewer.state.hover"),
        serde_json::json!([x, y])
    );
    let i = (y * t.width + x) as usize;
    shown_as(&row(&mut b, "test"), t.pixels[i], "test");
    shown_as(&row(&mut b, "reference"), r.pixels[i], "reference");
    let diff: [f32; 3] = std::array::from_fn(|k| t.pixels[i][k] - r.pixels[i][k]);
    shown_as(&row(&mut b, "test − ref"), diff, "difference");
    keep("viewer-zoomed.png", &b.screenshot());
    // the sRGB transfer shows what refshade's own sRGB PNGs hold there: the page computes
    // in f64, `to_srgb8` in f32, so a value within f32 rounding of a code's boundary may
    // round to the neighbouring code: 1 code of slack, no more
    let srgb = refshade::metrics::flip::to_srgb8(&t, 1.0);
    let got = b.eval(&format!("refshadeViewer.shown(0,{x},{y})"));
    for k in 0..3 {
        let (g, w) = (got[k].as_i64().unwrap(), srgb[3 * i + k] as i64);
        assert!(
            (g - w).abs() <= 1,
            "sRGB code {k}: shown {g}, refshade's {w}"
        );
    }
    // exposure: in the linear transfer the shown code is round(255·clamp(v·2^E))
    b.key("t");
    assert_eq!(b.eval("refshadeViewer.state.transfer"), "linear");
    let shown = |b: &mut Browser| -> Vec<i64> {
        b.eval(&format!("refshadeViewer.shown(0,{x},{y})"))
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_i64().unwrap())
            .collect()
    };
    let want = |e: f64| -> Vec<i64> {
        t.pixels[i]
            .iter()
            .map(|&v| (255.0 * (v as f64 * 2f64.powf(e)).clamp(0.0, 1.0)).round() as i64)
            .collect()
    };
    let ev0 = b.eval("refshadeViewer.state.ev").as_f64().unwrap();
    assert_eq!(shown(&mut b), want(ev0));
    b.key("]");
    b.key("]");
    assert_eq!(
        b.eval("refshadeViewer.state.ev").as_f64().unwrap(),
        ev0 + 1.0
    );
    let at1 = shown(&mut b);
    assert_eq!(at1, want(ev0 + 1.0));
    assert!(
        t.pixels[i].iter().all(|&v| v < 0.5),
        "the pixel does not clip at +1 EV: {:?}",
        t.pixels[i]
    );
    keep("viewer-exposure.png", &b.screenshot());
    // jump to the largest error: `max_at`, and the readout there
    b.key("n");
    let hover = b.eval("refshadeViewer.state.hover");
    assert_eq!(&hover, max_at, "the first jump lands on compare's max_at");
    let at = [
        hover[0].as_u64().unwrap() as u32,
        hover[1].as_u64().unwrap() as u32,
    ];
    let k = (at[1] * t.width + at[0]) as usize;
    shown_as(&row(&mut b, "test"), t.pixels[k], "test at max_at");
    // side by side: test, reference and a map, one view (back to sRGB at the page's
    // exposure, the whole image)
    b.key("t");
    b.eval(&format!("refshadeViewer.setExposure({ev0})"));
    b.key("2");
    b.key("0");
    assert_eq!(
        b.eval("refshadeViewer.panes()"),
        serde_json::json!(["test", "reference", "signed"])
    );
    keep("viewer-side-by-side.png", &b.screenshot());
}

/// `verify -o` of a failing suite: the index links each scene's page; on the failing
/// scene's page the flip key and the largest-error jump work as on `compare`'s (the jump
/// lands on verify.json's `max_at`, the readout shows the render's EXR floats), the masks
/// of the rule that failed it are there, and the accept command the page prints, run as
/// printed, rewrites the tolerance file (its comment and `[all]` kept) so that the scene
/// passes the next `verify`.
#[test]
fn a_failing_verify_page_reads_out_jumps_and_its_accept_command_makes_it_pass() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    std::fs::create_dir_all(dir.join("suite")).unwrap();
    std::fs::create_dir_all(dir.join("renders")).unwrap();
    let a = crate::common::icosphere_scene(120, 90, 2, 0.5, [0.05, 0.05, 0.1]);
    std::fs::write(dir.join("suite/a.toml"), &a).unwrap();
    std::fs::write(
        dir.join("suite/b.toml"),
        a.replace("subdivisions = 2", "subdivisions = 3"),
    )
    .unwrap();
    ok(&refshade(dir, &["references", "suite", "-o", "refs"]));
    for (n, shading) in [("a", "phong"), ("b", "gouraud")] {
        ok(&refshade(
            dir,
            &[
                "raster",
                &format!("suite/{n}.toml"),
                "--shading",
                shading,
                "--exr",
                &format!("renders/{n}.exr"),
            ],
        ));
    }
    let tol = "# the team's limits\n[all]\nflip = 0.01\npixels = { channel = 2, space = \"srgb8\", count = 10 }\n";
    std::fs::write(dir.join("tol.toml"), tol).unwrap();
    let o = refshade(
        dir,
        &[
            "verify",
            "renders",
            "refs",
            "--tolerances",
            "tol.toml",
            "-o",
            "out",
        ],
    );
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("see it: refshade compare renders/b.exr"),
        "{stdout}"
    );
    let index = std::fs::read_to_string(dir.join("out/index.html")).unwrap();
    assert!(index.contains("href=\"cases/b.html\"") && index.contains("href=\"cases/a.html\""));
    let v: Value =
        serde_json::from_slice(&std::fs::read(dir.join("out/verify.json")).unwrap()).unwrap();
    let b_json = v["scenes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "b")
        .unwrap()
        .clone();
    assert_eq!(b_json["status"], "fail");
    let max_at = &b_json["comparison"]["pixel"]["max_at"];
    let t = exr(&dir.join("renders/b.exr"));

    let mut br = Browser::start(dir, 1280, 900);
    br.open(
        &dir.join("out/index.html"),
        "document.readyState==='complete'",
    );
    keep("viewer-verify-index.png", &br.screenshot());
    // the filter: failures only leaves b
    br.eval("document.getElementById('failing').click()");
    assert_eq!(
        br.eval("Array.prototype.filter.call(document.querySelectorAll('#scenes tr[data-status]'),function(r){return !r.hidden}).map(function(r){return r.id})"),
        serde_json::json!(["b"])
    );
    br.open(
        &dir.join("out/cases/b.html"),
        "document.body.getAttribute('data-viewer')!=='loading'",
    );
    assert_eq!(
        br.eval("document.body.getAttribute('data-viewer')"),
        "ready"
    );
    assert_eq!(br.eval("document.body.getAttribute('data-status')"), "fail");
    // the failing figures are marked over their limits
    assert_eq!(
        br.eval("document.querySelector('#figures tr[data-figure=\"flip\"]').className"),
        "over"
    );
    let layers = br.eval("Array.prototype.map.call(document.querySelectorAll('[data-show]'),function(b){return b.getAttribute('data-show')})");
    for l in [
        "test",
        "reference",
        "signed",
        "absolute",
        "flip",
        "pixel_rule",
    ] {
        assert!(
            layers.as_array().unwrap().iter().any(|x| x == l),
            "{l} in {layers}"
        );
    }
    br.key("f");
    assert_eq!(
        br.eval("refshadeViewer.panes()"),
        serde_json::json!(["reference"])
    );
    br.key("n");
    let hover = br.eval("refshadeViewer.state.hover");
    assert_eq!(&hover, max_at);
    let at = [
        hover[0].as_u64().unwrap() as u32,
        hover[1].as_u64().unwrap() as u32,
    ];
    shown_as(
        &row(&mut br, "test"),
        t.pixels[(at[1] * t.width + at[0]) as usize],
        "test at max_at",
    );
    // the pixel rule's mask says yes at the largest error
    let rule =
        br.eval("document.querySelector('#readout tr[data-row=\"pixel rule\"] td').textContent");
    assert_eq!(rule, "yes");
    // exposure on this page too: −1 EV in the linear transfer halves the codes shown (of
    // the reference: the pane shows it since the flip)
    let r = exr(&dir.join("refs/b/reference.exr"));
    br.key("t");
    let ev0 = br.eval("refshadeViewer.state.ev").as_f64().unwrap();
    br.key("[");
    br.key("[");
    let shown: Vec<i64> = br
        .eval(&format!("refshadeViewer.shown(0,{},{})", at[0], at[1]))
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_i64().unwrap())
        .collect();
    let v = r.pixels[(at[1] * r.width + at[0]) as usize];
    let want: Vec<i64> = v
        .iter()
        .map(|&c| (255.0 * (c as f64 * 2f64.powf(ev0 - 1.0)).clamp(0.0, 1.0)).round() as i64)
        .collect();
    assert_eq!(shown, want, "{v:?} at {} EV", ev0 - 1.0);
    br.key("t");
    br.eval(&format!("refshadeViewer.setExposure({ev0})"));
    br.key("0");
    br.key("3");
    keep("viewer-verify-split.png", &br.screenshot());
    // the accept command, as its copy button puts it on the clipboard
    br.call(
        "Browser.grantPermissions",
        serde_json::json!({ "permissions": ["clipboardReadWrite", "clipboardSanitizedWrite"] }),
    );
    br.page(
        "Emulation.setFocusEmulationEnabled",
        serde_json::json!({ "enabled": true }),
    );
    let accept = br.eval(
        "(function(){var p=Array.prototype.filter.call(document.querySelectorAll('#commands pre'),function(e){return e.previousElementSibling.textContent.indexOf('accept')===0});\
         if(!p.length)return null;document.querySelector('button[data-for=\"'+p[0].id+'\"]').click();\
         return new Promise(function(ok){setTimeout(function(){navigator.clipboard.readText().then(ok,function(e){ok('clipboard: '+e)})},200)})})()",
    );
    let accept = accept
        .as_str()
        .expect("an accept command on the page")
        .to_string();
    assert!(
        accept.ends_with("--tolerances tol.toml --accept b"),
        "{accept}"
    );
    // the folder copied elsewhere (a CI artifact downloaded) works as it is: nothing the
    // pages need lies outside it
    let copy = dir.join("artifact/verify");
    for sub in ["cases", "images"] {
        std::fs::create_dir_all(copy.join(sub)).unwrap();
    }
    for sub in ["", "cases", "images"] {
        for e in std::fs::read_dir(dir.join("out").join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() {
                std::fs::copy(&p, copy.join(sub).join(p.file_name().unwrap())).unwrap();
            }
        }
    }
    std::fs::remove_dir_all(dir.join("out")).unwrap();
    br.open(
        &copy.join("cases/b.html"),
        "document.body.getAttribute('data-viewer')!=='loading'",
    );
    assert_eq!(
        br.eval("document.body.getAttribute('data-viewer')"),
        "ready"
    );
    br.open(
        &copy.join("index.html"),
        "document.body.getAttribute('data-status')",
    );
    assert_eq!(
        br.eval("document.body.getAttribute('data-status')"),
        "ok",
        "the index's thumbnails load from the copy"
    );
    drop(br);
    // run as printed, with refshade on PATH
    let bin = Path::new(env!("CARGO_BIN_EXE_refshade")).parent().unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let o = std::process::Command::new("sh")
        .args(["-c", &accept])
        .current_dir(dir)
        .env("PATH", path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let file = std::fs::read_to_string(dir.join("tol.toml")).unwrap();
    assert!(file.starts_with(tol), "the team's file kept: {file}");
    assert!(
        file.contains("[scenes.b]") && !file.contains("[scenes.a]"),
        "{file}"
    );
    let o = refshade(
        dir,
        &["verify", "renders", "refs", "--tolerances", "tol.toml"],
    );
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    // a name not in the suite is refused before anything is written
    let o = refshade(
        dir,
        &[
            "verify",
            "renders",
            "refs",
            "--tolerances",
            "tol.toml",
            "--accept",
            "zz",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no scene zz"));
    assert_eq!(std::fs::read_to_string(dir.join("tol.toml")).unwrap(), file);
}

/// `report -o`: each compared entry has its viewer page, linked from the index, which
/// opens, judges nothing, and jumps first to the entry's `max_at` in report.json.
#[test]
fn a_report_links_a_viewer_page_per_comparison() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    std::fs::write(
        dir.join("s.toml"),
        crate::common::icosphere_scene(96, 72, 1, 0.5, [0.05, 0.05, 0.1]),
    )
    .unwrap();
    ok(&refshade(dir, &["report", "s.toml", "-o", "rep"]));
    let index = std::fs::read_to_string(dir.join("rep/index.html")).unwrap();
    let r: Value =
        serde_json::from_slice(&std::fs::read(dir.join("rep/report.json")).unwrap()).unwrap();
    let entries = r["entries"].as_array().unwrap();
    assert!(entries.len() >= 7);
    let mut b = Browser::start(dir, 1280, 900);
    for e in &entries[1..] {
        let label = e["label"].as_str().unwrap();
        assert!(
            index.contains(&format!("href=\"view/{label}.html\"")),
            "{label}"
        );
        let page = dir.join(format!("rep/view/{label}.html"));
        b.open(
            &page,
            "document.body.getAttribute('data-viewer')!=='loading'",
        );
        assert_eq!(
            b.eval("document.body.getAttribute('data-viewer')"),
            "ready",
            "{label}"
        );
        assert_eq!(b.eval("document.body.getAttribute('data-status')"), "none");
        b.key("n");
        let max_abs = e["comparison"]["pixel"]["max_abs"].as_f64().unwrap();
        let hover = b.eval("refshadeViewer.state.hover");
        if max_abs > 0.0 {
            assert_eq!(hover, e["comparison"]["pixel"]["max_at"], "{label}");
        } else {
            assert_eq!(hover, Value::Null, "{label}: no error, no jump");
        }
    }
}
