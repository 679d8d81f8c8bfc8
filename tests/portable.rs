//! Reproducible references: a portable build (`-C target-cpu=x86-64`, no AVX, no FMA in our
//! code) renders every scene in `scenes/` to the same bits as the native build the tests
//! run (`-C target-cpu=native`, `.cargo/config.toml`). `.ci/run` builds the portable binary
//! and names it in `$REFSHADE_PORTABLE_BIN`; without it the test is skipped with the reason,
//! and under `CI=true` it fails, so CI cannot pass by skipping it.

use crate::common::refshade;

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn a_portable_build_renders_the_same_bits_as_the_native_one() {
    let Some(portable) = std::env::var_os("REFSHADE_PORTABLE_BIN") else {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!(
                "CI=true and REFSHADE_PORTABLE_BIN is not set (.ci/run builds the portable binary)"
            );
        }
        eprintln!(
            "skipped: set REFSHADE_PORTABLE_BIN to a build with RUSTFLAGS='-C target-cpu=x86-64' (.ci/run does)"
        );
        return;
    };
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
            let mut native = args.clone();
            native.extend(["--json", "native.json"]);
            let o = refshade(d, &native);
            assert!(
                o.status.success(),
                "{native:?}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            let mut port = args.clone();
            port.extend(["--json", "portable.json"]);
            let o = std::process::Command::new(&portable)
                .current_dir(d)
                .args(&port)
                .output()
                .expect("the portable binary runs");
            assert!(
                o.status.success(),
                "{port:?}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            let (a, b) = (json(&d.join("native.json")), json(&d.join("portable.json")));
            assert_eq!(
                a["image_sha256"], b["image_sha256"],
                "{args:?}: the portable and native builds differ"
            );
            compared += 1;
        }
    }
    eprintln!("{compared} renders bit-identical between the portable and native builds");
    assert!(
        scenes.len() >= 28 && compared == 5 * scenes.len(),
        "{} scenes",
        scenes.len()
    );
}
