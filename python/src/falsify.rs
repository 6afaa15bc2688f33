//! `topocert._native.falsify`: the falsifier of `topocert falsify` on a
//! policy given as a Python callable (batched observations in, actions out,
//! numpy both ways), so a policy trained anywhere can be swept.

use crate::InputError;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, PoisonError};
use topocert::analysis::{self, Verdict};
use topocert::confirm::{Examined, examine};
use topocert::rl::train::{Controller, TrainError};
use topocert::sim::Sim;

/// The most modes a gate may have: the limit of `topocert falsify --modes`
/// (`count_in::<1, 64>` in src/cli/confirm.rs).
const MAX_MODES: i64 = 64;

/// A batched Python policy: `policy(obs)` with `obs` an `n x obs_dim`
/// float32 array returns `n x 2` actions, or `(actions, modes)` with one
/// integer mode per row (a mixture's gate), each in `0..modes`.
struct PyPolicy {
    f: Py<PyAny>,
    obs_dim: usize,
    modes: usize,
    /// The first error of a call, kept so that the caller gets the
    /// exception itself rather than the library's string of it: a
    /// KeyboardInterrupt or SystemExit is re-raised unchanged, any other
    /// error becomes the ValueError it always was, with it as the cause.
    raised: Mutex<Option<PyErr>>,
}

impl PyPolicy {
    fn call(&self, obs: &[f32], n: usize) -> PyResult<(Vec<[f64; 2]>, Vec<usize>)> {
        Python::attach(|py| {
            // a Ctrl-C that came while Rust ran stops the sweep here
            py.check_signals()?;
            let arr = PyArray1::from_slice(py, obs).reshape([n, self.obs_dim])?;
            let out = self.f.call1(py, (arr,))?;
            let out = out.bind(py);
            let (acts, modes) = match out.extract::<(Bound<'_, PyAny>, Bound<'_, PyAny>)>() {
                Ok((a, m)) => (a, Some(m)),
                Err(_) => (out.clone(), None),
            };
            let np = py.import("numpy")?;
            let acts = np.call_method1("asarray", (acts, "float64"))?;
            let acts: PyReadonlyArray2<'_, f64> = acts.extract().map_err(|_| {
                InputError::new_err(format!("the policy must return an array of shape ({n}, 2)"))
            })?;
            let view = acts.as_array();
            if view.shape() != [n, 2] {
                return Err(InputError::new_err(format!(
                    "the policy returned actions of shape {:?} for {n} observations; expected ({n}, 2)",
                    view.shape()
                )));
            }
            let a: Vec<[f64; 2]> = view.rows().into_iter().map(|r| [r[0], r[1]]).collect();
            if a.iter().flatten().any(|x| !x.is_finite()) {
                return Err(InputError::new_err(
                    "the policy returned a non-finite action",
                ));
            }
            let modes = match modes {
                None => vec![0; n],
                Some(m) => {
                    let m = np.call_method1("asarray", (m, "int64"))?;
                    let m: PyReadonlyArray1<'_, i64> = m.extract()?;
                    let m: Vec<i64> = m.as_array().iter().copied().collect();
                    if m.len() != n {
                        return Err(InputError::new_err(format!(
                            "the policy returned {} modes for {n} observations",
                            m.len()
                        )));
                    }
                    let k = self.modes;
                    if let Some(bad) = m.iter().find(|&&v| v < 0 || v as u64 >= k as u64) {
                        return Err(InputError::new_err(format!(
                            "the policy returned the mode {bad}; with modes={k} a mode is an integer from 0 to {}",
                            k - 1
                        )));
                    }
                    m.into_iter().map(|k| k as usize).collect()
                }
            };
            Ok((a, modes))
        })
    }

    fn raised(&self) -> std::sync::MutexGuard<'_, Option<PyErr>> {
        self.raised.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The error `falsify` raises when the policy raised `orig`: a
/// KeyboardInterrupt, SystemExit or GeneratorExit (a BaseException that is
/// not an Exception) unchanged; any other error as topocert's InputError,
/// a ValueError as it has always been ("the policy failed: RuntimeError:
/// ..."), caused by `orig`.
fn policy_error(orig: PyErr) -> PyErr {
    Python::attach(|py| {
        if !orig.is_instance_of::<PyException>(py) {
            return orig;
        }
        let err = InputError::new_err(TrainError::Policy(orig.to_string()).to_string());
        err.set_cause(py, Some(orig));
        err
    })
}

impl Controller for PyPolicy {
    fn act(&self, obs: &[f32], n: usize) -> Result<(Vec<[f64; 2]>, Vec<usize>), TrainError> {
        if self.raised().is_some() {
            // the sweep stops at the first error: no more calls
            return Err(TrainError::Policy("an earlier call failed".into()));
        }
        self.call(obs, n).map_err(|e| {
            let msg = e.to_string();
            *self.raised() = Some(e);
            TrainError::Policy(msg)
        })
    }
}

/// Verifies the spec, sweeps `starts` starts of every piece of X_init (and
/// the critical states) with the policy, bisects between classes to `tol`,
/// and for `modes` > 1 locates the mode switches. Returns the JSON of
/// `topocert falsify --json`, or `(False, error)` for a bad spec. An
/// exception of the policy that is not an `Exception` (KeyboardInterrupt,
/// SystemExit, GeneratorExit) propagates unchanged; any other becomes a
/// ValueError caused by it.
#[pyfunction]
#[pyo3(signature = (path, text, policy, starts=1001, tol=1e-9, modes=None))]
pub fn falsify(
    py: Python<'_>,
    path: PathBuf,
    text: Option<String>,
    policy: Py<PyAny>,
    starts: usize,
    tol: f64,
    modes: Option<&Bound<'_, PyAny>>,
) -> PyResult<(bool, String)> {
    // any Python int: 0, -1 and 2**62 are errors, not a wrapped count
    let modes = match modes.map(|m| (m, m.extract::<i64>())) {
        None => 1,
        Some((_, Ok(k))) if (1..=MAX_MODES).contains(&k) => k as usize,
        Some((m, _)) => {
            return Err(InputError::new_err(format!(
                "modes must be in 1..={MAX_MODES} (the CLI's limit, topocert falsify --modes), got {}",
                m.repr()?
            )));
        }
    };
    if !(2..=100_000).contains(&starts) {
        return Err(InputError::new_err(format!(
            "starts must be in 2..=100000, got {starts}"
        )));
    }
    if !(tol > 0.0 && tol < 1.0) {
        return Err(InputError::new_err(format!(
            "tol must be in (0, 1), got {tol}"
        )));
    }
    let p = match crate::load(&path, text.as_deref(), &Default::default()) {
        Ok(p) => p,
        Err(e) => return Ok((false, crate::spec_error(&path, &e))),
    };
    let sim = Sim::from_problem(&p).map_err(|e| InputError::new_err(e.to_string()))?;
    let ctrl = PyPolicy {
        f: policy,
        obs_dim: sim.obs_dim(),
        modes,
        raised: Mutex::new(None),
    };
    py.detach(|| {
        let t0 = std::time::Instant::now();
        let a = analysis::verify(&p);
        if a.report.verdict == Verdict::InvalidSpec {
            return Ok((false, crate::invalid_spec(&p, &a)));
        }
        let pieces = topocert::falsify::pieces(&p, &a.report).map_err(InputError::new_err)?;
        let who = Examined {
            ctrl: &ctrl,
            modes,
            run: Path::new("python callable"),
            algo: "python",
            iteration: 0,
        };
        let r = examine(
            &p,
            &sim,
            &a.report.critical_states,
            &pieces,
            &who,
            starts,
            tol,
        );
        let raised = ctrl.raised().take();
        let r = match (r, raised) {
            (Ok(r), None) => r,
            (Err(e), None) => return Err(InputError::new_err(e.to_string())),
            (_, Some(orig)) => return Err(policy_error(orig)),
        };
        let doc = topocert::falsify::document(&path, &a.report, &r, t0.elapsed().as_secs_f64());
        Ok((true, doc.to_string()))
    })
}
