//! `prove` on ONNX policies (feature "onnx"): a PyTorch export
//! (`tests/data/pillar-point-mlp.onnx`, a tanh MLP cloned from the analytic
//! lane controller) proven where it is safe and failing where tract's
//! rollouts fail; its certificate and each way it can lie; the bound of a
//! point against tract's action; tract's rollouts inside pieces against
//! their tubes; a ReLU network of a saturated linear feedback whose reach
//! sets have closed forms with the clamp active and inactive; and the
//! graphs the bound does not read, refused with their reason.
#![cfg(feature = "onnx")]

mod common;
use common::{Tamper, assert_tampering_caught, root, topocert, topocert_in};
use prost::Message;
use std::path::Path;
use topocert::falsify::onnx::OnnxPolicy;
use topocert::kernel::policy::affine::{Af, NS_POINT};
use topocert::kernel::policy::{Loop, OnnxNet, Policy};
use topocert::rl::rollouts;
use topocert::rl::train::Controller;
use tract_onnx::pb::tensor_proto::DataType;
use tract_onnx::pb::*;

const SPEC: &str = "specs/pillar-point.toml";
const MODEL: &str = "tests/data/pillar-point-mlp.onnx";

fn problem() -> topocert::spec::Problem {
    topocert::spec::load(&root().join(SPEC), &Default::default()).expect("spec")
}

fn onnx_policy(bytes: &[u8]) -> Policy {
    Policy::Onnx(OnnxNet::from_bytes(bytes).expect("an ONNX MLP"))
}

fn sim() -> topocert::sim::Sim {
    topocert::sim::Sim::from_problem(&problem()).expect("sim")
}

#[test]
fn the_pytorch_mlp_is_proven_where_safe_and_fails_where_tract_fails() {
    let dir = tempfile::tempdir().expect("tmp");
    let cert = dir.path().join("mlp.cert.json");
    let r = topocert(&[
        "prove",
        SPEC,
        "--policy",
        MODEL,
        "--cert",
        cert.to_str().expect("utf8"),
        "--json",
        "-",
    ]);
    // a continuous policy on a class-disjoint spec: it fails somewhere
    assert_eq!(r.code, 1, "{}{}", r.stdout, r.stderr);
    let doc: serde_json::Value =
        serde_json::from_str(&r.stdout).expect("stdout is one JSON document");
    let fraction = doc["fraction"].as_f64().expect("fraction");
    assert!(fraction > 0.99 && fraction < 1.0, "{fraction}");
    let pieces = doc["pieces"].as_array().expect("pieces");
    let failing: Vec<[f64; 2]> = pieces
        .iter()
        .filter(|p| p["status"] == "fails")
        .map(|p| serde_json::from_value(p["start"].clone()).expect("a start"))
        .collect();
    assert!(!failing.is_empty(), "a failing piece");
    // every reported start fails under tract's own rollout
    let pol = OnnxPolicy::load(&root().join(MODEL), 6, 2).expect("model");
    let rs = rollouts(&sim(), &pol, &failing, false).expect("rollouts");
    assert!(rs.iter().all(|x| !(x.safe && x.reached_goal)));
    // and no proven piece holds a failing start of a dense sweep
    let starts: Vec<[f64; 2]> = (0..=2000)
        .map(|i| [0.0, -2.0 + 4.0 * i as f64 / 2000.0])
        .collect();
    let rs = rollouts(&sim(), &pol, &starts, false).expect("rollouts");
    for r in rs.iter().filter(|x| !(x.safe && x.reached_goal)) {
        let s = (r.start[1] + 2.0) / 4.0;
        assert!(
            !pieces.iter().any(|p| p["status"] == "proven"
                && p["s"][0].as_f64() < Some(s)
                && Some(s) < p["s"][1].as_f64()),
            "{:?} fails inside a proven piece",
            r.start
        );
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cert).expect("cert")).expect("json");
    assert_eq!(v["schema_version"], 4);
    assert_eq!(v["policy"]["gate"], "onnx-action");
    assert!(v["policy"].get("run").is_none() && v["policy"]["model"]["sha256"].is_string());
    let c = topocert_in(dir.path(), &["check", "mlp.cert.json"]);
    assert_eq!(c.code, 0, "{}", c.stdout);
    assert!(
        c.stdout.contains("the verdict partial is proved"),
        "{}",
        c.stdout
    );
}

#[test]
fn check_rejects_every_tampered_onnx_policy_certificate() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("mlp.onnx");
    std::fs::copy(root().join(MODEL), &model).expect("copy");
    let r = topocert(&[
        "prove",
        SPEC,
        "--policy",
        model.to_str().expect("utf8"),
        "--max-depth",
        "8",
        "--cert",
        dir.path().join("c.cert.json").to_str().expect("utf8"),
    ]);
    assert!(r.code == 1 || r.code == 3, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("c.cert.json")).expect("cert"),
    )
    .expect("json");
    // another model: the same graph with one weight changed
    let mut m =
        ModelProto::decode(std::fs::read(&model).expect("bytes").as_slice()).expect("decode");
    let g = m.graph.as_mut().expect("graph");
    let bias = g
        .initializer
        .iter_mut()
        .find(|t| t.name == "4.bias")
        .expect("the last bias");
    // a last bias that saturates the action upwards: the pieces fail
    bias.raw_data = [5f32, 0.0].iter().flat_map(|x| x.to_le_bytes()).collect();
    let other = m.encode_to_vec();
    std::fs::write(dir.path().join("other.onnx"), &other).expect("write");
    let other_sha = topocert::spec::sha256_hex(&other);
    // a Sigmoid where the model had Tanh (a graph the bound does not read)
    let mut m =
        ModelProto::decode(std::fs::read(&model).expect("bytes").as_slice()).expect("decode");
    m.graph.as_mut().expect("graph").node[1].op_type = "Sigmoid".into();
    let sig = m.encode_to_vec();
    std::fs::write(dir.path().join("sig.onnx"), &sig).expect("write");
    let sig_sha = topocert::spec::sha256_hex(&sig);
    let mut cases: Vec<Tamper> = common::policy_cert_tampers();
    cases.extend::<Vec<Tamper>>(vec![
        // the certificate names another model, with that model's hash
        (
            "pieces-proven",
            Box::new(move |v| {
                v["policy"]["model"]["path"] = "other.onnx".into();
                v["policy"]["model"]["sha256"] = other_sha.clone().into();
            }),
        ),
        (
            "policy",
            Box::new(move |v| {
                v["policy"]["model"]["path"] = "sig.onnx".into();
                v["policy"]["model"]["sha256"] = sig_sha.clone().into();
            }),
        ),
        // a run's gate rule for the model, and a model in a version-3 file
        (
            "policy",
            Box::new(|v| v["policy"]["gate"] = "argmax".into()),
        ),
        ("policy", Box::new(|v| v["schema_version"] = 3.into())),
        // a model and a run file at once
        (
            "policy",
            Box::new(|v| v["policy"]["run"] = v["policy"]["model"].clone()),
        ),
        (
            id_steps(),
            Box::new(|v| v["claims"][0]["steps"] = 34.into()),
        ),
    ]);
    assert_tampering_caught(dir.path(), &v, &cases);
}

fn id_steps() -> &'static str {
    "pieces-proven"
}

/// The bound of one observation (exact forms) holds the action tract
/// computes there, and is as tight as the f32 error bounds make it.
#[test]
fn the_bound_of_a_point_holds_the_action_tract_computes() {
    let bytes = std::fs::read(root().join(MODEL)).expect("model");
    let net = OnnxNet::from_bytes(&bytes).expect("net");
    assert_eq!((net.obs_dim, net.act_dim), (6, 2));
    assert_eq!(net.summary, "Gemm, Tanh, Gemm, Tanh, Gemm, Tanh");
    let pol = OnnxPolicy::load(&root().join(MODEL), 6, 2).expect("model");
    let _ftz = topocert::fpu::Flush::here(true);
    let mut worst = 0.0f64;
    for i in 0..500 {
        let t = i as f32 / 500.0;
        let obs: Vec<f32> = vec![
            -0.9 + 1.8 * t,
            (7.0 * t).sin(),
            0.6 - t,
            (3.0 * t).cos() * 0.8,
            0.7 - 1.3 * t,
            0.2 * (11.0 * t).sin(),
        ];
        let forms: Vec<Af<NS_POINT>> = obs.iter().map(|&x| Af::exact(x as f64)).collect();
        let out = net.eval(&forms);
        let (acts, _) = pol.act(&obs, 1).expect("act");
        for j in 0..2 {
            let (lo, hi) = out[j].range();
            assert!(
                lo <= acts[0][j] && acts[0][j] <= hi,
                "{obs:?}: {} not in [{lo}, {hi}]",
                acts[0][j]
            );
            worst = worst.max(hi - lo);
        }
    }
    // three layers of 64: the order-independent f32 bounds (gamma_65 sum
    // |w||x|, about 4e-6 of sums near 50) give a few 1e-4, as for the runs
    assert!(worst < 1e-3, "a point's bound is {worst} wide");
}

#[test]
fn tract_rollouts_from_inside_pieces_stay_in_their_tubes() {
    let p = problem();
    let bytes = std::fs::read(root().join(MODEL)).expect("model");
    let policy = onnx_policy(&bytes);
    let lp = Loop::new(&p, &policy).expect("loop");
    let pol = OnnxPolicy::load(&root().join(MODEL), 6, 2).expect("model");
    let (a, b) = ([0.0, -2.0], [0.0, 2.0]);
    let mut checked = 0;
    for (depth, index) in [(6, 3), (6, 20), (6, 40), (8, 200), (10, 600)] {
        let [s0, s1] = topocert::prove::Piece::params(depth, index);
        let (r, tube) = lp.tube(a, b, s0, s1);
        assert!(r.is_ok(), "piece {depth}/{index}: {r:?}");
        let starts: Vec<[f64; 2]> = (0..=250)
            .map(|i| [0.0, -2.0 + 4.0 * (s0 + (s1 - s0) * i as f64 / 250.0)])
            .collect();
        let rs = rollouts(&sim(), &pol, &starts, true).expect("rollouts");
        for r in &rs {
            assert!(
                r.safe && r.reached_goal,
                "{:?}: proven, yet it fails",
                r.start
            );
            for (k, st) in r.trace.as_ref().expect("trace").iter().enumerate() {
                if let Some(bx) = tube.get(k + 1) {
                    checked += 1;
                    assert!(
                        bx.contains(st.position),
                        "{:?} step {}: {:?} outside {bx:?}",
                        r.start,
                        k + 1,
                        st.position
                    );
                }
            }
        }
    }
    assert!(checked > 40_000, "{checked}");
}

/// An ONNX model built here: `obs` (N x obs_dim) through `nodes` to `act`.
fn model(
    obs_dim: i64,
    nodes: Vec<NodeProto>,
    init: Vec<TensorProto>,
    out_type: DataType,
) -> Vec<u8> {
    use tensor_shape_proto::{Dimension, dimension};
    let value = |name: &str, dims: &[Option<i64>], dt: DataType| ValueInfoProto {
        name: name.into(),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: dt as i32,
                shape: Some(TensorShapeProto {
                    dim: dims
                        .iter()
                        .map(|d| Dimension {
                            value: Some(match d {
                                Some(v) => dimension::Value::DimValue(*v),
                                None => dimension::Value::DimParam("N".into()),
                            }),
                            ..Default::default()
                        })
                        .collect(),
                }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    };
    ModelProto {
        ir_version: 8,
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: 17,
        }],
        graph: Some(GraphProto {
            name: "policy".into(),
            node: nodes,
            initializer: init,
            input: vec![value("obs", &[None, Some(obs_dim)], DataType::Float)],
            output: vec![value("act", &[None, Some(2)], out_type)],
            ..Default::default()
        }),
        ..Default::default()
    }
    .encode_to_vec()
}

fn floats(name: &str, dims: &[i64], v: &[f32]) -> TensorProto {
    TensorProto {
        name: name.into(),
        dims: dims.to_vec(),
        data_type: DataType::Float as i32,
        raw_data: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        ..Default::default()
    }
}

fn node(op: &str, inputs: &[&str], output: &str) -> NodeProto {
    NodeProto {
        op_type: op.into(),
        name: format!("{op}-{output}"),
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.into()],
        ..Default::default()
    }
}

fn attr_f(mut n: NodeProto, name: &str, f: f32) -> NodeProto {
    n.attribute.push(AttributeProto {
        name: name.into(),
        r#type: attribute_proto::AttributeType::Float as i32,
        f,
        ..Default::default()
    });
    n
}

/// `clip(k obs_1 + c, -1, 1)` as a ReLU network: hidden `relu(z + 1)` and
/// `relu(z - 1)` (MatMul, then Add), action `h_1 - h_2 - 1` (Gemm), the
/// second action 0.
fn saturated_feedback(k: f32, c: f32) -> Vec<u8> {
    let mut w1 = vec![0f32; 6 * 2];
    // [obs_dim, 2], row-major
    w1[2] = k;
    w1[3] = k;
    let nodes = vec![
        node("MatMul", &["obs", "w1"], "z"),
        node("Add", &["z", "b1"], "zb"),
        node("Relu", &["zb"], "h"),
        node("Gemm", &["h", "w2", "b2"], "act"),
    ];
    let init = vec![
        floats("w1", &[6, 2], &w1),
        floats("b1", &[2], &[c + 1.0, c - 1.0]),
        // Gemm without transB: [2 hidden, 2 actions]
        floats("w2", &[2, 2], &[1.0, 0.0, -1.0, 0.0]),
        floats("b2", &[2], &[-1.0, 0.0]),
    ];
    model(6, nodes, init, DataType::Float)
}

/// The double integrator under a saturated linear feedback: with the clamp
/// always active (a constant action) the reach sets are X_init shifted by
/// the constant-acceleration motion, braking at the velocity bound; with
/// it never active the closed loop is linear, and the reach set of a
/// piece is the segment between its ends' images. The tubes contain both
/// and are as wide as the f32 bounds make them.
#[test]
fn a_relu_network_of_a_saturated_feedback_has_the_closed_form_reach_sets() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = common::wide_pillar_point(dir.path());
    let (s0, s1) = (0.25, 0.375); // y0 in [-1, -0.5]
    // active: z = 5 everywhere, so the action is 1 (acceleration 1.69)
    let pol = onnx_policy(&saturated_feedback(0.0, 5.0));
    let lp = Loop::new(&p, &pol).expect("loop");
    let (_, tube) = lp.tube([0.0, -2.0], [0.0, 2.0], s0, s1);
    assert_eq!(tube.len(), 34, "the tube reaches the horizon");
    let acc = 1.69;
    let t_star = 3.0 / acc;
    let shift = |t: f64| common::climb(acc, t);
    for (k, bx) in tube.iter().enumerate() {
        let t = k as f64 * 0.1;
        let (lo, hi) = (-1.0 + shift(t), -0.5 + shift(t));
        assert!(
            bx.lo[1] <= lo && hi <= bx.hi[1],
            "step {k}: [{lo}, {hi}] not in {bx:?}"
        );
        let w = bx.hi[1] - bx.lo[1];
        // the action 1 = 6 - 4 - 1 carries gamma_3 11 (about 2e-6) of f32
        // error, which the clamp halves and the steps integrate
        let floats = 1e-5 * (t * t + 0.1);
        let allowed = if t <= t_star {
            0.5 + floats
        } else {
            0.5 + 0.3 + floats
        };
        assert!(w <= allowed, "step {k}: width {w} (true 0.5)");
    }
    // inactive: z = -0.5 obs_1 with obs_1 = (y - 12.5) / 17.5 (the wide
    // box's centre and half height), so z = (12.5 - y) / 35 stays in
    // (0.2, 0.45) and the action is z: acceleration 1.69 z, a linear loop
    let pol = onnx_policy(&saturated_feedback(-0.5, 0.0));
    let lp = Loop::new(&p, &pol).expect("loop");
    let (_, tube) = lp.tube([0.0, -2.0], [0.0, 2.0], s0, s1);
    assert_eq!(tube.len(), 34, "the tube reaches the horizon");
    let image = |y0: f64, k: usize| {
        let (mut y, mut v) = (y0, 0.0f64);
        for _ in 0..k {
            let z = (12.5 - y) / 35.0;
            assert!(0.2 < z && z < 0.45, "the clamp stays inactive: {z}");
            let a = 1.69 * z;
            y += 0.1 * v + 0.005 * a;
            v += 0.1 * a;
        }
        y
    };
    for (k, bx) in tube.iter().enumerate() {
        let (ya, yb) = (image(-1.0, k), image(-0.5, k));
        let (lo, hi) = (ya.min(yb), ya.max(yb));
        // (the simulator's f32 observation moves the true ends by about
        // 1e-9 from this real-arithmetic form)
        assert!(
            bx.lo[1] <= lo + 1e-8 && hi - 1e-8 <= bx.hi[1],
            "step {k}: [{lo}, {hi}] not in {bx:?}"
        );
        let w = bx.hi[1] - bx.lo[1];
        assert!(
            w <= (hi - lo) + 1e-4,
            "step {k}: width {w}, true {}",
            hi - lo
        );
    }
}

/// Runs `prove` on a model and asserts a clear exit 2 naming `needle`.
fn refused(dir: &Path, name: &str, bytes: &[u8], needle: &str) {
    let path = dir.join(name);
    std::fs::write(&path, bytes).expect("write");
    let r = topocert(&["prove", SPEC, "--policy", path.to_str().expect("utf8")]);
    assert_eq!(r.code, 2, "{name}: {}", r.stderr);
    assert!(
        r.stderr.contains(needle),
        "{name}: {needle:?} in {}",
        r.stderr
    );
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
}

#[test]
fn graphs_the_bound_does_not_read_are_refused_with_their_reason() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let w = floats("w", &[6, 2], &[0.1; 12]);
    let b = floats("b", &[2], &[0.0; 2]);
    let one = |op: &str| {
        model(
            6,
            vec![node("MatMul", &["obs", "w"], "z"), node(op, &["z"], "act")],
            vec![w.clone()],
            DataType::Float,
        )
    };
    refused(d, "sig.onnx", &one("Sigmoid"), "not Sigmoid");
    refused(
        d,
        "f64.onnx",
        &model(
            6,
            vec![node("MatMul", &["obs", "w"], "act")],
            vec![w.clone()],
            DataType::Double,
        ),
        "float32 actions",
    );
    let gemm = attr_f(node("Gemm", &["obs", "w", "b"], "act"), "alpha", 2.0);
    refused(
        d,
        "alpha.onnx",
        &model(6, vec![gemm], vec![w.clone(), b.clone()], DataType::Float),
        "alpha = beta = 1",
    );
    // two computed values meet: not a chain
    let add = model(
        6,
        vec![
            node("MatMul", &["obs", "w"], "z"),
            node("Add", &["z", "z"], "act"),
        ],
        vec![w.clone()],
        DataType::Float,
    );
    refused(d, "add.onnx", &add, "takes 2 computed values");
    // a weight with both raw and float data
    let mut both = w.clone();
    both.float_data = vec![0.1; 12];
    refused(
        d,
        "both.onnx",
        &model(
            6,
            vec![node("MatMul", &["obs", "w"], "act")],
            vec![both],
            DataType::Float,
        ),
        "ambiguous",
    );
    // data in another file
    let mut ext = w.clone();
    ext.raw_data.clear();
    ext.data_location = Some(tensor_proto::DataLocation::External as i32);
    refused(
        d,
        "ext.onnx",
        &model(
            6,
            vec![node("MatMul", &["obs", "w"], "act")],
            vec![ext],
            DataType::Float,
        ),
        "another file",
    );
    // another observation width
    let w5 = floats("w", &[5, 2], &[0.1; 10]);
    refused(
        d,
        "obs5.onnx",
        &model(
            5,
            vec![node("MatMul", &["obs", "w"], "act")],
            vec![w5],
            DataType::Float,
        ),
        "reads 5 numbers",
    );
    // not ONNX at all
    refused(d, "junk.onnx", b"not a model", "not a readable ONNX model");
    // an opset before Clip took its bounds as inputs
    let mut m = ModelProto::decode(one("Relu").as_slice()).expect("decode");
    m.opset_import[0].version = 9;
    refused(d, "opset9.onnx", &m.encode_to_vec(), "opsets 11 to 25");
    // alpha given as an integer (a reader that took its default would
    // bound another function than the runtime's)
    let mut gemm = node("Gemm", &["obs", "w", "b"], "act");
    gemm.attribute.push(AttributeProto {
        name: "alpha".into(),
        r#type: attribute_proto::AttributeType::Int as i32,
        i: 2,
        ..Default::default()
    });
    refused(
        d,
        "alpha-int.onnx",
        &model(6, vec![gemm], vec![w.clone(), b.clone()], DataType::Float),
        "is not a float",
    );
    // a weight that is also a graph input (a runtime may override it)
    let mut m = ModelProto::decode(one("Relu").as_slice()).expect("decode");
    let g = m.graph.as_mut().expect("graph");
    let mut wi = g.input[0].clone();
    wi.name = "w".into();
    g.input.push(wi);
    refused(
        d,
        "winput.onnx",
        &m.encode_to_vec(),
        "an initializer and a graph input",
    );
    // an action that does not depend on the observation
    refused(
        d,
        "const.onnx",
        &model(
            6,
            vec![node("Identity", &["b"], "act")],
            vec![b],
            DataType::Float,
        ),
        "does not depend on the observation",
    );
}

/// The stated bound of tract's f32 tanh (`TANH_REL`, `TANH_ABS`) on every
/// 4099th f32 bit pattern, through each kernel this CPU runs, with
/// flush-to-zero off and on (`benches/tanh_kernels.rs` runs all 2^32).
#[test]
fn tracts_tanh_kernels_are_within_the_stated_bound() {
    use topocert::kernel::policy::onnx::{TANH_ABS, TANH_REL};
    let scans = topocert::falsify::onnx::tanh_kernel_errors(4099, TANH_ABS);
    assert!(
        scans.len() >= 2,
        "this CPU runs a tract tanh kernel, in both modes"
    );
    for s in &scans {
        assert!(s.inside, "{}: a result outside [-1, 1]", s.kernel);
        // the worst is at the kernels' clamp (|x| > 7.5), about 6e-7
        assert!(
            s.worst > 1e-7 && s.worst < 0.5 * TANH_REL,
            "{}: {:e} at {:e}",
            s.kernel,
            s.worst,
            s.at
        );
    }
}

/// Empty input names: tract drops them before it counts an op's inputs
/// (Clip's optional inputs excepted), so `Gemm(obs, W, "", B)` adds B and
/// `Add(z, "", c)` adds c; the bound must read them the same way. A
/// constant without a name is refused.
#[test]
fn empty_input_names_are_read_as_tract_wires_them() {
    let dir = tempfile::tempdir().expect("tmp");
    let w: Vec<f32> = (0..12).map(|i| 0.05 * i as f32 - 0.3).collect();
    let gemm = model(
        6,
        vec![node("Gemm", &["obs", "w", "", "b"], "act")],
        vec![floats("w", &[6, 2], &w), floats("b", &[2], &[0.7, -0.4])],
        DataType::Float,
    );
    let add = model(
        6,
        vec![
            node("MatMul", &["obs", "w"], "z"),
            node("Add", &["z", "", "b"], "act"),
        ],
        vec![floats("w", &[6, 2], &w), floats("b", &[2], &[0.7, -0.4])],
        DataType::Float,
    );
    for (name, bytes) in [("gemm.onnx", gemm), ("add.onnx", add)] {
        let path = dir.path().join(name);
        std::fs::write(&path, &bytes).expect("write");
        let net = OnnxNet::from_bytes(&bytes).expect("read");
        let pol = OnnxPolicy::load(&path, 6, 2).expect("tract loads it");
        for i in 0..20 {
            let obs: Vec<f32> = (0..6)
                .map(|j| ((i * 7 + j * 3) % 11) as f32 / 11.0 - 0.5)
                .collect();
            let forms: Vec<Af<NS_POINT>> = obs.iter().map(|&x| Af::exact(x as f64)).collect();
            let out = net.eval(&forms);
            let (acts, _) = pol.act(&obs, 1).expect("act");
            for j in 0..2 {
                let (lo, hi) = out[j].range();
                assert!(
                    lo <= acts[0][j] && acts[0][j] <= hi,
                    "{name}: {} not in [{lo}, {hi}]",
                    acts[0][j]
                );
            }
            // the bias is there: without it the action would be 0.7 off
            assert!((acts[0][0] - (out[0].c)).abs() < 1e-5, "{name}");
        }
    }
    // a constant named "" (tract would load it and wire nothing to it)
    let mut m = ModelProto::decode(
        model(
            6,
            vec![node("MatMul", &["obs", "w"], "act")],
            vec![floats("w", &[6, 2], &w)],
            DataType::Float,
        )
        .as_slice(),
    )
    .expect("decode");
    m.graph
        .as_mut()
        .expect("graph")
        .initializer
        .push(floats("", &[2], &[1.0, 1.0]));
    let err = OnnxNet::from_bytes(&m.encode_to_vec()).expect_err("refused");
    assert!(err.contains("has no name"), "{err}");
}
