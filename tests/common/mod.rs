//! Shared helpers: scenes from TOML text, renders, assertions.

#![allow(dead_code)]

#[cfg(unix)]
pub mod cdp;

use std::path::Path;

use refshade::raycast::{self, RayCastOptions, RenderOutput, Space};
use refshade::scene::Scene;

/// A scene from TOML text, as if it were the file `test.toml` in `dir`.
pub fn scene_in(text: &str, dir: &Path) -> Scene {
    match Scene::parse(text, "test.toml", dir) {
        Ok(s) => s,
        Err(e) => panic!("test scene does not load: {e}\n{text}"),
    }
}

/// A scene from TOML text (no mesh files).
pub fn scene(text: &str) -> Scene {
    scene_in(text, Path::new("."))
}

/// Renders with AOVs, view space.
pub fn render(scene: &Scene) -> RenderOutput {
    raycast::render(
        scene,
        &RayCastOptions {
            aovs: true,
            space: Space::View,
            progress: false,
            precision: refshade::raycast::Precision::F64,
        },
    )
}

/// Renders on a pool of exactly `threads` threads.
pub fn render_on(scene: &Scene, threads: usize) -> RenderOutput {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| render(scene))
}

/// `|a − b| ≤ tol` per channel, with a message that shows all three.
#[macro_export]
macro_rules! assert_rgb_near {
    ($got:expr, $want:expr, $tol:expr, $($ctx:tt)*) => {{
        let (g, w, t): ([f64; 3], [f64; 3], f64) = ($got, $want, $tol);
        for k in 0..3 {
            assert!((g[k] - w[k]).abs() <= t,
                "{}: channel {k}: got {:?}, want {:?}, diff {:e} > tol {:e}",
                format!($($ctx)*), g, w, (g[k] - w[k]).abs(), t);
        }
    }};
}

/// Pixel `(x, y)` of an image as f64.
pub fn px(im: &refshade::image::Image, x: u32, y: u32) -> [f64; 3] {
    im.get(x, y).map(|v| v as f64)
}

/// Whether `../shared/meshes` (the real OBJ meshes scenes/shared/ reads) is beside the repo.
pub fn shared_meshes() -> bool {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/meshes")
        .is_dir()
}

/// Every scene file that can load here: scenes/, with scenes/shared/ when
/// `../shared/meshes` is there (CI has it).
pub fn loadable_scene_files() -> Vec<std::path::PathBuf> {
    scene_files(shared_meshes())
}

/// Every scene file under scenes/, sorted; with `shared = false`, without scenes/shared/
/// (those need ../shared/meshes).
pub fn scene_files(shared: bool) -> Vec<std::path::PathBuf> {
    let mut v = Vec::new();
    let mut stack = vec![std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                if shared || !p.ends_with("shared") {
                    stack.push(p);
                }
            } else if p.extension().is_some_and(|x| x == "toml") {
                v.push(p);
            }
        }
    }
    v.sort();
    v
}

/// The largest specular exponent of any material of the scene.
pub fn max_shininess(s: &Scene) -> f64 {
    s.objects
        .iter()
        .flat_map(|o| o.materials.iter().map(|m| m.shininess))
        .fold(0.0f64, f64::max)
}

/// Rasterizes with AOVs.
pub fn raster(
    scene: &Scene,
    shading: refshade::scene::ShadingMode,
    interpolation: refshade::scene::Interpolation,
) -> refshade::raster::RasterOutput {
    refshade::raster::render(
        scene,
        &refshade::raster::RasterOptions {
            shading,
            interpolation,
            aovs: true,
            progress: false,
        },
    )
}

/// Screen-space distance in pixels from image point `c` to scene triangle `id` (0 inside),
/// or ∞ if the triangle is not entirely in front of the eye.
pub fn screen_distance(s: &Scene, id: u32, c: [f64; 2]) -> f64 {
    let view = s.camera.view_from_world();
    let (w, h) = (s.render.width as f64, s.render.height as f64);
    let proj = s.camera.clip_from_view(w / h);
    let mut first = 0u32;
    for o in &s.objects {
        let n = o.mesh.triangle_count() as u32;
        if id < first + n {
            let m = o.mesh_in(&view);
            let p = m.corners((id - first) as usize).map(|q| {
                let k = proj * q.extend(1.0);
                [
                    (k.x / k.w + 1.0) * 0.5 * w,
                    (1.0 - k.y / k.w) * 0.5 * h,
                    k.w,
                ]
            });
            if p.iter().any(|q| q[2] <= 0.0) {
                return f64::INFINITY;
            }
            let side = |a: [f64; 3], b: [f64; 3]| {
                (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
            };
            let e = [side(p[0], p[1]), side(p[1], p[2]), side(p[2], p[0])];
            if e.iter().all(|&x| x >= 0.0) || e.iter().all(|&x| x <= 0.0) {
                return 0.0;
            }
            // distance to the nearest edge segment
            let seg = |a: [f64; 3], b: [f64; 3]| {
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let t = (((c[0] - a[0]) * dx + (c[1] - a[1]) * dy) / (dx * dx + dy * dy))
                    .clamp(0.0, 1.0);
                ((a[0] + t * dx - c[0]).powi(2) + (a[1] + t * dy - c[1]).powi(2)).sqrt()
            };
            return seg(p[0], p[1]).min(seg(p[1], p[2])).min(seg(p[2], p[0]));
        }
        first += n;
    }
    f64::INFINITY
}

/// Runs the binary in `dir` with `args`.
pub fn refshade(dir: &Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_refshade"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the binary runs")
}

/// The Chromium binary: `$CHROMIUM`, or the first of chromium, chromium-browser,
/// google-chrome on PATH. `.ci/run` installs Debian's chromium.
pub fn chromium() -> std::path::PathBuf {
    if let Some(p) = std::env::var_os("CHROMIUM") {
        return p.into();
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        for d in std::env::split_paths(&path) {
            if d.join(name).is_file() {
                return d.join(name);
            }
        }
    }
    panic!(
        "no Chromium found (chromium, chromium-browser or google-chrome on PATH, or $CHROMIUM): .ci/run installs Debian's chromium"
    );
}

/// Runs headless Chromium on `page` with `extra` flags, its profile under `out`.
pub fn headless(out: &Path, extra: &[String], page: &Path) -> std::process::Output {
    let mut c = std::process::Command::new(chromium());
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--virtual-time-budget=20000",
    ])
    .arg(format!(
        "--user-data-dir={}",
        out.join("chromium-profile").display()
    ))
    .args(extra)
    .arg(format!("file://{}", page.display()));
    c.output().expect("chromium runs")
}

/// A specular icosphere (smooth normals, `subdivisions`) `width × height` under a point
/// light, on a `background`: the scene of the comparison, outside-image and golden tests.
pub fn icosphere_scene(
    width: u32,
    height: u32,
    subdivisions: u32,
    ks: f32,
    background: [f32; 3],
) -> String {
    let [br, bg, bb] = background;
    format!(
        r#"
[render]
width = {width}
height = {height}
model = "phong"
background = [{br:?}, {bg:?}, {bb:?}]
[camera]
eye = [0.0, 0.0, 3.2]
fov_y_deg = 40.0
[ambient]
intensity = [0.1, 0.1, 0.1]
[[light]]
kind = "point"
position = [2.0, 2.5, 4.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "icosphere"
subdivisions = {subdivisions}
[object.material]
ka = [0.2, 0.2, 0.2]
kd = [0.5, 0.5, 0.6]
ks = [{ks:?}, {ks:?}, {ks:?}]
n = 30.0
"#
    )
}
