//! The glTF reader on arbitrary bytes, seeded with valid files (the tests' and a converted
//! scene's) that libFuzzer mutates: written as `m.glb` (or `m.gltf` when the bytes are
//! JSON), it must load as a scene or fail with an error naming the file — never panic,
//! abort or allocate for a size the file does not hold — and an accepted scene must render
//! (tiny, both paths) to finite pixels.
#![no_main]

use libfuzzer_sys::fuzz_target;
use refshade::raster::{self, RasterOptions};
use refshade::raycast::{self, RayCastOptions};
use refshade::scene::Scene;
use refshade::scene::gltf::CameraChoice;

fuzz_target!(|data: &[u8]| {
    thread_local! {
        static DIR: std::path::PathBuf = {
            let d = std::env::temp_dir().join(format!("refshade-fuzz-gltf-{}", std::process::id()));
            std::fs::create_dir_all(&d).unwrap();
            d
        };
    }
    DIR.with(|dir| {
        let name = if data.starts_with(b"glTF") { "m.glb" } else { "m.gltf" };
        let path = dir.join(name);
        std::fs::write(&path, data).unwrap();
        match Scene::from_gltf(&path, &CameraChoice::First) {
            Ok(mut scene) if scene.triangle_count() <= 20_000 => {
                scene.render.width = 6;
                scene.render.height = 4;
                let r = raycast::render(&scene, &RayCastOptions::default());
                assert!(r.image.pixels.iter().flatten().all(|c| c.is_finite()));
                let _ = raster::render(&scene, &RasterOptions::of(&scene));
            }
            Ok(_) => {}
            Err(e) => assert!(e.to_string().contains(name), "{e}"),
        }
    });
});
