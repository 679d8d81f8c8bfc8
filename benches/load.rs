//! Reading an OBJ mesh, side by side: refshade's parallel reader (`geometry::obj::parse`,
//! the file cut at line ends and parsed on every thread) against tobj alone
//! (`parse_with_tobj`, its oracle), on the same bytes in memory, both giving the same
//! `ObjData`.
//!
//! Meshes: a 1,310,720-triangle icosphere written by `obj::write_source` (positions only,
//! shortest round-trip numbers), the same with a `vn` per vertex and `f a//a` faces, the
//! Stanford bunny (../shared/meshes, when there), and `$REFSHADE_BIG_OBJ` (e.g. the peers'
//! 5.2M-triangle `gen_meshes.py --subdiv 9`) when set. After the criterion runs, the medians
//! of five alternating runs are printed as a ratio.
//!
//! Then PLY: each mesh above written as binary (little-endian, `double` positions, `uchar`
//! counts and `int` indices: the scans' layout) and as ASCII PLY, read by `ply::parse`,
//! against the OBJ reader on the same mesh's OBJ: medians of five alternating runs.
//!
//! Then the step after reading, `normals::build` (smooth normals: weld, average, split
//! vertices), in parallel against its sequential oracle `build_sequential`, both giving the
//! same bits: on each mesh above with uniform weighting and no crease, and with a 30° crease.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use refshade::geometry::normals::{build, build_sequential};
use refshade::geometry::obj::{parse, parse_with_tobj, write_source};
use refshade::geometry::{NormalOptions, NormalSource, Shape, SourceMesh, Weighting, ply};

// the allocator of the binary (src/main.rs), so the figures are what the CLI does
#[global_allocator]
static GLOBAL: refshade::alloc::Allocator = refshade::alloc::Allocator;

fn meshes() -> Vec<(String, PathBuf, Vec<u8>)> {
    let ico = Shape::Icosphere {
        radius: 1.0,
        subdivisions: 8,
    }
    .mesh();
    let mut plain = ico.clone();
    plain.normals = None;
    let mut out = vec![
        (
            "icosphere 1.3M".to_string(),
            PathBuf::from("icosphere.obj"),
            write_source(&plain, "icosphere, 8 subdivisions").into_bytes(),
        ),
        (
            "icosphere 1.3M with vn".to_string(),
            PathBuf::from("icosphere-vn.obj"),
            write_source(&ico, "icosphere, 8 subdivisions, vn").into_bytes(),
        ),
    ];
    let bunny = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes/stanford-bunny.obj");
    if let Ok(b) = std::fs::read(&bunny) {
        out.push(("bunny 69k".to_string(), bunny, b));
    }
    if let Some(p) = std::env::var_os("REFSHADE_BIG_OBJ") {
        let p = PathBuf::from(p);
        let b = std::fs::read(&p).expect("REFSHADE_BIG_OBJ");
        out.push((format!("{}", p.display()), p, b));
    }
    out
}

fn triangles(bytes: &[u8], path: &Path, tobj: bool) -> usize {
    let r = if tobj {
        parse_with_tobj(bytes, path)
    } else {
        parse(bytes, path)
    };
    r.expect("a valid OBJ").mesh.triangles.len()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn bench(c: &mut Criterion) {
    let meshes = meshes();
    read(c, &meshes);
    ply_read(c, &meshes);
    normals(c, &meshes);
}

/// `m` as a PLY file: binary little-endian (`double` x y z, `uchar`/`int` faces) or ASCII.
fn ply_bytes(m: &SourceMesh, binary: bool) -> Vec<u8> {
    let mut out = format!(
        "ply\nformat {} 1.0\nelement vertex {}\nproperty double x\nproperty double y\n\
         property double z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        if binary {
            "binary_little_endian"
        } else {
            "ascii"
        },
        m.positions.len(),
        m.triangles.len()
    )
    .into_bytes();
    for p in &m.positions {
        if binary {
            for x in p.to_array() {
                out.extend_from_slice(&x.to_le_bytes());
            }
        } else {
            out.extend_from_slice(format!("{:?} {:?} {:?}\n", p.x, p.y, p.z).as_bytes());
        }
    }
    for t in &m.triangles {
        if binary {
            out.push(3);
            for i in t {
                out.extend_from_slice(&(*i as i32).to_le_bytes());
            }
        } else {
            out.extend_from_slice(format!("3 {} {} {}\n", t[0], t[1], t[2]).as_bytes());
        }
    }
    out
}

fn ply_read(c: &mut Criterion, meshes: &[(String, PathBuf, Vec<u8>)]) {
    let files: Vec<(String, Vec<u8>, Vec<u8>, &Vec<u8>, &PathBuf)> = meshes
        .iter()
        .map(|(name, path, bytes)| {
            let m = parse(bytes, path).expect("a valid OBJ").mesh;
            (
                name.clone(),
                ply_bytes(&m, true),
                ply_bytes(&m, false),
                bytes,
                path,
            )
        })
        .collect();
    let ply_triangles = |b: &[u8]| {
        ply::parse(b, Path::new("m.ply"))
            .expect("a valid PLY")
            .mesh
            .triangles
            .len()
    };
    let mut g = c.benchmark_group("PLY read");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(10))
        .warm_up_time(Duration::from_secs(1));
    for (name, bin, ascii, obj, path) in &files {
        g.bench_function(format!("{name}: binary PLY"), |b| {
            b.iter(|| black_box(ply_triangles(bin)))
        });
        g.bench_function(format!("{name}: ASCII PLY"), |b| {
            b.iter(|| black_box(ply_triangles(ascii)))
        });
        g.bench_function(format!("{name}: OBJ"), |b| {
            b.iter(|| black_box(triangles(obj, path, false)))
        });
    }
    g.finish();
    for (name, bin, ascii, obj, path) in &files {
        let (mut b, mut a, mut o) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..5 {
            let run: [&dyn Fn() -> usize; 3] =
                [&|| ply_triangles(bin), &|| ply_triangles(ascii), &|| {
                    triangles(obj, path, false)
                }];
            for (v, f) in [&mut b, &mut a, &mut o].into_iter().zip(run) {
                let t = Instant::now();
                black_box(f());
                v.push(t.elapsed().as_secs_f64());
            }
        }
        let (b, a, o) = (median(&mut b), median(&mut a), median(&mut o));
        println!(
            "PLY read, {name}, medians of 5 alternating runs: binary {b:.3} s ({:.1} MB), ASCII \
             {a:.3} s ({:.1} MB), the OBJ reader on its OBJ {o:.3} s: binary {:.2}×, ASCII {:.2}× \
             the OBJ's time",
            bin.len() as f64 / 1e6,
            ascii.len() as f64 / 1e6,
            b / o,
            a / o
        );
    }
}

/// Smooth normals as the peers' timing scenes ask for them (uniform, welded), without and
/// with creases.
fn smooth(crease_deg: f64) -> NormalOptions {
    NormalOptions {
        source: NormalSource::Smooth,
        weighting: Weighting::Uniform,
        crease_deg,
        weld: true,
    }
}

fn normals(c: &mut Criterion, meshes: &[(String, PathBuf, Vec<u8>)]) {
    let sources: Vec<(String, SourceMesh)> = meshes
        .iter()
        .map(|(name, path, bytes)| (name.clone(), parse(bytes, path).expect("a valid OBJ").mesh))
        .collect();
    let mut g = c.benchmark_group("normals");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(10))
        .warm_up_time(Duration::from_secs(1));
    for (name, src) in &sources {
        for crease in [180.0, 30.0] {
            let o = smooth(crease);
            g.bench_function(format!("{name}, crease {crease}: parallel"), |b| {
                b.iter(|| black_box(build(src, &o).unwrap().positions.len()))
            });
            g.bench_function(format!("{name}, crease {crease}: sequential"), |b| {
                b.iter(|| black_box(build_sequential(src, &o).unwrap().positions.len()))
            });
        }
    }
    g.finish();
    let threads = rayon::current_num_threads();
    for (name, src) in &sources {
        for crease in [180.0, 30.0] {
            let o = smooth(crease);
            let (mut par, mut seq) = (Vec::new(), Vec::new());
            for _ in 0..5 {
                let t = Instant::now();
                black_box(build(src, &o).unwrap());
                par.push(t.elapsed().as_secs_f64());
                let t = Instant::now();
                black_box(build_sequential(src, &o).unwrap());
                seq.push(t.elapsed().as_secs_f64());
            }
            let (p, s) = (median(&mut par), median(&mut seq));
            println!(
                "normals::build, {name} ({} triangles), crease {crease}, medians of 5 \
                 alternating runs on {threads} threads: parallel {p:.3} s, sequential {s:.3} s: \
                 {:.2}× the sequential time",
                src.triangles.len(),
                p / s
            );
        }
    }
}

fn read(c: &mut Criterion, meshes: &[(String, PathBuf, Vec<u8>)]) {
    let mut g = c.benchmark_group("OBJ read");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(10))
        .warm_up_time(Duration::from_secs(1));
    for (name, path, bytes) in meshes {
        g.bench_function(format!("{name}: parallel reader"), |b| {
            b.iter(|| black_box(triangles(bytes, path, false)))
        });
        g.bench_function(format!("{name}: tobj"), |b| {
            b.iter(|| black_box(triangles(bytes, path, true)))
        });
    }
    g.finish();
    let threads = rayon::current_num_threads();
    for (name, path, bytes) in meshes {
        let (mut fast, mut tobj) = (Vec::new(), Vec::new());
        for _ in 0..5 {
            let t = Instant::now();
            black_box(triangles(bytes, path, false));
            fast.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            black_box(triangles(bytes, path, true));
            tobj.push(t.elapsed().as_secs_f64());
        }
        let (f, t) = (median(&mut fast), median(&mut tobj));
        println!(
            "OBJ read, {name} ({:.1} MB), medians of 5 alternating runs on {threads} threads: \
             parallel reader {f:.3} s ({:.0} MB/s), tobj {t:.3} s: {:.2}× tobj's time",
            bytes.len() as f64 / 1e6,
            bytes.len() as f64 / 1e6 / f,
            f / t
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
