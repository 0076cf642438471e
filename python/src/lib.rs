//! The native module of the `roulette` Python package (`roulette._roulette`): thin bindings of
//! `roulette::api`, so that a render from Python is the command line's render. Images cross as
//! little-endian float32 bytes that the Python side views as numpy arrays; statistics and
//! metrics as the JSON the command line writes. The pure-Python layer (`roulette/__init__.py`)
//! gives the documented API.
//!
//! Rendering runs on a thread of its own with the GIL released; the calling thread waits in
//! slices of 50 ms, checking for signals (Ctrl-C stops the render within a pixel) and calling
//! the progress callback.

use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict};
use roulette::api::{self, OptionError, RenderOptions, StudyOptions};
use roulette::math::Color;
use roulette::render::aov::Aov;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::Arc;
use std::time::Duration;

create_exception!(
    _roulette,
    RouletteError,
    PyValueError,
    "Bad input: a malformed or missing scene file, an unknown plugin, a bad option. The message is \
     the command line's: `file:line:column: message` where there is a file."
);

/// Maps the library's errors to Python: the user's (scene, options, study input) to
/// `RouletteError` with the command line's message, the rest to `RuntimeError`.
fn to_py(e: anyhow::Error) -> PyErr {
    if let Some(o) = e.downcast_ref::<OptionError>() {
        return RouletteError::new_err(o.python_message());
    }
    let user = e.downcast_ref::<roulette::scene::error::SceneError>().is_some()
        || e.downcast_ref::<roulette::study::InputError>().is_some();
    let msg = api::python_names(&api::error_text(&e));
    if user {
        RouletteError::new_err(msg)
    } else {
        PyRuntimeError::new_err(msg)
    }
}

fn defines_of(d: Option<HashMap<String, String>>) -> PyResult<HashMap<String, String>> {
    let d = d.unwrap_or_default();
    for k in d.keys() {
        api::check_define_name(k).map_err(|e| RouletteError::new_err(format!("defines: {e}")))?;
    }
    Ok(d)
}

fn f32_bytes<'py>(py: Python<'py>, values: impl ExactSizeIterator<Item = f32>) -> Bound<'py, PyByteArray> {
    let mut v = Vec::with_capacity(values.len() * 4);
    for x in values {
        v.extend_from_slice(&x.to_le_bytes());
    }
    PyByteArray::new(py, &v)
}

fn colors_of(bytes: &[u8]) -> Vec<Color> {
    bytes
        .chunks_exact(12)
        .map(|c| {
            let f = |k: usize| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap());
            Color::new(f(0), f(1), f(2))
        })
        .collect()
}

/// Runs `work` on a thread of its own without the GIL. Every 50 ms the calling thread checks
/// for signals (a KeyboardInterrupt sets the cancel flag; the work stops within a pixel) and
/// calls `progress(done, total)`. Returns the work's result and the interrupt, if any.
fn interruptible<T: Send>(
    py: Python<'_>,
    progress: Option<&Bound<'_, PyAny>>,
    total: u64,
    work: impl FnOnce(&AtomicBool, &(dyn Fn(u64) + Sync)) -> T + Send,
) -> PyResult<(T, Option<PyErr>)> {
    let cancel = AtomicBool::new(false);
    let done = AtomicU64::new(0);
    let (tx, rx) = std::sync::mpsc::channel::<()>();
    // (Shared with the GIL-free wait below, which must be Sync.)
    let rx = std::sync::Mutex::new(rx);
    std::thread::scope(|s| {
        let (cancel, done) = (&cancel, &done);
        let worker = s.spawn(move || {
            let add = |n: u64| {
                done.fetch_add(n, Ordering::Relaxed);
            };
            let r = work(cancel, &add);
            let _ = tx.send(());
            r
        });
        let mut interrupt: Option<PyErr> = None;
        let mut failure: Option<PyErr> = None;
        loop {
            let finished = py.detach(|| {
                // Done, or the worker is gone (a panic drops its sender).
                rx.lock().map_or(true, |r| {
                    !matches!(r.recv_timeout(Duration::from_millis(50)), Err(RecvTimeoutError::Timeout))
                })
            });
            if interrupt.is_none() && failure.is_none() {
                if let Err(e) = py.check_signals() {
                    cancel.store(true, Ordering::SeqCst);
                    interrupt = Some(e);
                }
            }
            if let (Some(cb), None) = (progress, &failure) {
                if let Err(e) = cb.call1((done.load(Ordering::Relaxed), total)) {
                    cancel.store(true, Ordering::SeqCst);
                    if e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py) {
                        // Ctrl-C landed while the callback ran: an interrupt like any other.
                        interrupt.get_or_insert(e);
                    } else {
                        // A failing callback stops the render and is raised.
                        failure = Some(e);
                    }
                }
            }
            if finished {
                break;
            }
        }
        let r = py.detach(|| worker.join()).map_err(|_| PyRuntimeError::new_err("the render thread panicked"))?;
        match failure {
            Some(e) => Err(e),
            None => Ok((r, interrupt)),
        }
    })
}

/// A scene loaded and built once, rendered with any options.
#[pyclass(frozen, module = "roulette._roulette")]
struct Scene {
    loaded: Arc<api::Loaded>,
}

#[pymethods]
impl Scene {
    #[getter]
    fn source(&self) -> String {
        self.loaded.source.clone()
    }
    #[getter]
    fn width(&self) -> u32 {
        self.loaded.scene.camera.width
    }
    #[getter]
    fn height(&self) -> u32 {
        self.loaded.scene.camera.height
    }
    #[getter]
    fn spp(&self) -> u32 {
        self.loaded.spp
    }
    #[getter]
    fn seed(&self) -> u64 {
        self.loaded.seed
    }
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.loaded.warnings.clone()
    }
    #[getter]
    fn load_seconds(&self) -> f64 {
        self.loaded.load_seconds
    }
    #[getter]
    fn accel(&self) -> &'static str {
        self.loaded.scene.accel_kind.name()
    }
    #[getter]
    fn termination(&self) -> String {
        match &self.loaded.settings.learned {
            Some(l) => l.to_string(),
            None => self.loaded.settings.termination.to_string(),
        }
    }

    /// Renders; returns (image bytes, {channel: bytes}, stats JSON, interrupted).
    #[pyo3(signature = (*, spp=None, seed=None, termination=None, dielectric=None, sampling=None, sampler=None,
                        max_depth=None, rr_depth=None, time=None, threads=None, aovs=None,
                        progress=None, on_interrupt="raise"))]
    #[allow(clippy::too_many_arguments)]
    fn render<'py>(
        &self,
        py: Python<'py>,
        spp: Option<u64>,
        seed: Option<u64>,
        termination: Option<String>,
        dielectric: Option<String>,
        sampling: Option<String>,
        sampler: Option<String>,
        max_depth: Option<i64>,
        rr_depth: Option<u32>,
        time: Option<f64>,
        threads: Option<usize>,
        aovs: Option<Vec<String>>,
        progress: Option<Bound<'py, PyAny>>,
        on_interrupt: &str,
    ) -> PyResult<(Bound<'py, PyByteArray>, Bound<'py, PyDict>, String, bool)> {
        if on_interrupt != "raise" && on_interrupt != "return" {
            return Err(RouletteError::new_err(format!("on_interrupt='{on_interrupt}': must be 'raise' or 'return'")));
        }
        let aovs = Aov::parse_list(&aovs.unwrap_or_default().join(","))
            .map_err(|e| RouletteError::new_err(format!("aovs: {e}")))?;
        let opts = RenderOptions {
            spp,
            seed,
            termination,
            dielectric,
            sampling,
            sampler,
            max_depth,
            rr_depth,
            time,
            threads,
            aovs,
            shard: None,
        };
        let loaded = &self.loaded;
        let plan = opts
            .plan(&loaded.settings, loaded.spp, loaded.seed)
            .map_err(|e| RouletteError::new_err(e.python_message()))?;
        let cam = &loaded.scene.camera;
        // A time budget has no sample total: progress then gets total 0.
        let total = if plan.time.is_some() { 0 } else { cam.width as u64 * cam.height as u64 * plan.spp as u64 };
        let (r, interrupt) = interruptible(py, progress.as_ref(), total, |cancel, add| {
            api::render(&loaded.scene, &plan, cancel, add, None)
        })?;
        if let Some(e) = interrupt {
            if on_interrupt == "raise" {
                return Err(e);
            }
        }
        let r = r.map_err(RouletteError::new_err)?;
        let mean = r.output.film.mean_image();
        let image = f32_bytes(py, mean.iter().flat_map(|c| [c.x, c.y, c.z]).collect::<Vec<_>>().into_iter());
        let channels = PyDict::new(py);
        for c in &r.aovs {
            channels.set_item(&c.name, f32_bytes(py, c.values.iter().copied()))?;
        }
        let stats = serde_json::to_string_pretty(&r.stats()).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok((image, channels, stats, r.output.interrupted))
    }
}

/// Loads and builds a scene (a Mitsuba 3 or 0.x XML file, or `builtin:NAME`).
#[pyfunction]
#[pyo3(signature = (source, defines=None, rect_solid_angle=false, accel=None))]
fn load(
    py: Python<'_>,
    source: String,
    defines: Option<HashMap<String, String>>,
    rect_solid_angle: bool,
    accel: Option<String>,
) -> PyResult<Scene> {
    let defines = defines_of(defines)?;
    let accel = match accel {
        Some(a) => {
            Some(a.parse::<roulette::accel::AccelKind>().map_err(|e| RouletteError::new_err(format!("accel={e}")))?)
        }
        None => None,
    };
    let loaded = py.detach(|| api::load_with(&source, &defines, rect_solid_angle, accel)).map_err(to_py)?;
    Ok(Scene { loaded: Arc::new(loaded) })
}

/// Runs a study and writes its outputs; returns the path of its metrics.json and whether it
/// was interrupted.
#[pyfunction]
#[pyo3(signature = (source, strategies, *, defines=None, spp=None, time=None, runs=4, out=None,
                    seed=1, reference=None, reference_spp=1024, reference_termination=None,
                    cache_dir=None, max_depth=None, rr_depth=None, dielectric=None, sampler=None, threads=None,
                    verbose=false, on_interrupt="raise"))]
#[allow(clippy::too_many_arguments)]
fn study(
    py: Python<'_>,
    source: String,
    strategies: String,
    defines: Option<HashMap<String, String>>,
    spp: Option<u64>,
    time: Option<f64>,
    runs: u32,
    out: Option<PathBuf>,
    seed: u64,
    reference: Option<PathBuf>,
    reference_spp: u64,
    reference_termination: Option<String>,
    cache_dir: Option<PathBuf>,
    max_depth: Option<i64>,
    rr_depth: Option<u32>,
    dielectric: Option<String>,
    sampler: Option<String>,
    threads: Option<usize>,
    verbose: bool,
    on_interrupt: &str,
) -> PyResult<(String, bool)> {
    if on_interrupt != "raise" && on_interrupt != "return" {
        return Err(RouletteError::new_err(format!("on_interrupt='{on_interrupt}': must be 'raise' or 'return'")));
    }
    let defines = defines_of(defines)?;
    let stem = source.strip_prefix("builtin:").map(str::to_string).unwrap_or_else(|| {
        std::path::Path::new(&source).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or("scene".into())
    });
    let out = out.unwrap_or_else(|| PathBuf::from(format!("study-{stem}")));
    let opts = StudyOptions {
        strategies,
        spp,
        time,
        runs,
        reference,
        reference_spp,
        // None: the command line's default.
        reference_termination: reference_termination.unwrap_or_else(|| StudyOptions::default().reference_termination),
        cache: cache_dir,
        out: out.clone(),
        seed,
        overrides: api::Overrides { max_depth, rr_depth, termination: None, dielectric, sampler },
        threads,
        verbose,
        command: format!("roulette.study({source:?}, …) from Python"),
    };
    let (r, interrupt) = interruptible(py, None, 0, |cancel, _| api::study(&source, &defines, &opts, cancel))?;
    let result = r.map_err(to_py)?;
    if let Some(e) = interrupt {
        if on_interrupt == "raise" {
            return Err(e);
        }
    }
    Ok((out.join("metrics.json").to_string_lossy().into_owned(), result.interrupted))
}

/// The `roulette diff` metrics of image `a` against reference `b` (both H×W×3 float32,
/// little-endian bytes), as JSON.
#[pyfunction]
fn diff(a: &[u8], b: &[u8]) -> PyResult<String> {
    if a.len() != b.len() || a.len() % 12 != 0 {
        return Err(RouletteError::new_err("diff: the images must have the same size and 3 channels"));
    }
    let d = roulette::study::metrics::diff(&colors_of(a), &colors_of(b));
    serde_json::to_string(&d).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// An EXR's width, height and channels (name, float32 bytes).
type ExrChannels<'py> = (u32, u32, Vec<(String, Bound<'py, PyByteArray>)>);

/// Reads an EXR: (width, height, {channel: float32 bytes}) in the file's channel order.
#[pyfunction]
fn read_exr<'py>(py: Python<'py>, path: PathBuf) -> PyResult<ExrChannels<'py>> {
    if !path.is_file() {
        return Err(RouletteError::new_err(format!("{}: no such file", path.display())));
    }
    let (w, h, chans) =
        roulette::image::read_exr_channels(&path).map_err(|e| RouletteError::new_err(api::error_text(&e)))?;
    Ok((w, h, chans.into_iter().map(|(n, v)| (n, f32_bytes(py, v.into_iter()))).collect()))
}

/// The names accepted by `aovs=`, in order.
#[pyfunction]
fn aov_names() -> Vec<&'static str> {
    roulette::render::aov::ALL.iter().map(|a| a.name()).collect()
}

#[pymodule]
fn _roulette(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("RouletteError", m.py().get_type::<RouletteError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Scene>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(study, m)?)?;
    m.add_function(wrap_pyfunction!(diff, m)?)?;
    m.add_function(wrap_pyfunction!(read_exr, m)?)?;
    m.add_function(wrap_pyfunction!(aov_names, m)?)?;
    Ok(())
}
