//! `refshade experiments`: runs the claims, prints each verdict, writes the page and JSON.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;

use crate::experiments::{self, Ctx};
use crate::image::io::OutputSet;

#[derive(Args, Debug)]
pub(super) struct ExperimentsArgs {
    /// The folder to write: index.html, experiments.json, images/, plots/ (created if
    /// missing; earlier files there are replaced).
    #[arg(short, long)]
    output: PathBuf,
    /// Run only these experiments (comma-separated).
    #[arg(long, value_delimiter = ',', value_parser = clap::builder::PossibleValuesParser::new(experiments::NAMES))]
    only: Vec<String>,
    /// Width of the main images in pixels (default 240; smaller is faster and coarser).
    #[arg(long)]
    width: Option<u32>,
    /// Worker threads (default: all cores). The images do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

pub(super) fn experiments(a: &ExperimentsArgs) -> Result<u8> {
    let all = experiments::all();
    let mut ctx = Ctx::full();
    if let Some(w) = a.width {
        if !(16..=4096).contains(&w) {
            bail!("--width {w} is outside 16..=4096");
        }
        ctx.width = w;
    }
    super::check_folder("--output", &a.output)?;
    let (pool, _) = super::worker_pool(a.threads)?;
    let chosen: Vec<&experiments::Experiment> = all
        .iter()
        .filter(|e| a.only.is_empty() || a.only.iter().any(|n| n == e.name))
        .collect();
    let bar = crate::progress::Progress::new(chosen.len() as u64, "experiments", true);
    let outcomes: Vec<experiments::Outcome> = pool.install(|| {
        chosen
            .iter()
            .map(|e| {
                let o = experiments::run(e, &ctx);
                bar.inc(1);
                eprintln!(
                    "{:<24} {:<14} {:>6.1} s",
                    o.name,
                    o.verdict.as_str(),
                    o.seconds
                );
                o
            })
            .collect()
    });
    bar.finish();
    let files = experiments::files(&outcomes, &ctx);
    let dir = &a.output;
    let mut created = Vec::new();
    for d in [dir.clone(), dir.join("images"), dir.join("plots")] {
        if !d.is_dir() {
            std::fs::create_dir(&d).with_context(|| format!("cannot create {}", d.display()))?;
            created.push(d);
        }
    }
    let mut outputs = OutputSet::new(Vec::new());
    let result = files
        .into_iter()
        .try_for_each(|(name, bytes)| outputs.add(&dir.join(name), bytes))
        .and_then(|_| outputs.commit());
    if let Err(e) = result {
        for d in created.iter().rev() {
            let _ = std::fs::remove_dir(d);
        }
        return Err(e.into());
    }
    for o in &outcomes {
        println!("{:<24} {}", o.name, o.verdict.as_str());
    }
    eprintln!("wrote {}", dir.join("index.html").display());
    Ok(0)
}
