//! The cache of prepared meshes and frames (docs/cache.md), through the binary as a user
//! runs it: hits give the bits a fresh render gives, every change of an input or setting
//! is a miss, a damaged entry is rebuilt, and a cache that cannot be written costs nothing
//! but a note.

use std::path::{Path, PathBuf};
use std::process::Output;

use serde_json::Value;

/// A lat-long sphere OBJ of `2·segments·(rings−1)` triangles whose faces use two MTL
/// materials, and its MTL.
pub(crate) fn write_sphere(dir: &Path, segments: usize, rings: usize) {
    let mut obj = String::from("mtllib ball.mtl\n");
    for r in 0..=rings {
        let th = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segments {
            let ph = 2.0 * std::f64::consts::PI * s as f64 / segments as f64;
            obj += &format!(
                "v {} {} {}\n",
                th.sin() * ph.cos(),
                th.cos(),
                th.sin() * ph.sin()
            );
        }
    }
    let v = |r: usize, s: usize| r * segments + s % segments + 1;
    for r in 0..rings {
        obj += if r < rings / 2 {
            "usemtl red\n"
        } else {
            "usemtl blue\n"
        };
        for s in 0..segments {
            let (a, b, c, d) = (v(r, s), v(r, s + 1), v(r + 1, s + 1), v(r + 1, s));
            if r > 0 {
                obj += &format!("f {a} {b} {c}\n");
            }
            if r + 1 < rings {
                obj += &format!("f {a} {c} {d}\n");
            }
        }
    }
    std::fs::write(dir.join("ball.obj"), obj).unwrap();
    write_mtl(dir, [0.8, 0.1, 0.1]);
}

fn write_mtl(dir: &Path, red: [f64; 3]) {
    let [r, g, b] = red;
    std::fs::write(
        dir.join("ball.mtl"),
        format!(
            "newmtl red\nKd {r} {g} {b}\nKs 0.5 0.5 0.5\nNs 40\n\nnewmtl blue\nKd 0.1 0.2 0.8\n"
        ),
    )
    .unwrap();
}

/// A Phong-lit scene of the sphere `write_sphere` writes.
pub(crate) const SCENE: &str = r#"
[render]
width = 96
height = 72
model = "phong"

[camera]
eye = [0.3, 0.4, 3.2]
target = [0.0, 0.0, 0.0]
fov_y_deg = 40.0

[[light]]
kind = "point"
position = [3.0, 4.0, 5.0]
intensity = [1.0, 1.0, 1.0]

[[object]]
mesh = "ball.obj"
normals = "smooth"
crease_deg = 60.0
"#;

struct Case {
    _tmp: TempDir,
    dir: PathBuf,
    cache: PathBuf,
}

/// A folder removed when the test ends.
struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn case(name: &str) -> Case {
    let dir = std::env::temp_dir().join(format!("refshade-cache-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    write_sphere(&dir, 48, 24);
    std::fs::write(dir.join("scene.toml"), SCENE).unwrap();
    Case {
        cache: dir.join("cache"),
        _tmp: TempDir(dir.clone()),
        dir,
    }
}

/// One render: its JSON summary and the process's output.
struct Run {
    json: Value,
    out: Output,
}

impl Run {
    /// `(kind, outcome)` of each cache use, in order.
    fn cache(&self) -> Vec<(String, String)> {
        self.json["cache"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|e| {
                        (
                            e["kind"].as_str().unwrap().to_string(),
                            e["outcome"].as_str().unwrap().to_string(),
                        )
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    fn sha(&self) -> String {
        self.json["image_sha256"].as_str().unwrap().to_string()
    }

    fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.out.stderr).into_owned()
    }
}

fn pair(kind: &str, outcome: &str) -> (String, String) {
    (kind.to_string(), outcome.to_string())
}

/// `refshade render scene.toml` with the cache in `c.cache`, written at any size.
fn render(c: &Case, extra: &[&str]) -> Run {
    render_with(
        c,
        "scene.toml",
        extra,
        &[("REFSHADE_CACHE_MIN_TRIANGLES", "0")],
    )
}

/// `refshade render SCENE` with the cache in `c.cache` and the environment `env`.
fn render_with(c: &Case, scene: &str, extra: &[&str], env: &[(&str, &str)]) -> Run {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_refshade"));
    cmd.current_dir(&c.dir)
        .args([
            "render", scene, "-o", "out.png", "--exr", "out.exr", "--json", "out.json",
        ])
        .args(extra)
        .env("REFSHADE_CACHE_DIR", &c.cache);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("the binary runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json = serde_json::from_slice(&std::fs::read(c.dir.join("out.json")).unwrap()).unwrap();
    Run { json, out }
}

fn entries(c: &Case, kind: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(c.cache.join("v1"))
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
        .unwrap_or_default();
    v.retain(|p| {
        let n = p.file_name().unwrap().to_string_lossy();
        n.starts_with(&format!("{kind}-")) && n.ends_with(".rsc")
    });
    v.sort();
    v
}

#[test]
fn a_second_render_reads_both_entries_and_gives_the_fresh_bits() {
    let c = case("hit");
    let fresh = render(&c, &["--no-cache", "--aov", "aov"]);
    assert!(fresh.cache().is_empty(), "--no-cache used the cache");
    assert!(!c.cache.exists(), "--no-cache wrote {}", c.cache.display());
    let outputs = || -> Vec<(PathBuf, Vec<u8>)> {
        let mut files = vec![c.dir.join("out.exr"), c.dir.join("out.png")];
        let mut aov: Vec<PathBuf> = std::fs::read_dir(c.dir.join("aov"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        aov.sort();
        assert!(aov.len() >= 4, "{aov:?}");
        files.extend(aov);
        files
            .into_iter()
            .map(|f| (f.clone(), std::fs::read(f).unwrap()))
            .collect()
    };
    let fresh_files = outputs();

    let first = render(&c, &["--aov", "aov"]);
    assert_eq!(
        first.cache(),
        [pair("mesh", "written"), pair("frame", "written")]
    );
    assert_eq!(
        (entries(&c, "mesh").len(), entries(&c, "frame").len()),
        (1, 1)
    );
    let second = render(&c, &["--aov", "aov"]);
    assert_eq!(second.cache(), [pair("mesh", "hit"), pair("frame", "hit")]);
    for r in [&first, &second] {
        assert_eq!(r.sha(), fresh.sha());
        assert_eq!(r.json["counts"], fresh.json["counts"]);
        assert_eq!(r.json["objects"], fresh.json["objects"]);
        assert_eq!(r.json["warnings"], fresh.json["warnings"]);
    }
    // every output byte, the AOVs (triangle ids, depth, normals) included
    assert!(outputs() == fresh_files, "a hit wrote other bytes");
    assert_eq!(
        second.json["timings"]["bvh_build_s"].as_f64(),
        Some(0.0),
        "a hit builds no BVH"
    );
}

/// The input records a hit gives (the OBJ's SHA-256 kept in the entry, the MTL's hashed
/// again) are the ones a read gives: a reference folder's manifest, which hashes them, is
/// the same byte for byte.
#[test]
fn a_hit_records_the_inputs_a_read_records() {
    let c = case("inputs");
    std::fs::create_dir_all(c.dir.join("suite")).unwrap();
    for f in ["scene.toml", "ball.obj", "ball.mtl"] {
        std::fs::rename(c.dir.join(f), c.dir.join("suite").join(f)).unwrap();
    }
    let manifest = |out: &str, extra: &[&str]| {
        let r = std::process::Command::new(env!("CARGO_BIN_EXE_refshade"))
            .current_dir(&c.dir)
            .args(["references", "suite", "-o", out])
            .args(extra)
            .env("REFSHADE_CACHE_DIR", &c.cache)
            .env("REFSHADE_CACHE_MIN_TRIANGLES", "0")
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let m: Value =
            serde_json::from_slice(&std::fs::read(c.dir.join(out).join("manifest.json")).unwrap())
                .unwrap();
        m["scenes"].clone()
    };
    let fresh = manifest("fresh", &["--no-cache"]);
    let written = manifest("written", &[]);
    assert_eq!(entries(&c, "mesh").len(), 1);
    let hit = manifest("hit", &[]);
    assert_eq!(written, fresh);
    assert_eq!(hit, fresh);
    assert!(
        fresh.to_string().contains("ball.mtl"),
        "the manifest records the MTL: {fresh}"
    );
}

#[test]
fn every_change_of_what_an_entry_was_made_from_is_a_miss() {
    let c = case("miss");
    let base = render(&c, &[]);
    assert_eq!(
        base.cache(),
        [pair("mesh", "written"), pair("frame", "written")]
    );

    // the camera: the mesh is the same, the frame (view space) is not
    let moved = render(&c, &["--set", "camera.eye=[0.5,0.4,3.0]"]);
    assert_eq!(
        moved.cache(),
        [pair("mesh", "hit"), pair("frame", "written")]
    );
    assert_eq!(
        moved.sha(),
        render(&c, &["--no-cache", "--set", "camera.eye=[0.5,0.4,3.0]"]).sha()
    );

    // a normal option: a new mesh, and so a new frame
    let creased = render(&c, &["--set", "object.normals=faceted"]);
    assert_eq!(
        creased.cache(),
        [pair("mesh", "written"), pair("frame", "written")]
    );
    assert_ne!(creased.sha(), base.sha());

    // a transform
    let turned = render(&c, &["--set", "object.transform.rotate_deg=[0,30,0]"]);
    assert_eq!(
        turned.cache(),
        [pair("mesh", "hit"), pair("frame", "written")]
    );

    // the MTL (same OBJ): the mesh entry is stale and rebuilt, the frame key changes
    write_mtl(&c.dir, [0.9, 0.6, 0.1]);
    let recoloured = render(&c, &[]);
    assert_eq!(
        recoloured.cache()[0].1,
        "rebuilt",
        "{:?}",
        recoloured.cache()
    );
    assert!(
        recoloured.json["cache"][0]["why"]
            .as_str()
            .unwrap()
            .contains("ball.mtl")
    );
    assert_eq!(recoloured.sha(), render(&c, &["--no-cache"]).sha());
    assert_ne!(recoloured.sha(), base.sha());

    // the OBJ: one vertex moved
    let obj = std::fs::read_to_string(c.dir.join("ball.obj")).unwrap();
    let nudged = obj.replacen("v 0 1 0\n", "v 0 1.05 0\n", 1);
    assert_ne!(nudged, obj, "the pole vertex is written as `v 0 1 0`");
    std::fs::write(c.dir.join("ball.obj"), nudged).unwrap();
    let edited = render(&c, &[]);
    assert_eq!(
        edited.cache(),
        [pair("mesh", "written"), pair("frame", "written")]
    );
    assert_eq!(edited.sha(), render(&c, &["--no-cache"]).sha());

    // and back: the first entries are still there and still right
    std::fs::write(c.dir.join("ball.obj"), obj).unwrap();
    write_mtl(&c.dir, [0.8, 0.1, 0.1]);
    let again = render(&c, &[]);
    assert_eq!(again.cache()[1], pair("frame", "hit"));
    assert_eq!(again.sha(), base.sha());
}

#[test]
fn a_missing_mtl_that_appears_makes_the_entry_stale() {
    let c = case("absent");
    std::fs::remove_file(c.dir.join("ball.mtl")).unwrap();
    let bare = render(&c, &[]);
    assert!(
        bare.stderr().contains("does not exist"),
        "{}",
        bare.stderr()
    );
    let again = render(&c, &[]);
    assert_eq!(again.cache(), [pair("mesh", "hit"), pair("frame", "hit")]);
    assert!(
        again.stderr().contains("does not exist"),
        "a hit drops the warning"
    );
    write_mtl(&c.dir, [0.8, 0.1, 0.1]);
    let coloured = render(&c, &[]);
    assert_eq!(coloured.cache()[0].1, "rebuilt");
    assert_eq!(coloured.sha(), render(&c, &["--no-cache"]).sha());
}

/// A byte changed in the middle of each entry, an entry cut short, an entry replaced by
/// another file: each is seen, rebuilt, noted, and the image is the fresh one.
#[test]
fn a_damaged_entry_is_rebuilt_never_used() {
    let c = case("damage");
    let fresh = render(&c, &["--no-cache"]).sha();
    render(&c, &[]);
    let (mesh, frame) = (
        entries(&c, "mesh")[0].clone(),
        entries(&c, "frame")[0].clone(),
    );
    let damages: [(&str, &dyn Fn(&mut Vec<u8>)); 4] = [
        ("a flipped byte", &|b: &mut Vec<u8>| {
            let i = b.len() * 2 / 3;
            b[i] ^= 0x01;
        }),
        ("cut short", &|b: &mut Vec<u8>| b.truncate(b.len() - 100)),
        ("emptied", &|b: &mut Vec<u8>| b.clear()),
        ("another file", &|b: &mut Vec<u8>| {
            *b = b"P6\n1 1\n255\n\0\0\0".to_vec()
        }),
    ];
    for (what, damage) in damages {
        for entry in [&mesh, &frame] {
            let mut bytes = std::fs::read(entry).unwrap();
            damage(&mut bytes);
            std::fs::write(entry, &bytes).unwrap();
            let r = render(&c, &[]);
            let kind = if entry == &mesh { "mesh" } else { "frame" };
            let used = r.cache().into_iter().find(|(k, _)| k == kind).unwrap();
            assert_eq!(used.1, "rebuilt", "{what} {kind} entry: {:?}", r.cache());
            assert!(
                r.stderr().contains("was unusable"),
                "{what}: no note: {}",
                r.stderr()
            );
            assert_eq!(r.sha(), fresh, "{what} {kind} entry changed the image");
            let healed = render(&c, &[]);
            assert_eq!(
                healed.cache(),
                [pair("mesh", "hit"), pair("frame", "hit")],
                "{what}"
            );
        }
    }
}

#[test]
fn small_scenes_are_not_written_by_default() {
    let c = case("small");
    let r = render_with(&c, "scene.toml", &[], &[]);
    assert_eq!(r.cache(), [pair("mesh", "small"), pair("frame", "small")]);
    assert!(entries(&c, "mesh").is_empty() && entries(&c, "frame").is_empty());
}

#[test]
fn a_cache_that_cannot_be_written_costs_a_note_not_the_render() {
    let c = case("readonly");
    // the cache folder's path is a file: nothing can be created below it
    std::fs::write(&c.cache, "not a folder").unwrap();
    let fresh_sha = {
        let r = render(&c, &[]);
        assert_eq!(r.cache()[0].1, "write-failed", "{:?}", r.cache());
        assert!(
            r.stderr().contains("could not be written"),
            "{}",
            r.stderr()
        );
        r.sha()
    };
    assert_eq!(render(&c, &["--no-cache"]).sha(), fresh_sha);
    assert_eq!(std::fs::read_to_string(&c.cache).unwrap(), "not a folder");
}

#[test]
fn a_bad_cache_setting_is_an_error_that_names_it() {
    let c = case("env");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_refshade"))
        .current_dir(&c.dir)
        .args(["render", "scene.toml", "-o", "out.png"])
        .env("REFSHADE_CACHE_DIR", &c.cache)
        .env("REFSHADE_CACHE_MIN_TRIANGLES", "lots")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("REFSHADE_CACHE_MIN_TRIANGLES=lots"), "{err}");
    assert!(!c.dir.join("out.png").exists());
}

/// Entries over the size limit are evicted oldest first; the one just written stays.
#[test]
fn the_folder_is_kept_within_its_limit() {
    let c = case("evict");
    render(&c, &[]);
    let first_frame = entries(&c, "frame");
    let size: u64 = std::fs::read_dir(c.cache.join("v1"))
        .unwrap()
        .map(|e| e.unwrap().metadata().unwrap().len())
        .sum();
    // room for about one scene's two entries: the second camera evicts the first frame
    let limit = (size + size / 4).to_string();
    let env = [
        ("REFSHADE_CACHE_MIN_TRIANGLES", "0"),
        ("REFSHADE_CACHE_MAX_BYTES", limit.as_str()),
    ];
    std::thread::sleep(std::time::Duration::from_millis(20));
    let r = render_with(
        &c,
        "scene.toml",
        &["--set", "camera.eye=[0.5,0.4,3.0]"],
        &env,
    );
    assert_eq!(r.cache(), [pair("mesh", "hit"), pair("frame", "written")]);
    let frames = entries(&c, "frame");
    assert_eq!(frames.len(), 1, "{frames:?}");
    assert_ne!(
        frames, first_frame,
        "the old frame stayed, the new one went"
    );
    assert_eq!(
        entries(&c, "mesh").len(),
        1,
        "the mesh was used last: it stays"
    );
}

/// A bare mesh (an OBJ or a PLY given as the scene) has its frame cached too: its mesh is
/// read by the bare-mesh rules, and its key is its file's hash.
#[test]
fn a_bare_mesh_hits_the_frame_cache() {
    let c = case("bare");
    let run = |args: &[&str]| -> Run {
        let args = [args, &["--width", "80", "--height", "60"]].concat();
        render_with(
            &c,
            "ball.obj",
            &args,
            &[("REFSHADE_CACHE_MIN_TRIANGLES", "0")],
        )
    };
    let fresh = run(&["--no-cache"]);
    let first = run(&[]);
    let second = run(&[]);
    assert_eq!(first.cache(), [pair("frame", "written")]);
    assert_eq!(second.cache(), [pair("frame", "hit")]);
    assert_eq!(second.sha(), fresh.sha());
    // the file edited: another key
    let obj = std::fs::read_to_string(c.dir.join("ball.obj")).unwrap();
    std::fs::write(
        c.dir.join("ball.obj"),
        obj.replacen("v 0 1 0\n", "v 0 1.1 0\n", 1),
    )
    .unwrap();
    assert_eq!(run(&[]).cache(), [pair("frame", "written")]);
}

/// A render writes its images first and its frame entry after them (the image does not
/// wait for the cache), and its JSON record, written last, says the entry was written.
///
/// File times tick coarsely (a few ms on Linux), so the frame is large enough that tracing
/// and encoding it, which an entry written first would precede, take many ticks.
#[test]
fn the_frame_entry_is_written_after_the_images() {
    let c = case("after");
    let run = render(&c, &["--width", "1600", "--height", "1200"]);
    assert_eq!(
        run.cache(),
        [pair("mesh", "written"), pair("frame", "written")]
    );
    let modified = |p: &Path| std::fs::metadata(p).unwrap().modified().unwrap();
    let frame = entries(&c, "frame");
    assert_eq!(frame.len(), 1);
    for image in ["out.png", "out.exr"] {
        assert!(
            modified(&frame[0]) >= modified(&c.dir.join(image)),
            "the frame entry was written before {image}"
        );
    }
    assert!(modified(&c.dir.join("out.json")) >= modified(&frame[0]));
}
