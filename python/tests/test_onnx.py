"""`topocert falsify --policy model.onnx` (the CLI, tract) against the same
policy as a numpy callable in `topocert.falsify`: an independent model of
the ONNX path. The network is built with the onnx package from known
weights, so the numpy mirror computes the same function exactly (in
float64, where tract computes in float32)."""

import json
import subprocess
from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

import topocert

ROOT = Path(__file__).resolve().parents[2]
CLI = ROOT / "target" / "release" / "topocert"
SPEC = str(ROOT / "specs" / "pillar-point.toml")

# One hidden tanh layer that steers to the lane y* = 1.5 tanh(y / 0.2):
# h0 = tanh(25 obs1) (obs1 = y / 5), h1 = tanh(0.01 obs1) and
# h2 = tanh(0.01 obs3) are nearly linear, and the action is
# clip(3 h0 - 1000 h1 - 300 h2) ~ clip(2 (y* - y) - 3 vy), action[1] = 0.
W1 = np.zeros((6, 3), np.float32)
W1[1, 0], W1[1, 1], W1[3, 2] = 25.0, 0.01, 0.01
W2 = np.zeros((3, 2), np.float32)
W2[:, 0] = [3.0, -1000.0, -300.0]


def mirror(obs):
    h = np.tanh(obs.astype(np.float64) @ W1.astype(np.float64))
    return np.clip(h @ W2.astype(np.float64), -1.0, 1.0)


def lane_model(path, obs_dim=6, modes=False):
    w1 = np.zeros((obs_dim, 3), np.float32)
    w1[: min(obs_dim, 6)] = W1[: min(obs_dim, 6)]
    nodes = [
        helper.make_node("MatMul", ["obs", "w1"], ["z"]),
        helper.make_node("Tanh", ["z"], ["h"]),
        helper.make_node("MatMul", ["h", "w2"], ["u"]),
        helper.make_node("Clip", ["u", "lo", "hi"], ["action"]),
    ]
    outputs = [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["n", 2])]
    if modes:
        # mode 1 below the centre line: Less(obs1, 0) cast to int64
        nodes += [
            helper.make_node("Gather", ["obs", "one"], ["y"], axis=1),
            helper.make_node("Less", ["y", "zero"], ["below"]),
            helper.make_node("Cast", ["below"], ["mode"], to=TensorProto.INT64),
        ]
        outputs.append(helper.make_tensor_value_info("mode", TensorProto.INT64, ["n"]))
    inits = [
        numpy_helper.from_array(w1, "w1"),
        numpy_helper.from_array(W2, "w2"),
        numpy_helper.from_array(np.array(-1.0, np.float32), "lo"),
        numpy_helper.from_array(np.array(1.0, np.float32), "hi"),
        numpy_helper.from_array(np.array(1, np.int64), "one"),
        numpy_helper.from_array(np.array(0.0, np.float32), "zero"),
    ]
    graph = helper.make_graph(
        nodes, "lane", [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["n", obs_dim])], outputs, inits
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def falsify_cli(*args):
    assert CLI.is_file(), f"{CLI} is missing: run `cargo build --release` (or `cargo test --release`) first"
    return subprocess.run([str(CLI), "falsify", *map(str, args)], capture_output=True, text=True)


def test_an_onnx_policy_fails_where_the_same_numpy_policy_fails(tmp_path):
    model = lane_model(tmp_path / "lane.onnx")
    out = tmp_path / "r.json"
    p = falsify_cli(SPEC, "--policy", model, "--starts", 201, "--json", out)
    assert p.returncode == 0, p.stderr  # 0: a failing start was found
    cli = json.loads(out.read_text())
    py = topocert.falsify(SPEC, mirror, starts=201)
    assert cli["verdict"] == py["verdict"] == "continuous-infeasible"
    a, b = cli["policy"]["pieces"][0], py["policy"]["pieces"][0]
    assert a["starts"] == b["starts"]
    # float32 against float64 may move a swept start across the boundary
    assert abs(a["ok"] - b["ok"]) <= 2, (a["ok"], b["ok"])
    fa, fb = a["falsified"]["failures"], b["falsified"]["failures"]
    assert fa and fb
    for f in fa:
        near = min(np.hypot(*(np.array(f["start"]) - g["start"])) for g in fb)
        assert near < 1e-3, (f["start"], [g["start"] for g in fb])
    assert cli["policy"]["algo"] == "onnx"


def test_an_onnx_mode_output_locates_the_switch(tmp_path):
    model = lane_model(tmp_path / "modes.onnx", modes=True)
    out = tmp_path / "r.json"
    p = falsify_cli(SPEC, "--policy", model, "--starts", 101, "--json", out)
    assert p.returncode in (0, 1), p.stderr
    piece = json.loads(out.read_text())["policy"]["pieces"][0]
    switches = piece["switches"]
    assert len(switches) == 1, switches
    w = switches[0]
    assert w["left"]["first_mode"] != w["right"]["first_mode"]
    assert abs(w["left"]["start"][1]) < 1e-6


@pytest.mark.parametrize(
    "case, needle",
    [
        ("garbage", "not a readable ONNX model"),
        ("wrong_dim", "does not take"),
        ("modes_without_output", "has no mode output"),
    ],
)
def test_a_bad_onnx_policy_is_a_clear_error(tmp_path, case, needle):
    extra = []
    if case == "garbage":
        model = tmp_path / "garbage.onnx"
        model.write_bytes(b"this is not a protobuf" * 10)
    elif case == "wrong_dim":
        model = lane_model(tmp_path / "seven.onnx", obs_dim=7)
    else:
        model = lane_model(tmp_path / "lane.onnx")
        extra = ["--modes", "2"]
    p = falsify_cli(SPEC, "--policy", model, "--starts", 11, *extra)
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert needle in p.stderr, p.stderr
    assert "panicked" not in p.stderr
