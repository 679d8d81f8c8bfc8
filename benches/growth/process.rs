//! The whole process as a user runs it (issue 35, item 4): `refshade render` on an icosphere
//! OBJ of 20,480 to 20,971,520 triangles, one cold process per run, timed from spawn to exit
//! (the PNG is written before the exit), with the run's own `load_s`, `bvh_build_s` and
//! `render_s` (its `--json`), and its peak resident memory (`wait4`'s `ru_maxrss`, on Unix).
//!
//! Per mesh and repetition, three processes in turn: `--no-cache`; the first render into an
//! emptied cache (it writes the mesh and frame entries); the second (a cache hit). The
//! medians of 3 (5 below a million triangles) are reported.
//!
//! The OBJ is written by `obj::write_source` (positions only, shortest round-trip digits) into
//! a temporary folder, so each run reads it from the page cache, as a user's second look at
//! a file does; a first read from a disk adds the disk's time, which is not ours to measure.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use refshade::geometry::Shape;
use refshade::geometry::obj::write_source;

/// One process's figures (seconds, and bytes of peak resident memory when known).
#[derive(Clone, Copy, Default)]
pub struct Run {
    pub wall: f64,
    pub load: f64,
    pub bvh: f64,
    pub render: f64,
    pub peak: Option<f64>,
}

/// The three ways a user meets a mesh.
#[derive(Clone, Copy, PartialEq)]
pub enum Mode {
    NoCache,
    FirstWrite,
    Hit,
}

/// The scene: the growth bench's camera, light and material on the OBJ at `mesh`.
fn scene_text(mesh: &Path) -> String {
    format!(
        "[render]\nwidth = 1920\nheight = 1080\nmodel = \"phong\"\n\
         [camera]\neye = [0.0, 0.0, 3.0]\nfov_y_deg = 45.0\n\
         [ambient]\nintensity = [0.1, 0.1, 0.1]\n\
         [[light]]\nkind = \"point\"\nposition = [3.0, 4.0, 5.0]\nintensity = [1.0, 1.0, 1.0]\n\
         [[object]]\nmesh = {:?}\nnormals = \"smooth\"\nweighting = \"uniform\"\nweld = true\n\
         [object.material]\nka = [0.2, 0.2, 0.2]\nkd = [0.5, 0.6, 0.7]\nks = [0.5, 0.5, 0.5]\nn = 32.0\n",
        mesh.display().to_string()
    )
}

/// Writes the icosphere of `subdivisions` as OBJ and its scene into `dir`: (scene,
/// triangles, the OBJ's bytes).
pub fn write_case(dir: &Path, subdivisions: u32) -> (PathBuf, usize, usize) {
    let mut mesh = Shape::Icosphere {
        radius: 1.0,
        subdivisions,
    }
    .mesh();
    mesh.normals = None;
    let n = mesh.triangles.len();
    let obj = dir.join(format!("icosphere-{subdivisions}.obj"));
    let text = write_source(&mesh, "growth bench icosphere");
    drop(mesh);
    std::fs::write(&obj, &text).expect("write the OBJ");
    let scene = dir.join(format!("icosphere-{subdivisions}.toml"));
    std::fs::write(&scene, scene_text(&obj)).expect("write the scene");
    (scene, n, text.len())
}

/// Waits for `child`: (exited with 0, peak resident bytes where the platform says).
#[cfg(unix)]
fn wait_with_peak(child: std::process::Child) -> (bool, Option<f64>) {
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: rusage is plain data, and wait4 reaps our own child, which std has not waited for
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4: {}", std::io::Error::last_os_error());
    // Linux gives kibibytes, macOS bytes
    let unit = if cfg!(target_os = "macos") {
        1.0
    } else {
        1024.0
    };
    let ok = libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0;
    (ok, Some(usage.ru_maxrss as f64 * unit))
}

#[cfg(not(unix))]
fn wait_with_peak(mut child: std::process::Child) -> (bool, Option<f64>) {
    (child.wait().map(|s| s.success()).unwrap_or(false), None)
}

/// Runs `refshade render` on `scene` once in `mode`, with `cache` as its cache folder.
pub fn run(scene: &Path, work: &Path, cache: &Path, mode: Mode) -> Run {
    if mode == Mode::FirstWrite {
        let _ = std::fs::remove_dir_all(cache);
    }
    let (png, json, log) = (
        work.join("out.png"),
        work.join("out.json"),
        work.join("stderr.txt"),
    );
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_refshade"));
    cmd.arg("render")
        .arg(scene)
        .arg("-o")
        .arg(&png)
        .arg("--json")
        .arg(&json)
        // every size goes through the cache, so that its growth is measured from the start
        .env("REFSHADE_CACHE_DIR", cache)
        .env("REFSHADE_CACHE_MIN_TRIANGLES", "0")
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).expect("stderr file"));
    if mode == Mode::NoCache {
        cmd.arg("--no-cache");
    }
    let t = Instant::now();
    let child = cmd.spawn().expect("spawn refshade");
    let (ok, peak) = wait_with_peak(child);
    let wall = t.elapsed().as_secs_f64();
    assert!(
        ok,
        "refshade render {} failed: {}",
        scene.display(),
        std::fs::read_to_string(&log).unwrap_or_default()
    );
    let record: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&json).expect("the JSON record")).expect("JSON");
    let outcomes: Vec<&str> = record["cache"]
        .as_array()
        .map(|a| a.iter().filter_map(|e| e["outcome"].as_str()).collect())
        .unwrap_or_default();
    let expected = match mode {
        Mode::NoCache => None,
        Mode::FirstWrite => Some("written"),
        Mode::Hit => Some("hit"),
    };
    // a measurement of the wrong path would be a wrong figure: the record says which it took
    match expected {
        None => assert!(
            outcomes.is_empty(),
            "--no-cache used the cache: {outcomes:?}"
        ),
        Some(o) => assert!(
            !outcomes.is_empty() && outcomes.iter().all(|x| *x == o),
            "expected every entry {o}, got {outcomes:?}"
        ),
    }
    let t = &record["timings"];
    let f = |k: &str| t[k].as_f64().unwrap_or_else(|| panic!("timings.{k}"));
    Run {
        wall,
        load: f("load_s"),
        bvh: f("bvh_build_s"),
        render: f("render_s"),
        peak,
    }
}

/// Per field, the median over `runs`.
pub fn median(runs: &[Run]) -> Run {
    let m = |g: &dyn Fn(&Run) -> f64| {
        let mut v: Vec<f64> = runs.iter().map(g).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    Run {
        wall: m(&|r| r.wall),
        load: m(&|r| r.load),
        bvh: m(&|r| r.bvh),
        render: m(&|r| r.render),
        peak: runs[0].peak.map(|_| m(&|r| r.peak.unwrap_or(0.0))),
    }
}
