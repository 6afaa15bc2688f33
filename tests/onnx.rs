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
