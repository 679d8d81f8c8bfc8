//! Where a renderer put its images: each scene's render found by a pattern, and every file
//! of the renders folder that no scene claims, with the reason.
//!
//! A pattern is a path below the renders folder with `{name}` (the scene's name,
//! `lights/spot`) or `{base}` (its last part, `spot`), ending in an extension or in `.*`
//! (any format `compare` reads). The default is `{name}.*`. Extensions match in any case
//! (`BUNNY.EXR` is an EXR); the rest of the path matches exactly, as names are
//! case-sensitive. Examples: `{name}.exr`, `{name}/beauty.exr`, `{name}_0001.png`.

use std::collections::BTreeMap;

use super::{GoldenError, gerr};

/// The extensions of the formats `compare` reads (its own readers and the `image`
/// crate's), lower case.
pub const READABLE: [&str; 16] = [
    "exr", "pfm", "hdr", "png", "jpg", "jpeg", "tif", "tiff", "bmp", "tga", "webp", "qoi", "ppm",
    "pgm", "pnm", "pam",
];

/// The default pattern.
pub const DEFAULT_PATTERN: &str = "{name}.*";

/// A checked render pattern.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pattern(String);

impl std::str::FromStr for Pattern {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = |why: &str| format!("render pattern {s:?}: {why}");
        if !(s.contains("{name}") || s.contains("{base}")) {
            return Err(bad(
                "needs {name} (the scene's name) or {base} (its last part)",
            ));
        }
        let rest = s.replace("{name}", "").replace("{base}", "");
        if rest.contains('{') || rest.contains('}') {
            return Err(bad("the placeholders are {name} and {base}"));
        }
        if s.starts_with('/') || s.split('/').any(|p| p == ".." || p.is_empty()) {
            return Err(bad(
                "a path below the renders folder, `/` between folders, no `..`",
            ));
        }
        let last = s.rsplit('/').next().unwrap_or(s);
        match last.rsplit_once('.') {
            Some((_, "*")) => {}
            Some((_, ext)) if READABLE.contains(&ext.to_ascii_lowercase().as_str()) => {}
            Some((_, ext)) => {
                return Err(bad(&format!(
                    "{ext:?} is not a format verify reads ({}, or .* for any)",
                    READABLE.join(", ")
                )));
            }
            None => return Err(bad("end it in an extension (.exr, .png, …) or .* for any")),
        }
        Ok(Pattern(s.to_string()))
    }
}

impl Default for Pattern {
    fn default() -> Self {
        Pattern(DEFAULT_PATTERN.into())
    }
}

impl std::fmt::Display for Pattern {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl Pattern {
    /// The path a scene's render has, split at the extension: (the part before it, the
    /// extension, `*` for any).
    fn expect(&self, name: &str) -> (String, String) {
        let base = name.rsplit('/').next().unwrap_or(name);
        let p = self.0.replace("{name}", name).replace("{base}", base);
        let (stem, ext) = p.rsplit_once('.').expect("checked: an extension");
        (stem.to_string(), ext.to_ascii_lowercase())
    }

    /// Whether `file` (a `/`-separated path below the renders folder) is `name`'s render.
    pub fn matches(&self, name: &str, file: &str) -> bool {
        let (stem, ext) = self.expect(name);
        let Some((fs, fe)) = file.rsplit_once('.') else {
            return false;
        };
        let fe = fe.to_ascii_lowercase();
        fs == stem && (fe == ext || (ext == "*" && READABLE.contains(&fe.as_str())))
    }

    /// What a missing render would have been called, for the message.
    pub fn describe(&self, name: &str) -> String {
        let (stem, ext) = self.expect(name);
        if ext == "*" {
            format!("{stem}.exr, {stem}.png or another format verify reads")
        } else {
            format!("{stem}.{ext} (extension in any case)")
        }
    }
}

/// The renders found.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Found {
    /// Each scene's render, relative to the renders folder.
    pub by_scene: BTreeMap<String, String>,
    /// Files no scene claims, and why (`(file, reason)`).
    pub unmatched: Vec<(String, String)>,
}

/// Matches `files` (below the renders folder) to `names` by `pattern`: two renders for one
/// scene are an error naming both; a file no scene claims is listed with the reason (not a
/// format verify reads; or no such scene, with the scene it differs from only in case).
pub fn find(pattern: &Pattern, names: &[&str], files: &[String]) -> Result<Found, GoldenError> {
    let mut out = Found::default();
    let mut claimed = vec![false; files.len()];
    for name in names {
        let hits: Vec<usize> = (0..files.len())
            .filter(|&i| pattern.matches(name, &files[i]))
            .collect();
        match hits[..] {
            [] => {}
            [i] => {
                claimed[i] = true;
                out.by_scene.insert(name.to_string(), files[i].clone());
            }
            _ => {
                let all: Vec<&str> = hits.iter().map(|&i| files[i].as_str()).collect();
                return Err(gerr(format!(
                    "two renders for scene {name} ({pattern}): {}; keep one, or give \
                     --render-pattern with the extension",
                    all.join(" and ")
                )));
            }
        }
    }
    for (i, f) in files.iter().enumerate() {
        if claimed[i] {
            continue;
        }
        let ext = f.rsplit_once('.').map(|(_, e)| e.to_ascii_lowercase());
        let reason = match ext {
            Some(e) if READABLE.contains(&e.as_str()) => {
                let near = names.iter().find(|n| {
                    let lowered = Pattern(pattern.0.to_ascii_lowercase());
                    lowered.matches(&n.to_ascii_lowercase(), &f.to_ascii_lowercase())
                });
                match near {
                    Some(n) => format!(
                        "no scene by that name; scene {n} differs only in case (names are \
                         case-sensitive)"
                    ),
                    None => format!("no scene of the suite matches it by {pattern}"),
                }
            }
            _ => format!("not a format verify reads ({})", READABLE.join(", ")),
        };
        out.unmatched.push((f.clone(), reason));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn files(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn patterns_find_renders_in_any_extension_case_and_report_the_rest() {
        let p = Pattern::default();
        let f = files(&[
            "BUNNY.EXR",
            "lights/spot.Png",
            "notes.txt",
            "teapot.tif",
            "x.jpg",
        ]);
        let got = find(&p, &["bunny", "lights/spot", "teapot"], &f).unwrap();
        assert_eq!(got.by_scene["lights/spot"], "lights/spot.Png");
        assert_eq!(got.by_scene["teapot"], "teapot.tif");
        assert!(!got.by_scene.contains_key("bunny"));
        let why: BTreeMap<_, _> = got.unmatched.iter().cloned().collect();
        assert!(why["BUNNY.EXR"].contains("differs only in case"), "{why:?}");
        assert!(why["notes.txt"].contains("not a format"), "{why:?}");
        assert!(why["x.jpg"].contains("no scene"), "{why:?}");
        // a renderer's own layout
        let p: Pattern = "{name}/beauty.exr".parse().unwrap();
        let got = find(&p, &["a/b"], &files(&["a/b/beauty.EXR", "a/b/depth.exr"])).unwrap();
        assert_eq!(got.by_scene["a/b"], "a/b/beauty.EXR");
        let p: Pattern = "{base}_0001.png".parse().unwrap();
        assert!(p.matches("lights/spot", "spot_0001.png"));
        assert!(!p.matches("lights/spot", "spot_0002.png"));
        // two for one scene
        let e = find(&Pattern::default(), &["a"], &files(&["a.exr", "a.png"])).unwrap_err();
        assert!(e.0.contains("a.exr and a.png"), "{e}");
        for bad in [
            "beauty.exr",
            "{name}",
            "{name}.txt",
            "../{name}.exr",
            "{scene}.exr",
            "/{name}.exr",
        ] {
            assert!(bad.parse::<Pattern>().is_err(), "{bad}");
        }
    }
}
