//! docs/scene-format.md held to the loader: its tables list exactly the fields the parser
//! knows (asked of the parser itself: an unknown field's error names every field it
//! expects), each default stated is the one the code applies (the scene with the field set
//! to it equals the scene without it), each list of words is the parser's, each range is
//! enforced at its ends with a message that states it, each light field applies to exactly
//! the kinds stated, and the complete example renders. And no link in README.md or docs/
//! leads outside the repository.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use refshade::scene::Scene;

use crate::common::refshade;

const DOC: &str = include_str!("../docs/scene-format.md");

/// A table of the document: the heading above it and its rows (cells trimmed).
struct Table {
    heading: String,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

fn tables(doc: &str) -> Vec<Table> {
    let mut out: Vec<Table> = Vec::new();
    let mut heading = String::new();
    let mut in_table = false;
    for line in doc.lines() {
        if line.starts_with('#') {
            heading = line.trim_start_matches('#').trim().to_string();
            in_table = false;
            continue;
        }
        if !line.starts_with('|') {
            in_table = false;
            continue;
        }
        let cells: Vec<String> = line
            .trim()
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim().to_string())
            .collect();
        if !in_table {
            out.push(Table {
                heading: heading.clone(),
                header: cells,
                rows: Vec::new(),
            });
            in_table = true;
        } else if !cells[0].starts_with("---") {
            let t = out.last_mut().unwrap();
            assert_eq!(cells.len(), t.header.len(), "row {line:?}");
            t.rows.push(cells);
        }
    }
    out
}

fn table<'a>(all: &'a [Table], heading: &str) -> &'a Table {
    all.iter()
        .find(|t| t.heading == heading)
        .unwrap_or_else(|| panic!("docs/scene-format.md has no table under {heading:?}"))
}

impl Table {
    fn col(&self, row: &[String], name: &str) -> String {
        let i = self
            .header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("{}: no column {name}", self.heading));
        row[i].clone()
    }
    fn names(&self, column: &str) -> BTreeSet<String> {
        self.rows
            .iter()
            .map(|r| unquote(&self.col(r, column)))
            .collect()
    }
}

fn unquote(cell: &str) -> String {
    cell.trim_matches('`').to_string()
}

/// The backticked words after "expected one of" (or "expected") in a serde message.
fn expected(message: &str) -> BTreeSet<String> {
    let tail = message
        .split_once("expected one of ")
        .or_else(|| message.split_once("expected "))
        .unwrap_or_else(|| panic!("no list in {message:?}"))
        .1;
    tail.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

fn parse(text: &str) -> Result<Scene, String> {
    Scene::parse(text, "doc.toml", Path::new(".")).map_err(|e| e.to_string())
}

/// What a section's table looks like as TOML: the text of a scene with `fields` set in it
/// (every other table and field absent, lights and objects given what they need).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Section {
    Render,
    Camera,
    Ambient,
    Light(&'static str),
    Object,
    Shape(&'static str),
    Transform,
    Material,
}

/// The fields a light of `kind` needs, with values (the test's, not the document's).
fn light_sample(field: &str) -> &'static str {
    match field {
        "intensity" => "[1.0, 1.0, 1.0]",
        "position" => "[0.0, 0.0, 4.0]",
        "direction" => "[0.0, 0.0, -1.0]",
        "cutoff_deg" => "30.0",
        "u" => "[1.0, 0.0, 0.0]",
        "v" => "[0.0, 0.0, 1.0]",
        "samples" => "[2, 2]",
        f => panic!("no sample value for the light field {f}"),
    }
}

fn light_kind(kind: &str) -> &'static str {
    ["point", "directional", "spot", "area"]
        .into_iter()
        .find(|k| *k == kind)
        .unwrap_or_else(|| panic!("unknown light kind {kind}"))
}

/// The required fields of a light of `kind`, from the document's table.
fn light_required(doc: &[Table], kind: &str) -> Vec<(String, String)> {
    let t = table(doc, "`[[light]]`");
    t.rows
        .iter()
        .filter(|r| t.col(r, "default") == "required")
        .filter(|r| kinds(&t.col(r, "kinds")).contains(&kind.to_string()))
        .map(|r| unquote(&t.col(r, "field")))
        .filter(|f| f != "kind")
        .map(|f| (f.clone(), light_sample(&f).to_string()))
        .collect()
}

fn kinds(cell: &str) -> Vec<String> {
    cell.split(',').map(|k| k.trim().to_string()).collect()
}

/// Scene text: `set` written into the section (a value `None` removes a field the section
/// would otherwise have).
fn text(doc: &[Table], section: Section, set: &[(&str, Option<&str>)]) -> String {
    let mut fields: Vec<(String, String)> = match section {
        Section::Light(kind) => {
            let mut f = vec![("kind".to_string(), format!("{kind:?}"))];
            f.extend(light_required(doc, kind));
            f
        }
        Section::Object | Section::Transform | Section::Material => {
            vec![("shape".into(), "\"cube\"".into())]
        }
        Section::Shape(s) => vec![("shape".into(), format!("{s:?}"))],
        _ => Vec::new(),
    };
    let mut sub: Vec<(String, String)> = Vec::new();
    for (k, v) in set {
        let target = match section {
            Section::Transform | Section::Material => &mut sub,
            _ => &mut fields,
        };
        target.retain(|(f, _)| f != k);
        if let Some(v) = v {
            target.push((k.to_string(), v.to_string()));
        }
    }
    let body = |f: &[(String, String)]| {
        f.iter()
            .map(|(k, v)| format!("{k} = {v}\n"))
            .collect::<String>()
    };
    match section {
        Section::Render => format!("[render]\n{}", body(&fields)),
        Section::Camera => format!("[camera]\n{}", body(&fields)),
        Section::Ambient => format!("[ambient]\n{}", body(&fields)),
        Section::Light(_) => format!("[[light]]\n{}", body(&fields)),
        Section::Object | Section::Shape(_) => format!("[[object]]\n{}", body(&fields)),
        Section::Transform => format!(
            "[[object]]\n{}[object.transform]\n{}",
            body(&fields),
            body(&sub)
        ),
        Section::Material => format!(
            "[[object]]\n{}[object.material]\n{}",
            body(&fields),
            body(&sub)
        ),
    }
}

/// What a scene is, for comparing defaults: everything but its name, hash and inputs.
fn essence(s: &Scene) -> String {
    format!(
        "{:?}",
        (&s.render, &s.camera, &s.ambient, &s.lights, &s.objects)
    )
}

/// The fields the parser expects in a section, asked of the parser: an unknown field's
/// error lists them.
fn parser_fields(doc: &[Table], section: Option<Section>) -> BTreeSet<String> {
    let t = match section {
        None => "zz_unknown = 1\n".to_string(),
        Some(s) => text(doc, s, &[("zz_unknown", Some("1"))]),
    };
    let e = parse(&t).expect_err("an unknown field is refused");
    assert!(e.contains("unknown field `zz_unknown`"), "{e}");
    expected(&e)
}

#[test]
fn every_field_the_parser_knows_is_documented_and_no_other() {
    let doc = tables(DOC);
    let top: BTreeSet<String> = ["render", "camera", "ambient", "light", "object"]
        .map(String::from)
        .into();
    assert_eq!(parser_fields(&doc, None), top);
    let cases = [
        ("`[render]`", Section::Render),
        ("`[camera]`", Section::Camera),
        ("`[ambient]`", Section::Ambient),
        ("`[[light]]`", Section::Light("point")),
        ("`[object.transform]`", Section::Transform),
        ("`[object.material]`", Section::Material),
    ];
    for (heading, section) in cases {
        assert_eq!(
            table(&doc, heading).names("field"),
            parser_fields(&doc, Some(section)),
            "{heading}"
        );
    }
    // an object's fields: its table, the shape parameters and its two sub-tables
    let mut object = table(&doc, "`[[object]]`").names("field");
    object.extend(table(&doc, "Shape parameters (*added*)").names("parameter"));
    object.extend(["transform".to_string(), "material".to_string()]);
    assert_eq!(object, parser_fields(&doc, Some(Section::Object)));
}

/// The rows of every field table, with the section each is tested in.
fn field_rows(doc: &[Table]) -> Vec<(Section, String, String, String, String)> {
    let mut out = Vec::new();
    for (heading, section) in [
        ("`[render]`", Section::Render),
        ("`[camera]`", Section::Camera),
        ("`[ambient]`", Section::Ambient),
        ("`[[object]]`", Section::Object),
        ("`[object.transform]`", Section::Transform),
        ("`[object.material]`", Section::Material),
    ] {
        let t = table(doc, heading);
        for r in &t.rows {
            out.push((
                section,
                unquote(&t.col(r, "field")),
                t.col(r, "type"),
                t.col(r, "default"),
                t.col(r, "allowed"),
            ));
        }
    }
    let t = table(doc, "`[[light]]`");
    for r in &t.rows {
        let k = kinds(&t.col(r, "kinds"));
        out.push((
            Section::Light(light_kind(&k[0])),
            unquote(&t.col(r, "field")),
            t.col(r, "type"),
            t.col(r, "default"),
            t.col(r, "allowed"),
        ));
    }
    let t = table(doc, "Shape parameters (*added*)");
    for r in &t.rows {
        let shape = t.col(r, "shape");
        let shape = [
            "icosphere",
            "uv-sphere",
            "torus",
            "plane",
            "cube",
            "cylinder",
        ]
        .into_iter()
        .find(|s| *s == shape)
        .unwrap_or_else(|| panic!("unknown shape {shape}"));
        out.push((
            Section::Shape(shape),
            unquote(&t.col(r, "parameter")),
            "number".into(),
            t.col(r, "default"),
            t.col(r, "allowed"),
        ));
    }
    out
}

#[test]
fn every_default_stated_is_the_one_the_loader_applies() {
    let doc = tables(DOC);
    let mut checked = 0;
    for (section, field, _, default, _) in field_rows(&doc) {
        if default == "required" || default == "—" {
            continue;
        }
        let value = unquote(&default);
        let without = parse(&text(&doc, section, &[]))
            .unwrap_or_else(|e| panic!("{section:?} without {field}: {e}"));
        let with = parse(&text(&doc, section, &[(&field, Some(&value))]))
            .unwrap_or_else(|e| panic!("{section:?} {field} = {value}: {e}"));
        assert_eq!(
            essence(&with),
            essence(&without),
            "{section:?}: {field} = {value} is not the default"
        );
        checked += 1;
    }
    assert!(checked >= 40, "{checked} defaults checked");
}

/// The machine-checked clause of an `allowed` cell (before any `;`).
fn clause(allowed: &str) -> &str {
    allowed.split(';').next().unwrap().trim()
}

fn refused(doc: &[Table], section: Section, field: &str, value: &str, needle: &str) {
    match parse(&text(doc, section, &[(field, Some(value))])) {
        Ok(_) => panic!("{section:?}: {field} = {value} is accepted; the document says not"),
        Err(e) => assert!(
            e.contains(needle) && e.contains(field),
            "{section:?}: {field} = {value}: {needle:?} not in {e}"
        ),
    }
}

fn accepted(doc: &[Table], section: Section, field: &str, value: &str) {
    if let Err(e) = parse(&text(doc, section, &[(field, Some(value))])) {
        panic!("{section:?}: {field} = {value} is refused: {e}");
    }
}

/// The ends of a range written as `lo..=hi` (integers) or `(a, b)`, `(a, b]`, `[a, b]`.
fn check_range(doc: &[Table], section: Section, field: &str, c: &str) -> bool {
    if let Some((lo, hi)) = c.split_once("..=") {
        let (lo, hi): (u64, u64) = (lo.parse().unwrap(), hi.parse().unwrap());
        let message = format!("outside {lo}..={hi}");
        refused(doc, section, field, &(hi + 1).to_string(), &message);
        if lo > 0 {
            refused(doc, section, field, &(lo - 1).to_string(), &message);
        }
        accepted(doc, section, field, &lo.to_string());
        return true;
    }
    let open_lo = c.starts_with('(');
    let closed_lo = c.starts_with('[');
    if !(open_lo || closed_lo) || !c.contains(", ") {
        return false;
    }
    let inner = &c[1..c.len() - 1];
    let (a, b) = inner.split_once(", ").unwrap();
    let (a, b): (f64, f64) = (a.parse().unwrap(), b.parse().unwrap());
    let message = format!("outside {c}");
    let show = |x: f64| format!("{x:?}");
    refused(
        doc,
        section,
        field,
        &show(if open_lo { a } else { a - 0.5 }),
        &message,
    );
    refused(
        doc,
        section,
        field,
        &show(if c.ends_with(')') { b } else { b + 0.5 }),
        &message,
    );
    accepted(doc, section, field, &show((a + b) / 2.0));
    if closed_lo {
        accepted(doc, section, field, &show(a));
    }
    if c.ends_with(']') {
        accepted(doc, section, field, &show(b));
    }
    true
}

#[test]
fn every_word_list_and_range_is_the_one_the_loader_enforces() {
    let doc = tables(DOC);
    for (section, field, ty, _, allowed) in field_rows(&doc) {
        let c = clause(&allowed);
        match c {
            "`any`" => {}
            _ if c.starts_with('`') && c.contains('"') => {
                let words: BTreeSet<String> = c
                    .split(", ")
                    .map(|w| unquote(w).trim_matches('"').to_string())
                    .collect();
                let e = parse(&text(&doc, section, &[(&field, Some("\"zz_unknown\""))]))
                    .expect_err("an unknown word is refused");
                assert_eq!(expected(&e), words, "{section:?} {field}: {e}");
                if field == "shape" || field == "kind" {
                    continue; // each needs its own fields: exercised by the tables below
                }
                for w in &words {
                    accepted(&doc, section, &field, &format!("{w:?}"));
                }
            }
            "`≥ 0`" => {
                refused(&doc, section, &field, "-1.0", "must be ≥ 0");
                accepted(&doc, section, &field, "0.0");
            }
            "`> 0`" => {
                refused(&doc, section, &field, "0.0", "must be > 0");
                accepted(&doc, section, &field, "1.0");
            }
            "`each ≥ 0`" => {
                refused(&doc, section, &field, "[0.5, -1.0, 0.5]", "must be ≥ 0");
                accepted(&doc, section, &field, "[0.5, 0.0, 0.5]");
            }
            "`finite`" if ty == "4×4 rows" => refused(
                &doc,
                section,
                &field,
                "[[inf, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]",
                "finite",
            ),
            "`finite`" => refused(&doc, section, &field, "[inf, 0.0, 0.0]", "not a finite"),
            "`non-zero`" => {
                refused(&doc, section, &field, "[0.0, 0.0, 0.0]", "zero-length");
                accepted(&doc, section, &field, "[0.0, 1.0, -1.0]");
            }
            "`a·b ≤ 65536, each ≥ 1`" => {
                refused(&doc, section, &field, "[0, 4]", "at least 1 × 1");
                refused(&doc, section, &field, "[256, 257]", "more than 65536");
                accepted(&doc, section, &field, "[256, 256]");
            }
            _ => assert!(
                check_range(&doc, section, &field, &unquote(c)),
                "{section:?} {field}: the allowed values {c:?} are not in the document's vocabulary"
            ),
        }
        // the type: a value of another type is refused at the field
        let other = match ty.as_str() {
            "integer" | "[integer, integer]" => Some("1.5"),
            "number" | "word" | "string" => Some("true"),
            "boolean" | "RGB" | "vector" | "4×4 rows" => Some("1"),
            t => panic!("{section:?} {field}: unknown type {t:?}"),
        };
        if let Some(v) = other {
            let e = parse(&text(&doc, section, &[(&field, Some(v))]))
                .expect_err("a value of another type is refused");
            assert!(e.contains("doc.toml:"), "{e}");
        }
    }
}

#[test]
fn each_light_field_applies_to_the_kinds_stated() {
    let doc = tables(DOC);
    let t = table(&doc, "`[[light]]`");
    for r in &t.rows {
        let field = unquote(&t.col(r, "field"));
        if field == "kind" {
            continue;
        }
        let takes = kinds(&t.col(r, "kinds"));
        let value = match t.col(r, "default").as_str() {
            "required" => light_sample(&field).to_string(),
            "—" => "[1.0, 0.0, 0.1]".to_string(),
            d => unquote(d),
        };
        for kind in ["point", "directional", "spot", "area"] {
            let s = Section::Light(kind);
            if takes.iter().any(|k| k == kind) {
                accepted(&doc, s, &field, &value);
                if t.col(r, "default") == "required" {
                    let e = parse(&text(&doc, s, &[(&field, None)])).expect_err("a required field");
                    assert!(e.contains(&format!("needs `{field}`")), "{kind}: {e}");
                }
            } else {
                refused(&doc, s, &field, &value, "does not apply to a");
            }
        }
    }
    // without `kind`, a light is refused
    let e = parse("[[light]]\nintensity = [1.0, 1.0, 1.0]\n").unwrap_err();
    assert!(e.contains("missing field `kind`"), "{e}");
}

#[test]
fn the_complete_example_renders() {
    let block = DOC
        .split("```toml\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("a toml block");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("example.toml"), block).unwrap();
    let out = refshade(dir.path(), &["render", "example.toml", "-o", "example.png"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = Scene::load(&dir.path().join("example.toml")).unwrap();
    assert_eq!((s.render.width, s.render.height), (320, 240));
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
}

/// The Markdown files a clone has: README.md and docs/*.md.
fn markdown_files() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = vec![root.join("README.md")];
    for e in std::fs::read_dir(root.join("docs")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            files.push(p);
        }
    }
    files.sort();
    files
}

/// The targets of a Markdown file's links `[text](target)` and images `![alt](target)`.
fn links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("](") {
        let after = &rest[i + 2..];
        if let Some(j) = after.find(')') {
            out.push(after[..j].trim().to_string());
        }
        rest = after;
    }
    out
}

#[test]
fn no_link_in_the_docs_leads_outside_the_repository() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .canonicalize()
        .unwrap();
    let mut bad = Vec::new();
    for f in markdown_files() {
        let text = std::fs::read_to_string(&f).unwrap();
        for target in links(&text) {
            if target.starts_with("http://")
                || target.starts_with("https://")
                || target.starts_with('#')
                || target.starts_with("mailto:")
            {
                continue;
            }
            let path = target.split('#').next().unwrap();
            let resolved = f.parent().unwrap().join(path);
            match resolved.canonicalize() {
                Ok(p) if p.starts_with(&root) => {}
                Ok(p) => bad.push(format!(
                    "{}: {target} leads outside ({})",
                    f.display(),
                    p.display()
                )),
                Err(_) => bad.push(format!("{}: {target} does not exist", f.display())),
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn the_link_reader_finds_links() {
    assert_eq!(
        links("a [b](c.md) and ![i](img/x.png) [r](../../shared/x.md#y)"),
        ["c.md", "img/x.png", "../../shared/x.md#y"]
    );
}
