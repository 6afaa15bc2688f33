//! `topocert._native`: the narrow calls the Python package makes into the
//! library. Each takes plain values and returns JSON text or a tagged
//! error, so the Python side (`topocert/__init__.py`) owns the Python
//! types and the library can change behind these few functions. Long work
//! runs with the GIL released.

mod env;
mod falsify;

mod shipped {
    include!(concat!(env!("OUT_DIR"), "/shipped.rs"));
}

use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

create_exception!(
    topocert,
    InputError,
    PyValueError,
    "Input topocert cannot use: an argument out of range, a certificate or policy that does not read, a spec that does not load (topocert.SpecError, a subclass, carries its problems)."
);
create_exception!(
    topocert,
    FileError,
    PyOSError,
    "A file topocert could not read or write (a certificate, a policy, an output)."
);
use serde_json::json;
use std::path::{Path, PathBuf};
use topocert::analysis::{self, Verdict};
use topocert::certificate::{self, CheckError};
use topocert::files;
use topocert::spec::{self, LoadOptions, Problem, SpecError};

/// Where a spec comes from: a file, or TOML text named as if from `path`.
fn load(path: &Path, text: Option<&str>, opts: &LoadOptions) -> Result<Problem, SpecError> {
    match text {
        Some(t) => spec::load_bytes(path, t.as_bytes(), opts),
        None => spec::load(path, opts),
    }
}

/// The load options of a Python call, with the CLI's limits (`--max-cells`
/// at most 2^31, `--max-vertices` 1,000,000, `--max-steps` 100,000): a
/// `ValueError` instead of an allocation that aborts the interpreter.
fn options(
    cell: Option<f64>,
    max_cells: Option<u64>,
    max_vertices: Option<u64>,
    max_steps: Option<u64>,
) -> PyResult<LoadOptions> {
    let d = LoadOptions::default();
    let within = |name: &str, v: Option<u64>, default: u64, max: u64| match v {
        None => Ok(default),
        Some(n) if (1..=max).contains(&n) => Ok(n),
        Some(n) => Err(InputError::new_err(format!(
            "{name} must be in 1..={max} (the CLI's limit), got {n}"
        ))),
    };
    if let Some(c) = cell
        && !(c.is_finite() && c > 0.0)
    {
        return Err(InputError::new_err(format!(
            "cell must be a finite number > 0, got {c}"
        )));
    }
    Ok(LoadOptions {
        cell,
        cell_budget: within("max_cells", max_cells, d.cell_budget, spec::MAX_CELL_BUDGET)?,
        vertex_budget: within(
            "max_vertices",
            max_vertices,
            d.vertex_budget,
            spec::MAX_VERTEX_BUDGET,
        )?,
        step_budget: within("max_steps", max_steps, d.step_budget, spec::MAX_STEP_BUDGET)?,
    })
}

/// A spec error as JSON: the message and every problem with its file, line
/// and key (the CLI's messages).
fn spec_error(path: &Path, e: &SpecError) -> String {
    let problems: Vec<_> = e
        .problems()
        .iter()
        .map(|p| {
            json!({
                "file": path.display().to_string(),
                "line": p.line,
                "key": p.key,
                "message": p.message,
                "help": p.help,
                "text": p.to_string(),
            })
        })
        .collect();
    json!({"message": e.to_string(), "problems": problems}).to_string()
}

/// Where X_init or X_goal leaves X_cstr, as the located problems of
/// `topocert verify` (an `invalid-spec` verdict).
fn invalid_spec(p: &Problem, a: &analysis::Analysis) -> String {
    spec_error(&p.source.path, &p.set_error(&a.outside))
}

/// A spec's summary, or `(False, error)`.
#[pyfunction]
#[pyo3(signature = (path, text=None, cell=None, max_cells=None, max_vertices=None, max_steps=None))]
fn load_spec(
    py: Python<'_>,
    path: PathBuf,
    text: Option<String>,
    cell: Option<f64>,
    max_cells: Option<u64>,
    max_vertices: Option<u64>,
    max_steps: Option<u64>,
) -> PyResult<(bool, String)> {
    let opts = options(cell, max_cells, max_vertices, max_steps)?;
    Ok(py.detach(|| match load(&path, text.as_deref(), &opts) {
        Err(e) => (false, spec_error(&path, &e)),
        Ok(p) => {
            let obstacles: Vec<_> = p
                .obstacles
                .iter()
                .map(|o| json!({"name": o.name, "kind": o.shape.kind()}))
                .collect();
            let summary = json!({
                "name": p.name,
                "description": p.description,
                "path": p.source.path.display().to_string(),
                "sha256": p.source.sha256,
                "axes": p.axes,
                "bounds": [[p.bounds.lo[0], p.bounds.hi[0]], [p.bounds.lo[1], p.bounds.hi[1]]],
                "cell": p.cell,
                "footprint_radius": p.footprint_radius,
                "obstacles": obstacles,
                "map": p.source.map_path.as_ref().map(|m| m.display().to_string()),
                "init": p.init.kind(),
                "goal": p.goal.kind(),
                "dynamics": p.dynamics.is_some(),
                "train": p.train.is_some(),
                "unknown_train_keys": p.train.as_ref().map(|t| t.unknown.clone()).unwrap_or_default(),
            });
            (true, summary.to_string())
        }
    }))
}

/// The JSON report of `topocert verify --json`, or `(False, error)` for a
/// spec that does not load or is `invalid-spec`. With `cert`, the
/// certificate is written there (its spec path relative to it).
#[pyfunction]
#[pyo3(signature = (path, text=None, cell=None, max_cells=None, max_vertices=None, max_steps=None, max_classes=64, starts=21, cert=None))]
#[allow(clippy::too_many_arguments)]
fn verify(
    py: Python<'_>,
    path: PathBuf,
    text: Option<String>,
    cell: Option<f64>,
    max_cells: Option<u64>,
    max_vertices: Option<u64>,
    max_steps: Option<u64>,
    max_classes: usize,
    starts: usize,
    cert: Option<PathBuf>,
) -> PyResult<(bool, String)> {
    if !(1..=65_536).contains(&max_classes) {
        return Err(InputError::new_err(format!(
            "max_classes must be in 1..=65536, got {max_classes}"
        )));
    }
    if !(2..=10_000).contains(&starts) {
        return Err(InputError::new_err(format!(
            "starts must be in 2..=10000, got {starts}"
        )));
    }
    let opts = options(cell, max_cells, max_vertices, max_steps)?;
    // before any work, as the CLI: a symlink, device, FIFO or folder at the
    // certificate's path is not replaced
    if let Some(c) = &cert {
        files::check_outputs(&[("cert", c)]).map_err(InputError::new_err)?;
    }
    py.detach(|| {
        let loaded = match text.as_deref() {
            Some(t) => spec::load_bytes_any(&path, t.as_bytes(), &opts),
            None => spec::load_any(&path, &opts),
        };
        let p = match loaded {
            Ok(spec::AnyProblem::Plane(p)) => *p,
            Ok(spec::AnyProblem::Space(p3)) => return verify3(&p3, cert.as_deref()),
            Err(e) => return Ok((false, spec_error(&path, &e))),
        };
        let opts = analysis::Options {
            max_classes,
            coarse_starts: starts,
            ..Default::default()
        };
        let mut a = analysis::verify_with(&p, &opts);
        if a.report.verdict == Verdict::InvalidSpec {
            return Ok((false, invalid_spec(&p, &a)));
        }
        if let Some(c) = &cert {
            write_certificate(&p, &mut a, c)?;
        }
        let report = serde_json::to_string(&a.report)
            .map_err(|e| InputError::new_err(format!("cannot serialize the report: {e}")))?;
        Ok((true, report))
    })
}

/// `verify` of a three-axis spec: its report (`analysis::space3::Report3`),
/// or `(False, error)` when X_init or X_goal leaves X_cstr.
fn verify3(p: &spec::Problem3, cert: Option<&Path>) -> PyResult<(bool, String)> {
    let mut a = analysis::space3::verify3(p);
    if a.report.verdict == Verdict::InvalidSpec {
        return Ok((false, spec_error(&p.source.path, &p.set_error(&a.outside))));
    }
    if let Some(path) = cert {
        a.certificate.spec.path = certificate::spec_path_for(&p.source.path, path);
        let text = serde_json::to_string_pretty(&a.certificate)
            .map_err(|e| InputError::new_err(format!("cannot serialize the certificate: {e}")))?
            + "\n";
        write_atomic(path, &text)?;
        a.report.certificate = Some(path.display().to_string());
    }
    let report = serde_json::to_string(&a.report)
        .map_err(|e| InputError::new_err(format!("cannot serialize the report: {e}")))?;
    Ok((true, report))
}

/// Writes the certificate next to nothing half-written (a temporary file,
/// then a rename) and records its path in the report.
fn write_certificate(p: &Problem, a: &mut analysis::Analysis, path: &Path) -> PyResult<()> {
    a.certificate.spec.path = certificate::spec_path_for(&p.source.path, path);
    let text = serde_json::to_string_pretty(&a.certificate)
        .map_err(|e| InputError::new_err(format!("cannot serialize the certificate: {e}")))?
        + "\n";
    write_atomic(path, &text)?;
    a.report.certificate = Some(path.display().to_string());
    Ok(())
}

/// Writes `text` to `path` through a temporary file beside it and a rename
/// (the CLI's [`files::write_atomic`]).
fn write_atomic(path: &Path, text: &str) -> PyResult<()> {
    files::write_atomic(path, text.as_bytes())
        .map_err(|e| FileError::new_err(format!("cannot write {}: {e}", path.display())))
}

/// `topocert check`: `{"valid": true, "claims": n}` or `{"valid": false,
/// "claim": id, "why": ...}`; an unreadable certificate or spec raises.
#[pyfunction]
fn check(py: Python<'_>, cert: PathBuf) -> PyResult<String> {
    py.detach(|| match certificate::check_report(&cert) {
        Ok(r) => serde_json::to_string(&r).map_err(|e| InputError::new_err(e.to_string())),
        Err(e @ CheckError::Io { .. }) => Err(FileError::new_err(e.to_string())),
        Err(e) => Err(InputError::new_err(e.to_string())),
    })
}

/// `topocert prove --json -`: the proof document of a run's policy on a
/// spec file, and with `cert` its certificate written there. A spec or
/// policy that cannot be read or that `prove` does not bound raises
/// `ValueError` (`OSError` for a certificate that cannot be written).
#[pyfunction]
#[pyo3(signature = (path, policy, max_depth=18, time_limit=None, cert=None, pieces=None))]
fn prove(
    py: Python<'_>,
    path: PathBuf,
    policy: PathBuf,
    max_depth: u32,
    time_limit: Option<f64>,
    cert: Option<PathBuf>,
    pieces: Option<String>,
) -> PyResult<String> {
    use topocert::prove::{self, Options, RunPolicy};
    if !(4..=prove::MAX_DEPTH).contains(&max_depth) {
        return Err(InputError::new_err(format!(
            "max_depth {max_depth} is outside 4..={}",
            prove::MAX_DEPTH
        )));
    }
    if time_limit.is_some_and(|t| !(t.is_finite() && t > 0.0)) {
        return Err(InputError::new_err(
            "time_limit must be a positive number of seconds",
        ));
    }
    let part = pieces
        .as_deref()
        .map(prove::parse_part)
        .transpose()
        .map_err(InputError::new_err)?;
    py.detach(|| {
        let p = spec::load(&path, &LoadOptions::default())
            .map_err(|e| InputError::new_err(e.to_string()))?;
        let pol = RunPolicy::read(&policy).map_err(InputError::new_err)?;
        let opts = Options {
            max_depth,
            time_limit,
            part,
            ..Options::default()
        };
        let proof = prove::prove_run(&p, &pol, &opts, &|_, _| {}).map_err(InputError::new_err)?;
        if let Some(c) = &cert {
            prove::write_certificate(&p, &path, &proof, &pol, c).map_err(FileError::new_err)?;
        }
        serde_json::to_string(&proof).map_err(|e| InputError::new_err(e.to_string()))
    })
}

/// The scene of a spec and a trajectory as an `h` x `w` x 3 uint8 array.
#[pyfunction]
#[pyo3(signature = (path, text, trail, w=480, h=360))]
fn scene_rgb<'py>(
    py: Python<'py>,
    path: PathBuf,
    text: Option<String>,
    trail: numpy::PyReadonlyArray2<'py, f64>,
    w: u32,
    h: u32,
) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
    use numpy::PyArrayMethods;
    if !(16..=4096).contains(&w) || !(16..=4096).contains(&h) {
        return Err(InputError::new_err(format!(
            "frame size {w} x {h} is outside 16..=4096"
        )));
    }
    let p = load(&path, text.as_deref(), &LoadOptions::default())
        .map_err(|e| InputError::new_err(e.to_string()))?;
    let pts: Vec<[f64; 2]> = trail
        .as_array()
        .rows()
        .into_iter()
        .filter(|r| r.len() == 2)
        .map(|r| [r[0], r[1]])
        .collect();
    let rgb = py
        .detach(|| topocert::render::sweep::scene_rgb(&p, &pts, w, h))
        .map_err(|e| InputError::new_err(e.to_string()))?;
    numpy::PyArray1::from_vec(py, rgb).reshape([h as usize, w as usize, 3])
}

/// The specs shipped with this version, as (path, TOML text).
#[pyfunction]
fn shipped_specs() -> Vec<(&'static str, &'static str)> {
    shipped::SHIPPED.to_vec()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(load_spec, m)?)?;
    m.add_function(wrap_pyfunction!(verify, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(prove, m)?)?;
    m.add_class::<env::VecSim>()?;
    m.add_function(wrap_pyfunction!(scene_rgb, m)?)?;
    m.add_function(wrap_pyfunction!(shipped_specs, m)?)?;
    m.add_function(wrap_pyfunction!(falsify::falsify, m)?)?;
    m.add("InputError", m.py().get_type::<InputError>())?;
    m.add("FileError", m.py().get_type::<FileError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
