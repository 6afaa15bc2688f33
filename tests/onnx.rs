//! ONNX policies (feature "onnx"): a PyTorch export run by tract against
//! PyTorch's own actions, and `topocert falsify --policy model.onnx` on it.
//!
//! The fixture `tests/data/pillar-point-mlp.onnx` is the MLP that
//! `examples/export_onnx.py --io-sample` clones from the analytic lane
//! controller and exports with `torch.onnx.export`;
//! `pillar-point-mlp.io.json` holds PyTorch's actions on 64 fixed
//! observations.
#![cfg(feature = "onnx")]

use std::path::Path;
use std::process::Command;
use topocert::falsify::onnx::OnnxPolicy;
use topocert::rl::train::Controller;

const MODEL: &str = "tests/data/pillar-point-mlp.onnx";
const SPEC: &str = "specs/pillar-point.toml";

fn io_sample() -> (Vec<Vec<f32>>, Vec<[f64; 2]>) {
    let doc: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string("tests/data/pillar-point-mlp.io.json").unwrap(),
    )
    .unwrap();
    let obs: Vec<Vec<f32>> = serde_json::from_value(doc["obs"].clone()).unwrap();
    let act: Vec<[f64; 2]> = serde_json::from_value(doc["action"].clone()).unwrap();
    (obs, act)
}

#[test]
fn tract_runs_a_pytorch_export_as_pytorch_does() {
    let (obs, want) = io_sample();
    assert_eq!(obs.len(), 64);
    let pol = OnnxPolicy::load(Path::new(MODEL), 6, 2).unwrap();
    assert!(!pol.has_modes());
    let flat: Vec<f32> = obs.concat();
    let (got, modes) = pol.act(&flat, obs.len()).unwrap();
    assert_eq!(modes, vec![0; 64]);
    let worst = got
        .iter()
        .zip(&want)
        .flat_map(|(g, w)| [(g[0] - w[0]).abs(), (g[1] - w[1]).abs()])
        .fold(0.0, f64::max);
    // float32 both ways; the two runtimes sum in different orders
    assert!(worst < 1e-5, "tract differs from PyTorch by {worst}");
    // the plan for one row gives the same rows as the plan for 64
    for (i, o) in obs.iter().enumerate().step_by(9) {
        let (one, _) = pol.act(o, 1).unwrap();
        assert!((one[0][0] - got[i][0]).abs() < 1e-6 && (one[0][1] - got[i][1]).abs() < 1e-6);
    }
}

#[test]
fn the_cli_falsifies_an_onnx_policy_where_the_certificate_says() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("r.json");
    let out = Command::new(env!("CARGO_BIN_EXE_topocert"))
        .args([
            "falsify", SPEC, "--policy", MODEL, "--starts", "201", "--json",
        ])
        .arg(&json)
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}"); // a failing start was found
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(r["verdict"], "continuous-infeasible");
    assert_eq!(r["policy"]["algo"], "onnx");
    let piece = &r["policy"]["pieces"][0];
    assert!(piece["ok"].as_u64().unwrap() > 100, "{}", piece["ok"]);
    let fails = piece["falsified"]["failures"].as_array().unwrap();
    assert!(!fails.is_empty());
    for f in fails {
        // on X_init: the segment x = 0, -2 <= y <= 2
        let (x, y) = (
            f["start"][0].as_f64().unwrap(),
            f["start"][1].as_f64().unwrap(),
        );
        assert!(x.abs() < 1e-9 && y.abs() <= 2.0, "{f}");
        assert!(!(f["safe"].as_bool().unwrap() && f["reached_goal"].as_bool().unwrap()));
    }
    assert!(dir.path().join("sweep.png").is_file());
}

#[test]
fn an_onnx_policy_for_another_observation_is_a_clear_error() {
    // bypass's vehicle observation has 14 numbers, the model takes 6
    let out = Command::new(env!("CARGO_BIN_EXE_topocert"))
        .args([
            "falsify",
            "specs/bypass.toml",
            "--policy",
            MODEL,
            "--starts",
            "11",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("does not take observations of 1 x 14 float32"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn a_missing_or_unreadable_onnx_file_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.onnx");
    std::fs::write(&junk, [0xffu8; 300]).unwrap();
    for (path, needle) in [
        (dir.path().join("absent.onnx"), "absent.onnx"),
        (junk, "not a readable ONNX model"),
    ] {
        let err = OnnxPolicy::load(&path, 6, 2).err().unwrap();
        assert!(err.contains(needle), "{err}");
    }
}

/// Hostile models, built here with tract's own protobuf types.
mod hostile {
    use prost::Message;
    use tract_onnx::pb::tensor_proto::DataType;
    use tract_onnx::pb::*;

    pub fn tensor(name: &str, dims: &[i64], dt: DataType) -> TensorProto {
        let n: i64 = dims.iter().product();
        let mut t = TensorProto {
            name: name.into(),
            dims: dims.to_vec(),
            data_type: dt as i32,
            ..Default::default()
        };
        match dt {
            DataType::Float => t.float_data = vec![0.5; n as usize],
            DataType::Int64 => t.int64_data = vec![1; n as usize],
            _ => t.raw_data = vec![0; 8 * n as usize],
        }
        t
    }

    pub fn ints(name: &str, v: &[i64]) -> TensorProto {
        TensorProto {
            name: name.into(),
            dims: vec![v.len() as i64],
            data_type: DataType::Int64 as i32,
            int64_data: v.to_vec(),
            ..Default::default()
        }
    }

    pub fn node(op: &str, inputs: &[&str], output: &str) -> NodeProto {
        NodeProto {
            op_type: op.into(),
            name: format!("{op}-{output}"),
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.into()],
            ..Default::default()
        }
    }

    pub fn with_int(mut n: NodeProto, name: &str, i: i64) -> NodeProto {
        n.attribute.push(AttributeProto {
            name: name.into(),
            r#type: attribute_proto::AttributeType::Int as i32,
            i,
            ..Default::default()
        });
        n
    }

    fn value(name: &str, dims: &[Option<i64>]) -> ValueInfoProto {
        use tensor_shape_proto::{Dimension, dimension};
        ValueInfoProto {
            name: name.into(),
            r#type: Some(TypeProto {
                value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                    elem_type: DataType::Float as i32,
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
        }
    }

    /// A model with input `obs` (N x obs_dim float32) and output `act`.
    pub fn model(obs_dim: i64, nodes: Vec<NodeProto>, init: Vec<TensorProto>) -> Vec<u8> {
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
                input: vec![value("obs", &[None, Some(obs_dim)])],
                output: vec![value("act", &[None, Some(2)])],
                ..Default::default()
            }),
            ..Default::default()
        }
        .encode_to_vec()
    }
}

/// Runs `falsify SPEC --policy FILE` and asserts a clear exit 2 whose
/// message holds `needle`, with no panic.
fn refused(model: &Path, needle: &str) {
    let out = Command::new(env!("CARGO_BIN_EXE_topocert"))
        .args(["falsify", SPEC, "--policy"])
        .arg(model)
        .args(["--starts", "11"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains(needle), "{needle:?}: {stderr}");
    assert!(!stderr.contains("panicked at"), "{stderr}");
}

#[test]
fn hostile_onnx_models_are_refused_with_a_reason_and_no_panic() {
    use hostile::*;
    use tract_onnx::pb::tensor_proto::DataType;
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    // a policy of the contract: act = obs x W (6 x 2), which must load
    let w = tensor("w", &[6, 2], DataType::Float);
    let ok = write(
        "ok.onnx",
        &model(
            6,
            vec![node("MatMul", &["obs", "w"], "act")],
            vec![w.clone()],
        ),
    );
    let p = OnnxPolicy::load(&ok, 6, 2).unwrap();
    let (a, _) = p.act(&[1.0; 6 * 300], 300).unwrap();
    assert_eq!(a.len(), 300);
    assert_eq!(a[299], [3.0, 3.0]);
    // ConstantOfShape 6 x 2e7 (a 361-byte file that asks for 4.8 GB)
    let big = write(
        "big.onnx",
        &model(
            6,
            vec![
                node("ConstantOfShape", &["shape"], "c"),
                node("MatMul", &["obs", "c"], "act"),
            ],
            vec![ints("shape", &[6, 20_000_000])],
        ),
    );
    assert!(std::fs::metadata(&big).unwrap().len() < 400);
    refused(&big, "above 16777216 elements");
    // a size computed from data (a Range) cannot be bounded: refused
    let range = write(
        "range.onnx",
        &model(
            6,
            vec![
                node("Range", &["a", "b", "c"], "r"),
                node("MatMul", &["obs", "w"], "act"),
            ],
            vec![
                ints("a", &[0]),
                ints("b", &[1 << 40]),
                ints("c", &[1]),
                w.clone(),
            ],
        ),
    );
    refused(&range, "computes a tensor size from data");
    // 50,000 nodes
    let mut chain = vec![node("Identity", &["obs"], "x0")];
    for i in 1..50_000 {
        chain.push(node(
            "Identity",
            &[&format!("x{}", i - 1)],
            &format!("x{i}"),
        ));
    }
    chain.push(node("MatMul", &["x49999", "w"], "act"));
    refused(
        &write("deep.onnx", &model(6, chain, vec![w.clone()])),
        "more than 10000 nodes",
    );
    // a file above the 64 MiB cap is not read
    let huge = dir.path().join("huge.onnx");
    std::fs::File::create(&huge)
        .unwrap()
        .set_len(65 << 20)
        .unwrap();
    refused(&huge, "larger than the limit");
    // an initializer tract cannot decode (a STRING tensor in raw_data):
    // tract's own `unimplemented!` is caught and reported
    let strange = write(
        "strange.onnx",
        &model(
            6,
            vec![
                node("Identity", &["s"], "t"),
                node("MatMul", &["obs", "w"], "act"),
            ],
            vec![tensor("s", &[2], DataType::String), w.clone()],
        ),
    );
    let err = OnnxPolicy::load(&strange, 6, 2).err().unwrap();
    assert!(!err.is_empty(), "{err}");
    refused(&strange, "strange.onnx");
    // G14: int64 actions are not the contract's float32 or float64
    let int = write(
        "int.onnx",
        &model(
            6,
            vec![
                node("MatMul", &["obs", "w"], "y"),
                with_int(node("Cast", &["y"], "act"), "to", DataType::Int64 as i64),
            ],
            vec![w.clone()],
        ),
    );
    refused(&int, "float32 or float64");
    // broadcasting two small constants into 7e10 elements: no static rule
    // sees it, the child's 4 GiB budget does
    let bcast = write(
        "bcast.onnx",
        &model(
            6,
            vec![
                node("Add", &["col", "row"], "sq"),
                node("Reshape", &["sq", "flat"], "v"),
                node("Add", &["v", "row"], "cube"),
                node("ReduceSum", &["cube"], "s"),
                node("MatMul", &["obs", "w"], "y"),
                node("Add", &["y", "s"], "act"),
            ],
            vec![
                tensor("col", &[4096, 1], DataType::Float),
                tensor("row", &[1, 4096], DataType::Float),
                ints("flat", &[4096 * 4096, 1]),
                w,
            ],
        ),
    );
    // (tract reports its failed allocation, a Vec's would abort the child:
    // either way a refusal with the reason, and this process unharmed)
    let out = Command::new(env!("CARGO_BIN_EXE_topocert"))
        .args(["falsify", SPEC, "--policy"])
        .arg(&bcast)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("failed to allocate") || stderr.contains("within 4 GiB"),
        "{stderr}"
    );
}
