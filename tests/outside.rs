//! Other renderers' images as they come: encodings, bit depths, PFM and HDR, alpha,
//! flipped rows; the measures without the test's AOVs; every bad input an error naming
//! the file.

use crate::common::refshade;
use std::path::Path;

use refshade::image::Image;
use refshade::metrics::flip::srgb_encode;

/// A specular icosphere on a grey-blue background: edges for the Mach measures, one
/// highlight, and a background that is not black (for alpha and the silhouette test).
fn scene_text() -> String {
    crate::common::icosphere_scene(160, 120, 2, 0.4, [0.1, 0.15, 0.2])
}

fn read_exr(path: &Path) -> Image {
    refshade::image::io::read_exr(path).unwrap().rgb().unwrap()
}

fn write_png8(path: &Path, im: &Image, encode: impl Fn(f32) -> f32, alpha: Option<&[u8]>) {
    let q = |v: f32| (encode(v.clamp(0.0, 1.0)) * 255.0).round() as u8;
    let (w, h) = (im.width, im.height);
    match alpha {
        None => {
            let raw: Vec<u8> = im.pixels.iter().flat_map(|p| p.map(q)).collect();
            image::RgbImage::from_raw(w, h, raw)
                .unwrap()
                .save(path)
                .unwrap();
        }
        Some(a) => {
            let raw: Vec<u8> = im
                .pixels
                .iter()
                .zip(a)
                .flat_map(|(p, &al)| [q(p[0]), q(p[1]), q(p[2]), al])
                .collect();
            image::RgbaImage::from_raw(w, h, raw)
                .unwrap()
                .save(path)
                .unwrap();
        }
    }
}

fn write_pfm(path: &Path, im: &Image, pixel: impl Fn(usize) -> [f32; 3]) {
    let mut b = format!("PF\n{} {}\n-1.0\n", im.width, im.height).into_bytes();
    let w = im.width as usize;
    for y in (0..im.height as usize).rev() {
        for x in 0..w {
            for v in pixel(y * w + x) {
                b.extend(v.to_le_bytes());
            }
        }
    }
    std::fs::write(path, b).unwrap();
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Renders the reference (with AOVs) and a Gouraud test (with AOVs) in `d`.
fn setup(d: &Path) {
    std::fs::write(d.join("s.toml"), scene_text()).unwrap();
    for args in [
        &["render", "s.toml", "--exr", "ref.exr", "--aov", "ref"][..],
        &[
            "raster",
            "s.toml",
            "--shading",
            "gouraud",
            "--exr",
            "g.exr",
            "--aov",
            "g",
        ],
    ] {
        let o = refshade(d, args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
}

fn compare_json(d: &Path, test: &str, extra: &[&str]) -> (serde_json::Value, String) {
    let mut args = vec![
        "compare",
        test,
        "ref.exr",
        "--ref-aov",
        "ref",
        "--json",
        "c.json",
    ];
    args.extend(extra);
    let o = refshade(d, &args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{args:?}: {err}");
    (json(&d.join("c.json")), err)
}

fn kink(j: &serde_json::Value) -> f64 {
    j["comparison"]["mach"]["geometric"]["excess"]["mean"]
        .as_f64()
        .unwrap()
}

fn band(j: &serde_json::Value) -> f64 {
    j["comparison"]["mach"]["perceptual"]["band"]["mean"]
        .as_f64()
        .unwrap()
}

fn rmse(j: &serde_json::Value) -> f64 {
    j["comparison"]["pixel"]["rmse"].as_f64().unwrap()
}

/// The reference, a Gouraud render `g.exr` and its comparison without AOVs (the figures
/// every other storage of the same image is held to).
fn baseline() -> (tempfile::TempDir, Image, serde_json::Value) {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    setup(d);
    let g = read_exr(&d.join("g.exr"));
    let (base, _) = compare_json(d, "g.exr", &[]);
    (t, g, base)
}

/// The float image without its AOVs: the reference's edges, an estimated specular term.
#[test]
fn a_float_image_without_aovs_gets_every_measure_labelled() {
    let (_t, _, base) = baseline();
    let c = &base["comparison"];
    assert_eq!(c["mach"]["edges"]["from"], "reference-aovs");
    assert_eq!(c["mach"]["edges"]["silhouette_mismatch_pixels"], 0);
    assert_eq!(c["specular"]["estimated"], true);
    assert_eq!(c["specular"]["source"], "estimate");
    assert_eq!(base["reading"]["test"]["format"], "exr");
    assert_eq!(
        base["reading"]["background"]["from"],
        "the reference's AOVs"
    );
    assert!(kink(&base) > 0.1, "{}", kink(&base));
    assert!(
        base["storage_floor"].is_null(),
        "float storage has no floor"
    );
}

/// 8-bit PNGs, sRGB and linear, read right and wrong.
#[test]
fn eight_bit_images_in_either_encoding_and_the_warnings() {
    let (t, g, base) = baseline();
    let d = t.path();
    // sRGB 8-bit PNG, read as sRGB: within an 8-bit rounding (sRGB's linear step at white
    // is 2.3/255, so RMSE rises by at most ~1/255); the band measure within 5%; the kink
    // measure's one-sided fits (3 pixels at 67 ppd) see the quantization: its floor, the
    // reference stored the same way, is reported, and a warning says when it dominates
    write_png8(&d.join("srgb.png"), &g, srgb_encode, None);
    let (j, err) = compare_json(d, "srgb.png", &["--test-encoding", "srgb"]);
    assert!(!err.contains("looks"), "{err}");
    assert_eq!(j["reading"]["test"]["encoding"], "srgb");
    assert_eq!(j["reading"]["test"]["bits"], 8);
    assert!((rmse(&j) - rmse(&base)).abs() < 1.0 / 255.0);
    assert!(
        (band(&j) - band(&base)).abs() < 0.05 * band(&base),
        "{}",
        band(&j)
    );
    let floor = &j["storage_floor"];
    assert_eq!(floor["stored_as"], "8-bit srgb");
    assert!(floor["mach_kink"].as_f64().unwrap() > 0.0);
    assert!(floor["mach_band"].as_f64().unwrap() < 0.1 * band(&base));
    if kink(&j) < 2.0 * floor["mach_kink"].as_f64().unwrap() {
        assert!(err.contains("storage floor"), "{err}");
    }
    assert!(
        base["storage_floor"].is_null(),
        "float storage has no floor"
    );
    let fit = &j["reading"]["encoding_fit"]["test"];
    assert!((fit["slope"].as_f64().unwrap() - 1.0).abs() < 0.1, "{fit}");
    // ... and read as linear by mistake: a warning naming the flag, the slope near 1/2.4
    let (j, err) = compare_json(d, "srgb.png", &[]);
    assert!(
        err.contains("srgb.png looks sRGB-encoded but is read as linear"),
        "{err}"
    );
    assert!(err.contains("--test-encoding srgb"), "{err}");
    assert_eq!(j["reading"]["encoding_fit"]["test"]["looks_wrong"], true);
    // a linear PNG read as sRGB: the other warning
    write_png8(&d.join("lin.png"), &g, |v| v, None);
    let (_, err) = compare_json(d, "lin.png", &["--test-encoding", "srgb"]);
    assert!(
        err.contains("lin.png looks linear but is read as srgb"),
        "{err}"
    );
    let (_, err) = compare_json(d, "lin.png", &[]);
    assert!(!err.contains("looks"), "{err}");
}

/// 16-bit PNG, PFM and HDR: the float figures, within what each storage loses.
#[test]
fn sixteen_bit_pfm_and_hdr_images_keep_the_float_figures() {
    let (t, g, base) = baseline();
    let d = t.path();
    let (w, h) = (g.width as usize, g.height as usize);
    // 16-bit PNG, linear: within a 16-bit rounding
    let raw: Vec<u16> = g
        .pixels
        .iter()
        .flat_map(|p| p.map(|v| (v.clamp(0.0, 1.0) * 65535.0).round() as u16))
        .collect();
    image::ImageBuffer::<image::Rgb<u16>, _>::from_raw(g.width, g.height, raw)
        .unwrap()
        .save(d.join("g16.png"))
        .unwrap();
    let (j, _) = compare_json(d, "g16.png", &[]);
    assert_eq!(j["reading"]["test"]["bits"], 16);
    assert!((rmse(&j) - rmse(&base)).abs() < 1e-4);
    eprintln!(
        "16-bit: kink {} vs {} (floor {}), band {} vs {}",
        kink(&j),
        kink(&base),
        j["storage_floor"]["mach_kink"],
        band(&j),
        band(&base)
    );
    // (measured 2026-12-17: both within 1e-5 relative)
    assert!((kink(&j) - kink(&base)).abs() < 0.01 * kink(&base));
    assert!((band(&j) - band(&base)).abs() < 0.01 * band(&base));

    // PFM (bottom row first by the format): the float figures exactly
    write_pfm(&d.join("g.pfm"), &g, |i| g.pixels[i]);
    let (j, _) = compare_json(d, "g.pfm", &[]);
    assert_eq!(j["reading"]["test"]["format"], "pfm");
    assert_eq!(j["comparison"]["pixel"], base["comparison"]["pixel"]);
    assert_eq!(j["comparison"]["mach"], base["comparison"]["mach"]);

    // Radiance HDR (RGBE: 8-bit mantissas, relative error ≤ 2^-8 per channel)
    let hdr: Vec<image::Rgb<f32>> = g.pixels.iter().map(|p| image::Rgb(*p)).collect();
    image::codecs::hdr::HdrEncoder::new(std::fs::File::create(d.join("g.hdr")).unwrap())
        .encode(&hdr, w, h)
        .unwrap();
    let (j, _) = compare_json(d, "g.hdr", &[]);
    assert_eq!(j["reading"]["test"]["format"], "hdr");
    assert!((rmse(&j) - rmse(&base)).abs() < 4e-3 * rmse(&base).max(0.1));
}

/// A bottom-up buffer with --flip-y, and alpha composited or ignored.
#[test]
fn flipped_rows_and_alpha() {
    let (t, g, base) = baseline();
    let d = t.path();
    let (w, h) = (g.width as usize, g.height as usize);
    // stored bottom row first (glReadPixels): --flip-y gives the figures back
    let flipped = Image {
        pixels: (0..w * h)
            .map(|i| g.pixels[(h - 1 - i / w) * w + i % w])
            .collect(),
        ..g.clone()
    };
    write_pfm(&d.join("up.pfm"), &g, |i| flipped.pixels[i]);
    let (j, _) = compare_json(d, "up.pfm", &["--flip-y"]);
    assert_eq!(j["reading"]["test"]["flipped"], true);
    assert_eq!(j["comparison"]["pixel"], base["comparison"]["pixel"]);

    // alpha: transparent where the reference sees background, composited over the scene's
    // background colour (found in the reference's AOVs); with --alpha ignore the black
    // under it is a silhouette mismatch at every background pixel
    let ra = refshade::image::io::read_aovs(&d.join("ref")).unwrap();
    let alpha: Vec<u8> = ra
        .triangle_id
        .iter()
        .map(|&t| if t == u32::MAX { 0 } else { 255 })
        .collect();
    let holes = Image {
        pixels: g
            .pixels
            .iter()
            .zip(&alpha)
            .map(|(p, &a)| if a == 0 { [0.0; 3] } else { *p })
            .collect(),
        ..g.clone()
    };
    write_png8(&d.join("rgba.png"), &holes, srgb_encode, Some(&alpha));
    let (j, _) = compare_json(d, "rgba.png", &["--test-encoding", "srgb"]);
    let a = &j["reading"]["test"]["alpha"];
    assert_eq!(a["mode"], "over");
    assert_eq!(a["premultiplied"], false);
    let background = alpha.iter().filter(|&&a| a == 0).count();
    assert_eq!(a["transparent_pixels"], background);
    assert_eq!(
        j["comparison"]["mach"]["edges"]["silhouette_mismatch_pixels"],
        0
    );
    assert!((rmse(&j) - rmse(&base)).abs() < 1.0 / 255.0);
    let (j, _) = compare_json(
        d,
        "rgba.png",
        &["--test-encoding", "srgb", "--alpha", "ignore"],
    );
    assert_eq!(
        j["comparison"]["mach"]["edges"]["silhouette_mismatch_pixels"],
        background
    );
}

/// Bad inputs: exit 2, a message naming the file, no output written.
#[test]
fn bad_outside_inputs_exit_2_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    setup(d);
    let g = read_exr(&d.join("g.exr"));
    // a crop, garbage, a NaN, a truncated PFM, another scene's AOVs of the same size
    let crop = Image {
        width: g.width - 1,
        pixels: g
            .pixels
            .iter()
            .enumerate()
            .filter(|(i, _)| (*i as u32 % g.width) != 0)
            .map(|(_, p)| *p)
            .collect(),
        ..g.clone()
    };
    write_png8(&d.join("crop.png"), &crop, |v| v, None);
    std::fs::write(d.join("junk.png"), b"this is not an image").unwrap();
    write_pfm(&d.join("nan.pfm"), &g, |i| {
        if i == 5 * g.width as usize + 7 {
            [0.5, f32::NAN, 0.5]
        } else {
            g.pixels[i]
        }
    });
    let mut cut = std::fs::read(d.join("nan.pfm")).unwrap();
    cut.truncate(cut.len() / 2);
    std::fs::write(d.join("cut.pfm"), cut).unwrap();
    std::fs::write(
        d.join("other.toml"),
        scene_text().replace("eye = [0.0, 0.0, 3.2]", "eye = [0.3, 0.0, 3.0]"),
    )
    .unwrap();
    let o = refshade(d, &["render", "other.toml", "--aov", "other"]);
    assert!(o.status.success());
    std::fs::write(
        d.join("big.toml"),
        scene_text().replace("width = 160", "width = 200"),
    )
    .unwrap();
    let o = refshade(d, &["render", "big.toml", "--aov", "big"]);
    assert!(o.status.success());
    for (args, names) in [
        (
            vec!["crop.png", "ref.exr"],
            vec!["crop.png", "159x120", "ref.exr", "160x120"],
        ),
        (vec!["junk.png", "ref.exr"], vec!["junk.png"]),
        (
            vec!["nan.pfm", "ref.exr"],
            vec!["nan.pfm", "non-finite", "(7, 5)"],
        ),
        (vec!["cut.pfm", "ref.exr"], vec!["cut.pfm", "bytes"]),
        (
            vec!["g.exr", "ref.exr", "--ref-aov", "other"],
            vec!["other", "do not belong to ref.exr"],
        ),
        (
            vec!["g.exr", "ref.exr", "--ref-aov", "big"],
            vec!["big", "200x120", "ref.exr"],
        ),
        (
            vec!["g.exr", "ref.exr", "--test-aov", "big"],
            vec!["big", "g.exr"],
        ),
        (
            vec!["g.exr", "ref.exr", "--background", "1,2"],
            vec!["--background"],
        ),
        (
            vec!["g.exr", "ref.exr", "--test-lambert", "g.exr"],
            vec!["--ref-aov"],
        ),
        (
            vec![
                "g.exr",
                "ref.exr",
                "--ref-aov",
                "ref",
                "--test-lambert",
                "crop.png",
            ],
            vec!["crop.png", "g.exr"],
        ),
    ] {
        let mut a = vec!["compare"];
        a.extend(&args);
        a.extend(["--json", "e.json", "--heatmap", "e.png"]);
        let o = refshade(d, &a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
        for n in names {
            assert!(err.contains(n), "{a:?}: {n:?} not in {err}");
        }
        assert!(
            !d.join("e.json").exists() && !d.join("e.png").exists(),
            "{a:?}"
        );
    }
}
