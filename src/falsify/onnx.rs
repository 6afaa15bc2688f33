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

/// Largest ONNX file read (a policy network is kilobytes to megabytes).
const MAX_BYTES: u64 = 512 << 20;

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
        let model = tract_onnx::onnx()
            .model_for_read(&mut bytes.as_slice())
            .map_err(|e| format!("{here}: not a readable ONNX model: {}", chain(&e)))?;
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
        let plan = self
            .model
            .clone()
            .with_input_fact(0, f32::fact([n, od]).into())
            .and_then(|m| m.into_optimized())
            .and_then(|m| m.into_runnable())
            .map_err(|e| {
                format!(
                    "{here}: the policy does not take observations of {n} x {od} float32: {}",
                    chain(&e)
                )
            })?;
        plans.insert(n, plan.clone());
        Ok(plan)
    }

    fn run(&self, obs: &[f32], n: usize) -> Result<(Vec<[f64; 2]>, Vec<usize>), String> {
        let here = self.path.display();
        let (od, ad) = (self.obs_dim, self.act_dim);
        if n == 0 {
            return Ok((Vec::new(), Vec::new()));
        }
        let input = Tensor::from_shape(&[n, od], obs).map_err(|e| format!("{here}: {e}"))?;
        let out = self
            .plan(n)?
            .run(tvec![input.into()])
            .map_err(|e| format!("{here}: running the policy failed: {}", chain(&e)))?;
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
