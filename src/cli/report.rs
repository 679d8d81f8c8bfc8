//! `refshade report`: every shading model of one scene against its reference, as a page.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use super::{check_folder, inputs_of, load, override_size, positive, worker_pool};
use crate::image::io::OutputSet;

#[derive(Args, Debug)]
pub(super) struct ReportArgs {
    /// The scene file (default: the built-in scene); an OBJ or glTF file is a scene too.
    pub(super) scene: Option<PathBuf>,
    #[command(flatten)]
    pub(super) cache: super::CacheArgs,
    /// glTF scenes: the camera (its index, its or its node's name, or `frame`).
    #[arg(long)]
    pub(super) camera: Option<String>,
    /// The folder to write (created if missing; existing report files are replaced).
    #[arg(short, long)]
    pub(super) output: PathBuf,
    /// Pixels per degree of the viewing condition.
    #[arg(long, default_value_t = crate::metrics::flip::DEFAULT_PPD)]
    pub(super) ppd: f64,
    /// Change a field of the scene, by its path in the scene format (`render.width=320`,
    /// `object.material.ks=[0.4,0.4,0.4]`, `light[1].intensity=[2,2,2]`); repeatable, a
    /// later one wins. A bare word is a string (`render.model=lambert`).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub(super) set: Vec<crate::scene::overrides::Override>,
    /// Override render.width.
    #[arg(long)]
    pub(super) width: Option<u32>,
    /// Override render.height.
    #[arg(long)]
    pub(super) height: Option<u32>,
    /// Worker threads (default: all cores). The images do not depend on it.
    #[arg(long)]
    pub(super) threads: Option<usize>,
    #[command(flatten)]
    pub(super) gpu: super::gpu::GpuSelect,
}

pub(super) fn report(a: &ReportArgs) -> Result<u8> {
    positive("--ppd", a.ppd)?;
    let mut scene = load(a.scene.as_deref(), a.camera.as_deref(), &a.set)?;
    override_size(&mut scene, a.width, a.height)?;
    let dir = &a.output;
    check_folder("--output", dir)?;
    let (pool, _) = worker_pool(a.threads)?;
    let opt = crate::report::ReportOptions {
        ppd: a.ppd,
        progress: true,
    };
    let device = a.gpu.open_if(a.gpu.gpu)?;
    let (report, files) = pool.install(|| -> Result<_> {
        let r = crate::report::run(&scene, &opt, device.as_ref())?;
        let f = crate::report::files(&r);
        Ok((r, f))
    })?;
    // folders first (remembered, to remove them again if the files cannot be written)
    let mut created = Vec::new();
    for d in [
        dir.clone(),
        dir.join("images"),
        dir.join("heatmaps"),
        dir.join("view"),
    ] {
        if !d.is_dir() {
            std::fs::create_dir(&d).with_context(|| format!("cannot create {}", d.display()))?;
            created.push(d);
        }
    }
    let mut outputs = OutputSet::new(inputs_of(&scene));
    let mut result = Ok(());
    for (name, bytes) in files {
        if let Err(e) = outputs.add(&dir.join(name), bytes) {
            result = Err(e);
            break;
        }
    }
    let result = result.and_then(|_| outputs.commit());
    if let Err(e) = result {
        for d in created.iter().rev() {
            let _ = std::fs::remove_dir(d);
        }
        return Err(e.into());
    }
    println!("{}", crate::report::markdown(&report));
    eprintln!("wrote {}", dir.join("index.html").display());
    Ok(0)
}
