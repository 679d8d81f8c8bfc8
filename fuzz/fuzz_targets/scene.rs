//! The scene parser on arbitrary bytes: it must return a scene or a `SceneError` (never
//! panic), and a scene it accepts must render (tiny, both paths) without panicking.
#![no_main]

use libfuzzer_sys::fuzz_target;
use refshade::raster::{self, RasterOptions};
use refshade::raycast::{self, RayCastOptions};
use refshade::scene::Scene;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(mut scene) = Scene::parse(text, "fuzz.toml", std::path::Path::new("/nonexistent"))
    else {
        return;
    };
    // keep the work per input small: a few pixels, one sample, few triangles
    if scene.triangle_count() > 20_000 {
        return;
    }
    (scene.render.width, scene.render.height, scene.render.spp) = (
        scene.render.width.min(6),
        scene.render.height.min(4),
        1,
    );
    let r = raycast::render(&scene, &RayCastOptions::default());
    let o = raster::render(&scene, &RasterOptions::of(&scene));
    for p in r.image.pixels.iter().chain(&o.image.pixels) {
        assert!(p.iter().all(|c| !c.is_nan()), "NaN in an image");
    }
});
