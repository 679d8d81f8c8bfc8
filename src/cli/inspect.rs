//! `refshade check` and `refshade mesh`: a scene looked at without rendering it.

use std::path::Path;

use anyhow::{Result, anyhow};

use super::{inputs_of, load};
use crate::image::io::OutputSet;
use crate::summary;

/// A value as the scene format spells it: a keyword as its string (`local`), a table as
/// `key = value` pairs (`shape = "icosphere", radius = 1.0, subdivisions = 4`), a keyword
/// inside a table quoted as in the file.
fn scene_words(v: &impl serde::Serialize) -> String {
    use serde_json::Value;
    fn value(v: &Value) -> String {
        match v {
            Value::Array(a) => format!("[{}]", a.iter().map(value).collect::<Vec<_>>().join(", ")),
            Value::Number(n) if n.is_f64() => format!("{:?}", n.as_f64().unwrap_or(f64::NAN)),
            other => other.to_string(),
        }
    }
    match serde_json::to_value(v).expect("serializable") {
        Value::String(s) => s,
        Value::Object(m) => {
            // the tag first (`shape = …`), then the parameters
            let mut pairs: Vec<(String, String)> =
                m.iter().map(|(k, v)| (k.clone(), value(v))).collect();
            pairs.sort_by_key(|(k, _)| k != "shape");
            pairs
                .into_iter()
                .map(|(k, v)| format!("{k} = {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        }
        other => value(&other),
    }
}

pub(super) fn check(
    path: &Path,
    camera: Option<&str>,
    set: &[crate::scene::overrides::Override],
) -> Result<u8> {
    let scene = load(Some(path), camera, set)?;
    let r = &scene.render;
    println!(
        "scene {} (sha256 {})",
        scene.display_name,
        &scene.content_hash[..16]
    );
    println!(
        "image {}x{}, spp {}, model {}, viewer {}, shadows {}, two-sided {}",
        r.width,
        r.height,
        r.spp,
        r.model.name(),
        scene_words(&r.viewer),
        r.shadows,
        r.two_sided
    );
    if let Some(text) = &scene.generated {
        let changed = if set.is_empty() {
            ""
        } else {
            ", changed by --set"
        };
        if crate::scene::gltf::is_gltf(path) {
            println!(
                "a glTF file, converted by refshade's rules (docs/gltf.md){changed}; as a scene file:"
            );
        } else if crate::scene::bare::is_bare_mesh(path) {
            println!("a bare mesh, framed and lit by refshade's rules{changed}; as a scene file:");
        } else {
            println!("the scene file, changed by --set; as rendered:");
        }
        for line in text.lines() {
            println!("  {line}");
        }
    }
    println!(
        "objects: {} ({} triangles)",
        scene.objects.len(),
        scene.triangle_count()
    );
    for (i, o) in summary::objects(&scene).iter().enumerate() {
        let src = match &o.source {
            crate::scene::ObjectSource::Shape(s) => scene_words(s),
            crate::scene::ObjectSource::File(p) => format!("mesh = {:?}", p.display().to_string()),
            crate::scene::ObjectSource::Gltf {
                path,
                mesh,
                primitive,
            } => format!("{} /meshes/{mesh}/primitives/{primitive}", path.display()),
        };
        let n = &o.normals;
        let normals = match n.source {
            crate::geometry::NormalSource::Smooth => format!(
                "normals = \"smooth\", weighting = \"{}\", crease_deg = {:?}, weld = {}",
                scene_words(&n.weighting),
                n.crease_deg,
                n.weld
            ),
            other => format!("normals = \"{}\"", scene_words(&other)),
        };
        println!(
            "  [{i}] {}: {} triangles, {} vertices; {src}; {normals}",
            o.name, o.triangles, o.vertices
        );
    }
    println!("lights: {}", scene.lights.len());
    for (i, l) in scene.lights.iter().enumerate() {
        println!(
            "  [{i}] {} ({} sample(s)), attenuation {}",
            l.kind_name(),
            l.sample_count(),
            if l.attenuation.is_some() { "yes" } else { "no" }
        );
    }
    println!("shading plan:");
    for reason in &scene.plan().reasons {
        println!("  {reason}");
    }
    Ok(0)
}

pub(super) fn mesh(path: &Path, index: usize, output: &Path) -> Result<u8> {
    let scene = load(Some(path), None, &[])?;
    let o = scene.objects.get(index).ok_or_else(|| {
        anyhow!(
            "--object {index}: the scene has {} object(s)",
            scene.objects.len()
        )
    })?;
    let mut out = OutputSet::new(inputs_of(&scene));
    out.check(output)?;
    let world = o.mesh_in(&glam::DMat4::IDENTITY);
    let first: usize = scene.objects[..index]
        .iter()
        .map(|o| o.mesh.triangle_count())
        .sum();
    let comment = format!(
        "refshade mesh: object {index} ({}) of {}\nworld space; triangle k here is scene triangle id {first} + k",
        o.name, scene.display_name
    );
    out.add(
        output,
        crate::geometry::obj::write(&world, &comment).into_bytes(),
    )?;
    out.commit()?;
    eprintln!(
        "wrote {} ({} triangles)",
        output.display(),
        world.triangle_count()
    );
    Ok(0)
}

/// `refshade convert`: a glTF scene as the scene format's TOML plus its meshes as OBJ, all
/// written together (nothing is written if any part fails).
pub(super) fn convert(path: &Path, output: &Path, camera: Option<&str>) -> Result<u8> {
    use crate::scene::gltf::{self, CameraChoice};
    if !gltf::is_gltf(path) {
        anyhow::bail!(
            "{}: convert reads a glTF file (.gltf or .glb)",
            path.display()
        );
    }
    let mut out = OutputSet::new(vec![path.to_path_buf()]);
    out.check(output)?;
    crate::image::io::check_extension("-o", output, crate::image::io::Written::Toml)?;
    let choice = camera.map(CameraChoice::parse).unwrap_or_default();
    let prefix = gltf::mesh_prefix(output);
    let c = gltf::convert(path, &choice, &prefix)?;
    for w in &c.warnings {
        eprintln!("warning: {w}");
    }
    let dir = output
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    // never write a scene that does not load: the text is parsed with its meshes first
    crate::scene::Scene::parse_with_meshes(&c.toml, &path.display().to_string(), dir, &c.meshes)
        .map_err(|e| {
            anyhow!(
                "{}: the converted scene does not load (a refshade bug; nothing written): {e}",
                path.display()
            )
        })?;
    std::fs::create_dir_all(dir.join(&prefix)).map_err(|e| {
        anyhow!(
            "{}: cannot create the folder: {e}",
            dir.join(&prefix).display()
        )
    })?;
    let mut keys: Vec<&String> = c.meshes.keys().collect();
    keys.sort();
    for key in &keys {
        let m = &c.meshes[*key];
        let (src, origin) = (&m.mesh, &m.source);
        let comment = match origin {
            crate::scene::ObjectSource::Gltf {
                mesh, primitive, ..
            } => format!(
                "refshade convert: {} /meshes/{mesh}/primitives/{primitive}",
                path.display()
            ),
            _ => String::new(),
        };
        out.add(
            &dir.join(key),
            crate::geometry::obj::write_source(src, &comment).into_bytes(),
        )?;
    }
    out.add(output, c.toml.into_bytes())?;
    out.commit()?;
    eprintln!(
        "wrote {} and {} mesh(es) in {}",
        output.display(),
        keys.len(),
        dir.join(&prefix).display()
    );
    Ok(0)
}
