//! The benchmark scenes shared by `benches/raycast.rs` and `benches/raster.rs`: a
//! 1,310,720-triangle icosphere filling a 1920×1080 frame (procedural) and the Stanford bunny
//! (69,451 triangles; needs ../shared/meshes, skipped without it), matching the peers'
//! timing scenes.

use std::path::Path;

use refshade::scene::Scene;

const ICOSPHERE: &str = r#"
[render]
width = 1920
height = 1080
model = "phong"
[camera]
eye = [0.0, 0.0, 3.0]
fov_y_deg = 22.0
[ambient]
intensity = [0.2, 0.2, 0.2]
[[light]]
kind = "point"
position = [3.0, 4.0, 5.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "icosphere"
subdivisions = 8
[object.material]
ka = [0.2, 0.2, 0.2]
kd = [0.5, 0.6, 0.7]
ks = [0.5, 0.5, 0.5]
n = 32.0
"#;

const BUNNY: &str = r#"
[render]
width = 1920
height = 1080
model = "phong"
[camera]
eye = [-0.03, 0.10, 0.2]
target = [-0.03, 0.10, 0.0]
fov_y_deg = 22.0
[ambient]
intensity = [0.2, 0.2, 0.2]
[[light]]
kind = "point"
position = [0.3, 0.5, 0.6]
intensity = [1.0, 1.0, 1.0]
[[object]]
mesh = "stanford-bunny.obj"
normals = "smooth"
[object.material]
ka = [0.2, 0.2, 0.2]
kd = [0.7, 0.6, 0.5]
ks = [0.5, 0.5, 0.5]
n = 32.0
"#;

pub fn scenes() -> Vec<(&'static str, Scene)> {
    let mut v = vec![(
        "icosphere-1.3M",
        Scene::parse(ICOSPHERE, "icosphere", Path::new(".")).unwrap(),
    )];
    let meshes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes");
    if meshes.join("stanford-bunny.obj").is_file() {
        v.push(("bunny-69k", Scene::parse(BUNNY, "bunny", &meshes).unwrap()));
    } else {
        eprintln!("../shared/meshes not found: skipping the bunny");
    }
    v
}
