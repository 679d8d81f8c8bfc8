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
