//! Reproducible references across builds and CPUs. The binary under test is the default
//! release build: the architecture's baseline, with its AVX2 loops chosen at run time
//! (src/simd.rs). Every scene in `scenes/` renders to the same bits
//! - through its wide path and, forced by `REFSHADE_SIMD=baseline`, its baseline path (the
//!   two a user gets on a CPU with and without AVX2);
//! - and by a build for the building CPU alone (`-C target-cpu=native`: AVX2, FMA and
//!   whatever else the CPU has, in every loop), which `.ci/run` builds and names in
//!   `$REFSHADE_NATIVE_BIN`; without it that half is skipped with the reason, and under
//!   `CI=true` it fails, so CI cannot pass by skipping it.

use crate::common::refshade;

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// The image checksum of a run of `bin` (with `env` set) in `dir`.
fn checksum(
    dir: &std::path::Path,
    bin: &std::ffi::OsStr,
    env: &[(&str, &str)],
    args: &[&str],
) -> serde_json::Value {
    let mut args: Vec<&str> = args.to_vec();
    args.extend(["--json", "run.json"]);
    let o = std::process::Command::new(bin)
        .current_dir(dir)
        .args(&args)
        .envs(env.iter().copied())
        .output()
        .expect("the binary runs");
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    json(&dir.join("run.json"))["image_sha256"].clone()
}

#[test]
fn every_build_and_path_renders_the_same_bits() {
    let native = std::env::var_os("REFSHADE_NATIVE_BIN");
    if native.is_none() {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("CI=true and REFSHADE_NATIVE_BIN is not set (.ci/run builds the native binary)");
        }
        eprintln!(
            "the native half skipped: set REFSHADE_NATIVE_BIN to a build with RUSTFLAGS='-C target-cpu=native' (.ci/run does)"
        );
    }
    let ours = std::ffi::OsString::from(env!("CARGO_BIN_EXE_refshade"));
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    let (mut compared, scenes) = (0, crate::common::loadable_scene_files());
    for scene in &scenes {
        let s = scene.display().to_string();
        for args in [
            vec!["render", s.as_str()],
            vec!["render", s.as_str(), "--precision", "f32"],
            vec!["raster", s.as_str(), "--shading", "flat"],
            vec!["raster", s.as_str(), "--shading", "gouraud"],
            vec!["raster", s.as_str(), "--shading", "phong"],
        ] {
            let wide = checksum(d, &ours, &[], &args);
            let baseline = checksum(d, &ours, &[("REFSHADE_SIMD", "baseline")], &args);
            assert_eq!(
                wide, baseline,
                "{args:?}: the wide and baseline paths differ"
            );
            if let Some(native) = &native {
                let n = checksum(d, native, &[], &args);
                assert_eq!(wide, n, "{args:?}: the default and native builds differ");
            }
            compared += 1;
        }
    }
    eprintln!("{compared} renders bit-identical on both paths and (where built) the native build");
    assert!(
        scenes.len() >= 28 && compared == 5 * scenes.len(),
        "{} scenes",
        scenes.len()
    );
    // the path the wide runs took is the one this machine has (the test would prove nothing
    // on a CPU without AVX2, where both runs are the baseline)
    let o = refshade(
        d,
        &[
            "render", "--width", "8", "--height", "8", "-o", "x.png", "--json", "x.json",
        ],
    );
    assert!(o.status.success());
    let simd = json(&d.join("x.json"))["simd"].clone();
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        assert_eq!(simd, "avx2");
    }
    assert!(simd == "avx2" || simd == "baseline", "{simd}");
}

/// A run of the Windows build under Wine in `dir`; a death of the Wine loader by a Linux
/// signal (Wine's own crash: a crash of refshade's code is a Windows exception code, which
/// fails here), or a silent exit 1 (nothing on stderr: refshade's every error prints one;
/// seen once from the loader on a loaded machine, 2026-12-24), is retried once, said on
/// stderr.
fn under_wine(dir: &std::path::Path, runner: &str, exe: &std::ffi::OsStr, args: &[&str]) {
    for attempt in 0..2 {
        let o = std::process::Command::new(runner)
            .current_dir(dir)
            .arg(exe)
            .args(args)
            .env("WINEDEBUG", "-all")
            .output()
            .expect("the Wine loader runs");
        if o.status.success() {
            return;
        }
        #[cfg(unix)]
        if attempt == 0 && std::os::unix::process::ExitStatusExt::signal(&o.status).is_some() {
            eprintln!(
                "{args:?}: the Wine loader died of {:?}; once more",
                o.status
            );
            continue;
        }
        if attempt == 0 && o.status.code() == Some(1) && o.stderr.is_empty() {
            eprintln!("{args:?}: exit 1 with nothing on stderr (not refshade's); once more");
            continue;
        }
        panic!(
            "{args:?} under {runner}: {:?}\n{}",
            o.status,
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

/// The Windows build (x86_64-pc-windows-gnu, cross-built by `.ci/run` and named in
/// `$REFSHADE_WINDOWS_BIN`, run by `$REFSHADE_WINDOWS_RUNNER`, Wine) against this build:
/// - README's default render: the same PNG, byte for byte;
/// - every scene's f64 reference: the same image bits;
/// - every scene's f32 reference and Phong raster: within 2⁻²⁰ per channel (8 ulp at 1.0).
///   Their `powf`/`expf`/`logf` come from mingw-w64's C library, not glibc: neither is
///   correctly rounded (glibc's within 1 ulp), so the last bit may differ (measured: at most
///   1.19e-7, on a few pixels per scene); 2⁻²⁰ is 1/4000 of an 8-bit step, invisible in
///   any PNG.
#[test]
fn the_windows_build_renders_the_same_references_under_wine() {
    let Some(exe) = std::env::var_os("REFSHADE_WINDOWS_BIN") else {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("CI=true and REFSHADE_WINDOWS_BIN is not set (.ci/run cross-builds it)");
        }
        eprintln!("skipped: set REFSHADE_WINDOWS_BIN to the Windows build (.ci/run does)");
        return;
    };
    let runner = std::env::var("REFSHADE_WINDOWS_RUNNER").unwrap_or_else(|_| "wine64".into());
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    under_wine(d, &runner, &exe, &["render", "-o", "win.png"]);
    assert!(refshade(d, &["render", "-o", "linux.png"]).status.success());
    assert!(
        std::fs::read(d.join("win.png")).unwrap() == std::fs::read(d.join("linux.png")).unwrap(),
        "the default render's PNG differs between Windows and Linux"
    );
    let ours = std::ffi::OsString::from(env!("CARGO_BIN_EXE_refshade"));
    let scenes = crate::common::loadable_scene_files();
    let mut close = 0;
    for scene in &scenes {
        // Wine's drive Z: is the Linux root
        let win_scene = format!("Z:{}", scene.display());
        let s = scene.display().to_string();
        let mut args = vec!["render", win_scene.as_str(), "--json", "run.json"];
        under_wine(d, &runner, &exe, &args);
        let win = json(&d.join("run.json"))["image_sha256"].clone();
        args[1] = s.as_str();
        assert_eq!(
            win,
            checksum(d, &ours, &[], &args[..2]),
            "{s}: the f64 reference differs between Windows and Linux"
        );
        for mode in [
            ["render", "--precision", "f32"],
            ["raster", "--shading", "phong"],
        ] {
            let mut a = vec![mode[0], win_scene.as_str(), mode[1], mode[2]];
            a.extend(["-o", "w.png", "--exr", "w.exr"]);
            under_wine(d, &runner, &exe, &a);
            a[1] = s.as_str();
            a[5] = "l.png";
            a[7] = "l.exr";
            assert!(refshade(d, &a).status.success(), "{a:?}");
            let o = refshade(d, &["compare", "w.exr", "l.exr", "--json", "c.json"]);
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let max = json(&d.join("c.json"))["comparison"]["pixel"]["max_abs"]
                .as_f64()
                .unwrap();
            assert!(
                max <= (2.0f64).powi(-20),
                "{a:?}: Windows and Linux differ by {max:e}"
            );
            close += 1;
        }
    }
    eprintln!(
        "{} scenes: f64 references bit-identical, {close} f32 renders within 2^-20",
        scenes.len()
    );
    assert!(scenes.len() >= 28);
}
