//! `fcl_gpu._native`: the Rust side of the Python package. Arrays come in as numpy arrays
//! (float32 or float64 vertices, any integer faces), are checked and welded exactly as the
//! command line's file readers do, run through the library, and go back as one new array of
//! the input's dtype. The Python wrapper (`fcl_gpu/__init__.py`) carries the docstrings and
//! the trimesh / Open3D adapters.

use fcl_gpu::filter::{BnfParams, TaubinParams};
use fcl_gpu::gpu::backend::{self, Backend};
use fcl_gpu::gpu::GpuDenoiser;
use fcl_gpu::net::{DenoiseOptions, PassCount, RelaxCount};
use fcl_gpu::{limits, Error, Mesh, Topology};
use glam::Vec3;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{
    PyFileExistsError, PyFileNotFoundError, PyKeyboardInterrupt, PyOSError, PyPermissionError,
    PyRuntimeError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::Mutex;

/// The library's error as the Python exception the package documents.
fn py_err(e: Error) -> PyErr {
    let msg = e.to_string();
    match e {
        Error::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(msg)
        }
        Error::Io { .. } => PyOSError::new_err(msg),
        Error::Unreadable { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(msg)
        }
        Error::Unreadable { source, .. }
            if source.kind() == std::io::ErrorKind::PermissionDenied =>
        {
            PyPermissionError::new_err(msg)
        }
        Error::Unreadable { .. } => PyOSError::new_err(msg),
        Error::NoAdapter(_) | Error::Gpu(_) | Error::VertexBuffer(_) => {
            PyRuntimeError::new_err(msg)
        }
        _ => PyValueError::new_err(msg),
    }
}

/// The dtype a result goes back in.
#[derive(Clone, Copy)]
enum Float {
    F32,
    F64,
}

/// Vertices from an `(n, 3)` float32 or float64 array (one copy, into the library's form).
fn vertices(v: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<Vec3>, Float)> {
    fn rows<T: numpy::Element + Copy + Into<f64>>(
        a: PyReadonlyArray2<'_, T>,
        what: &str,
    ) -> PyResult<Vec<Vec3>> {
        if a.shape()[1] != 3 {
            return Err(PyValueError::new_err(format!(
                "{what}: an array of shape (n, 3) is needed, got shape {:?}",
                a.shape()
            )));
        }
        let f = |x: T| x.into() as f32;
        Ok(a.as_array()
            .rows()
            .into_iter()
            .map(|r| Vec3::new(f(r[0]), f(r[1]), f(r[2])))
            .collect())
    }
    if let Ok(a) = v.extract::<PyReadonlyArray2<'_, f32>>() {
        return Ok((rows(a, what)?, Float::F32));
    }
    if let Ok(a) = v.extract::<PyReadonlyArray2<'_, f64>>() {
        return Ok((rows(a, what)?, Float::F64));
    }
    Err(PyValueError::new_err(format!(
        "{what}: a float32 or float64 numpy array of shape (n, 3) is needed"
    )))
}

/// Faces from an `(m, 3)` integer array.
fn faces(f: &Bound<'_, PyAny>) -> PyResult<Vec<[u32; 3]>> {
    fn take<T: Copy + numpy::Element + TryInto<u32> + std::fmt::Display>(
        a: PyReadonlyArray2<'_, T>,
    ) -> PyResult<Vec<[u32; 3]>> {
        if a.shape()[1] != 3 {
            return Err(PyValueError::new_err(format!(
                "faces: an array of shape (m, 3) is needed (triangles), got shape {:?}",
                a.shape()
            )));
        }
        a.as_array()
            .rows()
            .into_iter()
            .enumerate()
            .map(|(k, r)| {
                let mut t = [0u32; 3];
                for (j, &x) in r.iter().enumerate() {
                    t[j] = x.try_into().map_err(|_| {
                        PyValueError::new_err(format!(
                            "faces: face {k} has the index {x}, not a vertex index"
                        ))
                    })?;
                }
                Ok(t)
            })
            .collect()
    }
    macro_rules! try_dtype {
        ($($t:ty),*) => {$(
            if let Ok(a) = f.extract::<PyReadonlyArray2<'_, $t>>() {
                return take(a);
            }
        )*};
    }
    try_dtype!(i64, i32, u32, u64, i16, u16, u8, i8);
    Err(PyValueError::new_err(
        "faces: an integer numpy array of shape (m, 3) is needed",
    ))
}

/// The caller's arrays as a checked, welded mesh and each given vertex's welded index.
fn mesh_of(v: &Bound<'_, PyAny>, f: &Bound<'_, PyAny>) -> PyResult<(Mesh, Vec<u32>, Float)> {
    let (positions, dtype) = vertices(v, "vertices")?;
    let faces = faces(f)?;
    let (mesh, map) = fcl_gpu::io::from_arrays(positions, faces).map_err(py_err)?;
    Ok((mesh, map, dtype))
}

/// `positions` (welded) scattered back to the caller's vertices, as a new array.
fn array_of(py: Python<'_>, positions: &[Vec3], map: &[u32], dtype: Float) -> Py<PyAny> {
    let n = map.len();
    match dtype {
        Float::F32 => {
            let flat: Vec<f32> = map
                .iter()
                .flat_map(|&i| positions[i as usize].to_array())
                .collect();
            Array2::from_shape_vec((n, 3), flat)
                .expect("n × 3")
                .into_pyarray(py)
                .into_any()
                .unbind()
        }
        Float::F64 => {
            let flat: Vec<f64> = map
                .iter()
                .flat_map(|&i| positions[i as usize].to_array().map(f64::from))
                .collect();
            Array2::from_shape_vec((n, 3), flat)
                .expect("n × 3")
                .into_pyarray(py)
                .into_any()
                .unbind()
        }
    }
}

/// An FCL model: the built-in one or a file.
#[pyclass(name = "Model", module = "fcl_gpu._native", frozen)]
struct PyModel(fcl_gpu::net::Model);

#[pymethods]
impl PyModel {
    /// The model built into the package (what `fcl-gpu denoise` uses without --model).
    #[staticmethod]
    fn builtin() -> Self {
        Self(fcl_gpu::net::Model::builtin())
    }

    /// A model file (.safetensors, f32 or f16) or a training checkpoint.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        fcl_gpu::net::Model::load(&path).map(Self).map_err(py_err)
    }

    /// The config's name (`small`, `medium`, `paper`, ...).
    #[getter]
    fn name(&self) -> String {
        self.0.config.name.clone()
    }

    /// Number of parameters.
    #[getter]
    fn parameters(&self) -> usize {
        self.0.config.parameter_count()
    }

    fn __repr__(&self) -> String {
        format!(
            "Model('{}', {} parameters)",
            self.0.config.name,
            self.0.config.parameter_count()
        )
    }
}

/// The options of one FCL denoise from the Python arguments (the command line's parsers).
fn fcl_options(
    passes: &str,
    relax: &str,
    vertex_iters: Option<usize>,
    tangential: Option<f64>,
) -> PyResult<DenoiseOptions> {
    let bad = |what: &str, e: String| PyValueError::new_err(format!("{what}: {e}"));
    let passes: PassCount = passes.parse().map_err(|e| bad("passes", e))?;
    let relax: RelaxCount = relax.parse().map_err(|e| bad("relax", e))?;
    if let Some(k) = vertex_iters {
        limits::VERTEX_ITERS
            .check(k)
            .map_err(|e| bad("vertex_iters", e))?;
    }
    let base = DenoiseOptions::from_counts(passes, relax, vertex_iters);
    let tangential = match tangential {
        Some(t) => limits::TANGENTIAL
            .check(t)
            .map_err(|e| bad("tangential", e))? as f32,
        None => base.tangential,
    };
    Ok(DenoiseOptions { tangential, ..base })
}

/// What interrupted a run (Ctrl-C, or an exception from the progress callback).
struct Interrupt(Mutex<Option<PyErr>>);

impl Interrupt {
    fn new() -> Self {
        Self(Mutex::new(None))
    }

    /// Whether the run may go on: takes the GIL briefly to let Python deliver Ctrl-C.
    fn keep_going(&self) -> bool {
        if self.0.lock().unwrap().is_some() {
            return false;
        }
        match Python::attach(|py| py.check_signals()) {
            Ok(()) => true,
            Err(e) => {
                *self.0.lock().unwrap() = Some(e);
                false
            }
        }
    }

    fn report(&self, progress: Option<&Py<PyAny>>, stage: &str, done: usize, total: usize) {
        let Some(cb) = progress else { return };
        if let Err(e) = Python::attach(|py| cb.call1(py, (stage, done, total)).map(|_| ())) {
            self.0.lock().unwrap().get_or_insert(e);
        }
    }

    fn error(&self) -> PyErr {
        self.0
            .lock()
            .unwrap()
            .take()
            .unwrap_or_else(|| PyKeyboardInterrupt::new_err("interrupted"))
    }
}

/// Whether `relax auto` relaxed a run: its decision, or `false` where the sliver guard made
/// the run one plain pass before the rule looked (`None`: relaxation was not `auto`).
fn relaxed(
    opts: &DenoiseOptions,
    tangential: Option<fcl_gpu::net::TangentialDecision>,
    slivers: Option<fcl_gpu::net::SliverGuard>,
) -> Option<bool> {
    if !opts.auto_relax {
        return None;
    }
    tangential
        .map(|t| t.relaxed)
        .or_else(|| slivers.filter(|g| g.fired).map(|_| false))
}

/// What one FCL run decided: its passes, and whether `relax auto` relaxed it.
struct RunInfo {
    passes: usize,
    relaxed: Option<bool>,
    /// Whether the built-in model for long thin triangles ran instead of the default one.
    slivers_model: bool,
}

/// The denoise methods: name and what it is, in a user's words (one list for the checks,
/// the error messages and [`options`]).
const METHODS: &[(&str, &str)] = &[
    (
        "fcl",
        "FCL filtering coefficients: the built-in model or a model file",
    ),
    (
        "bnf",
        "Bilateral normal filtering (Zheng et al. 2011), the classic baseline",
    ),
    (
        "taubin",
        "Taubin λ|μ smoothing (uniform weights), what MeshLab users reach for",
    ),
];

/// Where FCL runs: name and what it means.
const BACKENDS: &[(&str, &str)] = &[
    (
        "auto",
        "The GPU when a hardware one is usable, else the CPU",
    ),
    (
        "gpu",
        "The GPU (WGSL kernels through wgpu); an error when none is usable",
    ),
    ("cpu", "The CPU reference (rayon + gemm)"),
];

/// `'a', 'b' or 'c'`.
fn choice_list(list: &[(&str, &str)]) -> String {
    let names: Vec<String> = list.iter().map(|(n, _)| format!("'{n}'")).collect();
    match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => names.join(""),
    }
}

/// A model, the device it runs on and its compiled kernels, kept for many meshes.
///
/// Safe to share between threads: on the CPU concurrent calls run in parallel (each has its
/// own scratch; the model is only read), on the GPU they take the device in turn (the mutex
/// is waited on without the GIL, so waiting threads never hold up the running one's
/// progress callback).
#[pyclass(module = "fcl_gpu._native", frozen)]
struct Denoiser {
    model: fcl_gpu::net::Model,
    gpu: Option<Mutex<GpuDenoiser>>,
    /// With the built-in default model, the built-in model for long thin triangles and its
    /// GPU denoiser on the same device: a mesh that `wants_slivers_model` runs on it.
    slivers: Option<(fcl_gpu::net::Model, Option<Mutex<GpuDenoiser>>)>,
    /// The adapter's name, read once: a getter must not wait for a running denoise.
    adapter: Option<String>,
    note: Option<String>,
}

#[pymethods]
impl Denoiser {
    #[new]
    #[pyo3(signature = (model=None, backend="auto"))]
    fn new(py: Python<'_>, model: Option<PyRef<'_, PyModel>>, backend: &str) -> PyResult<Self> {
        let choice = match backend {
            "auto" => Backend::Auto,
            "gpu" => Backend::Gpu,
            "cpu" => Backend::Cpu,
            b => {
                return Err(PyValueError::new_err(format!(
                    "backend '{b}': {}",
                    choice_list(BACKENDS)
                )))
            }
        };
        let builtin = model.is_none();
        let model = match model {
            Some(m) => m.0.clone(),
            None => fcl_gpu::net::Model::builtin(),
        };
        let (gpu, note) = py
            .detach(|| backend::open(&model, choice))
            .map_err(|e| match e {
                // No usable GPU when one was asked for: a RuntimeError, as documented.
                Error::NoAdapter(_) | Error::Gpu(_) => PyRuntimeError::new_err(e.to_string()),
                e => py_err(e),
            })?;
        let adapter = gpu.as_ref().and_then(|g| g.adapter());
        let slivers = if builtin {
            let m = fcl_gpu::net::Model::builtin_slivers();
            let g = match &gpu {
                Some(g) => Some(Mutex::new(g.sibling(&m).map_err(py_err)?)),
                None => None,
            };
            Some((m, g))
        } else {
            None
        };
        Ok(Self {
            model,
            gpu: gpu.map(Mutex::new),
            slivers,
            adapter,
            note,
        })
    }

    /// The GPU adapter in use, or None on the CPU.
    #[getter]
    fn adapter(&self) -> Option<String> {
        self.adapter.clone()
    }

    /// Whether FCL runs on a GPU.
    #[getter]
    fn is_gpu(&self) -> bool {
        self.gpu.is_some()
    }

    /// Why `auto` chose the CPU, when it did.
    #[getter]
    fn note(&self) -> Option<String> {
        self.note.clone()
    }

    /// The model's name.
    #[getter]
    fn model_name(&self) -> String {
        self.model.config.name.clone()
    }

    /// The denoised vertices; with `details`, `(vertices, {"method", "backend", "faces",
    /// "passes", "relaxed", "seconds"})`, what the command line's summary line says.
    #[pyo3(signature = (vertices, faces, method="fcl", passes="auto", relax="auto", vertex_iters=None, normal_iters=None, progress=None, tangential=None, details=false))]
    #[allow(clippy::too_many_arguments)]
    fn denoise(
        &self,
        py: Python<'_>,
        vertices: &Bound<'_, PyAny>,
        faces: &Bound<'_, PyAny>,
        method: &str,
        passes: &str,
        relax: &str,
        vertex_iters: Option<usize>,
        normal_iters: Option<usize>,
        progress: Option<Py<PyAny>>,
        tangential: Option<f64>,
        details: bool,
    ) -> PyResult<Py<PyAny>> {
        let (mesh, map, dtype) = mesh_of(vertices, faces)?;
        let t0 = std::time::Instant::now();
        let (out, run) = match method {
            "fcl" => {
                let opts = fcl_options(passes, relax, vertex_iters, tangential)?;
                let (m, run) = self.fcl(py, &mesh, &opts, progress.as_ref())?;
                (m, Some(run))
            }
            "bnf" => (bnf_mesh(py, &mesh, normal_iters, vertex_iters)?, None),
            "taubin" => (taubin_mesh(py, &mesh, None, None, None)?, None),
            m => {
                return Err(PyValueError::new_err(format!(
                    "method '{m}': {}",
                    choice_list(METHODS)
                )))
            }
        };
        let array = array_of(py, &out.positions, &map, dtype);
        if !details {
            return Ok(array);
        }
        let d = PyDict::new(py);
        d.set_item("method", method)?;
        let backend = match (&run, &self.adapter) {
            (None, _) | (_, None) => "CPU".to_string(),
            (Some(_), Some(a)) => format!("GPU: {a}"),
        };
        d.set_item("backend", backend)?;
        d.set_item("faces", mesh.num_faces())?;
        d.set_item("passes", run.as_ref().map(|r| r.passes))?;
        d.set_item("relaxed", run.as_ref().and_then(|r| r.relaxed))?;
        d.set_item("slivers_model", run.as_ref().map(|r| r.slivers_model))?;
        d.set_item("seconds", t0.elapsed().as_secs_f64())?;
        // What the command line warns about before the work, in the same words.
        let mut warnings: Vec<String> = Topology::new(&mesh).warning().into_iter().collect();
        if method == "fcl" {
            warnings.extend(mesh.sliver_warning());
        }
        d.set_item("warnings", warnings)?;
        Ok((array, d).into_pyobject(py)?.into_any().unbind())
    }

    fn __repr__(&self) -> String {
        format!(
            "Denoiser(model='{}', {})",
            self.model.config.name,
            match self.adapter() {
                Some(a) => format!("GPU: {a}"),
                None => "CPU".into(),
            }
        )
    }
}

impl Denoiser {
    /// FCL on this denoiser's device, without the GIL; Ctrl-C (or an exception from
    /// `progress`) stops it between chunks of patches on the CPU and before or after the
    /// GPU's run.
    fn fcl(
        &self,
        py: Python<'_>,
        mesh: &Mesh,
        opts: &DenoiseOptions,
        progress: Option<&Py<PyAny>>,
    ) -> PyResult<(Mesh, RunInfo)> {
        let stop = Interrupt::new();
        // The default model's run on a mesh made largely of long thin triangles takes the
        // built-in model trained on such parts, as the command line does.
        let routed = self
            .slivers
            .as_ref()
            .filter(|_| fcl_gpu::net::wants_slivers_model(mesh));
        let (model, gpu) = match routed {
            Some((m, g)) => (m, g.as_ref()),
            None => (&self.model, self.gpu.as_ref()),
        };
        let slivers_model = routed.is_some();
        let out = py.detach(|| -> Option<fcl_gpu::Result<(Mesh, RunInfo)>> {
            match gpu {
                Some(g) => {
                    stop.report(progress, "denoise", 0, 1);
                    if !stop.keep_going() {
                        return None;
                    }
                    // Another thread's run may hold the device: wait for it (GIL released).
                    let mut g = g.lock().unwrap_or_else(|e| e.into_inner());
                    let r = g.denoise(mesh, opts).map(|m| {
                        let info = RunInfo {
                            passes: opts.passes_ran(g.last_pass_signals().len()),
                            relaxed: relaxed(opts, g.last_tangential(), g.last_slivers()),
                            slivers_model,
                        };
                        (m, info)
                    });
                    drop(g);
                    stop.report(progress, "denoise", 1, 1);
                    Some(r)
                }
                None => {
                    let topo = Topology::new(mesh);
                    let report =
                        |done: usize, total: usize| stop.report(progress, "denoise", done, total);
                    let keep = || stop.keep_going();
                    fcl_gpu::cpu::denoise_until(mesh, &topo, model, opts, &report, &keep).map(
                        |(m, stats)| {
                            let info = RunInfo {
                                passes: opts.passes_ran(stats.pass_signals.len()),
                                relaxed: relaxed(opts, stats.tangential, stats.slivers),
                                slivers_model,
                            };
                            Ok((m, info))
                        },
                    )
                }
            }
        });
        match out {
            Some(r) => r.map_err(py_err),
            None => Err(stop.error()),
        }
    }
}

fn bnf_mesh(
    py: Python<'_>,
    mesh: &Mesh,
    normal_iters: Option<usize>,
    vertex_iters: Option<usize>,
) -> PyResult<Mesh> {
    let d = BnfParams::default();
    let bad = |e: String| PyValueError::new_err(e);
    let params = BnfParams {
        normal_iters: limits::NORMAL_ITERS
            .check(normal_iters.unwrap_or(d.normal_iters))
            .map_err(bad)?,
        vertex_iters: limits::VERTEX_ITERS
            .check(vertex_iters.unwrap_or(d.vertex_iters))
            .map_err(bad)?,
        ..d
    };
    Ok(py.detach(|| fcl_gpu::filter::bnf(mesh, &params)))
}

fn taubin_mesh(
    py: Python<'_>,
    mesh: &Mesh,
    lambda: Option<f32>,
    mu: Option<f32>,
    steps: Option<usize>,
) -> PyResult<Mesh> {
    let d = TaubinParams::default();
    let bad = |e: String| PyValueError::new_err(e);
    let lambda = limits::LAMBDA
        .check(lambda.unwrap_or(d.lambda) as f64)
        .map_err(bad)? as f32;
    let mu = limits::MU.check(mu.unwrap_or(d.mu) as f64).map_err(bad)? as f32;
    if mu >= -lambda {
        return Err(PyValueError::new_err(format!(
            "Taubin needs λ > 0 and μ < −λ (got λ {lambda}, μ {mu})"
        )));
    }
    let params = TaubinParams {
        lambda,
        mu,
        steps: limits::STEPS.check(steps.unwrap_or(d.steps)).map_err(bad)?,
    };
    Ok(py.detach(|| fcl_gpu::filter::taubin(mesh, &params)))
}

/// Bilateral normal filtering.
#[pyfunction]
#[pyo3(signature = (vertices, faces, normal_iters=None, vertex_iters=None))]
fn bnf(
    py: Python<'_>,
    vertices: &Bound<'_, PyAny>,
    faces: &Bound<'_, PyAny>,
    normal_iters: Option<usize>,
    vertex_iters: Option<usize>,
) -> PyResult<Py<PyAny>> {
    let (mesh, map, dtype) = mesh_of(vertices, faces)?;
    let out = bnf_mesh(py, &mesh, normal_iters, vertex_iters)?;
    Ok(array_of(py, &out.positions, &map, dtype))
}

/// Taubin λ|μ smoothing.
#[pyfunction]
#[pyo3(signature = (vertices, faces, lambda_=None, mu=None, steps=None))]
fn taubin(
    py: Python<'_>,
    vertices: &Bound<'_, PyAny>,
    faces: &Bound<'_, PyAny>,
    lambda_: Option<f32>,
    mu: Option<f32>,
    steps: Option<usize>,
) -> PyResult<Py<PyAny>> {
    let (mesh, map, dtype) = mesh_of(vertices, faces)?;
    let out = taubin_mesh(py, &mesh, lambda_, mu, steps)?;
    Ok(array_of(py, &out.positions, &map, dtype))
}

/// Synthetic noise from a spec string.
#[pyfunction]
#[pyo3(signature = (vertices, faces, spec, seed=0))]
fn add_noise(
    py: Python<'_>,
    vertices: &Bound<'_, PyAny>,
    faces: &Bound<'_, PyAny>,
    spec: &str,
    seed: u64,
) -> PyResult<Py<PyAny>> {
    let (mesh, map, dtype) = mesh_of(vertices, faces)?;
    let spec: fcl_gpu::noise::NoiseSpec = spec.parse().map_err(PyValueError::new_err)?;
    let noisy = py.detach(|| fcl_gpu::noise::add_noise(&mesh, &spec.with_seed(seed)));
    Ok(array_of(py, &noisy.positions, &map, dtype))
}

/// E_a, E_v, E_s of a result against the clean mesh (same faces).
#[pyfunction]
fn metrics<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    clean_vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let (den, _, _) = mesh_of(vertices, faces)?;
    let (clean, _, _) = mesh_of(clean_vertices, faces)?;
    let s = py
        .detach(|| fcl_gpu::metrics::evaluate(&den, &clean))
        .map_err(py_err)?;
    let d = PyDict::new(py);
    d.set_item("E_a", s.e_a)?;
    d.set_item("E_v", s.e_v)?;
    d.set_item("E_s", s.e_s)?;
    d.set_item("skipped_faces", s.skipped_faces)?;
    Ok(d)
}

/// What noise `vertices` holds against `clean_vertices` (same faces), as
/// `fcl-gpu eval --noise-stats`.
#[pyfunction]
fn noise_stats<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    clean_vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let (noisy, _, _) = mesh_of(vertices, faces)?;
    let (clean, _, _) = mesh_of(clean_vertices, faces)?;
    let rings = fcl_gpu::noise::stats::RINGS;
    let s = py
        .detach(|| fcl_gpu::noise::stats::noise_stats(&clean, &noisy, &rings))
        .map_err(py_err)?;
    let d = PyDict::new(py);
    d.set_item("rms", s.rms)?;
    d.set_item("rms_normal", s.rms_normal)?;
    d.set_item("rms_tangential", s.rms_tangential)?;
    d.set_item("axis_share", s.axis_share)?;
    d.set_item("axis", s.axis.to_array())?;
    let corr = PyDict::new(py);
    for (k, c) in s.ring_correlation {
        corr.set_item(k, c)?;
    }
    d.set_item("ring_correlation", corr)?;
    Ok(d)
}

/// A mesh file, kept whole so that writing it back keeps everything but the positions.
#[pyclass(name = "MeshFile", module = "fcl_gpu._native", frozen)]
struct MeshFile {
    loaded: fcl_gpu::io::LoadedMesh,
    path: PathBuf,
}

#[pymethods]
impl MeshFile {
    /// The (welded) vertex positions, float32 (n, 3).
    #[getter]
    fn vertices(&self, py: Python<'_>) -> Py<PyAny> {
        let flat: Vec<f32> = self
            .loaded
            .mesh
            .positions
            .iter()
            .flat_map(|p| p.to_array())
            .collect();
        Array2::from_shape_vec((self.loaded.mesh.num_vertices(), 3), flat)
            .expect("n × 3")
            .into_pyarray(py)
            .into_any()
            .unbind()
    }

    /// The triangles, int64 (m, 3), indexing `vertices`.
    #[getter]
    fn faces(&self, py: Python<'_>) -> Py<PyAny> {
        let flat: Vec<i64> = self
            .loaded
            .mesh
            .faces
            .iter()
            .flat_map(|f| f.map(i64::from))
            .collect();
        Array2::from_shape_vec((self.loaded.mesh.num_faces(), 3), flat)
            .expect("m × 3")
            .into_pyarray(py)
            .into_any()
            .unbind()
    }

    /// What reading it noticed.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.loaded.warnings.clone()
    }

    /// The file it was read from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    #[pyo3(signature = (path, vertices, force=false))]
    fn write(
        &self,
        py: Python<'_>,
        path: PathBuf,
        vertices: &Bound<'_, PyAny>,
        force: bool,
    ) -> PyResult<Vec<PathBuf>> {
        let (positions, _) = self::vertices(vertices, "vertices")?;
        let n = self.loaded.mesh.num_vertices();
        if positions.len() != n {
            return Err(PyValueError::new_err(format!(
                "vertices: this mesh has {n} vertices, got {}",
                positions.len()
            )));
        }
        for p in self.loaded.outputs_for(&path) {
            self.loaded.check_not_input(&p).map_err(py_err)?;
            if p.exists() && !force {
                return Err(PyFileExistsError::new_err(format!(
                    "{} already exists (pass force=True to replace it)",
                    p.display()
                )));
            }
        }
        py.detach(|| self.loaded.write(&positions, &path))
            .map_err(py_err)
    }

    fn __repr__(&self) -> String {
        format!(
            "MeshFile('{}', {} vertices, {} faces)",
            self.path.display(),
            self.loaded.mesh.num_vertices(),
            self.loaded.mesh.num_faces()
        )
    }
}

/// Reads a mesh file (.glb .gltf .obj .ply .off .stl).
/// What each denoise option takes, for a user interface (the Blender add-on's panel): the
/// methods and backends with their descriptions, the pass and relaxation counts' ranges
/// (besides `auto`), the defaults. The same lists and ranges the calls check against.
#[pyfunction]
fn options(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    let choices = |list: &[(&str, &str)], default: &str| -> PyResult<Bound<'_, PyDict>> {
        let o = PyDict::new(py);
        o.set_item("choices", list.to_vec())?;
        o.set_item("default", default)?;
        Ok(o)
    };
    let count = |c: limits::Count, help: &str| -> PyResult<Bound<'_, PyDict>> {
        let o = PyDict::new(py);
        o.set_item("auto", true)?;
        o.set_item("min", c.min)?;
        o.set_item("max", c.max)?;
        o.set_item("default", "auto")?;
        o.set_item("help", help)?;
        Ok(o)
    };
    d.set_item("method", choices(METHODS, "fcl")?)?;
    d.set_item("backend", choices(BACKENDS, "auto")?)?;
    d.set_item(
        "passes",
        count(
            limits::PASSES,
            "FCL passes: auto (another pass after heavy predicted noise or on a piecewise-flat surface, up to 4) or a count",
        )?,
    )?;
    d.set_item(
        "relax",
        count(
            limits::RELAX,
            "FCL relaxation rounds per pass: auto (one round when the input shows noise along the surface) or a count, 0 for off",
        )?,
    )?;
    Ok(d)
}

#[pyfunction]
fn read(py: Python<'_>, path: PathBuf) -> PyResult<MeshFile> {
    let loaded = py.detach(|| fcl_gpu::io::read(&path)).map_err(py_err)?;
    Ok(MeshFile { loaded, path })
}

#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyModel>()?;
    m.add_class::<Denoiser>()?;
    m.add_class::<MeshFile>()?;
    m.add_function(wrap_pyfunction!(bnf, m)?)?;
    m.add_function(wrap_pyfunction!(taubin, m)?)?;
    m.add_function(wrap_pyfunction!(add_noise, m)?)?;
    m.add_function(wrap_pyfunction!(metrics, m)?)?;
    m.add_function(wrap_pyfunction!(noise_stats, m)?)?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(options, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
