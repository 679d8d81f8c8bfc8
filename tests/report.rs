//! `refshade report`: every file, the JSON schema, an offline page that a headless
//! Chromium loads without a broken image or a script error (and a screenshot of it).

use std::path::PathBuf;

use crate::common::{headless, refshade};

#[test]
fn a_report_has_every_file_and_loads_in_a_headless_browser() {
    let d = tempfile::tempdir().unwrap();
    let o = refshade(
        d.path(),
        &["report", "--width", "240", "--height", "180", "-o", "rep"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rep = d.path().join("rep");
    // the Markdown table is printed and written
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains(md.lines().nth(2).unwrap()));
    assert_eq!(md.lines().filter(|l| l.starts_with("| ")).count(), 1 + 7);
    // JSON: versioned schema, the reference and six rasterizer paths, all measures present
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(rep.join("report.json")).unwrap()).unwrap();
    assert_eq!(j["schema"], "refshade-report/1");
    let entries = j["entries"].as_array().unwrap();
    let labels: Vec<&str> = entries
        .iter()
        .map(|e| e["label"].as_str().unwrap())
        .collect();
    assert_eq!(
        labels,
        [
            "reference",
            "flat-perspective",
            "flat-screen",
            "gouraud-perspective",
            "gouraud-screen",
            "phong-perspective",
            "phong-screen"
        ]
    );
    assert!(entries[0]["comparison"].is_null());
    for e in &entries[1..] {
        let c = &e["comparison"];
        for key in ["pixel", "ssim", "flip", "mach", "specular"] {
            assert!(!c[key].is_null(), "{}: {key}", e["label"]);
        }
        assert!(e["render_s"].as_f64().unwrap() > 0.0);
        assert!(e["evaluations"].as_u64().unwrap() > 0);
    }
    assert_eq!(j["render"]["shadows"], false);
    assert_eq!(j["render"]["spp"], 1);
    assert!(j["profile"]["edges"].as_array().unwrap().len() > 5);
    // every image the page names exists beside it, and nothing is fetched from a network
    let html = std::fs::read_to_string(rep.join("index.html")).unwrap();
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "offline page"
    );
    let srcs: Vec<&str> = html
        .split("src=\"")
        .skip(1)
        .map(|s| s.split('"').next().unwrap())
        .collect();
    assert_eq!(
        srcs.len(),
        7 + 1 + 6 * 5,
        "7 images, the profile, 6 × 5 heatmaps"
    );
    for s in &srcs {
        assert!(rep.join(s).is_file(), "{s}");
    }
    // a headless browser: every image loads, no script error
    let dom = headless(d.path(), &["--dump-dom".into()], &rep.join("index.html"));
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains("data-status=\"ok\""),
        "page status: {}",
        dom.lines()
            .find(|l| l.contains("<body"))
            .unwrap_or("no body")
    );
    assert!(dom.contains(&format!("data-images=\"{}\"", srcs.len())));
    // and a screenshot, kept for a person to look at
    let shot = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("report-screenshot.png");
    let _ = std::fs::remove_file(&shot);
    let o = headless(
        d.path(),
        &[
            format!("--screenshot={}", shot.display()),
            "--window-size=1280,2000".into(),
        ],
        &rep.join("index.html"),
    );
    assert!(shot.is_file(), "{}", String::from_utf8_lossy(&o.stderr));
    let (w, h) = image::image_dimensions(&shot).unwrap();
    assert_eq!((w, h), (1280, 2000));
}

#[test]
fn a_report_into_a_bad_place_fails_and_writes_nothing() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("file"), "x").unwrap();
    for args in [
        vec!["report", "-o", "file"],
        vec!["report", "-o", "missing/rep"],
        vec!["report", "-o", "rep", "--ppd", "-1"],
        vec!["report", "nope.toml", "-o", "rep"],
    ] {
        let o = refshade(d.path(), &args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stderr).starts_with("error: "));
        assert!(!d.path().join("rep").exists(), "{args:?}");
    }
    assert_eq!(std::fs::read_to_string(d.path().join("file")).unwrap(), "x");
}

#[test]
fn the_experiments_page_loads_in_a_headless_browser() {
    let d = tempfile::tempdir().unwrap();
    let o = refshade(d.path(), &["experiments", "-o", "ex", "--width", "48"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = d.path().join("ex/index.html");
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(!html.contains("http://") && !html.contains("https://"));
    let images = html.matches("<img ").count();
    assert!(images >= 12, "{images} images");
    let dom = headless(d.path(), &["--dump-dom".into()], &page);
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains("data-status=\"ok\""),
        "page status: {}",
        dom.lines()
            .find(|l| l.contains("<body"))
            .unwrap_or("no body")
    );
    assert!(dom.contains(&format!("data-images=\"{images}\"")));
}
