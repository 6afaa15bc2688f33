"""`topocert.prove` returns the document of `topocert prove --json -`, and
its certificate checks."""

import json
import os
import subprocess
from pathlib import Path

import pytest

import topocert

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TOPOCERT_BIN", ROOT / "target" / "release" / "topocert"))
SPEC = ROOT / "specs" / "pillar-point.toml"
MUPO = ROOT / "proofs" / "experiments" / "pillar-point-default" / "mupo"
SAC = ROOT / "proofs" / "experiments" / "pillar-point-default" / "sac"


def cli_doc(policy, depth):
    if not BIN.is_file():
        pytest.skip(f"no CLI binary at {BIN}")
    r = subprocess.run(
        [str(BIN), "prove", str(SPEC), "--policy", str(policy), "--max-depth", str(depth), "--json", "-"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    return r.returncode, json.loads(r.stdout)


def test_prove_is_the_cli_document_and_its_certificate_checks(tmp_path):
    doc = topocert.prove(SPEC, MUPO, cert=tmp_path / "mupo.cert.json")
    code, cli = cli_doc(MUPO, 18)
    assert code == 0
    assert doc == cli
    assert doc["fraction"] == 1.0
    assert all(p["status"] == "proven" for p in doc["pieces"])
    c = topocert.check(tmp_path / "mupo.cert.json")
    assert c["valid"] and c["verdict"] == "proved" and c["verdict_verified"]


def test_prove_reports_the_failing_band_of_the_continuous_baseline():
    doc = topocert.prove(SPEC, SAC, max_depth=16)
    fails = [p for p in doc["pieces"] if p["status"] == "fails"]
    assert fails and 0.999 < doc["fraction"] < 1.0
    ys = [p["start"][1] for p in fails]
    assert -0.1334 < min(ys) and max(ys) < -0.1309


def test_prove_takes_a_part_of_x_init():
    doc = topocert.prove(SPEC, MUPO, pieces="1/2")
    assert doc["fraction"] == 0.5
    assert min(p["s"][0] for p in doc["pieces"]) == 0.5
    with pytest.raises(ValueError, match="K/N"):
        topocert.prove(SPEC, MUPO, pieces="3/3")


def test_prove_refuses_what_it_cannot_bound():
    with pytest.raises(ValueError, match="max_depth"):
        topocert.prove(SPEC, MUPO, max_depth=99)
    with pytest.raises(ValueError, match="no checkpoint"):
        topocert.prove(SPEC, ROOT / "no-such-run")
    # a policy trained on another spec
    with pytest.raises(ValueError, match="another spec"):
        topocert.prove(ROOT / "specs" / "ring.toml", MUPO)


def test_an_onnx_mlp_is_proven_here_as_on_the_cli_and_its_certificate_checks(tmp_path):
    # the lane MLP of test_onnx (MatMul, Tanh, MatMul, Clip; its mode output
    # is off the action's path); this package has no ONNX runtime, so what
    # the CLI shows failing is undecided here, and the proven pieces agree
    from test_onnx import lane_model

    model = lane_model(tmp_path / "lane.onnx", modes=True)
    doc = topocert.prove(SPEC, model, max_depth=10, cert=tmp_path / "lane.cert.json")
    code, cli = cli_doc(model, 10)
    assert code == 1, "the CLI finds the continuous policy's failing start"
    proven = lambda d: [(p["depth"], p["index"]) for p in d["pieces"] if p["status"] == "proven"]
    assert proven(doc) == proven(cli) and doc["fraction"] == cli["fraction"]
    assert 0.5 < doc["fraction"] < 1.0
    assert not any(p["status"] == "fails" for p in doc["pieces"])
    assert any(p["status"] == "fails" for p in cli["pieces"])
    c = topocert.check(tmp_path / "lane.cert.json")
    assert c["valid"] and c["verdict"] == "partial" and c["verdict_verified"]
