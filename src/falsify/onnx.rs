//! A policy exported to ONNX (for example by `torch.onnx.export`) as a
//! [`Controller`], run by tract, so that `topocert falsify --policy
//! model.onnx` can sweep a policy trained anywhere without Python.
//!
//! The contract (python/README.md, "ONNX policies on the CLI"):
//! - one input, `n x obs_dim` float32: the observation of the spec's
//!   environment, the same as the Gymnasium environment's;
//! - the first output, `n x act_dim` (float32 or float64): the action in
//!   [-1, 1] per component, as the environment takes it (the simulator
//!   clips it);
//! - an optional second output, `n` integers (or floats holding integers):
//!   the mode of each row, for a mixture policy's gate.
//!
//! The batch size is made concrete per call: tract plans a model once for
//! each batch size the falsifier asks for (the sweep's, the bisection's, a
//! rollout's) and keeps the plans.

use crate::files::read_bounded;
use crate::rl::train::{Controller, TrainError};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use tract_onnx::prelude::*;

/// The caps `prove`'s reader has too: the largest ONNX file read (a policy
/// network is kilobytes to megabytes; the paper's 3 x 256 MLP is 0.6 MB),
/// the most nodes in the graph (subgraphs included here; a policy has
/// tens), and the most elements of one tensor written in the file or
/// computed from constants in it (an initializer, a `Constant`, the shape a
/// `ConstantOfShape`, `Expand`, `Tile` or `Range` makes): 16 M.
pub use crate::kernel::policy::onnx::{MAX_BYTES, MAX_ELEMENTS, MAX_NODES};
/// The largest batch the falsifier runs at once (its sweep's chunk); larger
/// calls are split. Sizes in a model grow with the batch, so a model that
/// plans and runs at this batch within a budget does so at every smaller one.
pub const MAX_BATCH: usize = 256;

type Plan = Arc<TypedRunnableModel>;

pub struct OnnxPolicy {
    path: PathBuf,
    model: InferenceModel,
    obs_dim: usize,
    act_dim: usize,
    /// The number of outputs: 1 (actions) or 2 (actions, modes).
    outputs: usize,
    plans: Mutex<HashMap<usize, Plan>>,
}

impl OnnxPolicy {
    /// Reads and checks the model: one input that takes `n x obs_dim`
    /// float32, one or two outputs, and an action of `act_dim` columns on a
    /// zero observation. Every error names the file and what is wrong.
    pub fn load(path: &Path, obs_dim: usize, act_dim: usize) -> Result<OnnxPolicy, String> {
        let here = path.display();
        let bytes = read_bounded(path, MAX_BYTES).map_err(|e| format!("{here}: {e}"))?;
        let onnx = tract_onnx::onnx();
        let proto = guarded(|| onnx.proto_model_for_read(&mut bytes.as_slice()))
            .map_err(|e| format!("{here}: not a readable ONNX model: {e}"))?;
        static_checks(&proto).map_err(|e| format!("{here}: refused before planning: {e}"))?;
        let model = guarded(|| onnx.model_for_proto_model(&proto))
            .map_err(|e| format!("{here}: not a readable ONNX model: {e}"))?;
        let inputs = model.inputs.len();
        if inputs != 1 {
            return Err(format!(
                "{here}: the policy must have exactly one input (the observation), it has {inputs}"
            ));
        }
        let outputs = model.outputs.len();
        if !(1..=2).contains(&outputs) {
            return Err(format!(
                "{here}: the policy must have one output (the action) or two (action, mode), it has {outputs}"
            ));
        }
        let p = OnnxPolicy {
            path: path.to_path_buf(),
            model,
            obs_dim,
            act_dim,
            outputs,
            plans: Mutex::new(HashMap::new()),
        };
        p.act(&vec![0.0; obs_dim], 1)
            .map_err(|e| format!("{e} (on a zero observation)"))?;
        Ok(p)
    }

    /// Whether the model reports a mode per row.
    pub fn has_modes(&self) -> bool {
        self.outputs == 2
    }

    fn plan(&self, n: usize) -> Result<Plan, String> {
        let here = self.path.display();
        let mut plans = self
            .plans
            .lock()
            .map_err(|_| format!("{here}: a run panicked"))?;
        if let Some(p) = plans.get(&n) {
            return Ok(p.clone());
        }
        let od = self.obs_dim;
        let plan = guarded(|| {
            self.model
                .clone()
                .with_input_fact(0, f32::fact([n, od]).into())
                .and_then(|m| m.into_optimized())
                .and_then(|m| m.into_runnable())
        })
        .map_err(|e| {
            format!("{here}: the policy does not take observations of {n} x {od} float32: {e}")
        })?;
        plans.insert(n, plan.clone());
        Ok(plan)
    }

    fn run(&self, obs: &[f32], n: usize) -> Result<(Vec<[f64; 2]>, Vec<usize>), String> {
        let od = self.obs_dim;
        if n > MAX_BATCH {
            // in chunks of at most MAX_BATCH rows: the probe's bound holds
            let (mut acts, mut modes) = (Vec::with_capacity(n), Vec::with_capacity(n));
            for (i, rows) in obs.chunks(MAX_BATCH * od).enumerate() {
                let m = (n - i * MAX_BATCH).min(MAX_BATCH);
                let (a, k) = self.run(rows, m)?;
                acts.extend(a);
                modes.extend(k);
            }
            return Ok((acts, modes));
        }
        let here = self.path.display();
        let ad = self.act_dim;
        if n == 0 {
            return Ok((Vec::new(), Vec::new()));
        }
        let input = Tensor::from_shape(&[n, od], obs).map_err(|e| format!("{here}: {e}"))?;
        let plan = self.plan(n)?;
        let out = guarded(|| plan.run(tvec![input.into()]))
            .map_err(|e| format!("{here}: running the policy failed: {e}"))?;
        let dt = out[0].datum_type();
        if dt != f32::datum_type() && dt != f64::datum_type() {
            return Err(format!(
                "{here}: the action output is {dt:?}; the contract asks for float32 or float64"
            ));
        }
        let acts = out[0]
            .cast_to::<f64>()
            .map_err(|e| format!("{here}: the action output is not numeric: {e}"))?;
        if acts.shape() != [n, ad] {
            return Err(format!(
                "{here}: the policy returned actions of shape {:?} for {n} observations; expected [{n}, {ad}]",
                acts.shape()
            ));
        }
        let a: Vec<f64> = acts
            .to_plain_array_view::<f64>()
            .map_err(|e| format!("{here}: {e}"))?
            .iter()
            .copied()
            .collect();
        if a.iter().any(|x| !x.is_finite()) {
            return Err(format!("{here}: the policy returned a non-finite action"));
        }
        let actions = a.chunks(ad).map(|r| [r[0], r[1]]).collect();
        let modes = if self.outputs == 2 {
            modes_of(&out[1], n).map_err(|e| format!("{here}: {e}"))?
        } else {
            vec![0; n]
        };
        Ok((actions, modes))
    }
}

/// The mode output: `n` non-negative integers, as any numeric type.
fn modes_of(t: &Tensor, n: usize) -> Result<Vec<usize>, String> {
    let m = t
        .cast_to::<f64>()
        .map_err(|e| format!("the mode output is not numeric: {e}"))?;
    if m.len() != n {
        return Err(format!(
            "the policy returned {} modes for {n} observations (shape {:?})",
            m.len(),
            m.shape()
        ));
    }
    let m = m.to_plain_array_view::<f64>().map_err(|e| e.to_string())?;
    m.iter()
        .map(|&k| {
            if k >= 0.0 && k.fract() == 0.0 && k < 1e6 {
                Ok(k as usize)
            } else {
                Err(format!(
                    "the policy returned the mode {k}; modes are integers 0, 1, ..."
                ))
            }
        })
        .collect()
}

/// Runs a tract call with its panics caught (tract has `unimplemented!`
/// paths for some tensor encodings): a panic becomes an error, never a
/// crash of the falsifier.
fn guarded<T>(f: impl FnOnce() -> TractResult<T>) -> Result<T, String> {
    thread_local! {
        static QUIET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }
    // once: a panic hook that stays silent inside a guarded call on this
    // thread (the panic becomes the error below) and prints as before
    // everywhere else
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(|q| q.get()) {
                previous(info);
            }
        }));
    });
    QUIET.with(|q| q.set(true));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET.with(|q| q.set(false));
    match r {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(chain(&e)),
        Err(p) => Err(format!(
            "tract panicked: {}",
            p.downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| p.downcast_ref::<&str>().copied())
                .unwrap_or("(no message)")
        )),
    }
}

/// Checks the graph before tract builds anything from it: at most
/// [`MAX_NODES`] nodes (subgraphs included), no tensor data outside the
/// file, every tensor written in it (initializers, `Constant` values) and
/// every shape an op makes from constants of at most [`MAX_ELEMENTS`]
/// elements. A size computed from data other than constants and the
/// input's shape (`Shape`) is refused: it could not be bounded here.
pub fn static_checks(m: &tract_onnx::pb::ModelProto) -> Result<(), String> {
    use tract_onnx::pb::{GraphProto, TensorProto};
    let Some(g) = &m.graph else {
        return Err("the model has no graph".into());
    };
    fn volume(t: &TensorProto, what: &str) -> Result<u64, String> {
        if t.data_location == Some(tract_onnx::pb::tensor_proto::DataLocation::External as i32) {
            return Err(format!("{what} keeps its data in another file"));
        }
        crate::kernel::policy::onnx::elements(&t.dims, what)
    }
    /// The integer values of a small constant tensor.
    fn ints(t: &TensorProto) -> Option<Vec<i64>> {
        if !t.int64_data.is_empty() {
            return Some(t.int64_data.clone());
        }
        if !t.int32_data.is_empty() {
            return Some(t.int32_data.iter().map(|&v| v as i64).collect());
        }
        (t.data_type == tract_onnx::pb::tensor_proto::DataType::Int64 as i32
            && t.raw_data.len().is_multiple_of(8))
        .then(|| {
            t.raw_data
                .chunks(8)
                .map(|c| i64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
                .collect()
        })
    }
    fn product(v: &[i64]) -> Option<u64> {
        v.iter().try_fold(1u64, |acc, &d| {
            u64::try_from(d.max(1))
                .ok()
                .and_then(|d| acc.checked_mul(d))
        })
    }
    fn walk(g: &GraphProto, nodes: &mut usize) -> Result<(), String> {
        use std::collections::HashMap;
        let mut consts: HashMap<&str, &TensorProto> = HashMap::new();
        let mut shapes: std::collections::HashSet<&str> = Default::default();
        for t in &g.initializer {
            volume(t, &format!("initializer {:?}", t.name))?;
            consts.insert(t.name.as_str(), t);
        }
        for n in &g.node {
            *nodes += 1;
            if *nodes > MAX_NODES {
                return Err(format!("more than {MAX_NODES} nodes"));
            }
            let what = format!("node {:?} ({})", n.name, n.op_type);
            for a in &n.attribute {
                if let Some(t) = &a.t {
                    volume(t, &what)?;
                }
                for t in &a.tensors {
                    volume(t, &what)?;
                }
                if let Some(sub) = &a.g {
                    walk(sub, nodes)?;
                }
                for sub in &a.graphs {
                    walk(sub, nodes)?;
                }
            }
            if n.op_type == "Constant"
                && let (Some(out), Some(t)) = (
                    n.output.first(),
                    n.attribute.iter().find_map(|a| a.t.as_ref()),
                )
            {
                consts.insert(out.as_str(), t);
            }
            if n.op_type == "Shape"
                && let Some(out) = n.output.first()
            {
                shapes.insert(out.as_str());
            }
            // the input that sets the output's size
            let sized = match n.op_type.as_str() {
                "ConstantOfShape" => Some(0),
                "Expand" | "Tile" => Some(1),
                "Range" | "Resize" | "Upsample" | "OneHot" => None,
                _ => continue,
            };
            match sized {
                Some(i) => {
                    let Some(input) = n.input.get(i) else {
                        continue;
                    };
                    if shapes.contains(input.as_str()) {
                        // the shape of a tensor the model has: bounded by it
                        continue;
                    }
                    let v = consts
                        .get(input.as_str())
                        .and_then(|t| ints(t))
                        .ok_or_else(|| {
                            format!("{what} takes its size from computed data, which is refused: export the policy with constant shapes")
                        })?;
                    if product(&v).is_none_or(|p| p > MAX_ELEMENTS) {
                        return Err(format!(
                            "{what} makes a tensor of {v:?}, above {MAX_ELEMENTS} elements"
                        ));
                    }
                }
                None => {
                    return Err(format!(
                        "{what} computes a tensor size from data, which is refused: export the policy with constant shapes"
                    ));
                }
            }
        }
        Ok(())
    }
    let mut nodes = 0;
    walk(g, &mut nodes)
}

/// Loads the model and runs it on zero observations at batch 1 and
/// [`MAX_BATCH`]: what the CLI does in a child process with a memory and
/// time budget before it loads the model itself
/// (`topocert falsify --policy model.onnx`).
pub fn probe(path: &Path, obs_dim: usize, act_dim: usize) -> Result<(), String> {
    let p = OnnxPolicy::load(path, obs_dim, act_dim)?;
    p.run(&vec![0.0; obs_dim * MAX_BATCH], MAX_BATCH)
        .map(|_| ())
        .map_err(|e| format!("{e} (on {MAX_BATCH} zero observations)"))
}

/// A tract error with its causes, on one line.
fn chain(e: &TractError) -> String {
    e.chain()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(": ")
}

impl Controller for OnnxPolicy {
    fn act(&self, obs: &[f32], n: usize) -> Result<(Vec<[f64; 2]>, Vec<usize>), TrainError> {
        self.run(obs, n).map_err(TrainError::Policy)
    }
}

/// What [`tanh_kernel_errors`] measured for one kernel in one mode.
#[derive(Debug, Clone)]
pub struct TanhScan {
    pub kernel: String,
    pub flush: bool,
    /// The worst `(e - abs).max(0) / |tanh x|`, `e = |kernel(x) - tanh(x)|`
    /// (libm's f64 tanh), and the `x` where it occurs.
    pub worst: f64,
    pub at: f32,
    /// Every result lay in [-1, 1].
    pub inside: bool,
    pub seconds: f64,
}

/// Every `step`-th f32 bit pattern, both signs, through each of tract's
/// f32 tanh kernels this CPU runs, with flush-to-zero off and on: the
/// measurement behind `kernel::policy::onnx::TANH_REL` (with `abs` its
/// `TANH_ABS`).
pub fn tanh_kernel_errors(step: u32, abs: f64) -> Vec<TanhScan> {
    use tract_linalg::element_wise::ElementWise;
    use tract_onnx::prelude::tract_linalg;
    let isa = tract_linalg::isa::native();
    let mut out = Vec::new();
    for r in tract_linalg::routines::declared() {
        if !(r.name().contains("tanh_f32") && r.runnable_on(&isa)) {
            continue;
        }
        let tract_linalg::routines::RoutineFactory::F32(make) = r.factory else {
            continue;
        };
        let k: Box<dyn ElementWise<f32>> = make();
        for flush in [false, true] {
            let _mode = crate::fpu::Flush::here(flush);
            let t0 = std::time::Instant::now();
            let (mut worst, mut at, mut inside) = (0f64, 0f32, true);
            let (mut buf, mut xs): (Vec<f32>, Vec<f32>) = (Vec::new(), Vec::new());
            let end = f32::INFINITY.to_bits();
            for sign in [1f32, -1.0] {
                let mut bits = 0u32;
                while bits < end {
                    buf.clear();
                    xs.clear();
                    while bits < end && buf.len() < (1 << 20) {
                        let x = sign * f32::from_bits(bits);
                        buf.push(x);
                        xs.push(x);
                        bits = bits.saturating_add(step.max(1));
                    }
                    if k.run(&mut buf).is_err() {
                        inside = false;
                        break;
                    }
                    for (x, y) in xs.iter().zip(&buf) {
                        let t = (*x as f64).tanh();
                        let e = (*y as f64 - t).abs();
                        let rel = (e - abs).max(0.0) / t.abs().max(1e-300);
                        if rel > worst {
                            worst = rel;
                            at = *x;
                        }
                        inside &= y.abs() <= 1.0;
                    }
                }
            }
            out.push(TanhScan {
                kernel: r.name().to_string(),
                flush,
                worst,
                at,
                inside,
                seconds: t0.elapsed().as_secs_f64(),
            });
        }
    }
    out
}
