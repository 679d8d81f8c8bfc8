//! Writing a frame's files: the beauty EXR and the nine AOV EXRs of the default scene at
//! 4096×3072 (what `refshade render --exr F --aov DIR` encodes), side by side:
//!
//! - **exr crate**: how refshade wrote them before — the `exr` crate's ZIP16 writer (deflate
//!   level 4, its own block compressor threads), one file after another;
//! - **refshade**: `image::openexr` — OpenEXR's ZIP16 blocks formed straight from the
//!   samples and deflated at level 1 on every worker, every file at once;
//! - **uncompressed**: the same writer with `--exr-compression none`.
//!
//! Both encode into memory (the disk is not measured here; `write_s` in a render's JSON
//! includes it). After the criterion runs the medians of five alternating runs are printed
//! as a ratio, with the total bytes of each.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use exr::prelude as x;
use exr::prelude::WritableImage;
use rayon::prelude::*;
use refshade::image::{Aovs, Image, io, openexr};
use refshade::raycast::{self, RayCastOptions};
use refshade::scene::Scene;

// the allocator of the binary (src/main.rs), so the figures are what the CLI does
#[global_allocator]
static GLOBAL: refshade::alloc::Allocator = refshade::alloc::Allocator;

/// The `exr` crate's own writer at its `SMALL_LOSSLESS` encoding (ZIP16, level 4).
fn exr_crate(w: u32, h: u32, channels: Vec<(&str, x::FlatSamples)>) -> Vec<u8> {
    let list = channels
        .into_iter()
        .map(|(n, s)| x::AnyChannel::new(n, s))
        .collect();
    let layer = x::Layer::new(
        (w as usize, h as usize),
        x::LayerAttributes::default(),
        x::Encoding::SMALL_LOSSLESS,
        x::AnyChannels::sort(list),
    );
    let mut buf = std::io::Cursor::new(Vec::new());
    x::Image::from_layer(layer)
        .write()
        .to_buffered(&mut buf)
        .expect("in memory");
    buf.into_inner()
}

fn rgb(im: &Image) -> Vec<(&'static str, x::FlatSamples)> {
    ["R", "G", "B"]
        .iter()
        .enumerate()
        .map(|(k, n)| {
            (
                *n,
                x::FlatSamples::F32(im.pixels.iter().map(|p| p[k]).collect()),
            )
        })
        .collect()
}

/// Every file, the old way: one after another.
fn old_files(beauty: &Image, a: &Aovs) -> usize {
    let (w, h) = (beauty.width, beauty.height);
    let mut files = vec![rgb(beauty)];
    for im in [
        &a.emissive,
        &a.ambient,
        &a.diffuse,
        &a.specular,
        &a.background,
        &a.normal,
    ] {
        files.push(rgb(im));
    }
    files.push(vec![("id", x::FlatSamples::U32(a.triangle_id.clone()))]);
    files.push(vec![("id", x::FlatSamples::U32(a.object_id.clone()))]);
    files.push(vec![("Z", x::FlatSamples::F32(a.depth.clone()))]);
    files.into_iter().map(|c| exr_crate(w, h, c).len()).sum()
}

/// Every file, refshade's way: all at once.
fn new_files(beauty: &Image, a: &Aovs) -> usize {
    let (b, aovs) = rayon::join(|| io::encode_rgb_exr(beauty), || io::encode_aovs(a));
    b.len() + aovs.par_iter().map(|(_, f)| f.len()).sum::<usize>()
}

/// Every file uncompressed (`--exr-compression none`), all at once.
fn uncompressed_files(beauty: &Image, a: &Aovs) -> usize {
    let (w, h) = (beauty.width, beauty.height);
    let none = |channels: &[io::Channel]| {
        openexr::encode_with(w, h, channels, io::ExrCompression::None).len()
    };
    let b = none(&io::rgb_channels(beauty));
    b + io::aov_channels(a)
        .par_iter()
        .map(|(_, channels)| none(channels))
        .sum::<usize>()
}

fn bench(c: &mut Criterion) {
    let mut scene = Scene::default_scene();
    (scene.render.width, scene.render.height) = (4096, 3072);
    let opt = RayCastOptions {
        aovs: true,
        ..Default::default()
    };
    let frame = raycast::render(&scene, &opt);
    let aovs = frame.aovs.as_ref().expect("asked for");
    let mut g = c.benchmark_group("write 4096x3072 beauty + 9 AOVs");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(20))
        .warm_up_time(Duration::from_secs(1));
    g.bench_function("exr crate (level 4, file by file)", |b| {
        b.iter(|| black_box(old_files(&frame.image, aovs)))
    });
    g.bench_function("refshade (level 1, all at once)", |b| {
        b.iter(|| black_box(new_files(&frame.image, aovs)))
    });
    g.bench_function("refshade --exr-compression none", |b| {
        b.iter(|| black_box(uncompressed_files(&frame.image, aovs)))
    });
    g.finish();

    // side by side: five alternating runs each, medians
    let (mut old, mut new, mut none) = (Vec::new(), Vec::new(), Vec::new());
    let (mut old_bytes, mut new_bytes, mut none_bytes) = (0, 0, 0);
    for _ in 0..5 {
        let t = Instant::now();
        old_bytes = black_box(old_files(&frame.image, aovs));
        old.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        new_bytes = black_box(new_files(&frame.image, aovs));
        new.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        none_bytes = black_box(uncompressed_files(&frame.image, aovs));
        none.push(t.elapsed().as_secs_f64());
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (mo, mn, mu) = (median(&mut old), median(&mut new), median(&mut none));
    println!(
        "write, medians of 5 alternating runs: exr crate {mo:.3} s ({:.1} MB), refshade {mn:.3} s \
         ({:.1} MB): {:.2}× the time, {:.2}× the bytes; uncompressed {mu:.3} s ({:.1} MB): \
         {:.2}× the time of refshade's ZIP, {:.2}× its bytes",
        old_bytes as f64 / 1e6,
        new_bytes as f64 / 1e6,
        mn / mo,
        new_bytes as f64 / old_bytes as f64,
        none_bytes as f64 / 1e6,
        mu / mn,
        none_bytes as f64 / new_bytes as f64
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
