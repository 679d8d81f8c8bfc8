//! refshade's Python extension (`refshade._refshade`): scenes, the reference, the rasterizer
//! and the comparison measures, with frames handed to NumPy. The Python package
//! (`pysrc/refshade/__init__.py`) wraps these functions in its `Frame` and keyword
//! arguments; every rendering and measuring call here releases the GIL.

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

mod compare;
mod files;
mod frames;
mod golden;
mod images;
mod scene;

// the same allocator as the command line, so that a call costs what the CLI's render does
#[global_allocator]
static GLOBAL: refshade::alloc::Allocator = refshade::alloc::Allocator;

create_exception!(
    _refshade,
    SceneError,
    PyValueError,
    "A scene that cannot be loaded; the message names the file, line and field."
);

fn scene_error(e: refshade::scene::SceneError) -> PyErr {
    SceneError::new_err(e.to_string())
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A pool of `threads` workers (None: every core).
fn pool(threads: Option<usize>) -> PyResult<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n == 0 {
            return Err(value_error("threads must be at least 1"));
        }
        b = b.num_threads(n);
    }
    b.build().map_err(value_error)
}

/// Runs `work` on a thread of its own while this one, without the GIL, waits for it and
/// every 50 ms lets Python handle its signals: Ctrl-C raises `KeyboardInterrupt` at once
/// (the abandoned work finishes in the background and its result is dropped; it writes
/// nothing). A panic becomes a Python exception, never a crash.
fn interruptible<T: Send + 'static>(
    py: Python<'_>,
    work: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    run_waiting(py, None, work)
}

/// [`interruptible`] for work that writes files: on Ctrl-C, `stop` is set (the work starts
/// nothing new) and the work is waited for, so what it wrote is whole, before
/// `KeyboardInterrupt` is raised.
fn stoppable<T: Send + 'static>(
    py: Python<'_>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    work: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    run_waiting(py, Some(stop), work)
}

fn run_waiting<T: Send + 'static>(
    py: Python<'_>,
    stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    work: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    use std::sync::mpsc::RecvTimeoutError;
    let (tx, rx) = std::sync::mpsc::channel();
    let rx = std::sync::Mutex::new(rx);
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(work));
        let _ = tx.send(r);
    });
    let mut interrupted: Option<PyErr> = None;
    loop {
        let wait = || {
            rx.lock()
                .expect("only this thread waits")
                .recv_timeout(std::time::Duration::from_millis(50))
        };
        match py.detach(wait) {
            Ok(_) if interrupted.is_some() => return Err(interrupted.expect("checked")),
            Ok(Ok(v)) => return Ok(v),
            Ok(Err(panic)) => {
                let what = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                return Err(pyo3::exceptions::PyRuntimeError::new_err(format!(
                    "refshade failed (a bug; please report it): {what}"
                )));
            }
            Err(RecvTimeoutError::Timeout) if interrupted.is_none() => {
                if let Err(e) = py.check_signals() {
                    match &stop {
                        None => return Err(e),
                        Some(flag) => {
                            flag.store(true, std::sync::atomic::Ordering::SeqCst);
                            interrupted = Some(e);
                        }
                    }
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => {
                return Err(pyo3::exceptions::PyRuntimeError::new_err(
                    "refshade's worker ended without a result",
                ));
            }
        }
    }
}

#[pymodule]
fn _refshade(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add("GoldenError", m.py().get_type::<golden::GoldenError>())?;
    m.add_class::<scene::PyScene>()?;
    m.add_function(wrap_pyfunction!(frames::render, m)?)?;
    m.add_function(wrap_pyfunction!(frames::raster, m)?)?;
    m.add_function(wrap_pyfunction!(frames::gpu, m)?)?;
    m.add_function(wrap_pyfunction!(compare::compare, m)?)?;
    m.add_function(wrap_pyfunction!(files::save, m)?)?;
    m.add_function(wrap_pyfunction!(files::save_aovs, m)?)?;
    m.add_function(wrap_pyfunction!(images::image_from_array, m)?)?;
    m.add_function(wrap_pyfunction!(images::read_image, m)?)?;
    m.add_function(wrap_pyfunction!(golden::references, m)?)?;
    m.add_function(wrap_pyfunction!(golden::verify, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
