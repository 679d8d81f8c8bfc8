//! A bare mesh is a scene too: `refshade render model.obj` frames the mesh with a stated
//! camera and lights it with a stated light, so a new user's first try renders.
//!
//! The rules (also in the README):
//! - **Normals**: the OBJ's `vn` when every face corner has one (`normals = "file"`), else smooth uniform
//!   normals, welded (`normals = "smooth"`); the material is the MTL's, else the format's
//!   defaults.
//! - **Bounding sphere**: the centre of the vertices' axis-aligned box, radius half its
//!   diagonal (every vertex is inside).
//! - **Camera**: `fov_y_deg = 40`, `up = +y`, looking at the centre from the direction
//!   [`VIEW_AZIMUTH_DEG`] to the right of +z and [`VIEW_ELEVATION_DEG`] above the horizon, at
//!   the distance where the sphere fills the narrower of the two fields of view of the
//!   `[render]` size (640×480: the vertical); `near` and `far` just outside the sphere.
//! - **Light**: one white directional light (intensity 1) arriving from above-left of the
//!   eye, ambient 0.1, Phong model; everything else the format's defaults.
//!
//! The scene is written out as TOML (`Scene::generated`), which `check` prints and the JSON
//! records: rendering that TOML gives the same image.

use std::path::Path;

use glam::DVec3;

use super::load::SceneError;
use super::{Camera, Scene};

/// The camera's direction from the centre: this many degrees to the right of +z (about +y).
pub const VIEW_AZIMUTH_DEG: f64 = 30.0;
/// … and this many degrees above the horizontal plane.
pub const VIEW_ELEVATION_DEG: f64 = 20.0;
/// The vertical field of view.
pub const FOV_Y_DEG: f64 = 40.0;

/// True for a path that names a bare mesh (an `.obj` file), not a scene file.
pub fn is_bare_mesh(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("obj"))
}

impl Scene {
    /// The scene of a bare OBJ mesh, by the rules of [`self`](crate::scene::bare).
    pub fn from_bare_mesh(path: &Path) -> Result<Scene, SceneError> {
        let display = path.display().to_string();
        let abs = std::path::absolute(path).map_err(|e| SceneError {
            file: display.clone(),
            line: None,
            field: None,
            message: format!("cannot resolve the path: {e}"),
        })?;
        // the mesh is read once: the camera and light come from its bounds, the final text
        // is parsed with the mesh in memory and a stand-in camera (the same loader checks
        // every value)
        let data = crate::geometry::obj::load(&abs).map_err(|e| SceneError {
            file: e.path.display().to_string(),
            line: e.line,
            field: None,
            message: e.message,
        })?;
        let object = object_toml(&abs, data.mesh.normals.is_some());
        let data_inputs = data.inputs;
        let mut meshes = super::load::MeshMap::new();
        meshes.insert(
            abs.display().to_string(),
            super::load::MemoryMesh {
                mesh: data.mesh,
                source: super::ObjectSource::File(abs.clone()),
                materials: data.materials,
            },
        );
        let probe = format!(
            "{}\n{object}",
            scene_toml(&placeholder_camera(), DVec3::NEG_Z)
        );
        let mut scene = Scene::parse_with_meshes(&probe, &display, Path::new("."), &meshes)?;
        scene.warnings.splice(0..0, data.warnings);
        let positions = &scene.objects[0].mesh.positions;
        let (centre, radius) = bounding_sphere(positions);
        let aspect = scene.render.width as f64 / scene.render.height as f64;
        let camera = framing(centre, radius, aspect);
        let text = format!(
            "{}\n{object}",
            scene_toml(&camera, light_direction(&camera))
        );
        let stand_in = format!(
            "{}\n[[object]]\nshape = \"cube\"\n",
            scene_toml(&camera, light_direction(&camera))
        );
        let settings = Scene::parse(&stand_in, &display, Path::new("."))?;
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

/// The camera of the rules: the sphere `(centre, radius)` fills the narrower field of view
/// of an image of this aspect (width / height).
pub fn framing(centre: DVec3, radius: f64, aspect: f64) -> Camera {
    let (az, el) = (
        VIEW_AZIMUTH_DEG.to_radians(),
        VIEW_ELEVATION_DEG.to_radians(),
    );
    let dir = DVec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos());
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

fn object_toml(path: &Path, has_vn: bool) -> String {
    let mesh = toml::Value::String(path.display().to_string());
    let normals = if has_vn {
        "normals = \"file\""
    } else {
        "normals = \"smooth\"\nweighting = \"uniform\"\nweld = true"
    };
    format!("[[object]]\nmesh = {mesh}\n{normals}\n")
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
