//! A bare mesh is a scene too: `refshade render model.obj` frames the mesh with a stated
//! camera, lights it with a stated light and gives it a stated material, so that a new
//! user's first try renders a useful reference (a highlight for Gouraud to miss, a frame the
//! model fills, creases kept).
//!
//! The rules (also in the README, "A bare mesh"):
//! - **Normals**: the OBJ's `vn` when every face corner has one (`normals = "file"`), else
//!   smooth uniform normals, welded, with edges sharper than [`CREASE_DEG`] kept as creases.
//! - **Material**: the MTL's; when no face has one, [`DEFAULT_MATERIAL`] (a specular term,
//!   so that interpolated shading's missed highlights show).
//! - **View**: `up = +y`, [`VIEW_ELEVATION_DEG`] above the horizon, from the *broadest
//!   side*: of the azimuths 0°, 15°, …, 345° (from +z towards +x), the one whose view sees
//!   the most front-facing area, `A(v) = Σ_triangles max(0, n·v)·area` in world space (a
//!   numerical tie, within 1e-9 relative, goes to the smaller azimuth). OBJ has no "front";
//!   the broadest side is a rule that needs none and shows the most shaded surface.
//! - **Framing**: `fov_y_deg = 40`, the target at the centre of the mesh's extent across
//!   the view, the eye at the nearest distance at which every vertex projects inside the
//!   central [`FILL`] of the image's width and height (of the `[render]` size, after
//!   `--set`); `near`/`far` just outside the mesh.
//! - **Light**: one white directional light (intensity 1) arriving from above-left of the
//!   eye, ambient 0.1, Phong model; everything else the format's defaults.
//!
//! `--set` ([`super::overrides`]) changes any field of that scene; the framing follows a
//! changed size, and a set camera field wins over the rule's. The scene is written out as
//! TOML (`Scene::generated`), which `check` prints and the JSON records: rendering that
//! TOML gives the same image.

use std::path::Path;

use glam::DVec3;
use rayon::prelude::*;

use super::load::SceneError;
use super::overrides::{self, Key, Override};
use super::{Camera, Scene};

/// glTF's framing rule (a file without a camera; glTF's front is +z): this many degrees to
/// the right of +z (about +y).
pub const VIEW_AZIMUTH_DEG: f64 = 30.0;
/// The camera's height above the horizontal plane through the target, in degrees.
pub const VIEW_ELEVATION_DEG: f64 = 20.0;
/// The vertical field of view.
pub const FOV_Y_DEG: f64 = 40.0;
/// The azimuths a bare mesh's view is chosen from, in degrees (0 = from +z).
pub const AZIMUTH_STEP_DEG: f64 = 15.0;
/// The fraction of the image's half-width and half-height the mesh may reach.
pub const FILL: f64 = 0.9;
/// A bare mesh's crease angle (smooth normals): edges whose faces meet at more than this
/// keep a normal on each side. 60° keeps a CAD part's 90° edges (fandisk) and splits at most
/// 0.11% of the edges of the scanned and sculpted meshes (bunny, spot, teapot).
pub const CREASE_DEG: f64 = 60.0;
/// A bare mesh's material when its OBJ names none (fields of `[object.material]`).
pub const DEFAULT_MATERIAL: &str = "kd = [0.7, 0.7, 0.7]\nks = [0.3, 0.3, 0.3]\nn = 32.0\n";

/// True for a path that names a bare mesh (an `.obj` or `.ply` file), not a scene file.
pub fn is_bare_mesh(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("obj") || e.eq_ignore_ascii_case("ply"))
}

impl Scene {
    /// The scene of a bare OBJ mesh, by the rules of [`self`](crate::scene::bare).
    pub fn from_bare_mesh(path: &Path) -> Result<Scene, SceneError> {
        Scene::from_bare_mesh_with(path, &[])
    }

    /// [`Scene::from_bare_mesh`] with `--set` overrides made to its scene (the framing
    /// computed for the changed size, a changed camera field kept).
    pub fn from_bare_mesh_with(path: &Path, overrides: &[Override]) -> Result<Scene, SceneError> {
        let display = path.display().to_string();
        let abs = std::path::absolute(path).map_err(|e| SceneError {
            file: display.clone(),
            line: None,
            field: None,
            message: format!("cannot resolve the path: {e}"),
        })?;
        // the mesh is read once and its normals made once: the probe scene has the mesh and
        // a stand-in camera; the final settings come from a stand-in object (every value
        // through the same loader either way)
        let data = crate::geometry::load_mesh_file(&abs).map_err(|e| SceneError {
            file: e.path.display().to_string(),
            line: e.line,
            field: None,
            message: e.message,
        })?;
        let has_material = data.materials.iter().any(Option::is_some);
        let object = object_toml(&abs, data.mesh.normals.is_some(), has_material);
        let data_inputs = data.inputs;
        let mut meshes = super::load::MeshMap::new();
        meshes.insert(
            abs.display().to_string(),
            super::load::MemoryMesh {
                mesh: data.mesh,
                source: super::ObjectSource::File(abs.clone()),
                materials: data.materials,
                key: Some(super::load::MemoryMesh::key_of("bare mesh", &data_inputs)),
            },
        );
        let with_sets = |text: String, sets: &[Override]| {
            overrides::apply(&text, sets).map_err(|message| SceneError {
                file: display.clone(),
                line: None,
                field: None,
                message,
            })
        };
        let name = super::load::name_with_overrides(&display, overrides);
        let probe = with_sets(
            format!(
                "{}\n{object}",
                scene_toml(&placeholder_camera(), DVec3::NEG_Z)
            ),
            overrides,
        )?;
        let mut scene = Scene::parse_with_meshes(&probe, &name, Path::new("."), &meshes)?;
        scene.warnings.splice(0..0, data.warnings);
        let aspect = scene.render.width as f64 / scene.render.height as f64;
        let camera = {
            let o = scene.objects.first().ok_or_else(|| SceneError {
                file: display.clone(),
                line: None,
                field: Some("object".into()),
                message: "--set left the bare mesh's scene without its object".into(),
            })?;
            let world: Vec<DVec3> = o
                .mesh
                .positions
                .iter()
                .map(|p| o.world_from_object.transform_point3(*p))
                .collect();
            fit_framing(&world, &o.mesh.triangles, aspect)
        };
        let settings = scene_toml(&camera, light_direction(&camera));
        let text = with_sets(format!("{settings}\n{object}"), overrides)?;
        // the stand-in takes the overrides of everything but the object (already made)
        let outside: Vec<Override> = overrides
            .iter()
            .filter(|o| !matches!(&o.path[0], Key::Field(n) | Key::Element(n, _) if n == "object"))
            .cloned()
            .collect();
        let stand_in = with_sets(
            format!("{settings}\n[[object]]\nshape = \"cube\"\n"),
            &outside,
        )?;
        let settings = Scene::parse(&stand_in, &name, Path::new("."))?;
        scene.render = settings.render;
        scene.camera = settings.camera;
        scene.lights = settings.lights;
        scene.ambient = settings.ambient;
        scene.path = Some(path.to_path_buf());
        scene.content_hash = crate::inputs::sha256_hex(text.as_bytes());
        scene.inputs = data_inputs;
        scene.generated = Some(text);
        Ok(scene)
    }
}

/// The centre of the points' axis-aligned box and half its diagonal (1 for a single point,
/// so that the camera has somewhere to stand).
pub fn bounding_sphere(points: &[DVec3]) -> (DVec3, f64) {
    let (lo, hi) = points.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let r = 0.5 * (hi - lo).length();
    (0.5 * (lo + hi), if r > 0.0 { r } else { 1.0 })
}

/// glTF's framing rule (a file with no camera): the sphere `(centre, radius)` fills the narrower field of view
/// of an image of this aspect (width / height).
pub fn framing(centre: DVec3, radius: f64, aspect: f64) -> Camera {
    let dir = view_direction(VIEW_AZIMUTH_DEG);
    let fov_y = FOV_Y_DEG.to_radians();
    let fov_x = 2.0 * ((fov_y / 2.0).tan() * aspect).atan();
    let distance = radius / (fov_y.min(fov_x) / 2.0).sin();
    Camera {
        eye: centre + dir * distance,
        target: centre,
        up: DVec3::Y,
        fov_y,
        near: 0.5 * (distance - radius),
        far: 2.0 * (distance + radius),
    }
}

/// The azimuth (degrees from +z towards +x) of the broadest side of the triangles: of
/// `0, 15, …, 345`, the one maximizing `A(v) = Σ max(0, n·v)·area` for the direction `v`
/// [`VIEW_ELEVATION_DEG`] above the horizon (towards the eye). Sums run in fixed chunks in
/// a fixed order, so the choice is the same at any thread count.
pub fn broadest_side(points: &[DVec3], triangles: &[[u32; 3]]) -> f64 {
    let steps = (360.0 / AZIMUTH_STEP_DEG) as usize;
    let dirs: Vec<DVec3> = (0..steps)
        .map(|i| view_direction(i as f64 * AZIMUTH_STEP_DEG))
        .collect();
    let partial: Vec<Vec<f64>> = triangles
        .par_chunks(1 << 16)
        .map(|chunk| {
            let mut a = vec![0.0; steps];
            for t in chunk {
                let [p, q, r] = t.map(|i| points[i as usize]);
                let n = 0.5 * (q - p).cross(r - p);
                for (s, d) in a.iter_mut().zip(&dirs) {
                    *s += n.dot(*d).max(0.0);
                }
            }
            a
        })
        .collect();
    let area: Vec<f64> = (0..steps)
        .map(|i| partial.iter().map(|a| a[i]).sum())
        .collect();
    let best = area.iter().copied().fold(0.0, f64::max);
    let i = area
        .iter()
        .position(|&a| a >= best * (1.0 - 1e-9))
        .unwrap_or(0);
    i as f64 * AZIMUTH_STEP_DEG
}

/// The unit direction from the target towards the eye at this azimuth (degrees from +z
/// towards +x) and [`VIEW_ELEVATION_DEG`] up.
fn view_direction(azimuth_deg: f64) -> DVec3 {
    let (az, el) = (azimuth_deg.to_radians(), VIEW_ELEVATION_DEG.to_radians());
    DVec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos())
}

/// A bare mesh's camera: from the [`broadest_side`], the target centred on the points'
/// extent across the view, at the nearest distance at which every point projects inside
/// [`FILL`] of the half-width and half-height of an image of this aspect (width / height).
pub fn fit_framing(points: &[DVec3], triangles: &[[u32; 3]], aspect: f64) -> Camera {
    if points.is_empty() {
        return framing(DVec3::ZERO, 1.0, aspect);
    }
    let w = view_direction(broadest_side(points, triangles));
    let u = DVec3::Y.cross(w).normalize();
    let v = w.cross(u);
    let (centre, radius) = bounding_sphere(points);
    let (lo, hi) = points.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| {
            let q = *p - centre;
            let c = DVec3::new(q.dot(u), q.dot(v), q.dot(w));
            (lo.min(c), hi.max(c))
        },
    );
    let (ox, oy) = (0.5 * (lo.x + hi.x), 0.5 * (lo.y + hi.y));
    let target = centre + ox * u + oy * v;
    let ty = FILL * (FOV_Y_DEG.to_radians() / 2.0).tan();
    let tx = ty * aspect;
    // |x| ≤ tx·(D − z) and |y| ≤ ty·(D − z) for every point: D ≥ z + |x|/tx, z + |y|/ty
    let fit = points.iter().fold(f64::NEG_INFINITY, |d, p| {
        let q = *p - target;
        let z = q.dot(w);
        d.max(z + q.dot(u).abs() / tx).max(z + q.dot(v).abs() / ty)
    });
    let distance = fit.max(hi.z + 1e-3 * radius);
    Camera {
        eye: target + w * distance,
        target,
        up: DVec3::Y,
        fov_y: FOV_Y_DEG.to_radians(),
        near: 0.5 * (distance - hi.z),
        far: 2.0 * (distance - lo.z),
    }
}

/// The way the light travels: towards the centre from above-left of the eye.
fn light_direction(c: &Camera) -> DVec3 {
    let back = (c.eye - c.target).normalize();
    let right = (-back).cross(c.up).normalize();
    -(back + 0.75 * c.up - 0.5 * right).normalize()
}

fn placeholder_camera() -> Camera {
    framing(DVec3::ZERO, 1.0, 4.0 / 3.0)
}

fn v3(v: DVec3) -> String {
    format!("[{:?}, {:?}, {:?}]", v.x, v.y, v.z)
}

/// `[render]`, `[camera]`, `[ambient]` and the light (numbers printed exactly: Rust's
/// shortest round-trip form).
fn scene_toml(c: &Camera, light: DVec3) -> String {
    format!(
        "# A bare mesh framed by refshade's rules (src/scene/bare.rs; README, \"A bare mesh\").\n\
         [render]\nmodel = \"phong\"\n\n\
         [camera]\neye = {}\ntarget = {}\nup = {}\nfov_y_deg = {:?}\nnear = {:?}\nfar = {:?}\n\n{}",
        v3(c.eye),
        v3(c.target),
        v3(c.up),
        FOV_Y_DEG,
        c.near,
        c.far,
        light_toml(light)
    )
}

/// The rule's `[ambient]` and light for a scene seen by the camera `c` (also a glTF scene's
/// when it has no lights).
pub fn default_light_toml(c: &Camera) -> String {
    light_toml(light_direction(c))
}

fn light_toml(direction: DVec3) -> String {
    format!(
        "[ambient]\nintensity = [0.1, 0.1, 0.1]\n\n\
         [[light]]\nkind = \"directional\"\ndirection = {}\nintensity = [1.0, 1.0, 1.0]\n",
        v3(direction)
    )
}

fn object_toml(path: &Path, has_vn: bool, has_material: bool) -> String {
    let mesh = toml::Value::String(path.display().to_string());
    let normals = if has_vn {
        "normals = \"file\"\n".to_string()
    } else {
        format!(
            "normals = \"smooth\"\nweighting = \"uniform\"\nweld = true\ncrease_deg = {CREASE_DEG:?}\n"
        )
    };
    let material = if has_material {
        String::new()
    } else {
        format!("\n[object.material]\n{DEFAULT_MATERIAL}")
    };
    format!("[[object]]\nmesh = {mesh}\n{normals}{material}")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every point of the sphere projects inside the image: its angular radius seen from the
    /// eye equals half the narrower field of view (closed form: sin(half) = r / d).
    #[test]
    fn the_sphere_fills_the_narrower_field() {
        for aspect in [4.0 / 3.0, 1.0, 0.5, 2.5] {
            let (c, r) = (DVec3::new(1.0, -2.0, 3.0), 0.7);
            let cam = framing(c, r, aspect);
            let d = (cam.eye - c).length();
            let fov_y = FOV_Y_DEG.to_radians();
            let fov_x = 2.0 * ((fov_y / 2.0).tan() * aspect).atan();
            let half = fov_y.min(fov_x) / 2.0;
            assert!(((r / d).asin() - half).abs() < 1e-12);
            assert!(cam.near > 0.0 && cam.near < d - r && cam.far > d + r);
            // the direction: 30° right of +z, 20° up
            let dir = (cam.eye - c) / d;
            assert!((dir.y - 20f64.to_radians().sin()).abs() < 1e-12);
            assert!((dir.x.atan2(dir.z) - 30f64.to_radians()).abs() < 1e-12);
        }
    }

    #[test]
    fn the_box_sphere_holds_every_point() {
        let pts = [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(2.0, 1.0, 0.0),
            DVec3::new(1.0, 3.0, -1.0),
        ];
        let (c, r) = bounding_sphere(&pts);
        assert_eq!(c, DVec3::new(1.0, 1.5, -0.5));
        assert!(pts.iter().all(|p| (*p - c).length() <= r + 1e-15));
        assert_eq!(bounding_sphere(&[DVec3::ONE]), (DVec3::ONE, 1.0));
    }

    #[test]
    fn the_light_comes_from_above_the_eye() {
        let cam = framing(DVec3::ZERO, 1.0, 4.0 / 3.0);
        let l = -light_direction(&cam);
        assert!(l.y > 0.0 && l.dot(cam.eye.normalize()) > 0.5);
    }
}
