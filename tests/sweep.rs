//! `refshade sweep`: one complete CSV row per configuration, a valid CSV after a kill or a
//! Ctrl-C, the trade's expected shape on an icosphere, the seed's evaluation counts.

use std::collections::HashMap;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn refshade(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_refshade"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

/// A specular icosphere, fully in view, lit by a point and a directional light.
const ICOSPHERE: &str = r#"
[render]
width = 128
height = 128
model = "phong"
[camera]
eye = [0.3, 0.4, 4.0]
target = [0.0, 0.0, 0.0]
fov_y_deg = 40.0
[ambient]
intensity = [0.1, 0.1, 0.1]
[[light]]
kind = "point"
position = [2.0, 3.0, 4.0]
intensity = [1.0, 1.0, 1.0]
[[light]]
kind = "directional"
direction = [1.0, -0.2, -1.0]
intensity = [0.3, 0.3, 0.3]
[[object]]
shape = "icosphere"
material = { kd = [0.7, 0.4, 0.3], ks = [0.6, 0.6, 0.6], n = 30.0 }
"#;

/// A CSV file as (header, rows of cells); every line must end with a line break and have
/// as many cells as the header.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.ends_with('\n'), "the CSV ends mid-line");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header")
        .split(',')
        .map(String::from)
        .collect();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect::<Vec<_>>())
        .collect();
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), header.len(), "row {i} has {} cells", r.len());
    }
    (header, rows)
}

fn table(path: &Path) -> Vec<HashMap<String, String>> {
    let (h, rows) = read_csv(path);
    rows.into_iter()
        .map(|r| h.iter().cloned().zip(r).collect())
        .collect()
}

fn num(r: &HashMap<String, String>, k: &str) -> f64 {
    r[k].parse()
        .unwrap_or_else(|_| panic!("{k} = {:?} is not a number", r[k]))
}

#[test]
fn every_configuration_is_one_complete_row_and_the_trade_has_its_shape() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("ico.toml"), ICOSPHERE).unwrap();
    let o = refshade(
        d.path(),
        &[
            "sweep",
            "ico.toml",
            "-o",
            "sw",
            "--subdivisions",
            "0..4",
            "--sizes",
            "128,96x64",
            "--interpolation",
            "perspective,screen",
            "--repeat",
            "2",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sw = d.path().join("sw");
    let rows = table(&sw.join("sweep.csv"));
    // 5 levels × (per-pixel + 3 methods × 2 interpolations) × 2 sizes
    assert_eq!(rows.len(), 5 * 7 * 2);
    let mut seen = std::collections::HashSet::new();
    for r in &rows {
        for (k, v) in r {
            assert!(!v.is_empty(), "{k} is empty");
            if !["method", "interpolation", "level_label"].contains(&k.as_str()) {
                // a specular scene: every figure is defined (NaN marks undefined ones)
                let x = num(r, k);
                assert!(!x.is_nan(), "{k} is NaN in {r:?}");
            }
        }
        assert!(seen.insert((
            r["width"].clone(),
            r["level"].clone(),
            r["method"].clone(),
            r["interpolation"].clone()
        )));
        assert_eq!(num(r, "repeat"), 2.0);
        assert!(num(r, "time_min_s") <= num(r, "time_median_s"));
        assert!(num(r, "time_median_s") <= num(r, "time_max_s"));
        assert!(num(r, "time_min_s") > 0.0);
        assert_eq!(
            r["interpolation"] == "none",
            r["method"] == "per-pixel",
            "{r:?}"
        );
    }
    let big: Vec<&HashMap<String, String>> = rows.iter().filter(|r| r["width"] == "128").collect();
    let get = |method: &str, interp: &str, level: u32| -> &HashMap<String, String> {
        big.iter()
            .find(|r| {
                r["method"] == method
                    && r["interpolation"] == interp
                    && num(r, "level") == level as f64
            })
            .unwrap()
    };
    // error falls with every subdivision, for every method, against the true sphere
    for (m, i) in [
        ("per-pixel", "none"),
        ("flat", "perspective"),
        ("gouraud", "perspective"),
        ("phong", "perspective"),
        ("flat", "screen"),
        ("gouraud", "screen"),
        ("phong", "screen"),
    ] {
        for s in 0..4 {
            let (a, b) = (num(get(m, i, s), "rmse"), num(get(m, i, s + 1), "rmse"));
            assert!(b < a, "{m}/{i}: rmse at level {} = {b} ≥ {a} at {s}", s + 1);
        }
    }
    // at the finest level, per-pixel and Phong beat Gouraud and flat
    for good in [get("per-pixel", "none", 4), get("phong", "perspective", 4)] {
        for bad in [
            get("gouraud", "perspective", 4),
            get("flat", "perspective", 4),
        ] {
            for e in ["rmse", "flip_mean"] {
                assert!(
                    num(good, e) < num(bad, e),
                    "{e}: {} {} ≥ {} {}",
                    good["method"],
                    num(good, e),
                    bad["method"],
                    num(bad, e)
                );
            }
        }
    }
    // the seed's counts: flat = triangles, Gouraud = vertices, Phong and per-pixel = pixels
    // covered — exactly, counting the triangles drawn (an edge-on silhouette triangle has
    // no pixel-grid area and is not shaded) and their vertices
    for r in &rows {
        let want = match r["method"].as_str() {
            "flat" => num(r, "triangles_drawn"),
            "gouraud" => num(r, "vertices_drawn"),
            _ => num(r, "covered_pixels"),
        };
        assert_eq!(num(r, "evaluations"), want, "{r:?}");
        assert!(num(r, "triangles_drawn") <= num(r, "triangles"));
        assert!(num(r, "vertices_drawn") <= num(r, "vertices"));
        // while triangles are many pixels wide, only the odd edge-on one at the silhouette
        // is skipped (1 of 80 at level 1); finer ones may miss every pixel centre
        if num(r, "level") <= 2.0 {
            assert!(
                num(r, "triangles_drawn") >= 0.95 * num(r, "triangles"),
                "{r:?}"
            );
            assert!(
                num(r, "vertices_drawn") >= 0.95 * num(r, "vertices"),
                "{r:?}"
            );
        }
        // an icosphere at level s: 20·4^s triangles, 10·4^s + 2 vertices
        let s = num(r, "level") as i32;
        assert_eq!(num(r, "triangles"), 20.0 * 4f64.powi(s));
        assert_eq!(num(r, "vertices"), 10.0 * 4f64.powi(s) + 2.0);
    }
    // the same triangles cover (nearly) the same pixels whichever path draws them
    for s in 0..5 {
        let (a, b) = (
            num(get("per-pixel", "none", s), "covered_pixels"),
            num(get("phong", "perspective", s), "covered_pixels"),
        );
        assert!((a - b).abs() <= 0.01 * a, "level {s}: {a} vs {b} pixels");
    }

    // sweep.json: the same rows, frontiers that are Pareto-optimal, the plots
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(sw.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(j["sweep"]["schema"], "refshade-sweep/1");
    assert_eq!(j["sweep"]["interrupted"], false);
    assert_eq!(j["sweep"]["options"]["truth"], "analytic");
    let jrows = j["sweep"]["rows"].as_array().unwrap();
    assert_eq!(jrows.len(), rows.len());
    for (jr, r) in jrows.iter().zip(&rows) {
        assert_eq!(
            jr["comparison"]["pixel"]["rmse"].as_f64().unwrap(),
            num(r, "rmse")
        );
        assert_eq!(jr["times_s"].as_array().unwrap().len(), 2);
    }
    let frontiers = j["frontiers"].as_array().unwrap();
    assert_eq!(frontiers.len(), 2 * 2, "two sizes × rmse, flip");
    for f in frontiers {
        let idx: Vec<usize> = f["rows"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        assert!(!idx.is_empty());
        let key = if f["error"] == "rmse" {
            "rmse"
        } else {
            "flip_mean"
        };
        let size = f["size"].as_array().unwrap()[0].as_u64().unwrap() as f64;
        let same: Vec<&HashMap<String, String>> =
            rows.iter().filter(|r| num(r, "width") == size).collect();
        // brute force: a row is on the frontier iff no row is faster-or-equal and better
        for (i, r) in rows.iter().enumerate() {
            if num(r, "width") != size {
                continue;
            }
            let (t, e) = (num(r, "time_median_s"), num(r, key));
            let dominated = same.iter().any(|o| {
                let (to, eo) = (num(o, "time_median_s"), num(o, key));
                to <= t && eo <= e && (to < t || eo < e)
            });
            assert_eq!(idx.contains(&i), !dominated, "row {i} {r:?}");
        }
    }
    for name in ["error-vs-time", "vs-triangles", "mach-vs-level"] {
        let svg = std::fs::read_to_string(sw.join(format!("{name}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("</svg>"),
            "{name}.svg"
        );
        let png = image::open(sw.join(format!("{name}.png")))
            .unwrap()
            .to_rgb8();
        assert!(png.width() > 500 && png.height() > 300);
        // something is drawn: dark (text, axes) and coloured (series) pixels
        assert!(
            png.pixels().any(|p| p.0.iter().all(|&v| v < 60)),
            "{name}: no text"
        );
        assert!(
            png.pixels().any(|p| p.0[2] > 150 && p.0[0] < 80),
            "{name}: no blue series"
        );
    }
    for name in ["error-vs-time", "vs-triangles", "mach-vs-level"] {
        assert!(
            j["plots"]
                .as_array()
                .unwrap()
                .iter()
                .any(|p| p == &format!("{name}.png")),
            "{name} not listed"
        );
    }
}

/// Polls until the CSV has at least `n` rows.
fn wait_for_rows(csv: &Path, n: usize, child: &mut std::process::Child) {
    let t0 = Instant::now();
    loop {
        if std::fs::read_to_string(csv).is_ok_and(|t| t.lines().count() > n) {
            return;
        }
        if let Some(s) = child.try_wait().unwrap() {
            panic!("the sweep ended ({s}) before {n} rows");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no rows after 2 min"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn long_sweep(dir: &Path) -> std::process::Child {
    std::fs::write(dir.join("ico.toml"), ICOSPHERE).unwrap();
    Command::new(env!("CARGO_BIN_EXE_refshade"))
        .current_dir(dir)
        .args([
            "sweep",
            "ico.toml",
            "-o",
            "sw",
            "--subdivisions",
            "0..7",
            "--sizes",
            "64,512",
            "--repeat",
            "20",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

#[test]
fn a_killed_sweep_leaves_a_valid_csv_of_the_finished_rows() {
    let d = tempfile::tempdir().unwrap();
    let mut child = long_sweep(d.path());
    let csv = d.path().join("sw/sweep.csv");
    wait_for_rows(&csv, 3, &mut child);
    child.kill().unwrap(); // SIGKILL: no chance to tidy up
    assert!(!child.wait().unwrap().success());
    let (header, rows) = read_csv(&csv);
    assert!(rows.len() >= 3 && rows.len() < 64, "{} rows", rows.len());
    assert_eq!(header[0], "width");
    for r in &rows {
        assert!(r.iter().all(|c| !c.is_empty()));
    }
    // nothing else was written: the JSON and plots come at the end
    assert!(!d.path().join("sw/sweep.json").exists());
}

#[test]
fn ctrl_c_finishes_the_configuration_under_way_and_writes_what_is_done() {
    let d = tempfile::tempdir().unwrap();
    let mut child = long_sweep(d.path());
    let csv = d.path().join("sw/sweep.csv");
    wait_for_rows(&csv, 2, &mut child);
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let status = child.wait().unwrap();
    assert_eq!(
        status.code(),
        Some(130),
        "exit code of an interrupted sweep"
    );
    let (_, rows) = read_csv(&csv);
    assert!(rows.len() >= 2 && rows.len() < 64);
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("sw/sweep.json")).unwrap()).unwrap();
    assert_eq!(j["sweep"]["interrupted"], true);
    assert_eq!(j["sweep"]["rows"].as_array().unwrap().len(), rows.len());
    assert!(d.path().join("sw/error-vs-time.png").is_file());
}

#[test]
fn a_list_of_meshes_sweeps_files_against_the_finest() {
    let d = tempfile::tempdir().unwrap();
    // the meshes: an icosphere at levels 1 and 3, written by `refshade mesh`
    for s in [1, 3] {
        let text = ICOSPHERE.replace(
            "shape = \"icosphere\"",
            &format!("shape = \"icosphere\"\nsubdivisions = {s}"),
        );
        std::fs::write(d.path().join("src.toml"), text).unwrap();
        let o = refshade(
            d.path(),
            &[
                "mesh",
                "src.toml",
                "--object",
                "0",
                "-o",
                &format!("ico{s}.obj"),
            ],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let scene = ICOSPHERE.replace(
        "shape = \"icosphere\"",
        "mesh = \"ico1.obj\"\nnormals = \"file\"",
    );
    std::fs::write(d.path().join("file.toml"), scene).unwrap();
    // the analytic truth is refused for a mesh from a file, naming it; nothing written
    let o = refshade(
        d.path(),
        &[
            "sweep",
            "file.toml",
            "-o",
            "bad",
            "--meshes",
            "ico1.obj,ico3.obj",
            "--truth",
            "analytic",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("object 0"));
    assert!(!d.path().join("bad").exists());

    let o = refshade(
        d.path(),
        &[
            "sweep",
            "file.toml",
            "-o",
            "sw",
            "--meshes",
            "ico1.obj,ico3.obj",
            "--sizes",
            "64",
            "--repeat",
            "1",
            "--shading",
            "per-pixel,gouraud",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = table(&d.path().join("sw/sweep.csv"));
    assert_eq!(rows.len(), 4);
    let labels: Vec<&str> = rows.iter().map(|r| r["level_label"].as_str()).collect();
    assert_eq!(labels, ["ico1.obj", "ico1.obj", "ico3.obj", "ico3.obj"]);
    assert_eq!(num(&rows[0], "triangles"), 80.0);
    assert_eq!(num(&rows[2], "triangles"), 1280.0);
    // the finest per-pixel render is the truth itself
    assert_eq!(num(&rows[2], "rmse"), 0.0);
    assert!(num(&rows[0], "rmse") > 0.0 && num(&rows[3], "rmse") > 0.0);
}

#[test]
fn bad_arguments_are_refused_before_any_file_is_written() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("ico.toml"), ICOSPHERE).unwrap();
    for (args, says) in [
        (vec!["--repeat", "0"], "--repeat"),
        (vec!["--subdivisions", "5..2"], "empty"),
        (vec!["--subdivisions", "0..12"], "more than 10"),
        (vec!["--sizes", "0"], "--sizes"),
        (vec!["--sizes", "64x"], "--sizes"),
        (vec!["--ppd=-1"], "--ppd"),
        (vec!["--meshes", "a.obj"], "exactly one object from a file"),
        (vec!["--shading", "toon"], "toon"),
    ] {
        let mut a = vec!["sweep", "ico.toml", "-o", "out"];
        a.extend(&args);
        let o = refshade(d.path(), &a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(
            !d.path().join("out").exists(),
            "{args:?} created the folder"
        );
    }
    // the built-in scene has no mesh file to replace
    let o = refshade(d.path(), &["sweep", "-o", "out", "--meshes", "a.obj"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!d.path().join("out").exists());
}

#[test]
fn the_figures_do_not_depend_on_the_thread_count() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("ico.toml"), ICOSPHERE).unwrap();
    let mut tables = Vec::new();
    for t in ["1", "3"] {
        let out = format!("sw{t}");
        let o = refshade(
            d.path(),
            &[
                "sweep",
                "ico.toml",
                "-o",
                &out,
                "--subdivisions",
                "1,3",
                "--sizes",
                "80",
                "--repeat",
                "1",
                "--threads",
                t,
            ],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        tables.push(table(&d.path().join(out).join("sweep.csv")));
    }
    let timing = |k: &str| k.starts_with("time_") || k.ends_with("_median_s");
    for (a, b) in tables[0].iter().zip(&tables[1]) {
        for (k, v) in a {
            if !timing(k) {
                assert_eq!(v, &b[k], "{k}");
            }
        }
    }
}
