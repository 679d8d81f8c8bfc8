//! A glTF 2.0 file is a scene: `refshade render scene.glb` converts it into the scene
//! format by stated rules (docs/gltf.md) and renders that. The conversion is a scene file's
//! text plus one mesh per (glTF mesh, primitive); `refshade convert` writes both out (the
//! meshes as OBJ), and rendering what it wrote gives the same image bits, because the glTF
//! path itself goes through that text ([`Scene::from_gltf`]).
//!
//! The rules, in short (every constant is named below):
//! - **Objects**: one per primitive of every node with a mesh, nodes depth-first (a node
//!   before its children), primitives in order; triangle ids count through them in that
//!   order. `M` is the node's world matrix (`transform.matrix`). Normals: `NORMAL` when given
//!   (`normals = "file"`, through `M`'s cofactor as everywhere), else faceted (glTF's "flat
//!   normals" rule). A node whose matrix mirrors (`det < 0`) gets its primitive with the
//!   winding reversed and the normals negated, which is glTF's "clockwise is front" rule
//!   expressed through the cofactor.
//! - **Camera**: the first perspective camera met in that order (or `--camera NAME|INDEX`):
//!   eye at the node's origin, looking along its −z, up its +y; `yfov`, `znear`; `zfar`, or
//!   for an infinite camera [`FAR_FACTOR`] × the farthest scene point's distance. The image
//!   is 640 wide and as tall as `aspectRatio` asks. Orthographic cameras are refused.
//!   No camera (or `--camera frame`): the bare-mesh framing rule ([`super::bare`]).
//! - **Lights** (`KHR_lights_punctual`): `I_p = colour · intensity / π`, so that
//!   `kd · I_p · N·L` equals glTF's Lambertian lobe `(baseColour/π) · E · N·L` (candela for
//!   point and spot lights at the distance's inverse square, lux for directional). Point and
//!   spot lights: `attenuation = [0, 0, 1]` (`f_att = min(1, 1/d²)`); `range` is not
//!   modelled (a warning). Spot: `cutoff_deg` = the outer cone; `exponent` puts
//!   `cos^e = 1/4` at the cosine halfway between the cones, where glTF's smooth falloff is
//!   `(1/2)² = 1/4` ([`spot_exponent`]). No lights: the bare-mesh light and ambient 0.1.
//! - **Exposure** (the 8-bit image only; float outputs hold `I`): `tone = "exposure"` with
//!   `exposure = 1 / E`, `E` the largest channel of `Σ I_p · f_att(d)` over the lights at
//!   the scene's centre: a white Lambertian surface there facing every light is display
//!   white, whatever the photometric scale (a Blender export's 683 lm/W included).
//! - **Materials** ([`classic`]): `kd = baseColour·(1 − metallic)`, `ks = mix(F0, baseColour,
//!   metallic)` with the dielectric `F0 = min(((ior−1)/(ior+1))² · specularColour, 1) ·
//!   specular`, `n = 2/α² − 2` with `α = max(roughness², 10⁻³)` (Blinn-Phong's match to a
//!   Beckmann lobe; the model is `blinn-phong`), `ka = kd`, `ke = emissive · strength`;
//!   unlit: `ke = baseColour` only; `extras.refshade` sets any of `ke ka kd ks n` exactly.

use std::fmt::Write as _;
use std::path::Path;

use glam::{DMat3, DMat4, DVec3};

use super::load::{MemoryMesh, MeshMap, SceneError};
use super::{ObjectSource, Scene, bare};
use crate::geometry::SourceMesh;
use crate::geometry::gltf::{Document, GltfError, Placed};

/// An infinite camera's `far`: this many times the distance from the eye to the farthest
/// point of the scene's bounding sphere.
pub const FAR_FACTOR: f64 = 2.0;
/// The smallest roughness α (`roughness²`) mapped to a shininess: `n ≤ 2/α² − 2 ≈ 2·10⁶`.
pub const MIN_ALPHA: f64 = 1e-3;
/// The image width of a converted scene (its height follows the camera's aspect).
pub const WIDTH: u32 = 640;

/// Which camera a glTF scene is seen through (`--camera`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum CameraChoice {
    /// The first perspective camera in node order, else the framing rule.
    #[default]
    First,
    /// A camera by index into `cameras`.
    Index(usize),
    /// A camera by its name or its node's name.
    Name(String),
    /// The bare-mesh framing rule, whatever cameras the file has.
    Frame,
}

impl CameraChoice {
    /// `--camera`'s value: an index, `frame`, or a name.
    pub fn parse(s: &str) -> CameraChoice {
        match s.parse::<usize>() {
            Ok(i) => CameraChoice::Index(i),
            Err(_) if s == "frame" => CameraChoice::Frame,
            Err(_) => CameraChoice::Name(s.to_string()),
        }
    }
}

/// A glTF file converted: the scene text and the meshes it names.
pub struct Conversion {
    /// The scene file's text.
    pub toml: String,
    /// The meshes, by the `mesh` string the text gives them.
    pub meshes: MeshMap,
    /// Non-fatal problems, each naming the file.
    pub warnings: Vec<String>,
    /// The camera's `aspectRatio`, where it has one.
    pub aspect: Option<f64>,
    /// SHA-256 of the glTF file (the `.gltf`'s JSON or the `.glb`), lower-case hex.
    pub sha256: String,
    /// The files read (the glTF file and its external buffers).
    pub inputs: crate::inputs::Inputs,
}

fn scene_error(e: GltfError) -> SceneError {
    SceneError {
        file: e.path.display().to_string(),
        line: e.line,
        field: (!e.pointer.is_empty()).then_some(e.pointer),
        message: e.message,
    }
}

/// True for a path that names a glTF file (`.gltf`, `.glb`).
pub fn is_gltf(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
}

impl Scene {
    /// The scene of a glTF file, by the rules of [`self`](crate::scene::gltf): the
    /// conversion's text parsed with its meshes in memory (as `refshade convert` writes it).
    pub fn from_gltf(path: &Path, camera: &CameraChoice) -> Result<Scene, SceneError> {
        Scene::from_gltf_with(path, camera, &[])
    }

    /// [`Scene::from_gltf`] with `--set` overrides made to the converted text.
    pub fn from_gltf_with(
        path: &Path,
        camera: &CameraChoice,
        overrides: &[super::overrides::Override],
    ) -> Result<Scene, SceneError> {
        let mut c = convert(path, camera, &mesh_prefix(path))?;
        let display = path.display().to_string();
        let dir = path.parent().unwrap_or(Path::new(""));
        if !overrides.is_empty() {
            c.toml = super::overrides::apply(&c.toml, overrides).map_err(|message| SceneError {
                file: display.clone(),
                line: None,
                field: None,
                message,
            })?;
            // the file's hash alone no longer names what is rendered: the file's and the
            // changed text's together do
            c.sha256 = crate::inputs::sha256_hex(format!("{}\n{}", c.sha256, c.toml).as_bytes());
        }
        let name = super::load::name_with_overrides(&display, overrides);
        let mut scene = Scene::parse_with_meshes(&c.toml, &name, dir, &c.meshes)?;
        scene.content_hash = c.sha256;
        scene.inputs = c.inputs;
        scene.path = Some(path.to_path_buf());
        scene.warnings.splice(0..0, c.warnings);
        scene.camera_aspect = c.aspect;
        scene.generated = Some(c.toml);
        Ok(scene)
    }
}

/// Where a conversion's meshes go, relative to the scene text: `STEM-meshes/`.
pub fn mesh_prefix(scene_path: &Path) -> String {
    let stem = scene_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    format!("{stem}-meshes/")
}

/// Converts a glTF file: the scene text (meshes named `prefix` + `meshM-P.obj`) and the
/// meshes.
pub fn convert(path: &Path, camera: &CameraChoice, prefix: &str) -> Result<Conversion, SceneError> {
    let mut doc = Document::open(path).map_err(scene_error)?;
    let placed = doc.placed_nodes().map_err(scene_error)?;
    let mut text = format!(
        "# {} as a refshade scene, converted by the rules of docs/gltf.md\n",
        path.file_name()
            .map(|f| f.to_string_lossy())
            .unwrap_or_default()
    );
    let (objects, meshes, two_sided, points) =
        objects(&mut doc, &placed, prefix).map_err(scene_error)?;
    let (centre, radius) = if points.is_empty() {
        (DVec3::ZERO, 1.0)
    } else {
        bare::bounding_sphere(&points)
    };
    let cam = camera_of(&doc, &placed, camera, centre, radius).map_err(scene_error)?;
    let aspect = cam.as_ref().and_then(|c| c.aspect);
    let height = aspect.map_or(480, |a| ((WIDTH as f64 / a).round() as u32).clamp(1, 16384));
    let (lights, irradiance) = lights(&doc, &placed, centre).map_err(scene_error)?;
    let tone = if irradiance > 0.0 && irradiance.is_finite() {
        format!("tone = \"exposure\"\nexposure = {:?}\n", 1.0 / irradiance)
    } else {
        String::new()
    };
    let _ = writeln!(
        text,
        "[render]\nwidth = {WIDTH}\nheight = {height}\nmodel = \"blinn-phong\"\n\
         two_sided = {two_sided}\n{tone}"
    );
    let camera = match cam {
        Some(c) => c.camera,
        None => bare::framing(centre, radius, WIDTH as f64 / height as f64),
    };
    text.push_str(&camera_toml(&camera));
    if lights.is_empty() {
        doc.warnings.push(format!(
            "{}: no KHR_lights_punctual lights; lit by the bare-mesh rule (one directional \
             light from above-left of the eye, ambient 0.1)",
            path.display()
        ));
        text.push_str(&bare::default_light_toml(&camera));
    } else {
        text.push_str(&lights);
    }
    for o in &objects {
        text.push_str(o);
    }
    materials_warnings(&mut doc);
    Ok(Conversion {
        toml: text,
        meshes,
        warnings: doc.warnings,
        aspect,
        sha256: doc.sha256,
        inputs: doc.inputs,
    })
}

/// The objects of a conversion: their tables, the meshes they name, whether any material
/// is double-sided, and the corners of every object's world-space box (for framing).
type Objects = (Vec<String>, MeshMap, bool, Vec<DVec3>);

/// `[[object]]` tables, one per primitive of every placed mesh, the meshes they name, and
/// whether any material used is double-sided (`render.two_sided`; a warning when mixed).
fn objects(doc: &mut Document, placed: &[Placed], prefix: &str) -> Result<Objects, GltfError> {
    let mut tables = Vec::new();
    let mut corners = Vec::new();
    let mut warnings = Vec::new();
    let mut meshes = MeshMap::new();
    let mut sided = [0usize; 2];
    for pl in placed {
        let node = doc.gltf.nodes().nth(pl.node).expect("placed nodes exist");
        let Some(mesh) = node.mesh() else { continue };
        if node.skin().is_some() {
            doc.warnings.push(format!(
                "{}: /nodes/{}: skin ignored (the mesh is drawn unskinned at the node)",
                doc.path.display(),
                pl.node
            ));
        }
        let (m, count) = (mesh.index(), mesh.primitives().len());
        let node_name = node
            .name()
            .map_or(format!("node{}", pl.node), str::to_string);
        let mesh_name = mesh.name().map_or(format!("mesh{m}"), str::to_string);
        let weights = doc.weights(pl.node);
        // a morphed mesh is this node's own; an unmorphed one is shared by every node
        let morph = if weights.iter().any(|&w| w != 0.0) {
            format!("-node{}", pl.node)
        } else {
            String::new()
        };
        let worlds = doc.mesh_worlds(pl)?;
        let instanced = worlds.len() != 1 || doc.instances(pl.node)?.is_some();
        for (k, world) in worlds.iter().enumerate() {
            let mirrored = DMat3::from_mat4(*world).determinant() < 0.0;
            for p in 0..count {
                let key = format!(
                    "{prefix}mesh{m}-{p}{morph}{}.obj",
                    if mirrored { "-mirrored" } else { "" }
                );
                let material = doc
                    .gltf
                    .meshes()
                    .nth(m)
                    .expect("index")
                    .primitives()
                    .nth(p)
                    .expect("index")
                    .material();
                if !meshes.contains_key(&key) {
                    let Some(prim) = doc.primitive(m, p, &weights, &mut warnings)? else {
                        continue;
                    };
                    let src = source_mesh(prim, mirrored);
                    let origin = ObjectSource::Gltf {
                        path: doc.path.clone(),
                        mesh: m,
                        primitive: p,
                    };
                    meshes.insert(
                        key.clone(),
                        MemoryMesh {
                            mesh: src,
                            source: origin,
                            materials: vec![None],
                            key: Some(MemoryMesh::key_of(&key, &doc.inputs)),
                        },
                    );
                }
                let src = &meshes[&key].mesh;
                let has_normals = src.normals.is_some();
                if !src.positions.is_empty() {
                    let (lo, hi) = src.positions.iter().fold(
                        (DVec3::INFINITY, DVec3::NEG_INFINITY),
                        |(lo, hi), q| {
                            let w = world.transform_point3(*q);
                            (lo.min(w), hi.max(w))
                        },
                    );
                    corners.extend([lo, hi]);
                }
                sided[material.double_sided() as usize] += 1;
                let classic = classic(doc, &material)?;
                let mut name = if count > 1 {
                    format!("{node_name}/{mesh_name}#{p}")
                } else {
                    format!("{node_name}/{mesh_name}")
                };
                if instanced {
                    name = format!("{name}@{k}");
                }
                tables.push(object_toml(&name, &key, has_normals, world, &classic));
            }
        }
    }
    doc.warnings.append(&mut warnings);
    if sided[0] > 0 && sided[1] > 0 {
        doc.warnings.push(format!(
            "{}: {} primitive(s) double-sided and {} single-sided; the scene is shaded \
             two-sided (render.two_sided applies to every object)",
            doc.path.display(),
            sided[1],
            sided[0]
        ));
    }
    Ok((tables, meshes, sided[1] > 0, corners))
}

/// A primitive as a source mesh (one material); mirrored: winding reversed, normals negated.
fn source_mesh(p: crate::geometry::gltf::Primitive, mirrored: bool) -> SourceMesh {
    let n = p.triangles.len();
    let (triangles, normals) = if mirrored {
        (
            p.triangles.into_iter().map(|[a, b, c]| [a, c, b]).collect(),
            p.normals.map(|v| v.into_iter().map(|x| -x).collect()),
        )
    } else {
        (p.triangles, p.normals)
    };
    SourceMesh {
        positions: p.positions,
        normals,
        triangles,
        normal_triangles: None,
        material_ids: vec![0; n],
    }
}

struct ChosenCamera {
    camera: super::Camera,
    aspect: Option<f64>,
}

/// The camera `choice` names, placed by the first node that instantiates it.
fn camera_of(
    doc: &Document,
    placed: &[Placed],
    choice: &CameraChoice,
    centre: DVec3,
    radius: f64,
) -> Result<Option<ChosenCamera>, GltfError> {
    let err = |p: String, m: String| GltfError {
        path: doc.path.clone(),
        pointer: p,
        line: None,
        message: m,
    };
    let with_camera: Vec<(Placed, gltf::Camera)> = placed
        .iter()
        .filter_map(|pl| {
            let node = doc.gltf.nodes().nth(pl.node)?;
            node.camera().map(|c| (*pl, c))
        })
        .collect();
    let node_name = |pl: &Placed| {
        doc.gltf
            .nodes()
            .nth(pl.node)
            .and_then(|n| n.name().map(str::to_string))
    };
    let perspective =
        |c: &gltf::Camera| matches!(c.projection(), gltf::camera::Projection::Perspective(_));
    let found = match choice {
        CameraChoice::Frame => return Ok(None),
        CameraChoice::First => {
            if let Some(x) = with_camera.iter().find(|(_, c)| perspective(c)) {
                Some(x)
            } else if let Some((_, c)) = with_camera.first() {
                return Err(err(
                    format!("/cameras/{}", c.index()),
                    "orthographic cameras are not supported (refshade's camera is perspective); \
                     --camera frame uses refshade's framing rule"
                        .into(),
                ));
            } else {
                return Ok(None);
            }
        }
        CameraChoice::Index(i) => {
            if *i >= doc.gltf.cameras().len() {
                return Err(err(
                    "/cameras".into(),
                    format!(
                        "--camera {i}: the file has {} camera(s)",
                        doc.gltf.cameras().len()
                    ),
                ));
            }
            with_camera.iter().find(|(_, c)| c.index() == *i)
        }
        CameraChoice::Name(n) => {
            let hit = with_camera.iter().find(|(pl, c)| {
                c.name() == Some(n.as_str()) || node_name(pl).as_deref() == Some(n)
            });
            if hit.is_none() {
                let names: Vec<String> = with_camera
                    .iter()
                    .map(|(pl, c)| {
                        c.name()
                            .map(str::to_string)
                            .or_else(|| node_name(pl))
                            .unwrap_or_else(|| format!("{}", c.index()))
                    })
                    .collect();
                return Err(err(
                    "/cameras".into(),
                    format!(
                        "--camera {n:?}: no camera or camera node of that name (the scene's: {})",
                        names.join(", ")
                    ),
                ));
            }
            hit
        }
    };
    let Some((pl, cam)) = found else {
        return Err(err(
            "/cameras".into(),
            "--camera: that camera is not placed by any node of the scene".into(),
        ));
    };
    let gltf::camera::Projection::Perspective(p) = cam.projection() else {
        return Err(err(
            format!("/cameras/{}", cam.index()),
            "orthographic cameras are not supported (refshade's camera is perspective)".into(),
        ));
    };
    let eye = pl.world.transform_point3(DVec3::ZERO);
    let forward = pl.world.transform_vector3(DVec3::NEG_Z).normalize_or_zero();
    let up = pl.world.transform_vector3(DVec3::Y).normalize_or_zero();
    if forward == DVec3::ZERO || up == DVec3::ZERO || forward.cross(up).length() < 1e-9 {
        return Err(err(
            format!("/nodes/{}", pl.node),
            "the camera node's matrix flattens its view direction or up".into(),
        ));
    }
    let (fov, near, zfar) = perspective_values(&p, cam.index()).map_err(|(f, m)| err(f, m))?;
    let far =
        zfar.unwrap_or_else(|| (FAR_FACTOR * ((eye - centre).length() + radius)).max(2.0 * near));
    Ok(Some(ChosenCamera {
        camera: super::Camera {
            eye,
            target: eye + forward,
            up,
            fov_y: fov,
            near,
            far,
        },
        aspect: p.aspect_ratio().map(f64::from),
    }))
}

/// A perspective camera's `(yfov, znear, zfar)`, held to the glTF's own rules first (§5.13:
/// yfov in (0, π), znear > 0, zfar > znear, aspectRatio > 0), each refused at its pointer,
/// not at a line of the scene text made from it: `(pointer, message)`.
fn perspective_values(
    p: &gltf::camera::Perspective,
    index: usize,
) -> Result<(f64, f64, Option<f64>), (String, String)> {
    let at = |f: &str| format!("/cameras/{index}/perspective/{f}");
    let near = p.znear() as f64;
    if !(near > 0.0 && near.is_finite()) {
        return Err((at("znear"), format!("{near}: must be a number > 0")));
    }
    let fov = p.yfov() as f64;
    if !(fov > 0.0 && fov < std::f64::consts::PI) {
        return Err((at("yfov"), format!("{fov}: must lie in (0, π) radians")));
    }
    if let Some(a) = p.aspect_ratio()
        && !(a > 0.0 && a.is_finite())
    {
        return Err((at("aspectRatio"), format!("{a}: must be a number > 0")));
    }
    match p.zfar() {
        Some(f) if !(f as f64 > near && f.is_finite()) => Err((
            at("zfar"),
            format!("{f}: must be a number > znear ({near})"),
        )),
        f => Ok((fov, near, f.map(f64::from))),
    }
}

fn v3(v: DVec3) -> String {
    format!("[{:?}, {:?}, {:?}]", v.x, v.y, v.z)
}

fn camera_toml(c: &super::Camera) -> String {
    format!(
        "[camera]\neye = {}\ntarget = {}\nup = {}\nfov_y_deg = {:?}\nnear = {:?}\nfar = {:?}\n\n",
        v3(c.eye),
        v3(c.target),
        v3(c.up),
        c.fov_y.to_degrees(),
        c.near,
        c.far
    )
}

/// `cos^e = 1/4` at the cosine halfway between the cones (glTF's falloff there is
/// `t² = (1/2)²`); 0 (a hard edge) when the cones coincide.
pub fn spot_exponent(inner: f64, outer: f64) -> f64 {
    let (ci, co) = (inner.cos(), outer.cos());
    if !(ci - co > 1e-9) {
        return 0.0;
    }
    0.25f64.ln() / (0.5 * (ci + co)).ln()
}

/// glTF's smooth spot falloff (KHR_lights_punctual's recommended implementation), for tests.
pub fn gltf_spot_falloff(cos_angle: f64, inner: f64, outer: f64) -> f64 {
    let scale = 1.0 / (inner.cos() - outer.cos()).max(0.001);
    let t = ((cos_angle - outer.cos()) * scale).clamp(0.0, 1.0);
    t * t
}

/// `[[light]]` tables for the placed `KHR_lights_punctual` lights, in node order, and the
/// exposure rule's irradiance: the largest channel of `Σ I_p · f_att(d)` with `d` each
/// light's distance to `centre` (the scene's), which a white Lambertian surface there facing
/// every light would reflect.
fn lights(doc: &Document, placed: &[Placed], centre: DVec3) -> Result<(String, f64), GltfError> {
    let mut out = String::new();
    let mut irradiance = DVec3::ZERO;
    for pl in placed {
        let node = doc.gltf.nodes().nth(pl.node).expect("placed nodes exist");
        let Some(light) = node.light() else { continue };
        let ptr = format!("/extensions/KHR_lights_punctual/lights/{}", light.index());
        let err = |f: &str, m: String| GltfError {
            path: doc.path.clone(),
            pointer: format!("{ptr}/{f}"),
            line: None,
            message: m,
        };
        let colour = DVec3::from(light.color().map(f64::from));
        let intensity = light.intensity() as f64;
        if !(intensity >= 0.0 && intensity.is_finite()) {
            return Err(err(
                "intensity",
                format!("{intensity} must be finite and ≥ 0"),
            ));
        }
        if colour
            .to_array()
            .iter()
            .any(|c| !(c.is_finite() && *c >= 0.0))
        {
            return Err(err("color", format!("{colour} must be finite and ≥ 0")));
        }
        let ip = colour * intensity / std::f64::consts::PI;
        let position = pl.world.transform_point3(DVec3::ZERO);
        irradiance += match light.kind() {
            gltf::khr_lights_punctual::Kind::Directional => ip,
            _ => ip * (1.0 / (position - centre).length_squared()).min(1.0),
        };
        let direction = pl.world.transform_vector3(DVec3::NEG_Z).normalize_or_zero();
        let name = light
            .name()
            .map_or(format!("light {}", light.index()), str::to_string);
        let _ = writeln!(out, "# {name}");
        let needs_direction = !matches!(light.kind(), gltf::khr_lights_punctual::Kind::Point);
        if needs_direction && direction == DVec3::ZERO {
            return Err(GltfError {
                pointer: format!("/nodes/{}", pl.node),
                ..err("", "the light's node matrix flattens its direction".into())
            });
        }
        match light.kind() {
            gltf::khr_lights_punctual::Kind::Directional => {
                let _ = writeln!(
                    out,
                    "[[light]]\nkind = \"directional\"\ndirection = {}",
                    v3(direction)
                );
            }
            gltf::khr_lights_punctual::Kind::Point => {
                let _ = writeln!(
                    out,
                    "[[light]]\nkind = \"point\"\nposition = {}\nattenuation = [0.0, 0.0, 1.0]",
                    v3(position)
                );
            }
            gltf::khr_lights_punctual::Kind::Spot {
                inner_cone_angle,
                outer_cone_angle,
            } => {
                let (inner, outer) = (inner_cone_angle as f64, outer_cone_angle as f64);
                if !(outer > 0.0 && outer <= std::f64::consts::FRAC_PI_2) {
                    return Err(err(
                        "spot/outerConeAngle",
                        format!("{outer_cone_angle} is outside (0, π/2]"),
                    ));
                }
                if !(inner >= 0.0 && inner < outer) {
                    return Err(err(
                        "spot/innerConeAngle",
                        format!("{inner_cone_angle} is outside [0, outerConeAngle)"),
                    ));
                }
                let _ = writeln!(
                    out,
                    "[[light]]\nkind = \"spot\"\nposition = {}\ndirection = {}\ncutoff_deg = {:?}\n\
                     exponent = {:?}\nattenuation = [0.0, 0.0, 1.0]",
                    v3(position),
                    v3(direction),
                    outer.to_degrees(),
                    spot_exponent(inner, outer)
                );
            }
        }
        let _ = writeln!(out, "intensity = {}\n", v3(ip));
        if light.range().is_some() {
            // recorded once per light: refshade's attenuation has no cutoff
            out.push_str("# range: not modelled (f_att has no cutoff)\n\n");
        }
    }
    Ok((out, irradiance.max_element()))
}

/// Classic coefficients of a material, by the rules of [`self`](crate::scene::gltf).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Classic {
    /// Emissive.
    pub ke: [f64; 3],
    /// Ambient reflection.
    pub ka: [f64; 3],
    /// Diffuse reflection.
    pub kd: [f64; 3],
    /// Specular reflection.
    pub ks: [f64; 3],
    /// Specular exponent.
    pub n: f64,
}

/// The glTF material `m`'s classic coefficients; a primitive without a material gets the
/// scene format's default material (glTF's default is a rough metal, which has no diffuse
/// term to show without environment light).
pub fn classic(doc: &Document, m: &gltf::Material) -> Result<Classic, GltfError> {
    let Some(index) = m.index() else {
        let d = crate::shading::Material::<f64>::default();
        return Ok(Classic {
            ke: d.ke.to_f64_array(),
            ka: d.ka.to_f64_array(),
            kd: d.kd.to_f64_array(),
            ks: d.ks.to_f64_array(),
            n: d.shininess,
        });
    };
    let ptr = format!("/materials/{index}");
    let err = |f: &str, msg: String| GltfError {
        path: doc.path.clone(),
        pointer: format!("{ptr}/{f}"),
        line: None,
        message: msg,
    };
    let check = |v: &[f32], f: &str| -> Result<(), GltfError> {
        match v.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
            Some(x) => Err(err(f, format!("{x} must be finite and ≥ 0"))),
            None => Ok(()),
        }
    };
    let pbr = m.pbr_metallic_roughness();
    let base4 = pbr.base_color_factor();
    check(&base4, "pbrMetallicRoughness/baseColorFactor")?;
    check(
        &[pbr.metallic_factor()],
        "pbrMetallicRoughness/metallicFactor",
    )?;
    check(
        &[pbr.roughness_factor()],
        "pbrMetallicRoughness/roughnessFactor",
    )?;
    check(&m.emissive_factor(), "emissiveFactor")?;
    let base = DVec3::new(base4[0] as f64, base4[1] as f64, base4[2] as f64);
    let strength = m.emissive_strength().unwrap_or(1.0) as f64;
    let ke = DVec3::from(m.emissive_factor().map(f64::from)) * strength;
    let mut c = if m.unlit() {
        Classic {
            ke: base.to_array(),
            ka: [0.0; 3],
            kd: [0.0; 3],
            ks: [0.0; 3],
            n: 1.0,
        }
    } else {
        let metallic = (pbr.metallic_factor() as f64).min(1.0);
        let roughness = (pbr.roughness_factor() as f64).min(1.0);
        let ior = m.ior().unwrap_or(1.5) as f64;
        let f0 = ((ior - 1.0) / (ior + 1.0)).powi(2);
        let (sf, sc) = m
            .specular()
            .map(|s| {
                (
                    s.specular_factor() as f64,
                    DVec3::from(s.specular_color_factor().map(f64::from)),
                )
            })
            .unwrap_or((1.0, DVec3::ONE));
        let dielectric = (f0 * sc).min(DVec3::ONE) * sf;
        let kd = base * (1.0 - metallic);
        let alpha = (roughness * roughness).max(MIN_ALPHA);
        Classic {
            ke: ke.to_array(),
            ka: kd.to_array(),
            kd: kd.to_array(),
            ks: (dielectric * (1.0 - metallic) + base * metallic).to_array(),
            n: 2.0 / (alpha * alpha) - 2.0,
        }
    };
    if m.unlit() {
        c.ke = base.to_array();
    }
    extras_override(m, &mut c, &err)?;
    Ok(c)
}

/// `extras.refshade`: `ke`, `ka`, `kd`, `ks` (three numbers ≥ 0) and `n` (≥ 0) set exactly;
/// any other key is an error.
fn extras_override(
    m: &gltf::Material,
    c: &mut Classic,
    err: &dyn Fn(&str, String) -> GltfError,
) -> Result<(), GltfError> {
    let Some(raw) = m.extras() else { return Ok(()) };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(raw.get()) else {
        return Ok(());
    };
    let Some(r) = v.get("refshade") else {
        return Ok(());
    };
    let Some(r) = r.as_object() else {
        return Err(err(
            "extras/refshade",
            "must be an object of ke, ka, kd, ks, n".into(),
        ));
    };
    for (k, val) in r {
        let f = format!("extras/refshade/{k}");
        let colour = || -> Result<[f64; 3], GltfError> {
            let a = val.as_array().filter(|a| a.len() == 3);
            let xs: Option<Vec<f64>> = a.map(|a| a.iter().filter_map(|x| x.as_f64()).collect());
            match xs {
                Some(x) if x.len() == 3 && x.iter().all(|y| y.is_finite() && *y >= 0.0) => {
                    Ok([x[0], x[1], x[2]])
                }
                _ => Err(err(&f, format!("{val} must be three numbers ≥ 0"))),
            }
        };
        match k.as_str() {
            "ke" => c.ke = colour()?,
            "ka" => c.ka = colour()?,
            "kd" => c.kd = colour()?,
            "ks" => c.ks = colour()?,
            "n" => {
                c.n = val
                    .as_f64()
                    .filter(|n| n.is_finite() && *n >= 0.0)
                    .ok_or_else(|| err(&f, format!("{val} must be a number ≥ 0")))?
            }
            _ => return Err(err(&f, "unknown field (ke, ka, kd, ks, n)".into())),
        }
    }
    Ok(())
}

/// One warning naming every material's textures (ignored: this project shades constant
/// coefficients) and one for blended or masked materials (opacity is not modelled).
fn materials_warnings(doc: &mut Document) {
    let mut textured = Vec::new();
    let mut alpha = Vec::new();
    for m in doc.gltf.materials() {
        let pbr = m.pbr_metallic_roughness();
        let mut t = Vec::new();
        let spec = m.specular();
        for (name, present) in [
            ("baseColorTexture", pbr.base_color_texture().is_some()),
            (
                "metallicRoughnessTexture",
                pbr.metallic_roughness_texture().is_some(),
            ),
            ("normalTexture", m.normal_texture().is_some()),
            ("occlusionTexture", m.occlusion_texture().is_some()),
            ("emissiveTexture", m.emissive_texture().is_some()),
            (
                "specularTexture",
                spec.as_ref()
                    .is_some_and(|s| s.specular_texture().is_some()),
            ),
            (
                "specularColorTexture",
                spec.as_ref()
                    .is_some_and(|s| s.specular_color_texture().is_some()),
            ),
        ] {
            if present {
                t.push(name);
            }
        }
        let label = m
            .name()
            .map_or(format!("{}", m.index().unwrap_or(0)), |n| format!("{n:?}"));
        if !t.is_empty() {
            textured.push(format!("material {label}: {}", t.join(", ")));
        }
        if m.alpha_mode() != gltf::material::AlphaMode::Opaque {
            alpha.push(label);
        }
    }
    if !textured.is_empty() {
        doc.warnings.push(format!(
            "{}: textures ignored (refshade shades constant coefficients): {}",
            doc.path.display(),
            textured.join("; ")
        ));
    }
    if !alpha.is_empty() {
        doc.warnings.push(format!(
            "{}: alphaMode ignored (drawn opaque): material {}",
            doc.path.display(),
            alpha.join(", ")
        ));
    }
}

fn object_toml(name: &str, mesh: &str, normals: bool, world: &DMat4, c: &Classic) -> String {
    let rows = world.transpose().to_cols_array_2d();
    let row = |r: [f64; 4]| format!("[{:?}, {:?}, {:?}, {:?}]", r[0], r[1], r[2], r[3]);
    let c3 = |v: [f64; 3]| format!("[{:?}, {:?}, {:?}]", v[0], v[1], v[2]);
    format!(
        "[[object]]\nname = {}\nmesh = {}\nnormals = \"{}\"\n\
         [object.transform]\nmatrix = [{}, {}, {}, {}]\n\
         [object.material]\nke = {}\nka = {}\nkd = {}\nks = {}\nn = {:?}\n\n",
        toml::Value::String(name.to_string()),
        toml::Value::String(mesh.to_string()),
        if normals { "file" } else { "faceted" },
        row(rows[0]),
        row(rows[1]),
        row(rows[2]),
        row(rows[3]),
        c3(c.ke),
        c3(c.ka),
        c3(c.kd),
        c3(c.ks),
        c.n
    )
}

/// Which of a glTF file's meshes one `[[object]]` takes (`mesh = "x.glb"`).
#[derive(Clone, Debug, PartialEq)]
pub enum MeshPick<'a> {
    /// Every mesh of the scene's nodes, at their world matrices.
    Scene,
    /// The node of this name and its descendants, in the node's own frame (its own matrix
    /// left out: the object's transform places it).
    Node(&'a str),
    /// Mesh `k` as stored (no node matrix).
    Mesh(usize),
}

/// One object's triangles from a glTF file (`mesh = "x.glb"` in a scene): the picked
/// primitives merged in node order (positions and normals through their matrices in f64,
/// a mirrored node's winding reversed as in [`convert`]), one material slot per primitive
/// with its classic coefficients; normals only where every primitive has `NORMAL`.
pub fn mesh_object(
    path: &Path,
    pick: &MeshPick,
) -> Result<
    (
        SourceMesh,
        Vec<crate::geometry::obj::MtlMaterial>,
        Vec<String>,
        crate::inputs::Inputs,
    ),
    GltfError,
> {
    let doc = Document::open(path)?;
    let err = |p: &str, m: String| GltfError {
        path: path.to_path_buf(),
        pointer: p.to_string(),
        line: None,
        message: m,
    };
    let parts: Vec<(usize, DMat4, Vec<f64>)> = match pick {
        MeshPick::Mesh(k) => {
            if *k >= doc.gltf.meshes().len() {
                return Err(err(
                    "/meshes",
                    format!(
                        "mesh_index {k}: the file has {} mesh(es)",
                        doc.gltf.meshes().len()
                    ),
                ));
            }
            let weights = doc
                .gltf
                .meshes()
                .nth(*k)
                .and_then(|m| m.weights().map(|w| w.iter().map(|&x| x as f64).collect()))
                .unwrap_or_default();
            vec![(*k, DMat4::IDENTITY, weights)]
        }
        MeshPick::Scene => draws(&doc, &doc.placed_nodes()?, DMat4::IDENTITY, |_| true)?,
        MeshPick::Node(name) => {
            let all = doc.placed_nodes()?;
            let Some(start) = all
                .iter()
                .position(|pl| doc.gltf.nodes().nth(pl.node).and_then(|n| n.name()) == Some(*name))
            else {
                let names: Vec<&str> = doc.gltf.nodes().filter_map(|n| n.name()).collect();
                return Err(err(
                    "/nodes",
                    format!(
                        "no node named {name:?} in the scene (its nodes: {})",
                        names.join(", ")
                    ),
                ));
            };
            // the subtree: the placed nodes after it that descend from it
            let below = descendants(&doc, all[start].node);
            let root = all[start].node;
            let base = all[start].world.inverse();
            draws(&doc, &all, base, |n| n == root || below.contains(&n))?
        }
    };
    let mut warnings = Vec::new();
    let mut out = SourceMesh::default();
    let mut normals: Option<Vec<DVec3>> = Some(Vec::new());
    let mut materials = Vec::new();
    for (m, world, weights) in parts {
        let mesh = doc.gltf.meshes().nth(m).expect("checked index");
        for (p, prim_json) in mesh.primitives().enumerate() {
            let Some(prim) = doc.primitive(m, p, &weights, &mut warnings)? else {
                continue;
            };
            let c = classic(&doc, &prim_json.material())?;
            let slot = materials.len() as u32;
            materials.push(crate::geometry::obj::MtlMaterial {
                ka: Some(c.ka),
                kd: Some(c.kd),
                ks: Some(c.ks),
                ns: Some(c.n),
                ke: Some(c.ke),
            });
            let mirrored = DMat3::from_mat4(world).determinant() < 0.0;
            let cof = crate::geometry::cofactor(DMat3::from_mat4(world));
            let base = out.positions.len() as u32;
            out.positions
                .extend(prim.positions.iter().map(|q| world.transform_point3(*q)));
            match (&mut normals, prim.normals) {
                (Some(all), Some(n)) => all.extend(n.iter().map(|v| {
                    let t = crate::geometry::transform_normal(&cof, *v);
                    if mirrored { -t } else { t }
                })),
                (n, _) => *n = None,
            }
            for [a, b, c] in prim.triangles {
                let t = [a + base, b + base, c + base];
                out.triangles
                    .push(if mirrored { [t[0], t[2], t[1]] } else { t });
                out.material_ids.push(slot);
            }
        }
    }
    out.normals = normals.filter(|n| n.len() == out.positions.len());
    Ok((out, materials, warnings, doc.inputs))
}

/// The meshes the placed nodes that `keep` accepts draw: (mesh, `base · world` of each
/// instance, the node's morph weights).
fn draws(
    doc: &Document,
    placed: &[Placed],
    base: DMat4,
    keep: impl Fn(usize) -> bool,
) -> Result<Vec<(usize, DMat4, Vec<f64>)>, GltfError> {
    let mut out = Vec::new();
    for pl in placed.iter().filter(|pl| keep(pl.node)) {
        let Some(mesh) = doc.gltf.nodes().nth(pl.node).and_then(|n| n.mesh()) else {
            continue;
        };
        let weights = doc.weights(pl.node);
        for w in doc.mesh_worlds(pl)? {
            out.push((mesh.index(), base * w, weights.clone()));
        }
    }
    Ok(out)
}

/// Every node below `node` (children, their children, …).
fn descendants(doc: &Document, node: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut stack = vec![node];
    while let Some(i) = stack.pop() {
        if let Some(n) = doc.gltf.nodes().nth(i) {
            for c in n.children() {
                if !out.contains(&c.index()) && c.index() != node {
                    out.push(c.index());
                    stack.push(c.index());
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exponent's rule: `cos^e` equals glTF's falloff (1/4) at the halfway cosine, and
    /// both are 1 on the axis.
    #[test]
    fn the_spot_exponent_meets_gltf_halfway() {
        for (inner, outer) in [(0.0, std::f64::consts::FRAC_PI_4), (0.3, 0.5), (0.1, 1.5)] {
            let e = spot_exponent(inner, outer);
            let mid = 0.5 * (f64::cos(inner) + f64::cos(outer));
            assert!((mid.powf(e) - 0.25).abs() < 1e-12);
            assert!((gltf_spot_falloff(mid, inner, outer) - 0.25).abs() < 1e-9);
            assert_eq!(gltf_spot_falloff(1.0, inner, outer), 1.0);
        }
        assert_eq!(spot_exponent(0.5, 0.5), 0.0);
    }

    #[test]
    fn camera_choices_parse() {
        assert_eq!(CameraChoice::parse("2"), CameraChoice::Index(2));
        assert_eq!(CameraChoice::parse("frame"), CameraChoice::Frame);
        assert_eq!(
            CameraChoice::parse("Camera"),
            CameraChoice::Name("Camera".into())
        );
    }
}
