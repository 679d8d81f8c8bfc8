//! `refshade references` and `refshade verify`: a suite end to end, skipping unchanged
//! scenes, shards and their merge, interruption, JUnit/JSON/HTML, exit codes, bad input.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use crate::common::{headless, refshade};

/// A small scene: an icosphere (subdivision `sub`) `w` pixels wide under a point light.
fn scene(w: u32, sub: u32, ks: f32) -> String {
    crate::common::icosphere_scene(w, w * 3 / 4, sub, ks, [0.05, 0.05, 0.1])
}

fn ok(o: &std::process::Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn sha256(path: &Path) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(std::fs::read(path).unwrap())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Writes scenes `a`, `b`, `c` (c reads an OBJ mesh written by `refshade mesh`) in
/// `d/suite/`.
fn suite(d: &Path) {
    let s = d.join("suite");
    std::fs::create_dir_all(&s).unwrap();
    std::fs::write(s.join("a.toml"), scene(64, 1, 0.4)).unwrap();
    std::fs::write(s.join("b.toml"), scene(80, 2, 0.6)).unwrap();
    std::fs::write(d.join("ico.toml"), scene(32, 2, 0.0)).unwrap();
    ok(&refshade(
        d,
        &["mesh", "ico.toml", "--object", "0", "-o", "suite/ico.obj"],
    ));
    let mesh = scene(72, 0, 0.5).replace(
        "shape = \"icosphere\"\nsubdivisions = 0",
        "mesh = \"ico.obj\"\nnormals = \"smooth\"",
    );
    std::fs::write(s.join("c.toml"), mesh).unwrap();
}

#[test]
fn references_render_a_suite_and_skip_what_did_not_change() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    suite(d);
    let err = ok(&refshade(d, &["references", "suite", "-o", "refs"]));
    assert!(err.contains("3 scenes (3 rendered, 0 unchanged)"), "{err}");
    let m = json(&d.join("refs/manifest.json"));
    assert_eq!(m["refshade_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(m["settings"]["precision"], "f64");
    let scenes = m["scenes"].as_object().unwrap();
    assert_eq!(scenes.keys().collect::<Vec<_>>(), ["a", "b", "c"]);
    for (name, e) in scenes {
        let dir = d.join("refs").join(name);
        for f in [
            "reference.exr",
            "reference.png",
            "render.json",
            "aov/triangle_id.exr",
        ] {
            assert!(dir.join(f).is_file(), "{name}/{f}");
        }
        // the scene file first among the inputs, by its path from the manifest's folder
        assert_eq!(e["inputs"][0]["path"], format!("../suite/{name}.toml"));
        assert_eq!(
            e["inputs"][0]["sha256"],
            sha256(&d.join(format!("suite/{name}.toml")))
        );
        for f in e["files"].as_array().unwrap() {
            assert!(d.join("refs").join(f.as_str().unwrap()).is_file());
        }
        // the same image `refshade render` makes, bit for bit
        let r = json(&dir.join("render.json"));
        assert_eq!(r["image_sha256"], e["image_sha256"]);
        ok(&refshade(
            d,
            &[
                "render",
                &format!("suite/{name}.toml"),
                "--json",
                "one.json",
            ],
        ));
        assert_eq!(json(&d.join("one.json"))["image_sha256"], e["image_sha256"]);
    }
    // c's mesh is an input, hashed
    let c_inputs = scenes["c"]["inputs"].as_array().unwrap();
    let obj = c_inputs
        .iter()
        .find(|i| i["path"].as_str().unwrap().ends_with("ico.obj"))
        .unwrap();
    assert_eq!(obj["sha256"], sha256(&d.join("suite/ico.obj")));
    // again: nothing to do, nothing touched
    let stamp = |n: &str| {
        std::fs::metadata(d.join(format!("refs/{n}/reference.exr")))
            .unwrap()
            .modified()
            .unwrap()
    };
    let before = ["a", "b", "c"].map(stamp);
    let err = ok(&refshade(d, &["references", "suite", "-o", "refs"]));
    assert!(err.contains("(0 rendered, 3 unchanged)"), "{err}");
    assert_eq!(["a", "b", "c"].map(stamp), before);
    // a changed scene file and a changed mesh: those two again; --force: all
    std::fs::write(d.join("suite/a.toml"), scene(64, 1, 0.3)).unwrap();
    let obj_text = std::fs::read_to_string(d.join("suite/ico.obj")).unwrap();
    std::fs::write(d.join("suite/ico.obj"), format!("# edited\n{obj_text}")).unwrap();
    let err = ok(&refshade(d, &["references", "suite", "-o", "refs"]));
    assert!(err.contains("(2 rendered, 1 unchanged)"), "{err}");
    assert_eq!(stamp("b"), before[1]);
    let err = ok(&refshade(
        d,
        &["references", "suite", "-o", "refs", "--force"],
    ));
    assert!(err.contains("(3 rendered, 0 unchanged)"), "{err}");
    // two scenes with one name: exit 2 naming both, nothing written
    std::fs::create_dir(d.join("more")).unwrap();
    std::fs::write(d.join("more/a.toml"), scene(16, 0, 0.1)).unwrap();
    let o = refshade(d, &["references", "suite", "more", "-o", "dup"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("suite/a.toml") && err.contains("more/a.toml"),
        "{err}"
    );
    assert!(!d.join("dup").exists());
    // a bad scene: exit 2 naming it; the good ones are rendered and listed
    std::fs::write(d.join("more/bad.toml"), "[render]\nwidth = -3\n").unwrap();
    let o = refshade(d, &["references", "more", "-o", "partial"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad"));
    let m = json(&d.join("partial/manifest.json"));
    assert_eq!(
        m["scenes"].as_object().unwrap().keys().collect::<Vec<_>>(),
        ["a"]
    );
    // and the manifest says the run did not finish, and why
    assert_eq!(m["complete"], false);
    assert!(
        m["failed"]["bad"].as_str().unwrap().contains("width"),
        "{m}"
    );
}

#[test]
fn shards_split_the_suite_and_merge_into_the_whole_manifest() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    let s = d.join("suite");
    std::fs::create_dir(&s).unwrap();
    for i in 0..8 {
        std::fs::write(s.join(format!("s{i}.toml")), scene(24 + 4 * i, 1, 0.5)).unwrap();
    }
    ok(&refshade(d, &["references", "suite", "-o", "whole"]));
    let mut names = Vec::new();
    for k in 1..=3 {
        let out = format!("part{k}");
        ok(&refshade(
            d,
            &[
                "references",
                "suite",
                "-o",
                &out,
                "--shard",
                &format!("{k}/3"),
            ],
        ));
        let m = json(&d.join(&out).join(format!("manifest.shard-{k}-of-3.json")));
        assert_eq!(m["shard"]["index"], k);
        names.extend(m["scenes"].as_object().unwrap().keys().cloned());
        assert!(!d.join(&out).join("manifest.json").exists());
    }
    names.sort();
    let all: Vec<String> = (0..8).map(|i| format!("s{i}")).collect();
    assert_eq!(names, all, "every scene in exactly one shard");
    // the shards' folders copied into one: verify refuses them unmerged; --merge writes the
    // whole manifest, equal to the unsharded run's
    std::fs::create_dir(d.join("merged")).unwrap();
    for k in 1..=3 {
        let o = Command::new("cp")
            .arg("-r")
            .arg(format!("{}/part{k}/.", d.display()))
            .arg(d.join("merged"))
            .status()
            .unwrap();
        assert!(o.success());
    }
    let o = refshade(d, &["verify", "merged", "merged"]);
    assert_eq!(o.status.code(), Some(2), "unmerged shards");
    assert!(String::from_utf8_lossy(&o.stderr).contains("merge them first"));
    ok(&refshade(d, &["references", "--merge", "-o", "merged"]));
    let o = refshade(d, &["verify", "merged", "merged"]);
    assert_eq!(o.status.code(), Some(1), "no renders: every scene missing");
    assert!(String::from_utf8_lossy(&o.stdout).contains("0 of 8 scenes pass"));
    let (mut a, mut b) = (
        json(&d.join("merged/manifest.json")),
        json(&d.join("whole/manifest.json")),
    );
    assert_eq!(a["shard"], serde_json::Value::Null);
    // the same scenes, images and hashes (render.json paths aside)
    for m in [&mut a, &mut b] {
        for e in m["scenes"].as_object_mut().unwrap().values_mut() {
            e.as_object_mut().unwrap().remove("files");
        }
    }
    assert_eq!(a["scenes"], b["scenes"]);
    // a missing shard: exit 2 naming it
    std::fs::remove_file(d.join("part2/manifest.shard-1-of-3.json")).ok();
    std::fs::create_dir(d.join("two")).unwrap();
    for k in [1, 3] {
        std::fs::copy(
            d.join(format!("part{k}/manifest.shard-{k}-of-3.json")),
            d.join(format!("two/manifest.shard-{k}-of-3.json")),
        )
        .unwrap();
    }
    let o = refshade(d, &["references", "--merge", "-o", "two"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("shard 2/3 is missing"), "{err}");
    assert!(err.contains("--shard 2/3"), "the command to run it: {err}");
    assert!(!d.join("two/manifest.json").exists());
}

/// A slow suite (16 scenes of 480×360 with 4 samples per pixel) run in the background.
fn slow_suite(d: &Path) -> std::process::Child {
    let s = d.join("slow");
    std::fs::create_dir(&s).unwrap();
    for i in 0..16 {
        let text = scene(480, 3, 0.5).replace("[camera]", "spp = 4\n[camera]");
        std::fs::write(
            s.join(format!("s{i:02}.toml")),
            text.replace("n = 30.0", &format!("n = {}.0", 10 + i)),
        )
        .unwrap();
    }
    Command::new(env!("CARGO_BIN_EXE_refshade"))
        .current_dir(d)
        .args(["references", "slow", "-o", "refs", "--threads", "2"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// Waits until the manifest lists at least one scene (or the child exits).
fn wait_for_a_scene(manifest: &Path, child: &mut std::process::Child) {
    for _ in 0..3000 {
        if let Ok(b) = std::fs::read(manifest) {
            let m: serde_json::Value = serde_json::from_slice(&b).unwrap();
            if !m["scenes"].as_object().unwrap().is_empty() {
                return;
            }
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before a scene was seen"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    panic!("no scene after 30 s");
}

/// Every scene the manifest lists has all its files, complete.
fn manifest_is_valid(dir: &Path) -> usize {
    let m = json(&dir.join("manifest.json"));
    let scenes = m["scenes"].as_object().unwrap();
    for (name, e) in scenes {
        for f in e["files"].as_array().unwrap() {
            assert!(dir.join(f.as_str().unwrap()).is_file(), "{name}: {f}");
        }
        let im = refshade::image::io::read_exr(&dir.join(name).join("reference.exr")).unwrap();
        assert_eq!(
            im.rgb().unwrap().checksum(),
            e["image_sha256"].as_str().unwrap()
        );
    }
    scenes.len()
}

#[test]
fn an_interrupted_or_killed_run_leaves_a_valid_manifest_of_the_scenes_done() {
    for signal in ["-INT", "-TERM", "-KILL"] {
        let d = tempfile::tempdir().unwrap();
        let d = d.path();
        let mut child = slow_suite(d);
        wait_for_a_scene(&d.join("refs/manifest.json"), &mut child);
        let sent = Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let status = child.wait().unwrap();
        match signal {
            "-INT" => assert_eq!(status.code(), Some(130), "an interrupted run"),
            "-TERM" => assert_eq!(status.code(), Some(143), "a terminated run"),
            _ => {}
        }
        let done = manifest_is_valid(&d.join("refs"));
        assert!((1..16).contains(&done), "{signal}: {done} scenes");
        // not finished, and verify refuses it as such, naming the command that finishes it
        assert_eq!(json(&d.join("refs/manifest.json"))["complete"], false);
        std::fs::create_dir(d.join("renders")).unwrap();
        let o = refshade(d, &["verify", "renders", "refs"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{signal}: {err}");
        assert!(
            err.contains("incomplete") && err.contains("refshade references slow -o refs"),
            "{err}"
        );
        // and a new run renders only the rest
        let o = refshade(d, &["references", "slow", "-o", "refs"]);
        let err = ok(&o);
        assert!(
            err.contains(&format!("({} rendered, {done} unchanged)", 16 - done)),
            "{err}"
        );
    }
}

/// A reference folder of `a`, `b`, `c` and renders: `a` Phong (EXR), `b` Gouraud (an sRGB
/// PNG), `c` missing, and a stray render.
fn verify_setup(d: &Path) {
    suite(d);
    ok(&refshade(d, &["references", "suite", "-o", "refs"]));
    std::fs::create_dir(d.join("renders")).unwrap();
    ok(&refshade(
        d,
        &[
            "raster",
            "suite/a.toml",
            "--shading",
            "phong",
            "--exr",
            "renders/a.exr",
        ],
    ));
    ok(&refshade(
        d,
        &[
            "raster",
            "suite/b.toml",
            "--shading",
            "gouraud",
            "--exr",
            "b.exr",
        ],
    ));
    let b = refshade::image::io::read_exr(&d.join("b.exr"))
        .unwrap()
        .rgb()
        .unwrap();
    let raw: Vec<u8> = b
        .pixels
        .iter()
        .flat_map(|p| {
            p.map(|v| {
                (refshade::metrics::flip::srgb_encode(v.clamp(0.0, 1.0)) * 255.0).round() as u8
            })
        })
        .collect();
    image::RgbImage::from_raw(b.width, b.height, raw)
        .unwrap()
        .save(d.join("renders/b.png"))
        .unwrap();
    std::fs::copy(d.join("renders/b.png"), d.join("renders/stray.png")).unwrap();
}

#[test]
fn verify_writes_junit_json_and_a_page_failures_first() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    verify_setup(d);
    std::fs::write(
        d.join("tol.toml"),
        "[all]\nflip = 0.05\n[scenes.b]\nflip = 0.5\npixels = { channel = 2, space = \"srgb8\", fraction = 0.0 }\n",
    )
    .unwrap();
    let o = refshade(
        d,
        &[
            "verify",
            "renders",
            "refs",
            "-o",
            "out",
            "--test-encoding",
            "srgb",
            "--fail-above",
            "mach_band=10",
            "--tolerances",
            "tol.toml",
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
        stdout.contains("PASS     a") && stdout.contains("FAIL     b"),
        "{stdout}"
    );
    assert!(
        stdout.contains("MISSING  c") && stdout.contains("UNMATCHED stray.png"),
        "{stdout}"
    );
    let v = json(&d.join("out/verify.json"));
    assert_eq!(v["summary"]["pass"], 1);
    assert_eq!(v["summary"]["fail"], 1);
    assert_eq!(v["summary"]["missing"], 1);
    assert_eq!(v["unmatched"][0]["file"], "stray.png");
    let scenes = v["scenes"].as_array().unwrap();
    let (a, b) = (&scenes[0], &scenes[1]);
    // a: [all]'s FLIP and the command line's band threshold; b: its own FLIP, and the
    // pixel rule (no pixel may differ by more than 2 codes: Gouraud's do)
    assert_eq!(a["thresholds"]["flip"], 0.05);
    assert_eq!(a["thresholds"]["mach_band"], 10.0);
    assert_eq!(b["thresholds"]["flip"], 0.5);
    assert_eq!(b["pixels"]["pass"], false);
    assert!(b["pixels"]["above"].as_u64().unwrap() > 0);
    assert_eq!(b["reading"]["test"]["encoding"], "srgb");
    assert_eq!(b["comparison"]["specular"]["estimated"], true);
    assert!(b["failures"][0].as_str().unwrap().contains("pixels differ"));
    // JUnit: three cases, two failures (the threshold and the missing render)
    let x = std::fs::read_to_string(d.join("out/junit.xml")).unwrap();
    assert!(x.contains("tests=\"3\" failures=\"2\" errors=\"0\""), "{x}");
    assert!(x.contains("<testcase classname=\"refshade.verify\" name=\"c\""));
    assert!(x.contains("type=\"missing\""));
    // the page: failures first, thumbnails that load in a browser
    let html = std::fs::read_to_string(d.join("out/index.html")).unwrap();
    let at = |n: &str| html.find(&format!("<tr id=\"{n}\" ")).unwrap();
    assert!(
        at("c") < at("b") && at("b") < at("a"),
        "missing, failed, then passed"
    );
    let srcs: Vec<&str> = html
        .split("src=\"")
        .skip(1)
        .map(|s| s.split('"').next().unwrap())
        .collect();
    assert_eq!(srcs.len(), 6, "test, reference and FLIP of the two renders");
    for s in &srcs {
        assert!(d.join("out").join(s).is_file(), "{s}");
    }
    let dom = headless(d, &["--dump-dom".into()], &d.join("out/index.html"));
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains("data-status=\"ok\""),
        "{}",
        dom.lines().find(|l| l.contains("<body")).unwrap_or("")
    );
    // all pass: exit 0 (the missing render supplied, thresholds loose)
    std::fs::copy(d.join("renders/a.exr"), d.join("renders/c.exr")).ok();
    ok(&refshade(
        d,
        &[
            "raster",
            "suite/c.toml",
            "--shading",
            "phong",
            "--exr",
            "renders/c.exr",
        ],
    ));
    std::fs::remove_file(d.join("renders/stray.png")).unwrap();
    let o = refshade(
        d,
        &[
            "verify",
            "renders",
            "refs",
            "--test-encoding",
            "srgb",
            "--fail-above",
            "flip=0.5",
        ],
    );
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
}

#[test]
fn verify_bad_input_exits_2_and_writes_nothing() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    verify_setup(d);
    std::fs::write(d.join("typo.toml"), "[all]\nflip = 0.1\nflp = 0.2\n").unwrap();
    std::fs::write(d.join("ghost.toml"), "[scenes.ghost]\nflip = 0.1\n").unwrap();
    std::fs::create_dir(d.join("twice")).unwrap();
    for f in ["a.exr", "a.png"] {
        std::fs::write(d.join("twice").join(f), b"x").unwrap();
    }
    std::fs::create_dir(d.join("empty")).unwrap();
    for (args, says) in [
        (
            vec!["renders", "refs", "--tolerances", "typo.toml"],
            vec!["typo.toml", "line 3", "flp"],
        ),
        (
            vec!["renders", "refs", "--tolerances", "ghost.toml"],
            vec!["ghost.toml", "ghost"],
        ),
        (
            vec!["renders", "refs", "--fail-above", "flop=1"],
            vec!["flop"],
        ),
        (vec!["twice", "refs"], vec!["a.exr", "a.png"]),
        (vec!["renders", "empty"], vec!["empty", "manifest.json"]),
        (vec!["nowhere", "refs"], vec!["nowhere"]),
    ] {
        let mut a = vec!["verify"];
        a.extend(&args);
        a.extend(["-o", "out"]);
        let o = refshade(d, &a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
        for s in says {
            assert!(err.contains(s), "{a:?}: {s:?} not in {err}");
        }
        assert!(!d.join("out").exists(), "{a:?}");
    }
    // a reference folder with a file gone: exit 2 naming it
    std::fs::remove_file(d.join("refs/b/aov/depth.exr")).unwrap();
    let o = refshade(d, &["verify", "renders", "refs"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("depth.exr"));
}

#[test]
fn references_and_verify_write_the_same_files_for_any_thread_count() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    verify_setup(d);
    for t in ["1", "3"] {
        ok(&refshade(
            d,
            &[
                "references",
                "suite",
                "-o",
                &format!("r{t}"),
                "--threads",
                t,
            ],
        ));
        let o = refshade(
            d,
            &[
                "verify",
                "renders",
                "refs",
                "-o",
                &format!("v{t}"),
                "--threads",
                t,
            ],
        );
        assert_eq!(o.status.code(), Some(1));
    }
    let same =
        |a: &str, b: &str| std::fs::read(d.join(a)).unwrap() == std::fs::read(d.join(b)).unwrap();
    // the manifests (hashes of inputs and images; no timings) and every reference image
    assert!(same("r1/manifest.json", "r3/manifest.json"));
    for n in ["a", "b", "c"] {
        assert!(same(
            &format!("r1/{n}/reference.exr"),
            &format!("r3/{n}/reference.exr")
        ));
    }
    // every figure, the page and the thumbnails (JUnit holds times, so only its verdicts)
    assert!(same("v1/verify.json", "v3/verify.json"));
    assert!(same("v1/index.html", "v3/index.html"));
    assert!(same("v1/images/b-flip.png", "v3/images/b-flip.png"));
    let cases = |p: &str| {
        std::fs::read_to_string(d.join(p))
            .unwrap()
            .lines()
            .filter(|l| !l.contains("time="))
            .map(String::from)
            .collect::<Vec<_>>()
    };
    assert_eq!(cases("v1/junit.xml"), cases("v3/junit.xml"));
}
