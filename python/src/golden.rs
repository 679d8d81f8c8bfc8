//! `references` and `verify`: the golden-image workflow of `refshade references` and
//! `refshade verify`, through the same library functions (`refshade::golden`), returning
//! what their JSON files hold.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use pyo3::create_exception;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

use refshade::golden::{self, Shard};
use refshade::metrics::pair::{MeasureSettings, TestReading};

use crate::{pool, stoppable, value_error};

create_exception!(
    _refshade,
    GoldenError,
    PyRuntimeError,
    "A golden-image run that could not be done (a bad folder, manifest, tolerance file or \
     render pattern), or a reference set with failed scenes; the message says which and how \
     to run again."
);

fn golden_error(e: impl std::fmt::Display) -> PyErr {
    GoldenError::new_err(e.to_string())
}

/// `refshade references SCENES -o OUTPUT`: each scene's reference rendered into `output`
/// (scenes up to date since the manifest kept unless `force`), the manifest written after
/// every scene. Returns the manifest (`manifest.json`'s text, or the shard's). Failed scenes
/// raise `GoldenError` naming them and the command that runs them again.
#[pyfunction]
#[pyo3(signature = (scenes, output, force=false, prune=false, shard=None, threads=None))]
pub(crate) fn references(
    py: Python<'_>,
    scenes: Vec<PathBuf>,
    output: PathBuf,
    force: bool,
    prune: bool,
    shard: Option<String>,
    threads: Option<usize>,
) -> PyResult<String> {
    let shard: Option<Shard> = shard
        .map(|s| {
            s.parse()
                .map_err(|e: String| value_error(format!("shard {e}")))
        })
        .transpose()?;
    let request = golden::references::Request {
        scenes,
        output: output.clone(),
        force,
        shard,
        prune,
    };
    let pool = pool(threads)?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let up = stoppable(py, stop, move || {
        pool.install(|| {
            golden::references::update(&request, || flag.load(Ordering::SeqCst), |_| {}, || {})
        })
    })?
    .map_err(golden_error)?;
    let m = up.run.manifest;
    if !up.run.errors.is_empty() {
        let list: Vec<String> = up
            .run
            .errors
            .iter()
            .map(|(n, e)| format!("{n}: {e}"))
            .collect();
        return Err(golden_error(format!(
            "{} scenes failed (the manifest says so: not complete):\n  {}\nrun again: {}",
            list.len(),
            list.join("\n  "),
            m.rerun_command(&output)
        )));
    }
    serde_json::to_string_pretty(&m).map_err(value_error)
}

/// `refshade verify RENDERS REFERENCES`: every scene of the reference folder's manifest
/// judged (its render found by `render_pattern`). Returns `verify.json`'s text; with
/// `output`, writes `junit.xml`, `verify.json`, `index.html` and the thumbnails there as the
/// command does. A failing scene is in the result (`failed`), not an exception.
#[pyfunction]
#[pyo3(signature = (
    renders, references, output=None, render_pattern=None, fail_above=Vec::new(),
    min_psnr=None, warn_above=Vec::new(), tolerances=None, baseline=None,
    test_encoding="linear", alpha="over", background=None, flip_y=false,
    ppd=refshade::metrics::flip::DEFAULT_PPD, exposure=1.0,
    kink_threshold=refshade::metrics::mach::DEFAULT_KINK_THRESHOLD, threads=None
))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn verify(
    py: Python<'_>,
    renders: PathBuf,
    references: PathBuf,
    output: Option<PathBuf>,
    render_pattern: Option<String>,
    fail_above: Vec<String>,
    min_psnr: Option<f64>,
    warn_above: Vec<String>,
    tolerances: Option<PathBuf>,
    baseline: Option<PathBuf>,
    test_encoding: &str,
    alpha: &str,
    background: Option<[f32; 3]>,
    flip_y: bool,
    ppd: f64,
    exposure: f32,
    kink_threshold: f64,
    threads: Option<usize>,
) -> PyResult<String> {
    let read = crate::images::options(test_encoding, alpha, background, flip_y)?;
    let mut options = golden::verify::Options::new(renders, references);
    if let Some(p) = render_pattern {
        options.pattern = p.parse().map_err(value_error)?;
    }
    options.thresholds = golden::verify::thresholds_from_specs(&fail_above, min_psnr, &warn_above)
        .map_err(value_error)?;
    options.tolerances = tolerances;
    options.baseline = baseline;
    options.reading = TestReading {
        test_encoding: read.encoding,
        alpha: read.alpha,
        background,
        flip_y,
    };
    options.measures = MeasureSettings {
        ppd,
        exposure,
        kink_threshold,
    };
    options.thumbnails = output.is_some();
    options.skip = output.clone();
    if let Some(out) = &output
        && out.exists()
        && !out.is_dir()
    {
        return Err(value_error(format!(
            "output {}: exists and is not a folder",
            out.display()
        )));
    }
    let pool = pool(threads)?;
    let stop = Arc::new(AtomicBool::new(false));
    let files = stoppable(py, stop, move || -> Result<_, golden::GoldenError> {
        let job = golden::verify::Job::new(options)?;
        let results = pool.install(|| job.run(|| {}));
        let files = job.outputs(&results);
        if let Some(out) = &output {
            golden::verify::write_outputs(out, &files)?;
        }
        Ok(files)
    })?
    .map_err(golden_error)?;
    let json = files
        .into_iter()
        .find(|(name, _)| name == "verify.json")
        .map(|(_, bytes)| bytes)
        .ok_or_else(|| PyRuntimeError::new_err("verify made no verify.json (a bug)"))?;
    String::from_utf8(json).map_err(value_error)
}
