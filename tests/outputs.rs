//! Outputs that respect what is at their path: a device or FIFO written into (never
//! replaced), a symbolic link followed (its target replaced, the link kept), `-` as stdout,
//! a name whose extension says another format refused, and no temporaries left behind by
//! SIGINT or SIGTERM at any moment of a large write.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::refshade;

fn scene(d: &Path, w: u32) {
    std::fs::write(
        d.join("s.toml"),
        crate::common::icosphere_scene(w, w * 3 / 4, 3, 0.5, [0.1; 3]),
    )
    .unwrap();
}

fn is_png(b: &[u8]) -> bool {
    b.starts_with(b"\x89PNG\r\n\x1a\n")
}

#[test]
fn a_name_whose_extension_says_another_format_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    scene(d, 32);
    for (args, needle) in [
        (
            vec!["-o", "x.exr"],
            "-o writes PNG, but the name says .exr: name it .png (--exr writes EXR)",
        ),
        (
            vec!["--exr", "x.png"],
            "--exr writes EXR, but the name says .png",
        ),
        (
            vec!["--json", "x.toml"],
            "--json writes JSON, but the name says .toml",
        ),
    ] {
        let mut a = vec!["render", "s.toml"];
        a.extend(&args);
        let out = refshade(d, &a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(needle), "{needle:?} not in {err}");
        assert!(!d.join(args[1]).exists());
    }
    // no extension, or one naming no format: as given
    let out = refshade(d, &["render", "s.toml", "-o", "picture"]);
    assert!(out.status.success());
    assert!(is_png(&std::fs::read(d.join("picture")).unwrap()));
}

#[test]
fn dash_is_stdout() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    scene(d, 32);
    let out = refshade(d, &["render", "s.toml", "-o", "x.png", "--json", "-"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    assert!(j["image_sha256"].is_string());
    assert!(!d.join("-").exists(), "no file named -");
    let out = refshade(d, &["render", "s.toml", "-o", "-"]);
    assert!(out.status.success());
    assert!(is_png(&out.stdout));
    assert!(!d.join("-").exists());
}

#[cfg(unix)]
#[test]
fn devices_and_fifos_are_written_into_and_links_followed() {
    use std::os::unix::fs::FileTypeExt as _;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    scene(d, 32);
    // /dev/null stays the device (as root, renaming over it would replace it)
    let out = refshade(d, &["render", "s.toml", "-o", "/dev/null"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m = std::fs::metadata("/dev/null").unwrap();
    assert!(
        m.file_type().is_char_device(),
        "/dev/null is still a device"
    );
    // a FIFO: a reader gets the PNG; the FIFO stays a FIFO
    let fifo = d.join("pipe.png");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(fifo).unwrap())
    };
    let out = refshade(d, &["render", "s.toml", "-o", "pipe.png"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(is_png(&reader.join().unwrap()));
    assert!(
        std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo()
    );
    // a symbolic link: the target is replaced, the link kept
    std::fs::create_dir(d.join("real")).unwrap();
    std::fs::write(d.join("real/t.png"), b"old").unwrap();
    std::os::unix::fs::symlink("real/t.png", d.join("link.png")).unwrap();
    let out = refshade(d, &["render", "s.toml", "-o", "link.png"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        std::fs::symlink_metadata(d.join("link.png"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(is_png(&std::fs::read(d.join("real/t.png")).unwrap()));
    let stray: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .chain(std::fs::read_dir(d.join("real")).unwrap())
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains("refshade-tmp"))
        .collect();
    assert!(stray.is_empty(), "{stray:?}");
}

/// The temporaries in `d` (and its `aov/`).
fn temporaries(d: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for dir in [d.to_path_buf(), d.join("aov")] {
        if let Ok(r) = std::fs::read_dir(dir) {
            for e in r.flatten() {
                let n = e.file_name().to_string_lossy().into_owned();
                if n.contains("refshade-tmp") {
                    out.push(n);
                }
            }
        }
    }
    out
}

/// A large `render --aov --exr` signalled at several moments of its write (as soon as the
/// first temporary appears, and later): it exits 130 or 143 and leaves no temporary.
#[cfg(unix)]
#[test]
fn a_signal_during_the_write_leaves_no_temporaries() {
    let bin = env!("CARGO_BIN_EXE_refshade");
    for (k, (sig, code)) in [("-TERM", 143), ("-INT", 130), ("-TERM", 143), ("-INT", 130)]
        .into_iter()
        .enumerate()
    {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        scene(d, 1600);
        let mut child = Command::new(bin)
            .current_dir(d)
            .args([
                "render",
                "s.toml",
                "-o",
                "x.png",
                "--exr",
                "x.exr",
                "--aov",
                "aov",
                "--threads",
                "2",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // wait for the write to start, then a little more the later the run
        let t = Instant::now();
        while temporaries(d).is_empty() {
            if child.try_wait().unwrap().is_some() || t.elapsed() > Duration::from_secs(120) {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        std::thread::sleep(Duration::from_millis(15 * k as u64));
        let seen = temporaries(d).len();
        let _ = Command::new("kill")
            .args([sig, &child.id().to_string()])
            .status();
        let out = child.wait_with_output().unwrap();
        let left = temporaries(d);
        assert!(left.is_empty(), "moment {k}: {left:?} left behind");
        if out.status.code() != Some(0) {
            assert_eq!(out.status.code(), Some(code), "moment {k}");
        }
        // a signal that came in time found temporaries to remove
        if k == 0 {
            assert!(seen > 0, "the write was caught under way");
            assert_eq!(out.status.code(), Some(code));
        }
    }
}
