//! The OBJ path on arbitrary bytes: the file is read by a fixed scene (smooth normals,
//! welded, with creases) exactly as `refshade render` would; loading must give a scene or an
//! error naming the file, and an accepted mesh must render (tiny, both paths).
#![no_main]

use libfuzzer_sys::fuzz_target;
use refshade::raster::{self, RasterOptions};
use refshade::raycast::{self, RayCastOptions};
use refshade::scene::Scene;

const SCENE: &str = r#"
[render]
width = 6
height = 4
[camera]
eye = [0.0, 0.0, 3.0]
[[light]]
kind = "point"
position = [1.0, 1.0, 3.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
mesh = "m.obj"
normals = "smooth"
weld = true
crease_deg = 60.0
"#;

fuzz_target!(|data: &[u8]| {
    thread_local! {
        static DIR: std::path::PathBuf = {
            let d = std::env::temp_dir().join(format!("refshade-fuzz-obj-{}", std::process::id()));
            std::fs::create_dir_all(&d).unwrap();
            d
        };
    }
    DIR.with(|dir| {
        std::fs::write(dir.join("m.obj"), data).unwrap();
        match Scene::parse(SCENE, "fuzz.toml", dir) {
            Ok(scene) if scene.triangle_count() <= 20_000 => {
                let r = raycast::render(&scene, &RayCastOptions::default());
                let o = raster::render(&scene, &RasterOptions::of(&scene));
                for p in r.image.pixels.iter().chain(&o.image.pixels) {
                    assert!(p.iter().all(|c| !c.is_nan()), "NaN in an image");
                }
            }
            Ok(_) => {}
            Err(e) => assert!(e.to_string().contains("m.obj") || e.to_string().contains("fuzz.toml"), "{e}"),
        }
    });
});
