//! `--set PATH=VALUE`: a field of the scene file changed from the command line, by its path
//! in the format (`render.width=320`, `object.material.ks=[0.4,0.4,0.4]`,
//! `light[1].intensity=[2,2,2]`).
//!
//! The change is made to the scene's *text* (with `toml_edit`, so comments and order stay),
//! and the changed text is then loaded exactly as a file would be: every value goes through
//! the same checks, and `check` prints the text that was rendered. That is also why a bare
//! mesh or glTF file takes `--set`: its scene is text too.

use std::fmt;
use std::str::FromStr;

use toml_edit::{DocumentMut, Item, Table, Value};

/// One step of a path: a table's field, or an element of an array of tables.
#[derive(Clone, Debug, PartialEq)]
pub enum Key {
    /// `name`: a field (for an array of tables, its only element).
    Field(String),
    /// `name[i]`: element `i` of an array of tables (`i` = its length appends one).
    Element(String, usize),
}

/// One `--set PATH=VALUE`.
#[derive(Clone, Debug)]
pub struct Override {
    /// The path, outermost first.
    pub path: Vec<Key>,
    /// The value, as TOML (a bare word such as `lambert` is the string `"lambert"`).
    pub value: Value,
    /// As the user wrote it (for messages).
    pub text: String,
}

impl fmt::Display for Override {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

impl FromStr for Override {
    type Err = String;

    /// `PATH=VALUE`: the path's steps are `name` or `name[index]`, joined by dots; the value
    /// is a TOML value (`0.5`, `[1, 2, 3]`, `"phong"`, `true`) or a bare word (a string).
    fn from_str(s: &str) -> Result<Override, String> {
        let (path, value) = s
            .split_once('=')
            .ok_or_else(|| format!("{s:?}: expected PATH=VALUE, e.g. render.width=320"))?;
        let path = path
            .trim()
            .split('.')
            .map(|step| {
                key(step)
                    .ok_or_else(|| format!("{s:?}: {step:?} is not a field name or name[index]"))
            })
            .collect::<Result<Vec<Key>, String>>()?;
        let raw = value.trim();
        let value = match raw.parse::<Value>() {
            Ok(mut v) => {
                // the default spacing when written (`key = value`), not the argument's
                v.decor_mut().clear();
                v
            }
            Err(_) if is_word(raw) => Value::from(raw),
            Err(e) => {
                return Err(format!(
                    "{s:?}: the value {raw:?} is not a TOML value ({})",
                    e.to_string().lines().last().unwrap_or("").trim()
                ));
            }
        };
        Ok(Override {
            path,
            value,
            text: s.to_string(),
        })
    }
}

fn is_word(s: &str) -> bool {
    s.starts_with(|c: char| c.is_ascii_alphabetic())
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

fn key(step: &str) -> Option<Key> {
    let name_ok = |n: &str| is_word(n);
    match step.split_once('[') {
        None => name_ok(step).then(|| Key::Field(step.to_string())),
        Some((name, rest)) => {
            let index = rest.strip_suffix(']')?.parse().ok()?;
            name_ok(name).then(|| Key::Element(name.to_string(), index))
        }
    }
}

/// The scene text with every override made, in order (a later one wins).
pub fn apply(text: &str, overrides: &[Override]) -> Result<String, String> {
    if overrides.is_empty() {
        return Ok(text.to_string());
    }
    let mut doc: DocumentMut = text
        .parse()
        .map_err(|e| format!("the scene is not TOML: {e}"))?;
    for o in overrides {
        set(doc.as_table_mut(), &o.path, &o.value).map_err(|e| format!("--set {o}: {e}"))?;
    }
    Ok(doc.to_string())
}

/// Sets `path` under `table`, making the tables on the way that are missing.
fn set(table: &mut Table, path: &[Key], value: &Value) -> Result<(), String> {
    let (first, rest) = path.split_first().expect("a path has a step");
    let (name, index) = match first {
        Key::Field(n) => (n.as_str(), None),
        Key::Element(n, i) => (n.as_str(), Some(*i)),
    };
    if rest.is_empty() {
        if index.is_some() {
            return Err(format!("{name}[…] names a table, not a value"));
        }
        if let Some(Item::Table(_) | Item::ArrayOfTables(_)) = table.get(name) {
            return Err(format!("{name} is a table; set one of its fields"));
        }
        let mut value = value.clone();
        if let Some(Item::Value(old)) = table.get(name) {
            // a replaced value keeps its spacing and trailing comment
            *value.decor_mut() = old.decor().clone();
        }
        table.insert(name, Item::Value(value));
        return Ok(());
    }
    let item = table.entry(name).or_insert_with(|| match index {
        Some(_) => Item::ArrayOfTables(Default::default()),
        None => {
            let mut t = Table::new();
            t.set_implicit(true);
            Item::Table(t)
        }
    });
    match item {
        Item::ArrayOfTables(array) => {
            let len = array.len();
            let i = match index {
                Some(i) if i <= len => i,
                Some(i) => {
                    return Err(format!(
                        "{name}[{i}]: the scene has {len} (a new one is {name}[{len}])"
                    ));
                }
                None if len <= 1 => 0,
                None => {
                    return Err(format!(
                        "the scene has {len} [[{name}]] tables: say which, {name}[0] to {name}[{}]",
                        len - 1
                    ));
                }
            };
            if i == len {
                array.push(Table::new());
            }
            set(array.get_mut(i).expect("in range"), rest, value)
        }
        Item::Table(t) if index.is_none() => set(t, rest, value),
        Item::Value(Value::InlineTable(t)) if index.is_none() => {
            // an inline table ({ kd = … }) becomes a table, so that the same code sets it
            let mut table = std::mem::take(t).into_table();
            set(&mut table, rest, value)?;
            *item = Item::Table(table);
            Ok(())
        }
        _ if index.is_some() => Err(format!("{name} is not an array of tables")),
        _ => Err(format!("{name} is a value, not a table")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ov(s: &str) -> Override {
        s.parse().unwrap_or_else(|e| panic!("{e}"))
    }

    fn applied(text: &str, sets: &[&str]) -> Result<String, String> {
        apply(text, &sets.iter().map(|s| ov(s)).collect::<Vec<_>>())
    }

    #[test]
    fn values_parse_as_toml_or_as_a_bare_word() {
        assert_eq!(ov("render.width=320").value.as_integer(), Some(320));
        assert_eq!(ov("a.b = 0.5").value.as_float(), Some(0.5));
        assert_eq!(ov("render.model=lambert").value.as_str(), Some("lambert"));
        assert_eq!(
            ov("render.model=\"blinn-phong\"").value.as_str(),
            Some("blinn-phong")
        );
        assert_eq!(ov("render.shadows=true").value.as_bool(), Some(true));
        assert_eq!(
            ov("x.ks=[1, 2.5, 3]").value.as_array().map(|a| a.len()),
            Some(3)
        );
        assert_eq!(
            ov("light[2].kind=point").path,
            vec![Key::Element("light".into(), 2), Key::Field("kind".into())]
        );
        for bad in [
            "render.width",
            "render..w=1",
            "render.w[x]=1",
            "a=[1,",
            "a=1 2",
            "=3",
        ] {
            assert!(bad.parse::<Override>().is_err(), "{bad}");
        }
    }

    #[test]
    fn a_field_is_replaced_or_added_and_comments_stay() {
        let text =
            "# mine\n[render]\nwidth = 64 # narrow\nheight = 48\n\n[[object]]\nshape = \"cube\"\n";
        let out = applied(
            text,
            &[
                "render.width=320",
                "render.spp=2",
                "object.material.ks=[0.5,0.5,0.5]",
            ],
        )
        .unwrap();
        let doc: toml::Table = toml::from_str(&out).unwrap();
        assert_eq!(doc["render"]["width"].as_integer(), Some(320));
        assert_eq!(doc["render"]["height"].as_integer(), Some(48));
        assert_eq!(doc["render"]["spp"].as_integer(), Some(2));
        let ks = doc["object"][0]["material"]["ks"].as_array().unwrap();
        assert_eq!(ks.len(), 3);
        assert!(out.starts_with("# mine\n"), "{out}");
        assert!(
            out.contains("width = 320 # narrow\n") && out.contains("spp = 2\n"),
            "{out}"
        );
        // a table that was absent is made
        let out = applied("", &["camera.fov_y_deg=30"]).unwrap();
        let doc: toml::Table = toml::from_str(&out).unwrap();
        assert_eq!(doc["camera"]["fov_y_deg"].as_integer(), Some(30));
    }

    #[test]
    fn arrays_of_tables_are_named_by_index_when_there_are_several() {
        let two = "[[light]]\nkind = \"point\"\n[[light]]\nkind = \"spot\"\n";
        let e = applied(two, &["light.exponent=2"]).unwrap_err();
        assert!(
            e.contains("2 [[light]] tables") && e.contains("light[0] to light[1]"),
            "{e}"
        );
        let out = applied(two, &["light[1].exponent=2", "light[2].kind=point"]).unwrap();
        let doc: toml::Table = toml::from_str(&out).unwrap();
        let lights = doc["light"].as_array().unwrap();
        assert_eq!(lights.len(), 3);
        assert_eq!(lights[1]["exponent"].as_integer(), Some(2));
        assert_eq!(lights[2]["kind"].as_str(), Some("point"));
        let e = applied(two, &["light[5].kind=point"]).unwrap_err();
        assert!(e.contains("has 2") && e.contains("light[2]"), "{e}");
        // one element needs no index
        let out = applied("[[object]]\nshape = \"cube\"\n", &["object.shape=torus"]).unwrap();
        assert!(out.contains("shape = \"torus\""), "{out}");
    }

    #[test]
    fn a_table_is_not_overwritten_by_a_value_and_inline_tables_are_entered() {
        let e = applied("[render]\nwidth = 3\n", &["render=3"]).unwrap_err();
        assert!(e.contains("render is a table"), "{e}");
        let e = applied("[render]\nwidth = 3\n", &["render.width.x=3"]).unwrap_err();
        assert!(e.contains("width is a value"), "{e}");
        let out = applied(
            "[[object]]\nshape = \"cube\"\nmaterial = { kd = [1, 0, 0] }\n",
            &["object.material.ks=[0.5, 0.5, 0.5]"],
        )
        .unwrap();
        let doc: toml::Table = toml::from_str(&out).unwrap();
        let m = &doc["object"][0]["material"];
        assert_eq!(m["kd"].as_array().unwrap().len(), 3);
        assert_eq!(m["ks"].as_array().unwrap().len(), 3);
    }
}
