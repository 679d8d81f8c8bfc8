//! A suite of scenes: the scene files named (folders searched), each scene's name from the
//! suite's layout, and the portable paths a manifest stores.
//!
//! **Names.** A scene found in a folder `F` given on the command line is named by its path
//! relative to `F`, without the extension, with `/` between folders: `F/lights/spot.toml`
//! is `lights/spot`. A scene file named directly is named by its stem. Two scenes with one
//! name, or names that differ only in case (one folder on macOS and Windows), are an error
//! naming both.
//!
//! **Paths.** A manifest stores every path relative to its own folder, with `/` between
//! components, so a suite and its references can move together, be checked out elsewhere
//! or be used from another working directory; nothing absolute of the machine is written.

use std::path::{Component, Path, PathBuf};

use super::{GoldenError, gerr};

/// One scene of a suite.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SuiteScene {
    /// Its name (`lights/spot`).
    pub name: String,
    /// Its file, as found (the argument joined with the path below it).
    pub path: PathBuf,
}

/// The scene files `args` name, with their names: files as given, folders searched
/// recursively for `*.toml` (sorted by name). Refuses an argument that is neither, two
/// scenes with one name (or names equal but for case), and a name that would put a scene's
/// folder inside another's `aov/`.
pub fn scenes(args: &[PathBuf]) -> Result<Vec<SuiteScene>, GoldenError> {
    let mut out = Vec::new();
    for a in args {
        if a.is_dir() {
            for rel in toml_files_below(a)? {
                let name = rel.trim_end_matches(".toml").to_string();
                out.push(SuiteScene {
                    path: a.join(&rel),
                    name,
                });
            }
        } else if a.is_file() {
            let name = a
                .file_stem()
                .and_then(|s| s.to_str())
                .ok_or_else(|| {
                    gerr(format!(
                        "{}: no file name to name the scene by",
                        a.display()
                    ))
                })?
                .to_string();
            out.push(SuiteScene {
                name,
                path: a.clone(),
            });
        } else {
            return Err(gerr(format!(
                "{}: no such scene file or folder",
                a.display()
            )));
        }
    }
    check_names(&out)?;
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

/// The `*.toml` files below `dir`, as `/`-separated paths relative to it.
fn toml_files_below(dir: &Path) -> Result<Vec<String>, GoldenError> {
    let mut found = Vec::new();
    for rel in files_below(dir)? {
        if rel.ends_with(".toml") {
            found.push(rel);
        }
    }
    Ok(found)
}

/// Every regular file below `dir` (not hidden: no component starting with `.`), as
/// `/`-separated paths relative to it, sorted.
pub fn files_below(dir: &Path) -> Result<Vec<String>, GoldenError> {
    let mut found = Vec::new();
    let mut stack = vec![(dir.to_path_buf(), String::new())];
    while let Some((d, prefix)) = stack.pop() {
        let rd = std::fs::read_dir(&d)
            .map_err(|e| gerr(format!("{}: cannot read the folder: {e}", d.display())))?;
        for e in rd {
            let e = e.map_err(|e| gerr(format!("{}: cannot read the folder: {e}", d.display())))?;
            let Some(file) = e.file_name().to_str().map(str::to_string) else {
                return Err(gerr(format!(
                    "{}: a file name that is not UTF-8",
                    e.path().display()
                )));
            };
            if file.starts_with('.') {
                continue;
            }
            let rel = format!("{prefix}{file}");
            let p = e.path();
            if p.is_dir() {
                stack.push((p, format!("{rel}/")));
            } else if p.is_file() {
                found.push(rel);
            }
        }
    }
    found.sort();
    Ok(found)
}

fn check_names(scenes: &[SuiteScene]) -> Result<(), GoldenError> {
    let mut by: std::collections::BTreeMap<String, &SuiteScene> = Default::default();
    for s in scenes {
        if let Some(other) = by.insert(s.name.to_lowercase(), s) {
            let how = if other.name == s.name {
                "are both named".to_string()
            } else {
                format!(
                    "are named {} and {}, one folder where case does not count",
                    other.name, s.name
                )
            };
            return Err(gerr(format!(
                "two scenes {how} {}: {} and {} (a scene's name is its path below the folder \
                 given, or a file's stem; rename one)",
                s.name,
                other.path.display(),
                s.path.display()
            )));
        }
    }
    let names: std::collections::BTreeSet<&str> = scenes.iter().map(|s| s.name.as_str()).collect();
    for s in scenes {
        let parts: Vec<&str> = s.name.split('/').collect();
        for k in 1..parts.len() {
            if parts[k] == "aov" && names.contains(parts[..k].join("/").as_str()) {
                return Err(gerr(format!(
                    "scene {} would be written inside scene {}'s aov/ folder: rename its folder",
                    s.name,
                    parts[..k].join("/")
                )));
            }
        }
    }
    Ok(())
}

/// `path` made absolute (against the working directory) with `.` and `..` taken out
/// lexically (a symlinked folder is a folder where it is seen).
pub fn absolute(path: &Path) -> Result<PathBuf, GoldenError> {
    let abs = std::path::absolute(path)
        .map_err(|e| gerr(format!("{}: cannot resolve the path: {e}", path.display())))?;
    let mut out = PathBuf::new();
    for c in abs.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    Ok(out)
}

/// `path` relative to the folder `base`, `/`-separated (`..` where it lies outside it):
/// what a manifest stores. An error when no relative path leads there (another drive).
pub fn relative(path: &Path, base: &Path) -> Result<String, GoldenError> {
    let (p, b) = (absolute(path)?, absolute(base)?);
    let (pc, bc): (Vec<Component>, Vec<Component>) =
        (p.components().collect(), b.components().collect());
    if pc.first() != bc.first() {
        return Err(gerr(format!(
            "{}: no relative path from {} leads there (another drive): keep a suite's \
             inputs and its references on one drive",
            path.display(),
            base.display()
        )));
    }
    let same = pc.iter().zip(&bc).take_while(|(a, b)| a == b).count();
    let mut parts: Vec<String> = vec!["..".into(); bc.len() - same];
    for c in &pc[same..] {
        let s = c
            .as_os_str()
            .to_str()
            .ok_or_else(|| gerr(format!("{}: a path that is not UTF-8", path.display())))?;
        parts.push(s.to_string());
    }
    Ok(if parts.is_empty() {
        ".".into()
    } else {
        parts.join("/")
    })
}

/// A stored path (relative to `base`, `/`-separated) as a path to open.
pub fn resolve(base: &Path, stored: &str) -> PathBuf {
    let mut p = base.to_path_buf();
    for part in stored.split('/') {
        p.push(part);
    }
    p
}

/// `path` as the working directory sees it, for a command to print: relative when it lies
/// below the working directory or near it, else absolute.
pub fn for_display(path: &Path) -> String {
    let cwd = std::env::current_dir().unwrap_or_default();
    match relative(path, &cwd) {
        Ok(r) if r.split('/').take_while(|p| *p == "..").count() <= 2 => r,
        _ => {
            absolute(path).map_or_else(|_| path.display().to_string(), |p| p.display().to_string())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_walk_up_and_down_and_resolve_back() {
        let b = Path::new("/a/b/refs");
        assert_eq!(
            relative(Path::new("/a/b/scenes/x.toml"), b).unwrap(),
            "../scenes/x.toml"
        );
        assert_eq!(
            relative(Path::new("/a/b/refs/x/y.obj"), b).unwrap(),
            "x/y.obj"
        );
        assert_eq!(
            relative(Path::new("/a/b/refs/../m/./z.obj"), b).unwrap(),
            "../m/z.obj"
        );
        assert_eq!(relative(Path::new("/q.obj"), b).unwrap(), "../../../q.obj");
        assert_eq!(relative(b, b).unwrap(), ".");
        let r = relative(Path::new("/a/b/scenes/x.toml"), b).unwrap();
        assert_eq!(
            absolute(&resolve(b, &r)).unwrap(),
            Path::new("/a/b/scenes/x.toml")
        );
    }

    #[test]
    fn names_come_from_the_layout_and_clashes_name_both_files() {
        let d = tempfile::tempdir().unwrap();
        let s = d.path().join("suite");
        for f in [
            "lights/spot.toml",
            "models/spot.toml",
            "a.toml",
            "lights/notes.txt",
        ] {
            let p = s.join(f);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, "").unwrap();
        }
        let got = scenes(&[s.clone()]).unwrap();
        let names: Vec<&str> = got.iter().map(|x| x.name.as_str()).collect();
        assert_eq!(names, ["a", "lights/spot", "models/spot"]);
        assert_eq!(got[1].path, s.join("lights/spot.toml"));
        // a file named directly: its stem, which clashes with the folder's "a"
        let e = scenes(&[s.clone(), s.join("a.toml")]).unwrap_err().0;
        assert!(e.contains("both named a"), "{e}");
        // (two files that differ in case: only where the file system tells them apart)
        #[cfg(target_os = "linux")]
        {
            std::fs::write(s.join("A.toml"), "").unwrap();
            let e = scenes(&[s.clone()]).unwrap_err().0;
            assert!(e.contains("case does not count"), "{e}");
            std::fs::remove_file(s.join("A.toml")).unwrap();
        }
        std::fs::create_dir_all(s.join("a/aov")).unwrap();
        std::fs::write(s.join("a/aov/x.toml"), "").unwrap();
        let e = scenes(&[s]).unwrap_err().0;
        assert!(e.contains("inside scene a's aov/"), "{e}");
    }
}
