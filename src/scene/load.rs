//! Scene file → [`Scene`]: defaults, units, enums, MTL overrides; every error located.

use std::path::{Path, PathBuf};

use glam::DVec3;
use toml::Spanned;

use super::file::{self, LightKind, S, ShapeKind};
use super::{Camera, Object, ObjectSource, RenderSettings, Scene, Tone, ToneKind};
use crate::geometry::{self, NormalOptions, NormalSource, Shape, Weighting, model_matrix};
use crate::math::AsV3;
use crate::math::Rgb;
use crate::shading::{Emitter, Light, Material, Model};

/// The largest image side accepted.
pub const MAX_SIDE: u32 = 16384;
/// The largest `spp` accepted (`spp²` samples per pixel).
pub const MAX_SPP: u32 = 64;
/// The most triangles one scene may hold (ids are `u32`, `u32::MAX` meaning "none").
pub const MAX_TRIANGLES: u64 = 200_000_000;

/// A scene that cannot be loaded: the file, the line (where known), the field and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}{}: {}{message}", line.map(|l| format!(":{l}")).unwrap_or_default(),
        field.as_ref().map(|f| format!("{f}: ")).unwrap_or_default())]
pub struct SceneError {
    /// The scene file (or mesh file) as given.
    pub file: String,
    /// 1-based line, where known.
    pub line: Option<usize>,
    /// The field, as a path (`light[1].intensity`), where known.
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
}

struct Ctx<'a> {
    file: String,
    text: &'a str,
    dir: PathBuf,
    /// Meshes already in memory, by the `mesh` string that names them (a glTF scene's).
    meshes: Option<&'a MeshMap>,
    /// The files the objects' loaders read.
    inputs: std::cell::RefCell<crate::inputs::Inputs>,
}

/// Meshes in memory for [`Scene::parse_with_meshes`]: an object whose `mesh` is a key takes
/// its triangles from here instead of reading the file.
pub type MeshMap = std::collections::HashMap<String, MemoryMesh>;

/// A mesh already read (or converted), as a file would give it.
#[derive(Clone, Debug)]
pub struct MemoryMesh {
    /// The triangles.
    pub mesh: geometry::SourceMesh,
    /// Where they came from.
    pub source: ObjectSource,
    /// The materials `mesh.material_ids` index into (`None`: the format's defaults).
    pub materials: Vec<Option<geometry::obj::MtlMaterial>>,
    /// A hash of what made `mesh` (a bare mesh's file, a glTF's files and primitive), for
    /// the frame cache; `None`: arrays from elsewhere, whose frames are not cached.
    pub key: Option<[u8; 32]>,
}

impl MemoryMesh {
    /// The key of a mesh made from the files `inputs` read, `what` saying which part of
    /// them (a glTF primitive's name).
    pub fn key_of(what: &str, inputs: &crate::inputs::Inputs) -> [u8; 32] {
        let mut k = crate::cache::Key::new(crate::cache::Kind::Mesh);
        k.text("memory").text(what);
        for f in inputs.files() {
            k.text(&f.path.to_string_lossy()).text(&f.sha256);
        }
        k.finish()
    }
}

impl Ctx<'_> {
    fn line_of(&self, offset: usize) -> usize {
        self.text[..offset.min(self.text.len())]
            .bytes()
            .filter(|&b| b == b'\n')
            .count()
            + 1
    }
    fn err(
        &self,
        span: Option<std::ops::Range<usize>>,
        field: &str,
        message: impl Into<String>,
    ) -> SceneError {
        SceneError {
            file: self.file.clone(),
            line: span.map(|s| self.line_of(s.start)),
            field: (!field.is_empty()).then(|| field.to_string()),
            message: message.into(),
        }
    }
    fn at<T>(&self, v: &Spanned<T>, field: &str, message: impl Into<String>) -> SceneError {
        self.err(Some(v.span()), field, message)
    }
}

type R<T> = Result<T, SceneError>;

impl Scene {
    /// Loads and validates a scene file (paths inside it are relative to it).
    pub fn load(path: &Path) -> R<Scene> {
        Scene::load_with(path, &[])
    }

    /// [`Scene::load`] with `--set` overrides made to the file's text first; the changed
    /// text is then the scene's [`Scene::generated`] text (what was rendered).
    pub fn load_with(path: &Path, overrides: &[super::overrides::Override]) -> R<Scene> {
        let display = path.display().to_string();
        let (bytes, read) = crate::inputs::read(path).map_err(|e| SceneError {
            file: display.clone(),
            line: None,
            field: None,
            message: format!("cannot read the scene file: {e}"),
        })?;
        let text = String::from_utf8(bytes).map_err(|e| SceneError {
            file: display.clone(),
            line: None,
            field: None,
            message: format!(
                "not UTF-8 text (byte {}): is this a scene file?",
                e.utf8_error().valid_up_to()
            ),
        })?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut scene = if overrides.is_empty() {
            Scene::parse(&text, &display, &dir)?
        } else {
            let name = name_with_overrides(&display, overrides);
            let changed =
                super::overrides::apply(&text, overrides).map_err(|message| SceneError {
                    file: display.clone(),
                    line: None,
                    field: None,
                    message,
                })?;
            let mut s = Scene::parse(&changed, &name, &dir)?;
            s.generated = Some(changed);
            s
        };
        scene.path = Some(path.to_path_buf());
        scene.inputs = with_scene_file(read, std::mem::take(&mut scene.inputs));
        Ok(scene)
    }

    /// The built-in default scene.
    pub fn default_scene() -> Scene {
        Scene::parse(
            super::DEFAULT_SCENE,
            "<built-in default scene>",
            Path::new("."),
        )
        .expect("the built-in scene is valid (tested)")
    }

    /// Parses and validates scene text; `name` is used in messages, `dir` resolves mesh paths.
    pub fn parse(text: &str, name: &str, dir: &Path) -> R<Scene> {
        Scene::parse_with(text, name, dir, None)
    }

    /// [`Scene::load`], with the scene's one object from a file reading `mesh` instead of
    /// its own OBJ (everything else — materials, normals, transform — as the file says; the
    /// MTL is the one beside `mesh`). What `refshade sweep --meshes` renders; an error when
    /// the scene has no object from a file or more than one.
    pub fn load_with_mesh(path: &Path, mesh: &Path) -> R<Scene> {
        let display = path.display().to_string();
        let (bytes, read) = crate::inputs::read(path).map_err(|e| SceneError {
            file: display.clone(),
            line: None,
            field: None,
            message: format!("cannot read the scene file: {e}"),
        })?;
        let text = String::from_utf8(bytes).map_err(|e| SceneError {
            file: display.clone(),
            line: None,
            field: None,
            message: format!(
                "not UTF-8 text (byte {}): is this a scene file?",
                e.utf8_error().valid_up_to()
            ),
        })?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut scene = Scene::parse_with(&text, &display, &dir, Some(mesh))?;
        scene.path = Some(path.to_path_buf());
        scene.inputs = with_scene_file(read, std::mem::take(&mut scene.inputs));
        Ok(scene)
    }

    /// [`Scene::parse`], with the objects whose `mesh` names a key of `meshes` taking their
    /// triangles from it (every other field, and every check, as for a file).
    pub fn parse_with_meshes(text: &str, name: &str, dir: &Path, meshes: &MeshMap) -> R<Scene> {
        Scene::parse_in(text, name, dir, None, Some(meshes))
    }

    fn parse_with(text: &str, name: &str, dir: &Path, mesh: Option<&Path>) -> R<Scene> {
        Scene::parse_in(text, name, dir, mesh, None)
    }

    fn parse_in(
        text: &str,
        name: &str,
        dir: &Path,
        mesh: Option<&Path>,
        meshes: Option<&MeshMap>,
    ) -> R<Scene> {
        let cx = Ctx {
            file: name.to_string(),
            text,
            dir: dir.to_path_buf(),
            meshes,
            inputs: Default::default(),
        };
        let mut f: file::SceneFile = toml::from_str(text).map_err(|e| {
            let span = e.span();
            let field = span
                .clone()
                .map(|s| key_at(text, s.start))
                .unwrap_or_default();
            cx.err(span, &field, e.message().trim().to_string())
        })?;
        if let Some(mesh) = mesh {
            let from_files: Vec<usize> = (0..f.object.len())
                .filter(|&i| f.object[i].get_ref().mesh.is_some())
                .collect();
            let [i] = from_files[..] else {
                return Err(cx.err(
                    None,
                    "object",
                    format!(
                        "a list of meshes needs exactly one object from a file; the scene has {}",
                        from_files.len()
                    ),
                ));
            };
            let o = f.object[i].get_mut();
            let span = o.mesh.as_ref().expect("filtered").span();
            // absolute, so it does not resolve against the scene's folder
            let abs = std::path::absolute(mesh).unwrap_or_else(|_| mesh.to_path_buf());
            o.mesh = Some(toml::Spanned::new(span, abs.display().to_string()));
        }
        let mut warnings = Vec::new();
        let render = render(&cx, f.render.as_ref())?;
        let camera = camera(&cx, f.camera.as_ref())?;
        let ambient = match f
            .ambient
            .as_ref()
            .map(|a| a.get_ref())
            .and_then(|a| a.intensity.as_ref())
        {
            Some(i) => rgb(&cx, i, "ambient.intensity")?,
            None => Rgb::zero(),
        };
        let lights = f
            .light
            .iter()
            .enumerate()
            .map(|(i, l)| light(&cx, l, i))
            .collect::<R<Vec<_>>>()?;
        let mut objects = Vec::with_capacity(f.object.len());
        let mut total: u64 = 0;
        for (i, o) in f.object.iter().enumerate() {
            let obj = object(&cx, o, i, &mut warnings)?;
            total += obj.mesh.triangle_count() as u64;
            if total > MAX_TRIANGLES {
                return Err(cx.at(
                    o,
                    &format!("object[{i}]"),
                    format!("the scene exceeds {MAX_TRIANGLES} triangles"),
                ));
            }
            objects.push(obj);
        }
        if objects.is_empty() {
            warnings.push(format!(
                "{name}: the scene has no objects; only the background is rendered"
            ));
        }
        if lights.is_empty() && render.model >= Model::Lambert {
            warnings.push(format!(
                "{name}: the scene has no lights; only emissive and ambient terms light it"
            ));
        }
        Ok(Scene {
            path: None,
            display_name: name.to_string(),
            content_hash: sha256_hex(text.as_bytes()),
            inputs: cx.inputs.into_inner(),
            render,
            camera,
            ambient,
            lights,
            objects,
            warnings,
            generated: None,
            camera_aspect: None,
        })
    }
}

/// How a scene changed by `--set` is named in messages: its file and the overrides, so that
/// an error's line (in the changed text) is not read as the file's.
pub fn name_with_overrides(file: &str, overrides: &[super::overrides::Override]) -> String {
    if overrides.is_empty() {
        return file.to_string();
    }
    let sets: Vec<String> = overrides.iter().map(|o| format!("--set {o}")).collect();
    format!("{file} with {}", sets.join(" "))
}

/// The value of an optional field.
fn g<T: Copy>(v: &S<T>) -> Option<T> {
    v.as_ref().map(|s| *s.get_ref())
}

use crate::inputs::sha256_hex;

/// The scene file's record first, then what its objects' loaders read.
fn with_scene_file(
    file: crate::inputs::InputFile,
    rest: crate::inputs::Inputs,
) -> crate::inputs::Inputs {
    let mut all = crate::inputs::Inputs::default();
    all.push(file);
    all.extend(rest);
    all
}

/// The dotted key whose value starts at `offset` (for serde's type errors, which give the
/// span of the value but not the field's name): the key before `=` on that line, prefixed
/// with the last table header above it.
fn key_at(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map(|i| i + 1).unwrap_or(0);
    let line = text[line_start..].lines().next().unwrap_or("");
    let key = line
        .split_once('=')
        .map(|(k, _)| k.trim().to_string())
        .filter(|k| {
            !k.is_empty()
                && k.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
        });
    let header = text[..line_start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    match (header, key) {
        (Some(h), Some(k)) => format!("{h}.{k}"),
        (None, Some(k)) => k,
        (Some(_), None) if line.trim_start().starts_with('[') => line
            .trim()
            .trim_matches(|c| c == '[' || c == ']')
            .to_string(),
        (Some(h), None) => h,
        (None, None) => String::new(),
    }
}

fn finite(cx: &Ctx, v: &Spanned<f64>, field: &str) -> R<f64> {
    let x = *v.get_ref();
    if !x.is_finite() {
        return Err(cx.at(v, field, format!("{x} is not a finite number")));
    }
    Ok(x)
}

fn non_negative(cx: &Ctx, v: &Spanned<f64>, field: &str) -> R<f64> {
    let x = finite(cx, v, field)?;
    if x < 0.0 {
        return Err(cx.at(v, field, format!("{x} is negative (must be ≥ 0)")));
    }
    Ok(x)
}

fn positive(cx: &Ctx, v: &Spanned<f64>, field: &str) -> R<f64> {
    let x = finite(cx, v, field)?;
    if !(x > 0.0) {
        return Err(cx.at(v, field, format!("{x} must be > 0")));
    }
    Ok(x)
}

fn vec3(cx: &Ctx, v: &Spanned<[f64; 3]>, field: &str) -> R<DVec3> {
    let a = *v.get_ref();
    if let Some(x) = a.iter().find(|x| !x.is_finite()) {
        return Err(cx.at(v, field, format!("{x} is not a finite number")));
    }
    Ok(DVec3::from_array(a))
}

fn nonzero(cx: &Ctx, v: &Spanned<[f64; 3]>, field: &str) -> R<DVec3> {
    let d = vec3(cx, v, field)?;
    if !(d.length_squared() > 0.0) || !d.length_squared().is_finite() {
        return Err(cx.at(v, field, "a zero-length vector has no direction"));
    }
    Ok(d)
}

fn rgb(cx: &Ctx, v: &Spanned<[f64; 3]>, field: &str) -> R<Rgb<f64>> {
    let c = vec3(cx, v, field)?;
    if let Some(x) = c.to_array().iter().find(|x| **x < 0.0) {
        return Err(cx.at(
            v,
            field,
            format!("{x} is negative (coefficients and intensities must be ≥ 0)"),
        ));
    }
    Ok(Rgb::new(c.x, c.y, c.z))
}

fn side(cx: &Ctx, v: &Spanned<u32>, field: &str) -> R<u32> {
    let x = *v.get_ref();
    if x == 0 || x > MAX_SIDE {
        return Err(cx.at(v, field, format!("{x} is outside 1..={MAX_SIDE} pixels")));
    }
    Ok(x)
}

fn render(cx: &Ctx, r: Option<&Spanned<file::RenderFile>>) -> R<RenderSettings> {
    let empty;
    let r = match r {
        Some(r) => r.get_ref(),
        None => {
            empty = toml::from_str::<file::RenderFile>("").expect("empty table");
            &empty
        }
    };
    let exposure = match &r.exposure {
        Some(e) => non_negative(cx, e, "render.exposure")?,
        None => 1.0,
    };
    let tone = match g(&r.tone).unwrap_or(ToneKind::Clamp) {
        ToneKind::Clamp => Tone::Clamp,
        ToneKind::Normalize => Tone::Normalize,
        ToneKind::Exposure => Tone::Exposure { exposure },
    };
    let spp = match &r.spp {
        Some(s) if *s.get_ref() == 0 || *s.get_ref() > MAX_SPP => {
            return Err(cx.at(
                s,
                "render.spp",
                format!("{} is outside 1..={MAX_SPP}", s.get_ref()),
            ));
        }
        Some(s) => *s.get_ref(),
        None => 1,
    };
    Ok(RenderSettings {
        width: r
            .width
            .as_ref()
            .map(|w| side(cx, w, "render.width"))
            .transpose()?
            .unwrap_or(640),
        height: r
            .height
            .as_ref()
            .map(|h| side(cx, h, "render.height"))
            .transpose()?
            .unwrap_or(480),
        model: g(&r.model).unwrap_or(Model::Phong),
        shading: g(&r.shading).unwrap_or(super::ShadingMode::Phong),
        interpolation: g(&r.interpolation).unwrap_or(super::Interpolation::Perspective),
        flat_at: g(&r.flat_at).unwrap_or(super::FlatAt::Centroid),
        viewer: g(&r.viewer).unwrap_or(super::Viewer::Local),
        tone,
        background: match &r.background {
            Some(b) => rgb(cx, b, "render.background")?.to_f64_array(),
            None => [0.0; 3],
        },
        spp,
        shadows: g(&r.shadows).unwrap_or(false),
        two_sided: g(&r.two_sided).unwrap_or(false),
    })
}

fn camera(cx: &Ctx, c: Option<&Spanned<file::CameraFile>>) -> R<Camera> {
    let mut cam = Camera {
        eye: DVec3::new(0.0, 0.0, 4.0),
        target: DVec3::ZERO,
        up: DVec3::Y,
        fov_y: 40f64.to_radians(),
        near: 0.05,
        far: 100.0,
    };
    let Some(c) = c else { return Ok(cam) };
    let span = c.span();
    let c = c.get_ref();
    if let Some(v) = &c.eye {
        cam.eye = vec3(cx, v, "camera.eye")?;
    }
    if let Some(v) = &c.target {
        cam.target = vec3(cx, v, "camera.target")?;
    }
    if let Some(v) = &c.up {
        cam.up = nonzero(cx, v, "camera.up")?;
    }
    let f = cam.target - cam.eye;
    let place = c
        .target
        .as_ref()
        .or(c.eye.as_ref())
        .map(|s| s.span())
        .unwrap_or(span.clone());
    if !(f.length_squared() > 0.0) {
        return Err(cx.err(
            Some(place),
            "camera.target",
            "eye == target: the camera has no view direction",
        ));
    }
    let up_span = c.up.as_ref().map(|s| s.span()).unwrap_or(span.clone());
    if !(f.normalize().cross(cam.up.normalize()).length() > 1e-9) {
        return Err(cx.err(
            Some(up_span),
            "camera.up",
            "up is parallel to the view direction (target − eye)",
        ));
    }
    if let Some(v) = &c.fov_y_deg {
        let x = finite(cx, v, "camera.fov_y_deg")?;
        if !(x > 0.0 && x < 180.0) {
            return Err(cx.at(
                v,
                "camera.fov_y_deg",
                format!("{x} is outside (0, 180) degrees"),
            ));
        }
        cam.fov_y = x.to_radians();
    }
    if let Some(v) = &c.near {
        cam.near = positive(cx, v, "camera.near")?;
    }
    if let Some(v) = &c.far {
        cam.far = positive(cx, v, "camera.far")?;
    }
    if !(cam.far > cam.near) {
        let s = c.far.as_ref().or(c.near.as_ref()).map(|s| s.span());
        return Err(cx.err(
            s,
            "camera.far",
            format!("far ({}) must be greater than near ({})", cam.far, cam.near),
        ));
    }
    Ok(cam)
}

/// A `[[light]]` table's field, required by its kind.
fn need(
    cx: &Ctx,
    v: &S<[f64; 3]>,
    span: &std::ops::Range<usize>,
    field: &str,
    kind: &str,
) -> R<Spanned<[f64; 3]>> {
    v.clone().ok_or_else(|| {
        let f = field.rsplit('.').next().unwrap_or(field);
        cx.err(
            Some(span.clone()),
            field,
            format!("a {kind} light needs `{f}`"),
        )
    })
}

fn light(cx: &Ctx, l: &Spanned<file::LightFile>, i: usize) -> R<Light<f64>> {
    let span = l.span();
    let l = l.get_ref();
    let name = |f: &str| format!("light[{i}].{f}");
    let kind = match &l.kind {
        Some(k) => *k.get_ref(),
        None => {
            return Err(cx.err(
                Some(span),
                &name("kind"),
                "missing field `kind` (point, directional, spot or area)",
            ));
        }
    };
    let kind_name = match kind {
        LightKind::Point => "point",
        LightKind::Directional => "directional",
        LightKind::Spot => "spot",
        LightKind::Area => "area",
    };
    light_fields_apply(cx, l, kind, kind_name, i)?;
    let field = |v: &S<[f64; 3]>, f: &str| need(cx, v, &span, &name(f), kind_name);
    let intensity = rgb(cx, &field(&l.intensity, "intensity")?, &name("intensity"))?;
    let attenuation = light_attenuation(cx, l, i)?;
    let emitter = match kind {
        LightKind::Point => Emitter::Point {
            position: vec3(cx, &field(&l.position, "position")?, &name("position"))?.v3(),
        },
        LightKind::Directional => Emitter::Directional {
            direction: nonzero(cx, &field(&l.direction, "direction")?, &name("direction"))?
                .normalize()
                .v3(),
        },
        LightKind::Spot => spot_emitter(cx, l, &span, i)?,
        LightKind::Area => {
            let position = vec3(cx, &field(&l.position, "position")?, &name("position"))?;
            let u = vec3(cx, &field(&l.u, "u")?, &name("u"))?;
            let v_s = field(&l.v, "v")?;
            let v = vec3(cx, &v_s, &name("v"))?;
            if !(u.cross(v).length_squared() > 0.0) {
                return Err(cx.at(&v_s, &name("v"), "u × v = 0: the rectangle has no area"));
            }
            let samples = area_samples(cx, l, &span, i)?;
            return Ok(Light::area(position, u, v, samples, intensity, attenuation));
        }
    };
    Ok(Light {
        intensity,
        attenuation,
        emitter,
    })
}

/// Fields that do not apply to a light's kind are errors, not silently ignored.
fn light_fields_apply(
    cx: &Ctx,
    l: &file::LightFile,
    kind: LightKind,
    kind_name: &str,
    i: usize,
) -> R<()> {
    let present: [(&str, Option<std::ops::Range<usize>>); 8] = [
        ("position", l.position.as_ref().map(|s| s.span())),
        ("direction", l.direction.as_ref().map(|s| s.span())),
        ("attenuation", l.attenuation.as_ref().map(|s| s.span())),
        ("cutoff_deg", l.cutoff_deg.as_ref().map(|s| s.span())),
        ("exponent", l.exponent.as_ref().map(|s| s.span())),
        ("u", l.u.as_ref().map(|s| s.span())),
        ("v", l.v.as_ref().map(|s| s.span())),
        ("samples", l.samples.as_ref().map(|s| s.span())),
    ];
    let allowed: &[&str] = match kind {
        LightKind::Point => &["position", "attenuation"],
        LightKind::Directional => &["direction"],
        LightKind::Spot => &[
            "position",
            "direction",
            "cutoff_deg",
            "exponent",
            "attenuation",
        ],
        LightKind::Area => &["position", "u", "v", "samples", "attenuation"],
    };
    for (f, s) in &present {
        if let Some(s) = s {
            if !allowed.contains(f) {
                return Err(cx.err(
                    Some(s.clone()),
                    &format!("light[{i}].{f}"),
                    format!("field `{f}` does not apply to a {kind_name} light"),
                ));
            }
        }
    }
    Ok(())
}

/// `attenuation = [c1, c2, c3]`: non-negative, not all zero (None: `f_att = 1`).
fn light_attenuation(cx: &Ctx, l: &file::LightFile, i: usize) -> R<Option<[f64; 3]>> {
    let name = format!("light[{i}].attenuation");
    let Some(a) = &l.attenuation else {
        return Ok(None);
    };
    let c = rgb(cx, a, &name)?;
    if c.is_zero() {
        return Err(cx.at(
            a,
            &name,
            "c1 = c2 = c3 = 0 makes f_att = 1/0 (omit the field for no attenuation)",
        ));
    }
    Ok(Some(c.to_f64_array()))
}

/// A spot light's position, axis, cone (`cutoff_deg` in (0, 90]) and falloff exponent.
fn spot_emitter(
    cx: &Ctx,
    l: &file::LightFile,
    span: &std::ops::Range<usize>,
    i: usize,
) -> R<Emitter<f64>> {
    let name = |f: &str| format!("light[{i}].{f}");
    let position = vec3(
        cx,
        &need(cx, &l.position, span, &name("position"), "spot")?,
        &name("position"),
    )?;
    let direction = need(cx, &l.direction, span, &name("direction"), "spot")?;
    let axis = nonzero(cx, &direction, &name("direction"))?.normalize();
    let cutoff = match &l.cutoff_deg {
        Some(c) => {
            let x = finite(cx, c, &name("cutoff_deg"))?;
            if !(x > 0.0 && x <= 90.0) {
                return Err(cx.at(
                    c,
                    &name("cutoff_deg"),
                    format!("{x} is outside (0, 90] degrees"),
                ));
            }
            x
        }
        None => {
            return Err(cx.err(
                Some(span.clone()),
                &name("cutoff_deg"),
                "a spot light needs `cutoff_deg`",
            ));
        }
    };
    let exponent = match &l.exponent {
        Some(e) => non_negative(cx, e, &name("exponent"))?,
        None => 0.0,
    };
    Ok(Emitter::Spot {
        position: position.v3(),
        axis: axis.v3(),
        cos_cutoff: cutoff.to_radians().cos(),
        exponent,
    })
}

/// An area light's sample grid: at least 1 × 1, at most 65536 samples.
fn area_samples(
    cx: &Ctx,
    l: &file::LightFile,
    span: &std::ops::Range<usize>,
    i: usize,
) -> R<[u32; 2]> {
    let name = format!("light[{i}].samples");
    let Some(s) = &l.samples else {
        return Err(cx.err(Some(span.clone()), &name, "an area light needs `samples`"));
    };
    let [a, b] = *s.get_ref();
    if a == 0 || b == 0 {
        return Err(cx.at(s, &name, "an area light needs at least 1 × 1 samples"));
    }
    if a as u64 * b as u64 > 65536 {
        return Err(cx.at(s, &name, format!("{a} × {b} samples is more than 65536")));
    }
    Ok([a, b])
}

/// The shape parameters an object may set, where they are, and which shapes take them.
type ShapeParams<'a> = [(&'a str, Option<std::ops::Range<usize>>, &'a [ShapeKind]); 8];

fn shape_params(o: &file::ObjectFile) -> ShapeParams<'static> {
    use ShapeKind::*;
    [
        (
            "subdivisions",
            o.subdivisions.as_ref().map(|s| s.span()),
            &[Icosphere, Plane, Cube],
        ),
        (
            "segments",
            o.segments.as_ref().map(|s| s.span()),
            &[UvSphere, Torus, Cylinder],
        ),
        (
            "rings",
            o.rings.as_ref().map(|s| s.span()),
            &[UvSphere, Torus],
        ),
        (
            "radius",
            o.radius.as_ref().map(|s| s.span()),
            &[Icosphere, UvSphere, Cylinder],
        ),
        (
            "major_radius",
            o.major_radius.as_ref().map(|s| s.span()),
            &[Torus],
        ),
        (
            "minor_radius",
            o.minor_radius.as_ref().map(|s| s.span()),
            &[Torus],
        ),
        ("size", o.size.as_ref().map(|s| s.span()), &[Plane, Cube]),
        ("height", o.height.as_ref().map(|s| s.span()), &[Cylinder]),
    ]
}

/// An object's triangles as its source gives them: to have their normals built, or built
/// already (a mesh-cache hit).
enum Triangles {
    Source(geometry::SourceMesh),
    Built(geometry::Mesh),
}

/// Where an object's triangles come from: the triangles, their source, its MTL materials,
/// the name it goes by when it has none, the key of what determines its mesh (for the
/// frame cache; `None` for an in-memory mesh), and a mesh-cache entry to write once the
/// normals are built.
struct Source {
    triangles: Triangles,
    source: ObjectSource,
    mtl: Vec<Option<geometry::obj::MtlMaterial>>,
    display: String,
    key: Option<[u8; 32]>,
    pending: Option<crate::cache::mesh::Pending>,
}

/// The key of a mesh that is not cached itself, for the frame cache: its kind, what it was
/// made from and its normal options.
fn mesh_key(kind: &str, parts: &[&str], options: &NormalOptions) -> [u8; 32] {
    let mut k = crate::cache::Key::new(crate::cache::Kind::Mesh);
    k.text(kind);
    for p in parts {
        k.text(p);
    }
    k.text(&serde_json::to_string(options).expect("plain fields"))
        .finish()
}

/// `mesh = "x.glb"`: the glTF's meshes as one object ([`super::gltf::mesh_object`]): all of
/// the scene's, a `node`'s subtree, or one `mesh_index`.
fn gltf_mesh_source(
    cx: &Ctx,
    o: &file::ObjectFile,
    m: &Spanned<String>,
    path: PathBuf,
    (i, options): (usize, &NormalOptions),
    warnings: &mut Vec<String>,
) -> R<Source> {
    use super::gltf::MeshPick;
    let pick = match (&o.node, &o.mesh_index) {
        (Some(n), Some(_)) => {
            return Err(cx.at(
                n,
                &format!("object[{i}].node"),
                "give either `node` or `mesh_index`, not both",
            ));
        }
        (Some(n), None) => MeshPick::Node(n.get_ref()),
        (None, Some(k)) => MeshPick::Mesh(*k.get_ref() as usize),
        (None, None) => MeshPick::Scene,
    };
    let (mesh, materials, w, read) =
        super::gltf::mesh_object(&path, &pick).map_err(|e| SceneError {
            file: e.path.display().to_string(),
            line: e.line,
            field: (!e.pointer.is_empty()).then_some(e.pointer.clone()),
            message: format!(
                "{} (mesh of object[{i}].mesh in {}, line {})",
                e.message,
                cx.file,
                cx.line_of(m.span().start)
            ),
        })?;
    warnings.extend(w);
    let mut parts = vec![path.to_string_lossy().into_owned(), format!("{pick:?}")];
    for f in read.files() {
        parts.push(f.path.to_string_lossy().into_owned());
        parts.push(f.sha256.clone());
    }
    let parts: Vec<&str> = parts.iter().map(String::as_str).collect();
    let key = mesh_key("gltf", &parts, options);
    cx.inputs.borrow_mut().extend(read);
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(Source {
        triangles: Triangles::Source(mesh),
        source: ObjectSource::File(path),
        mtl: materials.into_iter().map(Some).collect(),
        display: stem,
        key: Some(key),
        pending: None,
    })
}

/// `mesh = "…"`: the OBJ (and its MTL) read, no shape parameter allowed.
fn mesh_source(
    cx: &Ctx,
    o: &file::ObjectFile,
    m: &Spanned<String>,
    params: &ShapeParams,
    (i, options): (usize, &NormalOptions),
    warnings: &mut Vec<String>,
) -> R<Source> {
    let name = |f: &str| format!("object[{i}].{f}");
    if let Some((p, Some(s), _)) = params.iter().find(|(_, s, _)| s.is_some()) {
        return Err(cx.err(
            Some(s.clone()),
            &name(p),
            format!("`{p}` is a shape parameter; it does not apply to a mesh"),
        ));
    }
    if let Some(mem) = cx.meshes.and_then(|map| map.get(m.get_ref())) {
        let stem = Path::new(m.get_ref())
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        return Ok(Source {
            triangles: Triangles::Source(mem.mesh.clone()),
            source: mem.source.clone(),
            mtl: mem.materials.clone(),
            display: stem,
            key: mem
                .key
                .map(|k| mesh_key("memory", &[&crate::inputs::hex(&k)], options)),
            pending: None,
        });
    }
    let path = cx.dir.join(m.get_ref());
    if super::gltf::is_gltf(&path) {
        return gltf_mesh_source(cx, o, m, path, (i, options), warnings);
    }
    for (f, s) in [
        ("node", o.node.as_ref().map(|s| s.span())),
        ("mesh_index", o.mesh_index.as_ref().map(|s| s.span())),
    ] {
        if let Some(s) = s {
            return Err(cx.err(
                Some(s),
                &name(f),
                format!(
                    "`{f}` picks from a glTF mesh (.gltf, .glb); this mesh is an {}",
                    if geometry::ply::is_ply(&path) {
                        "PLY"
                    } else {
                        "OBJ"
                    }
                ),
            ));
        }
    }
    let obj_error = |e: geometry::obj::ObjError| SceneError {
        file: e.path.display().to_string(),
        line: e.line,
        field: None,
        message: format!(
            "{} (mesh of {} in {}, line {})",
            e.message,
            name("mesh"),
            cx.file,
            cx.line_of(m.span().start)
        ),
    };
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let Some(config) = crate::cache::config() else {
        let data = geometry::load_mesh_file(&path).map_err(obj_error)?;
        warnings.extend(data.warnings.iter().cloned());
        cx.inputs.borrow_mut().extend(data.inputs);
        return Ok(Source {
            triangles: Triangles::Source(data.mesh),
            source: ObjectSource::File(path),
            mtl: data.materials,
            display: stem,
            key: None,
            pending: None,
        });
    };
    cached_obj(cx, path, stem, config, options, warnings).map_err(obj_error)
}

/// An OBJ object with the mesh cache on: the file hashed, then its mesh from the cache, or
/// (a miss) the OBJ read, with the entry to write once the normals are built. A file that
/// cannot be hashed (not a regular file, unreadable) is read as without the cache, so that
/// its error is the reader's.
fn cached_obj(
    cx: &Ctx,
    path: PathBuf,
    stem: String,
    config: crate::cache::Config,
    options: &NormalOptions,
    warnings: &mut Vec<String>,
) -> Result<Source, geometry::obj::ObjError> {
    use crate::cache::{Kind, Outcome, mesh};
    let digest = mesh::file_digest(&path);
    let key = digest.map(|d| mesh::key(&path, &d, options));
    let rebuilt = match key.map(|k| mesh::load(&config, &k, &path)) {
        Some(Ok(Some(hit))) => {
            let key = key.expect("matched");
            crate::cache::record(
                Kind::Mesh,
                config.entry_path(Kind::Mesh, &key),
                Outcome::Hit,
            );
            warnings.extend(hit.warnings);
            let geometry = obj_geometry_key(&key, &hit.inputs);
            cx.inputs.borrow_mut().extend(hit.inputs);
            return Ok(Source {
                triangles: Triangles::Built(hit.mesh),
                source: ObjectSource::File(path),
                mtl: hit.materials,
                display: stem,
                key: Some(geometry),
                pending: None,
            });
        }
        Some(Err(why)) => Some(why),
        _ => None,
    };
    // the bytes parsed are hashed again: a file changed since `digest` is not written under
    // the old key
    let ((data, read_digest), read) = crate::inputs::read_then(&path, |bytes| {
        rayon::join(
            || geometry::parse_mesh_file(bytes, &path),
            || mesh::digest(bytes),
        )
    })
    .map_err(|e| geometry::obj::ObjError {
        path: path.clone(),
        line: None,
        message: format!(
            "cannot read the {} file: {e}",
            if geometry::ply::is_ply(&path) {
                "PLY"
            } else {
                "OBJ"
            }
        ),
    })?;
    let data = data?;
    let mut inputs = crate::inputs::Inputs::default();
    inputs.push(read);
    inputs.extend(data.inputs);
    warnings.extend(data.warnings.iter().cloned());
    cx.inputs.borrow_mut().extend(inputs.clone());
    let key = key.filter(|_| digest == Some(read_digest));
    let geometry = obj_geometry_key(&mesh::key(&path, &read_digest, options), &inputs);
    Ok(Source {
        triangles: Triangles::Source(data.mesh),
        source: ObjectSource::File(path),
        mtl: data.materials.clone(),
        display: stem,
        key: Some(geometry),
        pending: key.map(|key| mesh::Pending {
            config,
            key,
            materials: data.materials,
            warnings: data.warnings,
            inputs,
            absent: data.absent,
            rebuilt,
        }),
    })
}

/// An OBJ object's geometry key: its mesh key and the hashes of every file read (the MTL
/// files decide which faces share a material slot, so they shape the frame too).
fn obj_geometry_key(mesh_key: &[u8; 32], inputs: &crate::inputs::Inputs) -> [u8; 32] {
    let mut k = crate::cache::Key::new(crate::cache::Kind::Mesh);
    k.text("obj object").bytes(mesh_key);
    for f in inputs.files() {
        k.text(&f.sha256);
    }
    k.finish()
}

/// `shape = "…"` and its parameters (only the shape's own, each in range), generated.
fn shape_source(
    cx: &Ctx,
    o: &file::ObjectFile,
    k: &Spanned<ShapeKind>,
    params: &ShapeParams,
    span: &std::ops::Range<usize>,
    (i, options): (usize, &NormalOptions),
) -> R<Source> {
    let name = |f: &str| format!("object[{i}].{f}");
    let kind = *k.get_ref();
    for (p, s, kinds) in params {
        if let Some(s) = s {
            if !kinds.contains(&kind) {
                return Err(cx.err(
                    Some(s.clone()),
                    &name(p),
                    format!("`{p}` does not apply to shape {}", shape_name(kind)),
                ));
            }
        }
    }
    let pos = |v: &S<f64>, f: &str, d: f64| -> R<f64> {
        v.as_ref()
            .map(|s| positive(cx, s, &name(f)))
            .transpose()
            .map(|x| x.unwrap_or(d))
    };
    let count = |v: &S<u32>, f: &str, d: u32, lo: u32, hi: u32| -> R<u32> {
        let x = v.as_ref().map(|s| *s.get_ref()).unwrap_or(d);
        if x < lo || x > hi {
            let s = v.as_ref().map(|s| s.span()).unwrap_or(span.clone());
            return Err(cx.err(Some(s), &name(f), format!("{x} is outside {lo}..={hi}")));
        }
        Ok(x)
    };
    let shape = match kind {
        ShapeKind::Icosphere => Shape::Icosphere {
            radius: pos(&o.radius, "radius", 1.0)?,
            subdivisions: count(&o.subdivisions, "subdivisions", 3, 0, 10)?,
        },
        ShapeKind::UvSphere => Shape::UvSphere {
            radius: pos(&o.radius, "radius", 1.0)?,
            segments: count(&o.segments, "segments", 32, 3, 1 << 14)?,
            rings: count(&o.rings, "rings", 16, 2, 1 << 14)?,
        },
        ShapeKind::Torus => Shape::Torus {
            major_radius: pos(&o.major_radius, "major_radius", 1.0)?,
            minor_radius: pos(&o.minor_radius, "minor_radius", 0.3)?,
            segments: count(&o.segments, "segments", 64, 3, 1 << 14)?,
            rings: count(&o.rings, "rings", 32, 3, 1 << 14)?,
        },
        ShapeKind::Plane => Shape::Plane {
            size: pos(&o.size, "size", 2.0)?,
            subdivisions: count(&o.subdivisions, "subdivisions", 0, 0, 13)?,
        },
        ShapeKind::Cube => Shape::Cube {
            size: pos(&o.size, "size", 2.0)?,
            subdivisions: count(&o.subdivisions, "subdivisions", 0, 0, 11)?,
        },
        ShapeKind::Cylinder => Shape::Cylinder {
            radius: pos(&o.radius, "radius", 1.0)?,
            height: pos(&o.height, "height", 2.0)?,
            segments: count(&o.segments, "segments", 32, 3, 1 << 20)?,
        },
    };
    if shape.triangle_count() > MAX_TRIANGLES {
        return Err(cx.err(
            Some(k.span()),
            &name("shape"),
            format!(
                "{} triangles is more than {MAX_TRIANGLES}",
                shape.triangle_count()
            ),
        ));
    }
    let key = mesh_key(
        "shape",
        &[&serde_json::to_string(&shape).expect("plain fields")],
        options,
    );
    Ok(Source {
        triangles: Triangles::Source(shape.mesh()),
        source: ObjectSource::Shape(shape),
        mtl: vec![None],
        display: shape.name().to_string(),
        key: Some(key),
        pending: None,
    })
}

/// `normals`, `weighting`, `crease_deg` (in [0, 180]) and `weld`, with their defaults.
fn normal_options(cx: &Ctx, o: &file::ObjectFile, i: usize) -> R<NormalOptions> {
    let name = format!("object[{i}].crease_deg");
    let crease_deg = match &o.crease_deg {
        Some(c) => {
            let x = finite(cx, c, &name)?;
            if !(0.0..=180.0).contains(&x) {
                return Err(cx.at(c, &name, format!("{x} is outside [0, 180] degrees")));
            }
            x
        }
        None => 180.0,
    };
    Ok(NormalOptions {
        source: g(&o.normals).unwrap_or(NormalSource::File),
        weighting: g(&o.weighting).unwrap_or(Weighting::Uniform),
        crease_deg,
        weld: g(&o.weld).unwrap_or(true),
    })
}

/// `[object.transform]`: `M = T·R·S` (identity without it).
fn transform(cx: &Ctx, o: &file::ObjectFile, i: usize) -> R<glam::DMat4> {
    let Some(t) = &o.transform else {
        return Ok(glam::DMat4::IDENTITY);
    };
    let t = t.get_ref();
    if let Some(m) = &t.matrix {
        return matrix(cx, t, m, i);
    }
    let get = |v: &S<[f64; 3]>, f: &str, d: DVec3| -> R<DVec3> {
        v.as_ref()
            .map(|s| vec3(cx, s, &format!("object[{i}].transform.{f}")))
            .transpose()
            .map(|x| x.unwrap_or(d))
    };
    Ok(model_matrix(
        get(&t.scale, "scale", DVec3::ONE)?,
        get(&t.rotate_deg, "rotate_deg", DVec3::ZERO)?,
        get(&t.translate, "translate", DVec3::ZERO)?,
    ))
}

/// `transform.matrix`: finite, affine (last row `[0, 0, 0, 1]`), alone in its table.
fn matrix(
    cx: &Ctx,
    t: &file::TransformFile,
    m: &Spanned<[[f64; 4]; 4]>,
    i: usize,
) -> R<glam::DMat4> {
    let name = format!("object[{i}].transform.matrix");
    for (f, s) in [
        ("scale", t.scale.as_ref().map(|s| s.span())),
        ("rotate_deg", t.rotate_deg.as_ref().map(|s| s.span())),
        ("translate", t.translate.as_ref().map(|s| s.span())),
    ] {
        if let Some(s) = s {
            return Err(cx.err(
                Some(s),
                &format!("object[{i}].transform.{f}"),
                "give either `matrix` or scale/rotate_deg/translate, not both",
            ));
        }
    }
    let rows = *m.get_ref();
    if rows.iter().flatten().any(|x| !x.is_finite()) {
        return Err(cx.at(m, &name, "every entry must be finite"));
    }
    if rows[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(cx.at(
            m,
            &name,
            format!(
                "the last row is {:?}; an affine matrix has [0, 0, 0, 1]",
                rows[3]
            ),
        ));
    }
    Ok(glam::DMat4::from_cols_array_2d(&rows).transpose())
}

fn object(
    cx: &Ctx,
    o: &Spanned<file::ObjectFile>,
    i: usize,
    warnings: &mut Vec<String>,
) -> R<Object> {
    let span = o.span();
    let o = o.get_ref();
    let name = |f: &str| format!("object[{i}].{f}");
    let params = shape_params(o);
    let normal_options = normal_options(cx, o, i)?;
    let at = (i, &normal_options);
    let src = match (&o.mesh, &o.shape) {
        (Some(m), Some(_)) => {
            return Err(cx.at(m, &name("mesh"), "give either `mesh` or `shape`, not both"));
        }
        (None, None) => {
            return Err(cx.err(
                Some(span),
                &name("mesh"),
                "an object needs `mesh` (an OBJ file) or `shape`",
            ));
        }
        (Some(m), None) => mesh_source(cx, o, m, &params, at, warnings)?,
        (None, Some(k)) => {
            if let Some(n) = o
                .node
                .as_ref()
                .map(|n| n.span())
                .or(o.mesh_index.as_ref().map(|k| k.span()))
            {
                return Err(cx.err(
                    Some(n),
                    &name("node"),
                    "`node` and `mesh_index` pick from a glTF mesh, not a shape",
                ));
            }
            shape_source(cx, o, k, &params, &span, at)?
        }
    };
    let Source {
        triangles,
        source,
        mtl,
        display,
        key,
        pending,
    } = src;
    let mesh = match triangles {
        Triangles::Built(mesh) => mesh,
        Triangles::Source(src) => {
            let mesh = geometry::normals::build(&src, &normal_options).map_err(|e| {
                let s = o.normals.as_ref().map(|s| s.span()).unwrap_or(span.clone());
                cx.err(Some(s), &name("normals"), e.to_string())
            })?;
            drop(src);
            if let Some(p) = pending {
                p.store(&mesh);
            }
            mesh
        }
    };
    let world_from_object = transform(cx, o, i)?;
    let materials = mtl
        .iter()
        .map(|m| material(cx, m.as_ref(), o.material.as_ref(), i, &display))
        .collect::<R<Vec<_>>>()?;
    let degenerate = mesh.degenerate_count();
    if degenerate > 0 {
        warnings.push(format!(
            "{}: {} has {degenerate} zero-area triangle(s); no path shades them",
            cx.file,
            name("mesh")
        ));
    }
    Ok(Object {
        name: o
            .name
            .as_ref()
            .map(|n| n.get_ref().clone())
            .unwrap_or(display),
        source,
        normal_options,
        world_from_object,
        mesh,
        materials,
        geometry_key: key,
    })
}

fn shape_name(k: ShapeKind) -> &'static str {
    match k {
        ShapeKind::Icosphere => "icosphere",
        ShapeKind::UvSphere => "uv-sphere",
        ShapeKind::Torus => "torus",
        ShapeKind::Plane => "plane",
        ShapeKind::Cube => "cube",
        ShapeKind::Cylinder => "cylinder",
    }
}

/// Format defaults, then the MTL's values, then the scene's `[object.material]`, field by field.
fn material(
    cx: &Ctx,
    mtl: Option<&geometry::obj::MtlMaterial>,
    over: Option<&Spanned<file::MaterialFile>>,
    i: usize,
    mesh_name: &str,
) -> R<Material<f64>> {
    let mut m = Material::default();
    if let Some(t) = mtl {
        let check = |c: [f64; 3], f: &str| -> R<Rgb<f64>> {
            if c.iter().any(|x| !x.is_finite() || *x < 0.0) {
                return Err(SceneError {
                    file: mesh_name.to_string(),
                    line: None,
                    field: Some(format!("MTL {f}")),
                    message: format!(
                        "{c:?} must be finite and ≥ 0 (material of object[{i}] in {})",
                        cx.file
                    ),
                });
            }
            Ok(Rgb::new(c[0], c[1], c[2]))
        };
        if let Some(c) = t.ka {
            m.ka = check(c, "Ka")?;
        }
        if let Some(c) = t.kd {
            m.kd = check(c, "Kd")?;
        }
        if let Some(c) = t.ks {
            m.ks = check(c, "Ks")?;
        }
        if let Some(c) = t.ke {
            m.ke = check(c, "Ke")?;
        }
        if let Some(n) = t.ns {
            m.shininess = check([n; 3], "Ns")?.r;
        }
    }
    if let Some(o) = over {
        let o = o.get_ref();
        let name = |f: &str| format!("object[{i}].material.{f}");
        if let Some(c) = &o.ke {
            m.ke = rgb(cx, c, &name("ke"))?;
        }
        if let Some(c) = &o.ka {
            m.ka = rgb(cx, c, &name("ka"))?;
        }
        if let Some(c) = &o.kd {
            m.kd = rgb(cx, c, &name("kd"))?;
        }
        if let Some(c) = &o.ks {
            m.ks = rgb(cx, c, &name("ks"))?;
        }
        if let Some(n) = &o.n {
            m.shininess = non_negative(cx, n, &name("n"))?;
        }
    }
    Ok(m)
}
