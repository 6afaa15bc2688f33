//! `topocert._native.VecSim`: the simulator of a spec's `[train]` section
//! for any number of environments, stepped in Rust (in parallel over
//! rayon's threads from 256 environments on) with numpy arrays in and out.
//! The Python `gymnasium` classes wrap it.

use crate::InputError;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use topocert::geometry::Pt;
use topocert::sim::{Mode, Sim, State, step_all};
use topocert::spec::Problem;

/// What one step of every environment gives.
type StepArrays<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray2<f32>>,
);

#[pyclass(module = "topocert._native")]
pub struct VecSim {
    /// The spec, for the questions about a start (box, obstacles, X_init).
    problem: Problem,
    sim: Sim,
    states: Vec<State>,
    rngs: Vec<ChaCha8Rng>,
    mode: Mode,
}

impl VecSim {
    fn obs_of(&self, i: usize) -> Vec<f32> {
        let mut o = vec![0.0; self.sim.obs_dim()];
        self.sim.observe(&self.states[i], &mut o);
        o
    }

    /// Starts episode `i` at `start`, or at a start drawn from X_init.
    fn start(&mut self, i: usize, start: Option<Pt>) {
        let rng = &mut self.rngs[i];
        let s = start.unwrap_or_else(|| self.sim.sample_start(rng));
        self.states[i] = self.sim.reset_episode(s, rng);
    }

    /// Why an episode cannot start at `s`, or None: a start must be finite,
    /// inside the space box and outside every obstacle (the footprint
    /// included), and on X_init unless `off_init`. Within the spec's
    /// tolerance (1e-9 of the box's width) a point counts as on the box and
    /// on X_init, as the verifier's own sets do; a point on an obstacle's
    /// boundary is not refused (the verifier does not call it X_viol).
    fn refusal(&self, s: Pt, off_init: bool) -> Option<String> {
        let p = &self.problem;
        let tol = p.tolerance();
        let b = &p.bounds;
        if !(s[0].is_finite() && s[1].is_finite()) {
            return Some(format!("start {s:?} is not finite"));
        }
        if !b.inflate(tol).contains(s) {
            return Some(format!(
                "start {s:?} is outside the space box [[{}, {}], [{}, {}]]",
                b.lo[0], b.hi[0], b.lo[1], b.hi[1]
            ));
        }
        if let Some(ob) = p.violation_at(s) {
            let what = if ob == "map" {
                "an obstacle of the map".to_string()
            } else {
                format!("obstacle `{ob}`")
            };
            let footprint = if p.footprint_radius > 0.0 {
                format!(" (grown by the footprint radius {})", p.footprint_radius)
            } else {
                String::new()
            };
            return Some(format!("start {s:?} lies in {what}{footprint}"));
        }
        if !off_init {
            let d = p.init.dist_point(s);
            if d > tol {
                return Some(format!(
                    "start {s:?} is not in X_init (the {} X_init is {d} away); to start off X_init pass options={{\"start\": ..., \"off_init\": True}}",
                    p.init.kind()
                ));
            }
        }
        None
    }
}

fn rng_for(seed: u64, i: usize) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(i as u64);
    r
}

#[pymethods]
impl VecSim {
    /// `reward_mode` is `train` (the penalty from h > -0.1, as topocert
    /// trains) or `eval` (from h > 0).
    #[new]
    #[pyo3(signature = (path, text=None, num_envs=1, reward_mode="train"))]
    fn new(
        path: PathBuf,
        text: Option<String>,
        num_envs: usize,
        reward_mode: &str,
    ) -> PyResult<Self> {
        if !(1..=1 << 20).contains(&num_envs) {
            return Err(InputError::new_err(format!(
                "num_envs must be in 1..=1048576, got {num_envs}"
            )));
        }
        let mode = match reward_mode {
            "train" => Mode::Train,
            "eval" => Mode::Eval,
            other => {
                return Err(InputError::new_err(format!(
                    "reward_mode must be train or eval, got {other:?}"
                )));
            }
        };
        let opts = topocert::spec::LoadOptions::default();
        let p = crate::load(&path, text.as_deref(), &opts)
            .map_err(|e| InputError::new_err(e.to_string()))?;
        let sim = Sim::from_problem(&p).map_err(|e| InputError::new_err(e.to_string()))?;
        let rngs: Vec<ChaCha8Rng> = (0..num_envs).map(|i| rng_for(0, i)).collect();
        let mut v = VecSim {
            states: vec![sim.reset([0.0, 0.0]); num_envs],
            problem: p,
            sim,
            rngs,
            mode,
        };
        for i in 0..num_envs {
            v.start(i, None);
        }
        Ok(v)
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.states.len()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.sim.obs_dim()
    }

    #[getter]
    fn act_dim(&self) -> usize {
        self.sim.act_dim()
    }

    #[getter]
    fn dt(&self) -> f64 {
        self.sim.dt()
    }

    #[getter]
    fn env(&self) -> &'static str {
        self.sim.name()
    }

    /// Why an episode cannot start at `start` (not finite, outside the
    /// space box, in an obstacle, or off X_init unless `off_init`), or None
    /// where it can.
    #[pyo3(signature = (start, off_init=false))]
    fn start_refusal(&self, start: [f64; 2], off_init: bool) -> Option<String> {
        self.refusal(start, off_init)
    }

    /// Resets environment `i` (every one when `i` is None): with `seed`, its
    /// random stream restarts (environment j takes stream j of the seed);
    /// with `start`, the episode starts exactly there, which must be inside
    /// the space box, outside every obstacle and on X_init (anywhere in the
    /// box outside the obstacles with `off_init`): a ValueError says why
    /// not, before anything is reset. Returns the observations, one row per
    /// environment reset.
    #[pyo3(signature = (i=None, seed=None, start=None, off_init=false))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        i: Option<usize>,
        seed: Option<u64>,
        start: Option<[f64; 2]>,
        off_init: bool,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let n = self.states.len();
        let which: Vec<usize> = match i {
            Some(i) if i < n => vec![i],
            Some(i) => {
                return Err(InputError::new_err(format!("environment {i} of {n}")));
            }
            None => (0..n).collect(),
        };
        if let Some(why) = start.and_then(|s| self.refusal(s, off_init)) {
            return Err(InputError::new_err(why));
        }
        let mut out = Vec::with_capacity(which.len() * self.sim.obs_dim());
        for &j in &which {
            if let Some(seed) = seed {
                self.rngs[j] = rng_for(seed, j);
            }
            self.start(j, start);
            out.extend(self.obs_of(j));
        }
        PyArray1::from_vec(py, out).reshape([which.len(), self.sim.obs_dim()])
    }

    /// Steps every environment once with `actions` (num_envs x act_dim,
    /// in [-1, 1]). Returns (obs, reward, terminated, truncated, h,
    /// in_goal, final_obs). With `autoreset`, an environment whose episode
    /// ended starts a new one at once (drawn from X_init): `obs` is then
    /// its first observation and `final_obs` the last one of the episode
    /// that ended (elsewhere `final_obs` equals `obs`).
    #[pyo3(signature = (actions, autoreset=true))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
        autoreset: bool,
    ) -> PyResult<StepArrays<'py>> {
        let (n, od, ad) = (self.states.len(), self.sim.obs_dim(), self.sim.act_dim());
        let view = actions.as_array();
        let shape = view.shape();
        if shape != [n, ad] {
            return Err(InputError::new_err(format!(
                "actions must have shape ({n}, {ad}), got {shape:?}"
            )));
        }
        let acts: Vec<f64> = view.iter().copied().collect();
        if acts.iter().any(|a| !a.is_finite()) {
            return Err(InputError::new_err("actions must be finite"));
        }
        let mut obs = vec![0.0f32; n * od];
        let (sim, mode) = (&self.sim, self.mode);
        let states = &mut self.states;
        let steps = py.detach(|| step_all(sim, states, &acts, mode, &mut obs));
        let final_obs = obs.clone();
        if autoreset {
            for (i, st) in steps.iter().enumerate() {
                if st.done {
                    self.start(i, None);
                    let o = self.obs_of(i);
                    obs[i * od..(i + 1) * od].copy_from_slice(&o);
                }
            }
        }
        let col =
            |f: &dyn Fn(&topocert::sim::Step) -> f64| steps.iter().map(f).collect::<Vec<f64>>();
        let flag =
            |f: &dyn Fn(&topocert::sim::Step) -> bool| steps.iter().map(f).collect::<Vec<bool>>();
        Ok((
            PyArray1::from_vec(py, obs).reshape([n, od])?,
            PyArray1::from_vec(py, col(&|s| s.reward)),
            PyArray1::from_vec(py, flag(&|s| s.absorbing)),
            PyArray1::from_vec(py, flag(&|s| s.done && !s.absorbing)),
            PyArray1::from_vec(py, col(&|s| s.h)),
            PyArray1::from_vec(py, flag(&|s| s.in_goal)),
            PyArray1::from_vec(py, final_obs).reshape([n, od])?,
        ))
    }

    /// The positions of the environments in the spec's plane (num_envs x 2).
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v: Vec<f64> = self
            .states
            .iter()
            .flat_map(|s| self.sim.position(s))
            .collect();
        PyArray1::from_vec(py, v).reshape([self.states.len(), 2])
    }
}
