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

/// The colour tags of refshade's PNGs, read by a real viewer: headless Chromium shows a
/// linear PNG's stored 128 (light 0.5) as sRGB 188 — what 0.5 looks like — because of its
/// `gAMA` 1.0/`cICP` tag (an untagged copy of the same bytes shows 128: the tag is what does
/// it), and `--png-encoding srgb`'s stored 188 as 188. The chunks are checked as written,
/// and the preview's bytes are `round(255·OETF(0.5))` = 188.
#[test]
fn png_colour_tags_make_a_browser_show_linear_light_as_light() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let base = [
        "render",
        "--width",
        "64",
        "--height",
        "48",
        "--set",
        "render.background=[0.5,0.5,0.5]",
    ];
    for (name, enc) in [("lin.png", "linear"), ("srgb.png", "srgb")] {
        let mut a = base.to_vec();
        a.extend(["-o", name, "--png-encoding", enc]);
        let o = refshade(p, &a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    // the chunks as written, in order (a decoder may drop gAMA when cICP is there: cICP
    // takes precedence, PNG third edition 11.3.2.6)
    let chunks = |name: &str| {
        let b = std::fs::read(p.join(name)).unwrap();
        let (mut pos, mut out) = (8, Vec::new());
        while pos + 8 <= b.len() {
            let n = u32::from_be_bytes(b[pos..pos + 4].try_into().unwrap()) as usize;
            let kind = String::from_utf8_lossy(&b[pos + 4..pos + 8]).to_string();
            out.push((kind, b[pos + 8..pos + 8 + n].to_vec()));
            pos += 12 + n;
        }
        out
    };
    let find = |c: &[(String, Vec<u8>)], k: &str| {
        c.iter()
            .position(|(n, _)| n == k)
            .map(|i| (i, c[i].1.clone()))
    };
    let lin = chunks("lin.png");
    let idat = find(&lin, "IDAT").unwrap().0;
    let (g, gama) = find(&lin, "gAMA").expect("gAMA");
    assert_eq!(gama, 100_000u32.to_be_bytes(), "gAMA 1.0");
    let (c, cicp) = find(&lin, "cICP").expect("cICP");
    assert_eq!(
        cicp,
        [1, 8, 0, 1],
        "BT.709 primaries, linear, RGB, full range"
    );
    assert!(find(&lin, "cHRM").is_some() && find(&lin, "sRGB").is_none());
    assert!(g < idat && c < idat, "tags before the image data");
    let srgb = chunks("srgb.png");
    assert_eq!(
        find(&srgb, "sRGB").expect("sRGB").1,
        [0],
        "perceptual intent"
    );
    assert_eq!(find(&srgb, "cICP").expect("cICP").1, [1, 13, 0, 1]);
    let corner = |name: &str| {
        image::open(p.join(name))
            .unwrap()
            .to_rgb8()
            .get_pixel(0, 0)
            .0
    };
    assert_eq!(corner("lin.png"), [128; 3]);
    assert_eq!(corner("srgb.png"), [188; 3]);
    // the same bytes without a tag (the image crate writes none)
    image::open(p.join("lin.png"))
        .unwrap()
        .to_rgb8()
        .save(p.join("untagged.png"))
        .unwrap();
    let names = ["lin", "srgb", "untagged"];
    let imgs: String = names
        .iter()
        .enumerate()
        .map(|(i, n)| {
            format!(
                "<img src='{n}.png' style='position:absolute;left:{}px;top:0'>",
                i * 64
            )
        })
        .collect();
    std::fs::write(
        p.join("page.html"),
        format!("<html><body style='margin:0;background:#000'>{imgs}</body></html>"),
    )
    .unwrap();
    let shot = p.join("shot.png");
    let o = crate::common::headless(
        p,
        &[
            format!("--screenshot={}", shot.display()),
            "--window-size=192,48".into(),
        ],
        &p.join("page.html"),
    );
    assert!(shot.is_file(), "{}", String::from_utf8_lossy(&o.stderr));
    let shot = image::open(&shot).unwrap().to_rgb8();
    let shown: Vec<u8> = (0..3).map(|i| shot.get_pixel(i * 64 + 1, 1).0[0]).collect();
    // Chromium's colour conversion rounds through its own tables: within one step of 188
    for (n, v) in names.iter().zip(&shown).take(2) {
        assert!(
            v.abs_diff(188) <= 1,
            "{n}.png shown as {v}, not 188: {shown:?}"
        );
    }
    assert_eq!(shown[2], 128, "the untagged copy: {shown:?}");
}
