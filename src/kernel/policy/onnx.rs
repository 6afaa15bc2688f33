//! An MLP exported to ONNX (`torch.onnx.export` of a `Linear`/`ReLU`/`Tanh`
//! stack, a Stable-Baselines3 actor) as `prove` and `check` read it: the
//! file decoded with prost into the few ONNX messages it needs (no tract),
//! the chain of nodes from the observation to the first output (the
//! action) compiled into dense layers and element-wise ops, and a bound of
//! the f32 values tract computes for inputs given as affine forms
//! (THEOREMS.md §8, "ONNX policies").
//!
//! What is read: Gemm (`transA = 0`, `alpha = beta = 1`), MatMul with a
//! constant right side (and an Add of a constant right after it, one dense
//! layer with a bias), Add of a constant, Relu, Tanh, Clip, Identity and
//! Flatten (axis 1), in one chain: every node on the action's path takes
//! one value computed from the observation, the rest constants. Anything
//! else on that path is refused with its name. Nodes off the path (a
//! second output, the mode) are not read: the action alone drives the
//! simulator.
//!
//! The f32 semantics: a dense layer is bounded as [`super::net`]'s
//! (`gamma_{n+1} (sum |w||x| + |b|)` in any summation order, fused bias or
//! not, plus the flush of results to zero); Add one f32 rounding; Relu and
//! Clip are exact in f32 (plus `2^-126` for a subnormal input that
//! denormals-are-zero reads as 0); tract's f32 tanh kernels are within
//! [`TANH_REL`] `|tanh x|` + [`TANH_ABS`] of the exact tanh.

use super::affine::{self, Af, U32, U64, up};
use super::net::Layer;
use std::collections::HashMap;

/// Largest ONNX file read (`falsify` has the same cap).
pub const MAX_BYTES: u64 = 64 << 20;
/// Most nodes in the graph.
pub const MAX_NODES: usize = 10_000;
/// Most elements of one tensor (16 M).
pub const MAX_ELEMENTS: u64 = 1 << 24;
/// `|tract_tanh(x) - tanh(x)| <= TANH_REL |tanh(x)| + TANH_ABS` for every
/// f32 `x`, for each of tract 0.23.10's f32 tanh kernels (generic, AVX,
/// FMA, AVX-512). Measured on every f32 (`benches/tanh_kernels.rs`, all
/// 2^32 bit patterns, flush-to-zero off and on): the worst relative error
/// is 7.2e-7 (the FMA kernel at its clamp, where it returns `1 - 6e-7`);
/// the bound doubles it and more. The absolute term covers results near
/// zero that a kernel flushes.
pub const TANH_REL: f64 = 2e-6;
pub const TANH_ABS: f64 = 1e-30;
/// The gate rule certificates name for an ONNX policy: its first output is
/// the action (a mode output only labels it).
pub const RULE: &str = "onnx-action";

/// The smallest normal f32: a result below it may be flushed to zero.
const MIN_NORMAL32: f64 = f32::MIN_POSITIVE as f64;

/// The ONNX messages `prove` reads (onnx.proto's field numbers); every
/// other field is skipped by the decoder, unread.
mod pb {
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Model {
        #[prost(message, optional, tag = "7")]
        pub graph: Option<Graph>,
        #[prost(message, repeated, tag = "8")]
        pub opset_import: Vec<OpsetId>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct OpsetId {
        #[prost(string, tag = "1")]
        pub domain: String,
        #[prost(int64, tag = "2")]
        pub version: i64,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Graph {
        #[prost(message, repeated, tag = "1")]
        pub node: Vec<Node>,
        #[prost(message, repeated, tag = "5")]
        pub initializer: Vec<Tensor>,
        #[prost(message, repeated, tag = "11")]
        pub input: Vec<ValueInfo>,
        #[prost(message, repeated, tag = "12")]
        pub output: Vec<ValueInfo>,
        #[prost(message, repeated, tag = "15")]
        pub sparse_initializer: Vec<SparseTensor>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Node {
        #[prost(string, repeated, tag = "1")]
        pub input: Vec<String>,
        #[prost(string, repeated, tag = "2")]
        pub output: Vec<String>,
        #[prost(string, tag = "3")]
        pub name: String,
        #[prost(string, tag = "4")]
        pub op_type: String,
        #[prost(message, repeated, tag = "5")]
        pub attribute: Vec<Attribute>,
        #[prost(string, tag = "7")]
        pub domain: String,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Attribute {
        #[prost(string, tag = "1")]
        pub name: String,
        #[prost(float, optional, tag = "2")]
        pub f: Option<f32>,
        #[prost(int64, optional, tag = "3")]
        pub i: Option<i64>,
        #[prost(message, optional, tag = "5")]
        pub t: Option<Tensor>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Tensor {
        #[prost(int64, repeated, tag = "1")]
        pub dims: Vec<i64>,
        #[prost(int32, tag = "2")]
        pub data_type: i32,
        #[prost(message, optional, tag = "3")]
        pub segment: Option<Segment>,
        #[prost(float, repeated, tag = "4")]
        pub float_data: Vec<f32>,
        #[prost(string, tag = "8")]
        pub name: String,
        #[prost(bytes = "vec", tag = "9")]
        pub raw_data: Vec<u8>,
        #[prost(message, repeated, tag = "13")]
        pub external_data: Vec<Entry>,
        #[prost(int32, optional, tag = "14")]
        pub data_location: Option<i32>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Segment {
        #[prost(int64, tag = "1")]
        pub begin: i64,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Entry {
        #[prost(string, tag = "1")]
        pub key: String,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct SparseTensor {
        #[prost(int64, repeated, tag = "3")]
        pub dims: Vec<i64>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ValueInfo {
        #[prost(string, tag = "1")]
        pub name: String,
        #[prost(message, optional, tag = "2")]
        pub r#type: Option<Type>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Type {
        #[prost(message, optional, tag = "1")]
        pub tensor_type: Option<TensorType>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorType {
        #[prost(int32, tag = "1")]
        pub elem_type: i32,
        #[prost(message, optional, tag = "2")]
        pub shape: Option<Shape>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Shape {
        #[prost(message, repeated, tag = "1")]
        pub dim: Vec<Dim>,
    }
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Dim {
        #[prost(int64, optional, tag = "1")]
        pub dim_value: Option<i64>,
        #[prost(string, optional, tag = "2")]
        pub dim_param: Option<String>,
    }
}

/// ONNX's FLOAT element type.
const FLOAT: i32 = 1;
/// The default domain's opsets read: from 11 (Clip takes its bounds as
/// inputs) to 25; the ops read have kept their semantics through them.
const OPSETS: std::ops::RangeInclusive<i64> = 11..=25;

/// One step of the chain.
#[derive(Debug, Clone)]
enum Op {
    Dense(Layer),
    AddConst(Vec<f64>),
    Relu,
    Tanh,
    /// `min(max(x, lo), hi)`, either end may be infinite.
    Clip(f64, f64),
}

/// An ONNX MLP as the bound reads it.
#[derive(Debug, Clone)]
pub struct OnnxNet {
    ops: Vec<Op>,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// The ops on the action's path, as `Gemm, Tanh, ...` (for messages).
    pub summary: String,
}

/// A constant of the graph: its dims and f32 values.
struct Const {
    dims: Vec<i64>,
    v: Vec<f32>,
}

/// The number of elements of a tensor of these dims, refused above
/// [`MAX_ELEMENTS`] or for a negative dim (`falsify`'s static checks use it
/// too).
pub fn elements(dims: &[i64], what: &str) -> Result<u64, String> {
    dims.iter().try_fold(1u64, |acc, &d| {
        u64::try_from(d)
            .ok()
            .and_then(|d| acc.checked_mul(d))
            .filter(|v| *v <= MAX_ELEMENTS)
            .ok_or_else(|| format!("{what} has dims {dims:?}, above {MAX_ELEMENTS} elements"))
    })
}

fn constant(t: &pb::Tensor, what: &str) -> Result<Const, String> {
    if t.data_location == Some(1) || !t.external_data.is_empty() {
        return Err(format!("{what} keeps its data in another file"));
    }
    if t.segment.is_some() {
        return Err(format!("{what} is a segment of a tensor"));
    }
    let n = elements(&t.dims, what)? as usize;
    if t.data_type != FLOAT {
        return Err(format!(
            "{what} has element type {} (ONNX's FLOAT is 1); prove reads float32 networks",
            t.data_type
        ));
    }
    let v: Vec<f32> = match (t.raw_data.is_empty(), t.float_data.is_empty()) {
        (false, false) => {
            return Err(format!(
                "{what} holds both raw_data and float_data: which one a runtime reads is ambiguous"
            ));
        }
        (false, true) => {
            if t.raw_data.len() != 4 * n {
                return Err(format!(
                    "{what} has {} bytes of raw_data for {n} float32 values",
                    t.raw_data.len()
                ));
            }
            t.raw_data
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect()
        }
        (true, _) => {
            if t.float_data.len() != n {
                return Err(format!(
                    "{what} has {} float_data values for dims {:?}",
                    t.float_data.len(),
                    t.dims
                ));
            }
            t.float_data.clone()
        }
    };
    if v.iter().any(|x| !x.is_finite()) {
        return Err(format!("{what} holds a value that is not finite"));
    }
    Ok(Const {
        dims: t.dims.clone(),
        v,
    })
}

/// A concrete dimension of a value's declared shape.
fn dims_of(v: &pb::ValueInfo) -> Option<(i32, Vec<Option<i64>>)> {
    let t = v.r#type.as_ref()?.tensor_type.as_ref()?;
    let dims = t
        .shape
        .as_ref()
        .map(|s| s.dim.iter().map(|d| d.dim_value).collect())
        .unwrap_or_default();
    Some((t.elem_type, dims))
}

impl OnnxNet {
    /// Reads an ONNX file's bytes. Every refusal names what is wrong.
    pub fn from_bytes(bytes: &[u8]) -> Result<OnnxNet, String> {
        use prost::Message;
        if bytes.len() as u64 > MAX_BYTES {
            return Err(format!("the model is above {MAX_BYTES} bytes"));
        }
        let m = pb::Model::decode(bytes).map_err(|e| format!("not a readable ONNX model: {e}"))?;
        let opsets: Vec<i64> = m
            .opset_import
            .iter()
            .filter(|o| o.domain.is_empty() || o.domain == "ai.onnx")
            .map(|o| o.version)
            .collect();
        match opsets.as_slice() {
            [v] if OPSETS.contains(v) => {}
            [v] => {
                return Err(format!(
                    "the model imports opset {v}; prove reads opsets {} to {}",
                    OPSETS.start(),
                    OPSETS.end()
                ));
            }
            _ => {
                return Err(format!(
                    "the model imports the default opset {} times; prove reads one",
                    opsets.len()
                ));
            }
        }
        let g = m.graph.ok_or("the model has no graph")?;
        if g.node.len() > MAX_NODES {
            return Err(format!("more than {MAX_NODES} nodes"));
        }
        if !g.sparse_initializer.is_empty() {
            return Err("the model has sparse initializers, which prove does not read".into());
        }
        // constants: initializers and Constant nodes
        let mut consts: HashMap<&str, &pb::Tensor> = HashMap::new();
        for t in &g.initializer {
            if t.name.is_empty() {
                return Err("an initializer has no name".into());
            }
            if consts.insert(t.name.as_str(), t).is_some() {
                return Err(format!("the initializer {:?} is given twice", t.name));
            }
        }
        let mut producer: HashMap<&str, usize> = HashMap::new();
        for (i, n) in g.node.iter().enumerate() {
            for o in &n.output {
                if o.is_empty() {
                    continue;
                }
                if producer.insert(o.as_str(), i).is_some() || consts.contains_key(o.as_str()) {
                    return Err(format!("the value {o:?} is defined twice"));
                }
            }
            if n.op_type == "Constant" && n.domain.is_empty() {
                let t = n
                    .attribute
                    .iter()
                    .find(|a| a.name == "value")
                    .and_then(|a| a.t.as_ref())
                    .ok_or_else(|| format!("Constant node {:?} has no tensor value", n.name))?;
                match n.output.first().map(String::as_str) {
                    Some("") | None => {
                        return Err(format!("Constant node {:?} has no output name", n.name));
                    }
                    Some(o) => {
                        consts.insert(o, t);
                    }
                }
            }
        }
        if let Some(v) = g
            .input
            .iter()
            .find(|v| g.initializer.iter().any(|t| t.name == v.name))
        {
            return Err(format!(
                "{:?} is an initializer and a graph input, which a runtime may override: export without it among the inputs",
                v.name
            ));
        }
        let [obs] = g.input.as_slice() else {
            return Err(format!(
                "the policy must have exactly one input (the observation), it has {}",
                g.input.len()
            ));
        };
        if producer.contains_key(obs.name.as_str()) || consts.contains_key(obs.name.as_str()) {
            return Err(format!(
                "the input {:?} is also computed in the graph",
                obs.name
            ));
        }
        let declared_obs = match dims_of(obs) {
            Some((FLOAT, d)) if d.len() == 2 => d[1],
            Some((FLOAT, d)) => {
                return Err(format!(
                    "the observation input has rank {}; the contract is n x obs_dim",
                    d.len()
                ));
            }
            Some((t, _)) => {
                return Err(format!(
                    "the observation input has element type {t}; the contract is float32 (1)"
                ));
            }
            None => return Err("the observation input has no tensor type".into()),
        };
        let Some(out) = g.output.first() else {
            return Err("the model has no output".into());
        };
        if g.output.len() > 2 {
            return Err(format!(
                "the policy must have one output (the action) or two (action, mode), it has {}",
                g.output.len()
            ));
        }
        match dims_of(out) {
            Some((FLOAT, _)) => {}
            Some((t, _)) => {
                return Err(format!(
                    "the action output has element type {t}; prove bounds float32 actions (ONNX's FLOAT, 1)"
                ));
            }
            None => return Err("the action output has no tensor type".into()),
        }
        // the chain, from the action back to the observation
        let is_const = |s: &str| consts.contains_key(s);
        let mut chain: Vec<&pb::Node> = Vec::new();
        let mut cur = out.name.as_str();
        while cur != obs.name {
            if chain.len() > MAX_NODES {
                return Err("the action's path has a cycle".into());
            }
            if is_const(cur) {
                return Err(format!(
                    "the action does not depend on the observation ({cur:?} is a constant)"
                ));
            }
            let Some(&i) = producer.get(cur) else {
                return Err(format!("nothing in the graph computes {cur:?}"));
            };
            let n = &g.node[i];
            let vars: Vec<&str> = n
                .input
                .iter()
                .map(String::as_str)
                .filter(|s| !s.is_empty() && !is_const(s))
                .collect();
            if vars.is_empty() {
                return Err(format!(
                    "the action does not depend on the observation (node {:?}, {}, takes constants only)",
                    n.name, n.op_type
                ));
            }
            let [v] = vars.as_slice() else {
                return Err(format!(
                    "node {:?} ({}) takes {} computed values; prove reads a chain (an MLP) where every node takes one",
                    n.name,
                    n.op_type,
                    vars.len()
                ));
            };
            if n.output.first().map(String::as_str) != Some(cur) {
                return Err(format!(
                    "node {:?} ({}) gives the action's path as its second output",
                    n.name, n.op_type
                ));
            }
            chain.push(n);
            cur = v;
        }
        chain.reverse();
        let get = |name: &str, what: &str| -> Result<Const, String> {
            let t = consts
                .get(name)
                .ok_or_else(|| format!("{what}: {name:?} is not a constant"))?;
            constant(t, &format!("{what} ({name:?})"))
        };
        // an attribute by name, once, of the type it is read as
        let attr = |n: &pb::Node, key: &str| -> Result<Option<pb::Attribute>, String> {
            let mut it = n.attribute.iter().filter(|a| a.name == key);
            let a = it.next().cloned();
            if it.next().is_some() {
                return Err(format!("node {:?} has the attribute {key} twice", n.name));
            }
            Ok(a)
        };
        let float_attr = |n: &pb::Node, key: &str| -> Result<Option<f32>, String> {
            match attr(n, key)? {
                None => Ok(None),
                Some(a) if a.f.is_some() && a.i.is_none() && a.t.is_none() => Ok(a.f),
                Some(_) => Err(format!(
                    "node {:?}: its attribute {key} is not a float",
                    n.name
                )),
            }
        };
        let int_attr = |n: &pb::Node, key: &str| -> Result<Option<i64>, String> {
            match attr(n, key)? {
                None => Ok(None),
                Some(a) if a.i.is_some() && a.f.is_none() && a.t.is_none() => Ok(a.i),
                Some(_) => Err(format!(
                    "node {:?}: its attribute {key} is not an integer",
                    n.name
                )),
            }
        };
        let mut ops: Vec<Op> = Vec::new();
        let mut names: Vec<&str> = Vec::new();
        let mut width: Option<usize> = declared_obs.and_then(|d| usize::try_from(d).ok());
        let obs_dim = width;
        let mut k = 0;
        while k < chain.len() {
            let n = chain[k];
            let what = format!("node {:?} ({})", n.name, n.op_type);
            if !(n.domain.is_empty() || n.domain == "ai.onnx") {
                return Err(format!("{what} is of the domain {:?}", n.domain));
            }
            // the inputs as tract wires them: empty names dropped before the
            // slots are counted, except for Clip, whose optional inputs are
            // positional (tract-onnx's model.rs and clip.rs)
            let ins: Vec<&str> = if n.op_type == "Clip" {
                n.input.iter().map(String::as_str).collect()
            } else {
                n.input
                    .iter()
                    .map(String::as_str)
                    .filter(|x| !x.is_empty())
                    .collect()
            };
            let arity = match n.op_type.as_str() {
                "Gemm" => 2..=3,
                "MatMul" | "Add" => 2..=2,
                "Clip" => 1..=3,
                _ => 1..=1,
            };
            if !arity.contains(&ins.len()) {
                return Err(format!(
                    "{what} takes {} inputs; prove reads {} to {}",
                    ins.len(),
                    arity.start(),
                    arity.end()
                ));
            }
            let first_is_var = ins.first().is_some_and(|s| !is_const(s));
            let dense = |w: &Const, b: Option<&Const>, trans: bool, width: Option<usize>| {
                // w: [inp, out] (or [out, inp] with trans)
                let [d0, d1] = w.dims[..] else {
                    return Err(format!("{what}: the weight has rank {}", w.dims.len()));
                };
                let (inp, outd) = if trans { (d1, d0) } else { (d0, d1) };
                let (inp, outd) = (inp as usize, outd as usize);
                if inp == 0 || outd == 0 {
                    return Err(format!("{what}: an empty weight"));
                }
                if let Some(wd) = width
                    && wd != inp
                {
                    return Err(format!(
                        "{what} takes {inp} numbers, but its input has {wd}"
                    ));
                }
                // row-major [out][inp]
                let mut rows = vec![0f32; inp * outd];
                for i in 0..outd {
                    for j in 0..inp {
                        rows[i * inp + j] = if trans {
                            w.v[i * inp + j]
                        } else {
                            w.v[j * outd + i]
                        };
                    }
                }
                let bias = match b {
                    None => vec![0f32; outd],
                    Some(b) => broadcast(b, outd).ok_or_else(|| {
                        format!("{what}: a bias of dims {:?} for {outd} outputs", b.dims)
                    })?,
                };
                Ok((Layer::new(&rows, &bias, inp, outd, (1.0, 1.0)), outd))
            };
            match n.op_type.as_str() {
                "Gemm" => {
                    let ta = int_attr(n, "transA")?.unwrap_or(0);
                    let tb = int_attr(n, "transB")?.unwrap_or(0);
                    let alpha = float_attr(n, "alpha")?.unwrap_or(1.0);
                    let beta = float_attr(n, "beta")?.unwrap_or(1.0);
                    if ta != 0 || !(tb == 0 || tb == 1) || alpha != 1.0 || beta != 1.0 {
                        return Err(format!(
                            "{what}: prove reads Gemm with transA = 0, transB 0 or 1 and alpha = beta = 1 (torch.nn.Linear's), not transA {ta}, transB {tb}, alpha {alpha}, beta {beta}"
                        ));
                    }
                    if !first_is_var {
                        return Err(format!("{what}: the computed value must be Gemm's A"));
                    }
                    let w = get(ins[1], &what)?;
                    let b = match ins.get(2) {
                        Some(c) => Some(get(c, &what)?),
                        None => None,
                    };
                    let (l, o) = dense(&w, b.as_ref(), tb == 1, width)?;
                    ops.push(Op::Dense(l));
                    width = Some(o);
                }
                "MatMul" => {
                    if !first_is_var {
                        return Err(format!(
                            "{what}: prove reads MatMul of the computed value by a constant matrix"
                        ));
                    }
                    let w = get(ins[1], &what)?;
                    // an Add of a constant right after it is the layer's bias
                    // (two inputs, as tract wires them)
                    let bias = match chain.get(k + 1) {
                        Some(a)
                            if a.op_type == "Add"
                                && a.domain.is_empty()
                                && a.input.iter().filter(|x| !x.is_empty()).count() == 2 =>
                        {
                            let c = a.input.iter().find(|s| !s.is_empty() && is_const(s));
                            match c {
                                Some(c) => Some(get(c, &format!("node {:?} (Add)", a.name))?),
                                None => None,
                            }
                        }
                        _ => None,
                    };
                    let (l, o) = dense(&w, bias.as_ref(), false, width)?;
                    ops.push(Op::Dense(l));
                    width = Some(o);
                    if bias.is_some() {
                        names.push("MatMul+Add");
                        k += 2;
                        continue;
                    }
                }
                "Add" => {
                    let c = ins
                        .iter()
                        .find(|s| is_const(s))
                        .ok_or_else(|| format!("{what} adds no constant"))?;
                    let c = get(c, &what)?;
                    let wd = width.ok_or_else(|| {
                        format!("{what}: the width before the first dense layer is not declared")
                    })?;
                    let b = broadcast(&c, wd).ok_or_else(|| {
                        format!("{what}: a constant of dims {:?} for {wd} numbers", c.dims)
                    })?;
                    ops.push(Op::AddConst(b.iter().map(|&x| x as f64).collect()));
                }
                "Relu" => ops.push(Op::Relu),
                "Tanh" => ops.push(Op::Tanh),
                "Identity" => {}
                "Flatten" => {
                    let axis = int_attr(n, "axis")?.unwrap_or(1);
                    if axis != 1 {
                        return Err(format!(
                            "{what}: axis {axis}; prove reads Flatten of axis 1"
                        ));
                    }
                }
                "Clip" => {
                    if !n.attribute.is_empty() {
                        return Err(format!(
                            "{what} has attributes; from opset 11 Clip takes its bounds as inputs"
                        ));
                    }
                    let bound = |i: usize, key: &str, inf: f64| -> Result<f64, String> {
                        match ins.get(i).filter(|s| !s.is_empty()) {
                            Some(s) => {
                                let c = get(s, &what)?;
                                match c.v[..] {
                                    // a subnormal bound reads as 0 under
                                    // denormals-are-zero
                                    [x] if x != 0.0 && x.abs() < f32::MIN_POSITIVE => {
                                        Err(format!("{what}: its {key} {x:e} is subnormal"))
                                    }
                                    [x] => Ok(x as f64),
                                    _ => Err(format!("{what}: its {key} is not one number")),
                                }
                            }
                            None => Ok(inf),
                        }
                    };
                    let lo = bound(1, "min", f64::NEG_INFINITY)?;
                    let hi = bound(2, "max", f64::INFINITY)?;
                    if lo.is_nan() || hi.is_nan() || lo > hi {
                        return Err(format!("{what}: min {lo} is above max {hi}"));
                    }
                    ops.push(Op::Clip(lo, hi));
                }
                other => {
                    return Err(format!(
                        "{what} is on the action's path; prove reads MLPs of Gemm, MatMul, Add, Relu, Tanh, Clip, Identity and Flatten, not {other}"
                    ));
                }
            }
            names.push(n.op_type.as_str());
            k += 1;
        }
        let first_dense = ops.iter().find_map(|o| match o {
            Op::Dense(l) => Some(l.inp),
            _ => None,
        });
        let obs_dim = match (obs_dim, first_dense) {
            (Some(d), _) => d,
            (None, Some(d)) if matches!(ops.first(), Some(Op::Dense(_))) => d,
            _ => {
                return Err(
                    "the observation's width is neither declared nor set by a first dense layer"
                        .into(),
                );
            }
        };
        let act_dim = width.unwrap_or(obs_dim);
        if let Some((_, d)) = dims_of(out)
            && let Some(Some(a)) = d.get(1)
            && *a as usize != act_dim
        {
            return Err(format!(
                "the action output is declared {a} wide, but the network computes {act_dim}"
            ));
        }
        Ok(OnnxNet {
            ops,
            obs_dim,
            act_dim,
            summary: names.join(", "),
        })
    }

    /// The f32 action output for inputs that enclose the f32 observation.
    pub fn eval<const N: usize>(&self, obs: &[Af<N>]) -> Vec<Af<N>> {
        let mut h = obs.to_vec();
        for op in &self.ops {
            h = match op {
                Op::Dense(l) => l.dense(&h),
                Op::AddConst(b) => h
                    .iter()
                    .zip(b)
                    .map(|(x, &b)| {
                        // one rounding, and a subnormal operand read as 0
                        // (tract's kernels run with denormals-are-zero)
                        let y = affine::lin(&[(1.0, *x)], b);
                        y.widen(U32 * y.mag() + 2.0 * MIN_NORMAL32)
                    })
                    .collect(),
                Op::Relu => h
                    .iter()
                    .map(|x| piecewise_linear(x, 0.0, f64::INFINITY))
                    .collect(),
                Op::Clip(lo, hi) => h.iter().map(|x| piecewise_linear(x, *lo, *hi)).collect(),
                Op::Tanh => h
                    .iter()
                    .map(|x| {
                        let t = super::net::tanh64(x);
                        t.widen(TANH_REL * t.mag() + TANH_ABS)
                    })
                    .collect(),
            };
        }
        h
    }
}

/// A bias or added constant of dims `[]`, `[1]`, `[n]` or `[1, n]` as `n`
/// numbers (ONNX's broadcast onto the last axis).
fn broadcast(c: &Const, n: usize) -> Option<Vec<f32>> {
    match (c.dims.as_slice(), c.v.len()) {
        ([] | [1] | [1, 1], 1) => Some(vec![c.v[0]; n]),
        ([m] | [1, m], len) if *m as usize == n && len == n => Some(c.v.clone()),
        _ => None,
    }
}

/// `clip(x) = min(max(x, lo), hi)` (Relu is `lo = 0`, `hi = inf`), exact
/// in f32, on values enclosed by `a`. Where the range lies within one
/// linear piece the result is `a` or a constant; otherwise `clip(x) =
/// lambda x + g(x)` with `lambda` the secant's slope, and `g`, piecewise
/// linear, has its range at the ends and the breaks `lo`, `hi` inside.
pub fn piecewise_linear<const N: usize>(a: &Af<N>, lo: f64, hi: f64) -> Af<N> {
    let (l, h) = a.range();
    if !(l.is_finite() && h.is_finite()) {
        return Af::interval(f64::NEG_INFINITY, f64::INFINITY);
    }
    if l >= lo && h <= hi {
        return *a;
    }
    if h <= lo {
        return Af::exact(lo);
    }
    if l >= hi {
        return Af::exact(hi);
    }
    let f = |x: f64| x.max(lo).min(hi);
    let lambda = (f(h) - f(l)) / (h - l);
    let (mut gmin, mut gmax) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in [l, h, lo, hi] {
        if !(l <= x && x <= h) {
            continue;
        }
        let fx = f(x);
        let lx = lambda * x;
        let g = fx - lx;
        // the roundings of lambda x and of the difference
        let e = 4.0 * U64 * (fx.abs() + lx.abs()) + 1e-300;
        gmin = gmin.min(g - e);
        gmax = gmax.max(g + e);
    }
    let mid = 0.5 * gmin + 0.5 * gmax;
    let half = up(up(gmax - mid).max(up(mid - gmin)));
    affine::lin(&[(lambda, *a)], mid).widen(half)
}

#[cfg(test)]
mod tests {
    use super::*;
    type A = Af<{ super::affine::NS_POINT }>;

    /// Clip and Relu hold the exact value of every point the form holds.
    #[test]
    fn the_piecewise_linear_relaxation_holds_every_value() {
        for (c, g, r, lo, hi) in [
            (0.0, 1.0, 0.1, 0.0, f64::INFINITY),
            (0.5, 2.0, 0.0, -1.0, 1.0),
            (-3.0, 0.5, 0.0, -1.0, 1.0),
            (2.0, 0.5, 0.0, 0.0, f64::INFINITY),
            (0.9, 0.2, 0.05, -1.0, 1.0),
        ] {
            let a = A::on_start(c, g, r);
            let y = piecewise_linear(&a, lo, hi);
            for i in 0..=400 {
                let e = -1.0 + i as f64 / 200.0;
                for d in [-r, 0.0, r] {
                    let x = c + g * e + d;
                    let want = x.max(lo).min(hi);
                    assert!(
                        (want - y.at(e)).abs()
                            <= y.r + y.g[1..].iter().map(|v| v.abs()).sum::<f64>(),
                        "x {x}: {want} vs {y:?}"
                    );
                }
            }
        }
        // within one piece: the form itself, or the constant
        let a = A::on_start(0.2, 0.1, 0.0);
        assert_eq!(piecewise_linear(&a, -1.0, 1.0), a);
        assert_eq!(
            piecewise_linear(&A::on_start(3.0, 0.5, 0.0), -1.0, 1.0),
            A::exact(1.0)
        );
        assert_eq!(
            piecewise_linear(&A::on_start(-3.0, 0.5, 0.0), 0.0, f64::INFINITY),
            A::exact(0.0)
        );
        // the triangle relaxation of relu on [-1, 1]: slope 1/2, width 1/2
        let r = piecewise_linear(&A::on_start(0.0, 1.0, 0.0), 0.0, f64::INFINITY);
        assert!(
            (r.g[0] - 0.5).abs() < 1e-12 && (r.c - 0.25).abs() < 1e-12 && (r.r - 0.25).abs() < 1e-9,
            "{r:?}"
        );
    }
}
