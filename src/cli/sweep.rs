//! `refshade sweep`: argument checks, the CSV written row by row, Ctrl-C, and the files.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;

use crate::image::io::OutputSet;
use crate::scene::{Interpolation, Scene};
use crate::sweep::{self, Level, Method, SweepOptions, TruthChoice};

#[derive(Args, Debug)]
pub(super) struct SweepArgs {
    /// The scene file (default: the built-in scene).
    scene: Option<PathBuf>,
    #[command(flatten)]
    pub(super) cache: super::CacheArgs,
    /// The folder to write: sweep.csv (row by row), sweep.json and the plots (created if
    /// missing; an earlier sweep's files there are replaced).
    #[arg(short, long)]
    output: PathBuf,
    /// Tessellation levels of the procedural shapes: `A..B` (both included) or a list
    /// `0,2,4`. Icosphere, plane and cube: subdivisions = level; uv-sphere and torus:
    /// 6·2^level segments and 3·2^level rings; cylinder: 6·2^level segments.
    #[arg(long, default_value = "0..6", conflicts_with = "meshes")]
    subdivisions: String,
    /// Instead of subdivisions: OBJ files, coarse to fine, each read in turn in place of
    /// the scene's one object from a file.
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    meshes: Vec<PathBuf>,
    /// Shading methods (per-pixel: the ray-cast reference of the level's triangles).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "per-pixel,flat,gouraud,phong"
    )]
    shading: Vec<Method>,
    /// Interpolations of flat, Gouraud and Phong.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "perspective")]
    interpolation: Vec<Interpolation>,
    /// Image sizes: a width (the height keeps the scene's aspect ratio) or WxH.
    #[arg(long, value_delimiter = ',', default_value = "256,512,1024")]
    sizes: Vec<String>,
    /// Timed runs per configuration, after a warm-up (the median is reported).
    #[arg(long, default_value_t = 5)]
    repeat: usize,
    /// The truth: the procedural shapes' true surfaces ("analytic"), or the per-pixel
    /// reference of the finest level ("finest"). Default: analytic when every object is a
    /// procedural shape, otherwise finest.
    #[arg(long, value_enum)]
    truth: Option<TruthChoice>,
    /// Pixels per degree of the viewing condition (FLIP, the per-degree measures).
    #[arg(long, default_value_t = crate::metrics::flip::DEFAULT_PPD)]
    ppd: f64,
    /// Worker threads (default: all cores). The images do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    #[command(flatten)]
    gpu: super::gpu::GpuSelect,
}

/// `A..B` (inclusive) or `a,b,c`, each in `0..=MAX_LEVEL`.
fn parse_levels(s: &str) -> Result<Vec<u32>> {
    const MAX_LEVEL: u32 = 10;
    let num = |t: &str| -> Result<u32> {
        let v: u32 = t
            .trim()
            .parse()
            .map_err(|_| anyhow!("--subdivisions {s}: {t:?} is not a whole number"))?;
        if v > MAX_LEVEL {
            bail!("--subdivisions {s}: {v} is more than {MAX_LEVEL}");
        }
        Ok(v)
    };
    let v: Vec<u32> = match s.split_once("..") {
        Some((a, b)) => {
            let (a, b) = (num(a)?, num(b.trim_start_matches('='))?);
            if a > b {
                bail!("--subdivisions {s}: the range is empty");
            }
            (a..=b).collect()
        }
        None => s.split(',').map(num).collect::<Result<_>>()?,
    };
    Ok(dedup(v))
}

fn dedup<T: PartialEq + Copy>(v: Vec<T>) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for x in v {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out
}

/// `W` (height from the scene's aspect ratio, at least 1) or `WxH`.
fn parse_size(s: &str, scene: &Scene) -> Result<[u32; 2]> {
    let max = crate::scene::load::MAX_SIDE;
    let num = |t: &str| -> Result<u32> {
        let v: u32 = t
            .trim()
            .parse()
            .map_err(|_| anyhow!("--sizes {s}: {t:?} is not a whole number"))?;
        if v == 0 || v > max {
            bail!("--sizes {s}: {v} is outside 1..={max}");
        }
        Ok(v)
    };
    Ok(match s.split_once(['x', 'X']) {
        Some((w, h)) => [num(w)?, num(h)?],
        None => {
            let w = num(s)?;
            let r = &scene.render;
            let h = (w as f64 * r.height as f64 / r.width as f64)
                .round()
                .max(1.0) as u32;
            [w, h.min(max)]
        }
    })
}

fn mesh_levels(scene_path: Option<&Path>, meshes: &[PathBuf]) -> Result<Vec<Level>> {
    let Some(path) = scene_path else {
        bail!(
            "--meshes needs a scene file with an object from a file (the built-in scene has none)"
        );
    };
    meshes
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let scene = Scene::load_with_mesh(path, m)
                .with_context(|| format!("--meshes {}", m.display()))?;
            Ok(Level {
                index: i as u32,
                label: m
                    .file_name()
                    .map(|f| f.to_string_lossy().into_owned())
                    .unwrap_or_else(|| m.display().to_string()),
                scene,
            })
        })
        .collect()
}

/// Whether every object has a true surface (the analytic truth is possible).
fn analytic_possible(scene: &Scene) -> Result<(), crate::raycast::analytic::NoAnalyticSurface> {
    crate::raycast::analytic::AnalyticScene::new(
        scene,
        &glam::DMat4::IDENTITY,
        &vec![0; scene.objects.len()],
    )
    .map(|_| ())
}

pub(super) fn sweep(a: &SweepArgs) -> Result<u8> {
    super::positive("--ppd", a.ppd)?;
    if a.repeat == 0 {
        bail!("--repeat 0: need at least one timed run");
    }
    let scene = super::load(a.scene.as_deref(), None, &[])?;
    let mut methods = a.shading.clone();
    if a.gpu.gpu {
        methods.extend(Method::GPU);
    }
    let methods = dedup(methods);
    let interpolations = dedup(a.interpolation.clone());
    let sizes = dedup(
        a.sizes
            .iter()
            .map(|s| parse_size(s, &scene))
            .collect::<Result<Vec<_>>>()?,
    );
    let levels = if a.meshes.is_empty() {
        sweep::subdivision_levels(&scene, &parse_levels(&a.subdivisions)?)
            .context("--subdivisions")?
    } else {
        mesh_levels(a.scene.as_deref(), &a.meshes)?
    };
    let truth = match a.truth {
        Some(TruthChoice::Analytic) => {
            analytic_possible(&scene)?;
            TruthChoice::Analytic
        }
        Some(t) => t,
        None if analytic_possible(&scene).is_ok() => TruthChoice::Analytic,
        None => TruthChoice::Finest,
    };
    let dir = &a.output;
    super::check_folder("--output", dir)?;
    let (pool, threads) = super::worker_pool(a.threads)?;
    let device = a.gpu.open_if(methods.iter().any(|m| m.on_gpu()))?;
    let opt = SweepOptions {
        methods,
        interpolations,
        sizes,
        repeat: a.repeat,
        truth,
        ppd: a.ppd,
        progress: true,
    };
    let configs = sweep::configurations(levels.len(), &opt).len();
    eprintln!(
        "sweep: {} level(s) × {} configuration(s) per level and size × {} size(s) = {configs} rows, {} timed run(s) each, truth {}, {threads} thread(s)",
        levels.len(),
        configs / (levels.len() * opt.sizes.len()).max(1),
        opt.sizes.len(),
        opt.repeat,
        match truth {
            TruthChoice::Analytic => "analytic",
            TruthChoice::Finest => "finest",
        }
    );

    if !dir.is_dir() {
        std::fs::create_dir(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let csv_path = dir.join("sweep.csv");
    let mut csv = std::fs::File::create(&csv_path)
        .with_context(|| format!("cannot create {}", csv_path.display()))?;
    csv.write_all(sweep::csv_header().as_bytes())
        .with_context(|| format!("cannot write {}", csv_path.display()))?;

    let stop = super::signals::Stop::on_signals("the configuration under way");
    let result = pool.install(|| {
        sweep::run(
            &scene,
            &levels,
            &opt,
            device.as_ref(),
            |row| -> Result<()> {
                csv.write_all(sweep::csv_row(row).as_bytes())
                    .and_then(|_| csv.flush())
                    .with_context(|| format!("cannot write {}", csv_path.display()))
            },
            || stop.requested(),
        )
    });
    let (sweep, written) = result;
    if let Err(e) = written {
        return Err(e.context(format!(
            "the sweep stopped ({} finished row(s) kept in {})",
            sweep.rows.len(),
            csv_path.display()
        )));
    }
    let frontiers = write_results(dir, &scene, &sweep)?;
    print_frontiers(&sweep, &frontiers);
    eprintln!(
        "wrote {} ({} rows), sweep.json and the plots in {} s",
        csv_path.display(),
        sweep.rows.len(),
        format_args!("{:.1}", sweep.wall_s)
    );
    Ok(if sweep.interrupted {
        eprintln!("interrupted: {} of {configs} rows", sweep.rows.len());
        stop.exit_code()
    } else {
        0
    })
}

/// Writes DIR/sweep.json (every figure, the frontiers, the columns) and the plots, together;
/// the Pareto frontiers.
fn write_results(
    dir: &std::path::Path,
    scene: &crate::scene::Scene,
    sweep: &sweep::Sweep,
) -> Result<Vec<sweep::Frontier>> {
    let frontiers = sweep::frontiers(sweep);
    let plots = sweep::plots::files(sweep).map_err(|e| anyhow!("drawing the plots: {e}"))?;
    let columns: Vec<serde_json::Value> = sweep::COLUMNS
        .iter()
        .map(|c| serde_json::json!({"name": c.0, "meaning": c.1}))
        .collect();
    let json = serde_json::json!({
        "sweep": sweep,
        "frontiers": frontiers,
        "csv_columns": columns,
        "plots": plots.iter().map(|p| p.0.clone()).collect::<Vec<_>>(),
    });
    let mut outputs = OutputSet::new(super::inputs_of(scene));
    for (name, bytes) in plots {
        outputs.add(&dir.join(name), bytes)?;
    }
    outputs.add(
        &dir.join("sweep.json"),
        serde_json::to_vec_pretty(&json).expect("serializable"),
    )?;
    outputs.commit()?;
    Ok(frontiers)
}

fn print_frontiers(s: &sweep::Sweep, frontiers: &[sweep::Frontier]) {
    for f in frontiers.iter().filter(|f| f.error == "rmse") {
        println!(
            "Pareto frontier (time, RMSE) at {}x{}:",
            f.size[0], f.size[1]
        );
        for &i in &f.rows {
            let r = &s.rows[i];
            println!(
                "  {:>9.3} ms  rmse {:.3e}  {} level {}{}",
                1e3 * r.time_median_s,
                r.comparison.pixel.rmse,
                r.method.name(),
                r.level_label,
                match r.interpolation {
                    Some(Interpolation::Screen) => " (screen)",
                    _ => "",
                }
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_parse_as_ranges_and_lists() {
        assert_eq!(parse_levels("0..6").unwrap(), (0..=6).collect::<Vec<_>>());
        assert_eq!(parse_levels("2..=3").unwrap(), vec![2, 3]);
        assert_eq!(parse_levels("4,1,4").unwrap(), vec![4, 1]);
        assert!(parse_levels("3..1").is_err());
        assert!(parse_levels("0..11").is_err());
        assert!(parse_levels("a").is_err());
    }

    #[test]
    fn sizes_keep_the_aspect_ratio() {
        let s = Scene::default_scene(); // 640 × 480
        assert_eq!(parse_size("256", &s).unwrap(), [256, 192]);
        assert_eq!(parse_size("100x50", &s).unwrap(), [100, 50]);
        assert!(parse_size("0", &s).is_err());
        assert!(parse_size("12xq", &s).is_err());
    }
}
