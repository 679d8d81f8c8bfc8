//! Every shell block of README.md and docs/*.md is run as written, by a test here or by
//! the one that owns it, or by `.ci/run` itself (each of its lines found there verbatim), or
//! is listed with the reason it cannot run on this machine. A block added to the docs and
//! not listed here fails the first test.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// How a block is held to what it says.
#[derive(Debug)]
enum How {
    /// Run by the test of this name (in this file or another).
    Test(&'static str),
    /// Each command line is a line of `.ci/run` (CI runs it on every stop).
    CiRun,
    /// Cannot run here, with the reason.
    NotRun(&'static str),
}

/// The blocks, by their file and first line.
const BLOCKS: &[(&str, &str, How)] = &[
    (
        "docs/cache.md",
        "export REFSHADE_CACHE_DIR=",
        How::Test("the_cache_recipe_runs_as_written"),
    ),
    ("README.md", "cargo run --release -- render", How::CiRun),
    (
        "docs/outside-renderers.md",
        "refshade render scene.toml --exr ref.exr --aov ref/",
        How::Test("the_compare_recipe_runs_as_written"),
    ),
    (
        "docs/outside-renderers.md",
        "PY=$HOME/.cache/refshade-peers/venv-gl/bin/python",
        How::NotRun(
            "it runs Mesa's llvmpipe through the peer set up outside the repository \
             (../shared/peers/gl), which the project's own tests must not need; the figures it \
             gave are in the doc",
        ),
    ),
    (
        "docs/outside-renderers.md",
        "refshade references scenes/ -o refs/",
        How::Test("the_reference_folder_recipe_runs_as_written"),
    ),
    (
        "docs/outside-renderers.md",
        "# Slurm: the array on a shared folder",
        How::Test("the_docs_slurm_recipe_runs_shards_refuses_a_failed_one_and_merges_its_rerun"),
    ),
    (
        "docs/outside-renderers.md",
        "sbatch --wait --cpus-per-task=4 \\",
        How::Test("the_docs_slurm_recipe_runs_shards_refuses_a_failed_one_and_merges_its_rerun"),
    ),
    (
        "docs/python.md",
        "pip install target/wheels/refshade-*.whl",
        How::CiRun,
    ),
    (
        "docs/python.md",
        "pip install \"maturin>=1.8,<2\"",
        How::CiRun,
    ),
    (
        "docs/robustness.md",
        "cargo install cargo-fuzz",
        How::NotRun(
            "the fuzzers need the nightly toolchain and run 600 s per target; their runs and \
             findings are recorded in the doc (fuzz_targets_named_by_the_docs_exist checks the \
             names)",
        ),
    ),
    (
        "docs/robustness.md",
        "cd fuzz && cargo +nightly fuzz run gltf corpus/gltf",
        How::NotRun("as the block above"),
    ),
];

/// The `sh`/`bash` blocks of a Markdown text.
fn sh_blocks(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("\n```sh\n").or_else(|| rest.find("\n```bash\n")) {
        let body = &rest[i..];
        let body = &body[body.find('\n').unwrap() + 1..];
        let body = &body[body.find('\n').unwrap() + 1..];
        let end = body.find("\n```").expect("a closed block");
        out.push(body[..end + 1].to_string());
        rest = &body[end + 4..];
    }
    out
}

fn docs() -> Vec<(String, String)> {
    let mut files = vec!["README.md".to_string()];
    let mut docs: Vec<String> = std::fs::read_dir(Path::new(ROOT).join("docs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".md"))
        .map(|n| format!("docs/{n}"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
        .into_iter()
        .flat_map(|f| {
            let text = std::fs::read_to_string(Path::new(ROOT).join(&f)).unwrap();
            sh_blocks(&text).into_iter().map(move |b| (f.clone(), b))
        })
        .collect()
}

/// The commands of a block: comment lines and trailing comments dropped, continuation
/// lines joined.
fn commands(block: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut pending = String::new();
    for line in block.lines() {
        let code = match line.find("  #") {
            Some(i) => &line[..i],
            None => line,
        };
        let code = code.trim_end();
        if code.trim_start().starts_with('#') || code.trim().is_empty() {
            continue;
        }
        if let Some(c) = code.strip_suffix('\\') {
            pending.push_str(c);
            continue;
        }
        pending.push_str(code);
        out.push(std::mem::take(&mut pending));
    }
    out
}

#[test]
fn every_shell_block_is_run_or_accounted_for() {
    let ci = std::fs::read_to_string(Path::new(ROOT).join(".ci/run")).unwrap();
    let tests: String = std::fs::read_dir(Path::new(ROOT).join("tests"))
        .unwrap()
        .map(|e| std::fs::read_to_string(e.unwrap().path()).unwrap_or_default())
        .collect();
    let found = docs();
    assert!(found.len() >= 10, "{found:?}");
    for (file, block) in &found {
        let first = block.lines().next().unwrap_or("");
        let Some((_, _, how)) = BLOCKS
            .iter()
            .find(|(f, start, _)| f == file && first.starts_with(start))
        else {
            panic!("{file}: a shell block not run by any test: {first:?}");
        };
        match how {
            How::Test(name) => assert!(
                tests.contains(&format!("fn {name}()")),
                "{file}: {first:?} names the test {name}, which does not exist"
            ),
            How::CiRun => {
                for c in commands(block) {
                    // `.ci/run` is CI itself
                    if c == ".ci/run" {
                        continue;
                    }
                    assert!(
                        ci.lines().any(|l| l.contains(&c)),
                        "{file}: {c:?} is not a line of .ci/run"
                    );
                }
            }
            How::NotRun(why) => assert!(!why.is_empty()),
        }
    }
    // every listed block still exists
    for (file, start, _) in BLOCKS {
        assert!(
            found
                .iter()
                .any(|(f, b)| f == file && b.lines().next().unwrap_or("").starts_with(start)),
            "{file}: no block starts with {start:?} any more"
        );
    }
}

/// A block's text run by `sh -e` in `dir`, with refshade on PATH.
fn run(dir: &Path, script: &str) -> Output {
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_refshade"));
    let path = format!(
        "{}:{}",
        bin.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = Command::new("sh")
        .arg("-ec")
        .arg(script)
        .current_dir(dir)
        .env("PATH", path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{script}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn block(file: &str, start: &str) -> String {
    docs()
        .into_iter()
        .find(|(f, b)| f == file && b.starts_with(start))
        .map(|(_, b)| b)
        .unwrap_or_else(|| panic!("{file}: no block starts with {start:?}"))
}

/// docs/cache.md's recipe on an OBJ scene: the first render writes both entries, the second
/// reads both, and the three PNGs are the same bytes.
#[test]
fn the_cache_recipe_runs_as_written() {
    let dir = tempfile::tempdir().unwrap();
    crate::cache::write_sphere(dir.path(), 48, 24);
    std::fs::write(dir.path().join("scene.toml"), crate::cache::SCENE).unwrap();
    run(
        dir.path(),
        &block("docs/cache.md", "export REFSHADE_CACHE_DIR="),
    );
    let outcomes = |f: &str| -> Vec<(String, String)> {
        let j: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join(f)).unwrap()).unwrap();
        j["cache"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| {
                (
                    e["kind"].as_str().unwrap().into(),
                    e["outcome"].as_str().unwrap().into(),
                )
            })
            .collect()
    };
    let pairs = |a: &str, b: &str| {
        vec![
            ("mesh".to_string(), a.to_string()),
            ("frame".into(), b.into()),
        ]
    };
    assert_eq!(outcomes("first.json"), pairs("written", "written"));
    assert_eq!(outcomes("second.json"), pairs("hit", "hit"));
    let png = |f: &str| std::fs::read(dir.path().join(f)).unwrap();
    assert!(png("first.png") == png("second.png") && png("second.png") == png("fresh.png"));
    assert!(dir.path().join("refshade-cache/v1").is_dir());
}

/// docs/outside-renderers.md's first recipe: a scene (the built-in one), another renderer's
/// sRGB PNG of it (refshade's raster, encoded by the sRGB curve here), then the block.
#[test]
fn the_compare_recipe_runs_as_written() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        Path::new(ROOT).join("scenes/default.toml"),
        dir.path().join("scene.toml"),
    )
    .unwrap();
    run(
        dir.path(),
        "refshade raster scene.toml --shading gouraud --exr theirs.exr",
    );
    let im = image::open(dir.path().join("theirs.exr"))
        .unwrap()
        .into_rgb32f();
    let encode = |c: f32| {
        let c = c.clamp(0.0, 1.0);
        let s = if c <= 0.0031308 {
            12.92 * c
        } else {
            1.055 * c.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round() as u8
    };
    let png = image::RgbImage::from_fn(im.width(), im.height(), |x, y| {
        image::Rgb(im.get_pixel(x, y).0.map(encode))
    });
    png.save(dir.path().join("theirs.png")).unwrap();
    run(
        dir.path(),
        &block(
            "docs/outside-renderers.md",
            "refshade render scene.toml --exr ref.exr",
        ),
    );
    let c: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("c.json")).unwrap()).unwrap();
    // the sRGB PNG decoded is the raster within 8-bit quantization: a small error
    let rmse = c["comparison"]["pixel"]["rmse"].as_f64().unwrap();
    assert!(rmse > 0.0 && rmse < 0.1, "{rmse}");
}

/// docs/outside-renderers.md's reference-folder recipe over this repository's `scenes/`: its
/// first command, then "your renderer" (here: each reference's EXR, as a renderer that
/// matches it would write; not the PNG, which is tone-mapped where a scene says
/// `tone = "normalize"`), a tolerance file made from that run, then its verify line.
#[test]
fn the_reference_folder_recipe_runs_as_written() {
    if !Path::new(ROOT).join("../shared/meshes").is_dir() {
        // scenes/shared reads ../shared/meshes (CI has it)
        assert_ne!(
            std::env::var("CI").as_deref(),
            Ok("true"),
            "CI has ../shared/meshes"
        );
        eprintln!("skipped: ../shared/meshes is not there");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    copy_dir(&Path::new(ROOT).join("scenes"), &dir.path().join("scenes"));
    let text = block("docs/outside-renderers.md", "refshade references scenes/");
    let (before, after) = text
        .split_once("# ... your renderer")
        .expect("the renderer's step");
    let after = &after[after.find('\n').unwrap() + 1..];
    relink_shared(dir.path());
    run(dir.path(), before);
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("refs/manifest.json")).unwrap())
            .unwrap();
    assert_eq!(manifest["complete"], true);
    let names: Vec<String> = manifest["scenes"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    assert!(names.len() >= 20, "{names:?}");
    for n in &names {
        let to = dir.path().join("renders").join(format!("{n}.exr"));
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(dir.path().join("refs").join(n).join("reference.exr"), &to).unwrap();
    }
    run(
        dir.path(),
        "refshade verify renders/ refs/ --write-tolerances tolerances.toml > /dev/null",
    );
    let out = run(dir.path(), after);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains(&format!("{} of {} scenes pass", names.len(), names.len())),
        "{text}"
    );
    assert!(dir.path().join("verify/index.html").is_file());
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// The copied `scenes/shared` scenes name `../../../shared/meshes/…`, relative to the
/// repository: in the copy they name the same meshes by absolute path (the only change made
/// to the suite).
fn relink_shared(dir: &Path) {
    let meshes = std::fs::canonicalize(Path::new(ROOT).join("../shared/meshes")).unwrap();
    let shared = dir.join("scenes/shared");
    if !shared.is_dir() {
        return;
    }
    for e in std::fs::read_dir(&shared).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let text = std::fs::read_to_string(&p).unwrap();
            let fixed = text.replace("../../../shared/meshes", &meshes.display().to_string());
            std::fs::write(&p, fixed).unwrap();
        }
    }
}

/// The fuzz targets and the seed script the robustness doc's blocks name exist.
#[test]
fn fuzz_targets_named_by_the_docs_exist() {
    let text = std::fs::read_to_string(Path::new(ROOT).join("docs/robustness.md")).unwrap();
    let mut named = 0;
    for c in sh_blocks(&text).iter().flat_map(|b| commands(b)) {
        if let Some(rest) = c.split("fuzz run ").nth(1) {
            let target = rest.split_whitespace().next().unwrap();
            assert!(
                Path::new(ROOT)
                    .join(format!("fuzz/fuzz_targets/{target}.rs"))
                    .is_file(),
                "{c}"
            );
            named += 1;
        }
        if c.starts_with("bash ") {
            assert!(Path::new(ROOT).join(&c[5..]).is_file(), "{c}");
        }
    }
    assert!(named >= 4, "{named}");
}
