//! `refshade experiments`: every experiment runs on a tiny image and produces its figures;
//! the page and the JSON have one entry per experiment; bad names are refused.

use crate::common::refshade;

use refshade::experiments::{self, Ctx, Verdict};

#[test]
fn every_experiment_runs_on_a_tiny_image_and_produces_its_figures() {
    let ctx = Ctx::tiny();
    for e in experiments::all() {
        let o = experiments::run(&e, &ctx);
        assert!(!o.claim.is_empty() && !o.seed.is_empty(), "{}", o.name);
        assert!(!o.checks.is_empty(), "{}: no checks", o.name);
        assert!(!o.table.rows.is_empty(), "{}: empty table", o.name);
        for r in &o.table.rows {
            assert_eq!(r.len(), o.table.columns.len(), "{}: ragged table", o.name);
        }
        let n = match &o.figures {
            serde_json::Value::Array(a) => a.len(),
            serde_json::Value::Object(m) => m.len(),
            _ => 0,
        };
        assert!(n > 0, "{}: no figures", o.name);
        // the verdict is the checks' (verdict::verdict is unit-tested on synthetic checks)
        assert_eq!(
            o.verdict,
            experiments::verdict::verdict(&o.checks),
            "{}",
            o.name
        );
        for p in &o.pictures {
            assert_eq!(
                p.picture.pixels.len(),
                (p.picture.width * p.picture.height) as usize
            );
        }
        if let Some(svg) = &o.plot {
            assert!(
                svg.starts_with("<svg") && svg.contains("</svg>"),
                "{}",
                o.name
            );
        }
    }
}

#[test]
fn front_lit_blinn_phong_fits_phong_at_four_times_the_exponent_even_when_tiny() {
    // the one claim that holds at any size: a known answer for the experiment machinery
    let e = experiments::all()
        .into_iter()
        .find(|e| e.name == "blinn-4n")
        .unwrap();
    let o = experiments::run(&e, &Ctx::tiny());
    assert_eq!(o.verdict, Verdict::Supported, "{:#?}", o.checks);
}

#[test]
fn the_command_writes_the_page_and_one_json_entry_per_experiment() {
    let d = tempfile::tempdir().unwrap();
    let o = refshade(
        d.path(),
        &[
            "experiments",
            "-o",
            "ex",
            "--width",
            "48",
            "--only",
            "blinn-ellipse,attenuation-range,flat-infinity",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ex = d.path().join("ex");
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(ex.join("experiments.json")).unwrap()).unwrap();
    assert_eq!(j["schema"], "refshade-experiments/1");
    let list = j["experiments"].as_array().unwrap();
    let names: Vec<&str> = list.iter().map(|e| e["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["blinn-ellipse", "flat-infinity", "attenuation-range"]
    );
    let page = std::fs::read_to_string(ex.join("index.html")).unwrap();
    for e in list {
        let v = e["verdict"].as_str().unwrap();
        assert!(["supported", "not supported", "inconclusive"].contains(&v));
        assert!(!e["claim"].as_str().unwrap().is_empty());
        assert!(!e["checks"].as_array().unwrap().is_empty());
        for p in e["pictures"].as_array().unwrap() {
            let p = p.as_str().unwrap();
            assert!(ex.join(p).is_file(), "{p}");
            assert!(page.contains(p), "{p} not on the page");
        }
        if let Some(p) = e["plot"].as_str() {
            assert!(ex.join(p).is_file());
        }
        assert!(page.contains(&format!("id=\"{}\"", e["name"].as_str().unwrap())));
    }
    // stdout: one verdict per line
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(out.lines().count(), 3, "{out}");

    // an unknown name: exit 2, the list of names, nothing written
    let o = refshade(d.path(), &["experiments", "-o", "bad", "--only", "nope"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("blinn-4n"));
    assert!(!d.path().join("bad").exists());
}

/// Every verdict is decided by deterministic quantities: each experiment's checks (their
/// figures, limits and outcomes) are the same bits on one thread and on two. A check on a
/// wall-clock time would differ between any two runs.
#[test]
fn every_check_is_the_same_at_any_thread_count() {
    let ctx = Ctx::tiny();
    let on = |threads: usize, e: &experiments::Experiment| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| format!("{:?}", experiments::run(e, &ctx).checks))
    };
    for e in experiments::all() {
        assert_eq!(on(1, &e), on(2, &e), "{}", e.name);
    }
}

/// The verdicts at two widths are the ones docs/experiments.md's table states for them
/// ("supported at 48–96; not supported at 128–480").
#[test]
fn the_verdicts_at_two_widths_are_the_documented_ones() {
    let doc = include_str!("../docs/experiments.md");
    let table = doc
        .split("| experiment | verdict by width |")
        .nth(1)
        .expect("the table of verdicts by width");
    let stated = |name: &str, width: u32| -> String {
        let row = table
            .lines()
            .find(|l| l.starts_with(&format!("| `{name}` |")))
            .unwrap_or_else(|| panic!("{name}: no row"));
        let cell = row.split('|').nth(2).unwrap().trim();
        for part in cell.split("; ") {
            let (verdict, range) = part.split_once(" at ").unwrap();
            let (lo, hi) = range.split_once('–').unwrap();
            let (lo, hi): (u32, u32) = (lo.parse().unwrap(), hi.parse().unwrap());
            if (lo..=hi).contains(&width) {
                return verdict.to_string();
            }
        }
        panic!("{name}: no verdict stated at {width} px");
    };
    for width in [48, 160] {
        let ctx = Ctx {
            width,
            ..Ctx::tiny()
        };
        for e in experiments::all() {
            let o = experiments::run(&e, &ctx);
            let got = match o.verdict {
                Verdict::Supported => "supported",
                Verdict::NotSupported => "not supported",
                Verdict::Inconclusive => "inconclusive",
            };
            assert_eq!(got, stated(e.name, width), "{} at {width} px", e.name);
        }
    }
}
