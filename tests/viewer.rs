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

fn panes(b: &mut Browser) -> Value {
    b.eval("refshadeViewer.panes()")
}

fn attr(b: &mut Browser, name: &str) -> Value {
    b.eval(&format!("document.body.getAttribute('{name}')"))
}

/// Opens a viewer page and waits until it has decoded its data (or failed to).
fn open_case(b: &mut Browser, page: &Path) {
    b.open(
        page,
        "document.body.getAttribute('data-viewer')!=='loading'",
    );
    assert_eq!(attr(b, "data-viewer"), "ready", "{}", page.display());
}

/// The pixel the mouse is over, as `[x, y]`.
fn hovered(b: &mut Browser) -> [u32; 2] {
    let h = b.eval("refshadeViewer.state.hover");
    [h[0].as_u64().unwrap() as u32, h[1].as_u64().unwrap() as u32]
}

/// The 8-bit codes pane 0 shows at `(x, y)`.
fn codes(b: &mut Browser, x: u32, y: u32) -> Vec<i64> {
    b.eval(&format!("refshadeViewer.shown(0,{x},{y})"))
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_i64().unwrap())
        .collect()
}

/// In the linear transfer a value `v` is shown as `round(255·clamp(v·2^E))`.
fn linear_codes(v: [f32; 3], ev: f64) -> Vec<i64> {
    v.iter()
        .map(|&c| (255.0 * (c as f64 * 2f64.powf(ev)).clamp(0.0, 1.0)).round() as i64)
        .collect()
}

/// A Gouraud render of a small icosphere scene and its reference, as EXRs, compared with
/// `--html g.html --json g.json` (failing its flip limit); returns the JSON's `max_at`.
fn compared_case(dir: &Path) -> Value {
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
    j["comparison"]["pixel"]["max_at"].clone()
}

/// A/B: the flip key shows the reference, pressed again the test.
fn flip_swaps_test_and_reference(b: &mut Browser) {
    assert_eq!(panes(b), serde_json::json!(["test"]));
    b.key("f");
    assert_eq!(panes(b), serde_json::json!(["reference"]));
    b.key("f");
    assert_eq!(panes(b), serde_json::json!(["test"]));
}

/// Zoomed to pixel `(x, y)` at 32 screen pixels per pixel and hovered, the readout shows
/// the test's and the reference's floats and their difference.
fn readout_at_zoomed_pixel(b: &mut Browser, t: &Image, r: &Image, (x, y): (u32, u32)) {
    b.eval(&format!("refshadeViewer.zoomTo({x},{y},32)"));
    let (sx, sy) = screen_of(b, x, y);
    b.mouse_to(sx, sy);
    assert_eq!(hovered(b), [x, y]);
    let i = (y * t.width + x) as usize;
    shown_as(&row(b, "test"), t.pixels[i], "test");
    shown_as(&row(b, "reference"), r.pixels[i], "reference");
    let diff: [f32; 3] = std::array::from_fn(|k| t.pixels[i][k] - r.pixels[i][k]);
    shown_as(&row(b, "test − ref"), diff, "difference");
}

/// The sRGB transfer shows what refshade's own sRGB PNGs hold at `(x, y)`: the page
/// computes in f64, `to_srgb8` in f32, so a value within f32 rounding of a code's boundary
/// may round to the neighbouring code: 1 code of slack, no more.
fn srgb_codes_match_refshades(b: &mut Browser, t: &Image, (x, y): (u32, u32)) {
    let srgb = refshade::metrics::flip::to_srgb8(t, 1.0);
    let i = (y * t.width + x) as usize;
    let got = codes(b, x, y);
    for k in 0..3 {
        let w = srgb[3 * i + k] as i64;
        assert!(
            (got[k] - w).abs() <= 1,
            "sRGB code {k}: shown {}, refshade's {w}",
            got[k]
        );
    }
}

/// In the linear transfer, two presses of `]` (+1 EV) double the codes shown at `(x, y)`
/// exactly (the pixel is chosen not to clip). Leaves the page in the linear transfer at +1
/// EV; returns the page's starting exposure.
fn exposure_raises_codes_by_2_to_the_e(b: &mut Browser, t: &Image, (x, y): (u32, u32)) -> f64 {
    b.key("t");
    assert_eq!(b.eval("refshadeViewer.state.transfer"), "linear");
    let v = t.pixels[(y * t.width + x) as usize];
    let ev0 = b.eval("refshadeViewer.state.ev").as_f64().unwrap();
    assert_eq!(codes(b, x, y), linear_codes(v, ev0));
    b.key("]");
    b.key("]");
    assert_eq!(
        b.eval("refshadeViewer.state.ev").as_f64().unwrap(),
        ev0 + 1.0
    );
    assert_eq!(codes(b, x, y), linear_codes(v, ev0 + 1.0));
    assert!(
        v.iter().all(|&c| c < 0.5),
        "the pixel does not clip at +1 EV: {v:?}"
    );
    ev0
}

/// `n` jumps to the largest error, which is `max_at`, and the readout there shows the
/// test's floats; returns the pixel.
fn first_jump_lands_on_max_at(b: &mut Browser, max_at: &Value, t: &Image) -> [u32; 2] {
    b.key("n");
    let hover = b.eval("refshadeViewer.state.hover");
    assert_eq!(&hover, max_at, "the first jump lands on max_at");
    let at = hovered(b);
    shown_as(
        &row(b, "test"),
        t.pixels[(at[1] * t.width + at[0]) as usize],
        "test at max_at",
    );
    at
}

/// `compare --html` of a Gouraud render against the reference, driven like a user: the flip
/// key swaps the panes' image, the readout at a zoomed pixel shows the EXRs' floats, the
/// exposure control scales the shown codes by 2^E, and "next largest error" lands on
/// `compare --json`'s `max_at`.
#[test]
fn a_compare_page_flips_reads_out_the_exr_values_and_jumps_to_max_at() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let max_at = compared_case(dir);
    let (t, r) = (exr(&dir.join("g.exr")), exr(&dir.join("ref.exr")));
    let mut b = Browser::start(dir, 1280, 900);
    open_case(&mut b, &dir.join("g.html"));
    assert_eq!(attr(&mut b, "data-status"), "fail");
    keep("viewer-compare.png", &b.screenshot());
    flip_swaps_test_and_reference(&mut b);
    // a lit pixel of the sphere
    let lit = (70u32, 50u32);
    readout_at_zoomed_pixel(&mut b, &t, &r, lit);
    keep("viewer-zoomed.png", &b.screenshot());
    srgb_codes_match_refshades(&mut b, &t, lit);
    let ev0 = exposure_raises_codes_by_2_to_the_e(&mut b, &t, lit);
    keep("viewer-exposure.png", &b.screenshot());
    first_jump_lands_on_max_at(&mut b, &max_at, &t);
    // side by side: test, reference and a map, one view (back to sRGB at the page's
    // exposure, the whole image)
    b.key("t");
    b.eval(&format!("refshadeViewer.setExposure({ev0})"));
    b.key("2");
    b.key("0");
    assert_eq!(
        panes(&mut b),
        serde_json::json!(["test", "reference", "signed"])
    );
    keep("viewer-side-by-side.png", &b.screenshot());
}

/// The team's tolerance file of the failing suite: a comment, a flip limit and a pixel rule.
const TEAM_TOLERANCES: &str = "# the team's limits\n[all]\nflip = 0.01\npixels = { channel = 2, space = \"srgb8\", count = 10 }\n";

/// A suite of two icosphere scenes (a: Phong, passes; b: Gouraud on a finer sphere, fails
/// the team's limits), its references in refs/, renders in renders/, `verify -o out` run
/// (exit 1, `see it:` printed); returns b's entry of verify.json.
fn failing_suite(dir: &Path) -> Value {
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
    std::fs::write(dir.join("tol.toml"), TEAM_TOLERANCES).unwrap();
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
    let b = v["scenes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "b")
        .unwrap()
        .clone();
    assert_eq!(b["status"], "fail");
    b
}

/// The index's "failures only" box leaves only b's row.
fn index_filter_leaves_the_failure(br: &mut Browser, dir: &Path) {
    br.open(
        &dir.join("out/index.html"),
        "document.readyState==='complete'",
    );
    keep("viewer-verify-index.png", &br.screenshot());
    br.eval("document.getElementById('failing').click()");
    assert_eq!(
        br.eval("Array.prototype.filter.call(document.querySelectorAll('#scenes tr[data-status]'),function(r){return !r.hidden}).map(function(r){return r.id})"),
        serde_json::json!(["b"])
    );
}

/// The failing figure is marked over its limit, and the maps include the judging rule's
/// mask beside the images and the differences.
fn failure_is_marked_with_its_rules_mask(br: &mut Browser) {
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
}

/// Shown the reference (after a flip), −1 EV in the linear transfer halves its codes at
/// `at` exactly; the page is put back to sRGB at its exposure.
fn exposure_lowers_the_references_codes(br: &mut Browser, r: &Image, at: [u32; 2]) {
    br.key("t");
    let ev0 = br.eval("refshadeViewer.state.ev").as_f64().unwrap();
    br.key("[");
    br.key("[");
    let v = r.pixels[(at[1] * r.width + at[0]) as usize];
    assert_eq!(
        codes(br, at[0], at[1]),
        linear_codes(v, ev0 - 1.0),
        "{v:?} at {} EV",
        ev0 - 1.0
    );
    br.key("t");
    br.eval(&format!("refshadeViewer.setExposure({ev0})"));
}

/// The accept command as the page's copy button puts it on the clipboard (Chromium's
/// clipboard permission granted, the page given focus).
fn copied_accept_command(br: &mut Browser) -> String {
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
    accept
        .as_str()
        .expect("an accept command on the page")
        .to_string()
}

/// The output folder copied elsewhere (a CI artifact downloaded), the original deleted:
/// the copy's case page and index load, since nothing they need lies outside it.
fn copied_folder_works_alone(br: &mut Browser, dir: &Path) {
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
    open_case(br, &copy.join("cases/b.html"));
    br.open(
        &copy.join("index.html"),
        "document.body.getAttribute('data-status')",
    );
    assert_eq!(
        attr(br, "data-status"),
        "ok",
        "the index's thumbnails load from the copy"
    );
}

/// The accept command run by `sh` as copied, with refshade on PATH: the team's file is
/// kept, `[scenes.b]` (only) is added, and the next `verify` passes. A name not in the
/// suite is then refused before anything is written.
fn accept_command_makes_the_suite_pass(dir: &Path, accept: &str) {
    let bin = Path::new(env!("CARGO_BIN_EXE_refshade")).parent().unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let o = std::process::Command::new("sh")
        .args(["-c", accept])
        .current_dir(dir)
        .env("PATH", path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let file = std::fs::read_to_string(dir.join("tol.toml")).unwrap();
    assert!(
        file.starts_with(TEAM_TOLERANCES),
        "the team's file kept: {file}"
    );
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
    let b_json = failing_suite(dir);
    let max_at = &b_json["comparison"]["pixel"]["max_at"];
    let t = exr(&dir.join("renders/b.exr"));
    let mut br = Browser::start(dir, 1280, 900);
    index_filter_leaves_the_failure(&mut br, dir);
    open_case(&mut br, &dir.join("out/cases/b.html"));
    assert_eq!(attr(&mut br, "data-status"), "fail");
    failure_is_marked_with_its_rules_mask(&mut br);
    br.key("f");
    assert_eq!(panes(&mut br), serde_json::json!(["reference"]));
    let at = first_jump_lands_on_max_at(&mut br, max_at, &t);
    // the pixel rule's mask says yes at the largest error
    let rule =
        br.eval("document.querySelector('#readout tr[data-row=\"pixel rule\"] td').textContent");
    assert_eq!(rule, "yes");
    exposure_lowers_the_references_codes(&mut br, &exr(&dir.join("refs/b/reference.exr")), at);
    br.key("0");
    br.key("3");
    keep("viewer-verify-split.png", &br.screenshot());
    let accept = copied_accept_command(&mut br);
    assert!(
        accept.ends_with("--tolerances tol.toml --accept b"),
        "{accept}"
    );
    copied_folder_works_alone(&mut br, dir);
    drop(br);
    accept_command_makes_the_suite_pass(dir, &accept);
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
        open_case(&mut b, &dir.join(format!("rep/view/{label}.html")));
        assert_eq!(attr(&mut b, "data-status"), "none");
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
