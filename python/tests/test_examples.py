"""The examples that need no trainer of their own: the analytic controller
falsified (examples/analytic.py), and the Ray sweep (examples/sweep.py) on a
local 2-CPU instance with two tiny tasks, and its tables merged."""

import csv
import hashlib
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
SPEC = ROOT / "specs" / "pillar-point.toml"


def run(*args, cwd=None):
    return subprocess.run([sys.executable, *map(str, args)], capture_output=True, text=True, cwd=cwd)


def test_the_analytic_example_finds_the_certified_failure(tmp_path):
    png = tmp_path / "fail.png"
    p = run(EXAMPLES / "analytic.py", "--starts", 201, "--png", png)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "verdict: continuous-infeasible" in p.stdout
    assert "failing start(s) found" in p.stdout and "from [" in p.stdout
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and int.from_bytes(data[16:20], "big") == 480


def test_the_ray_sweep_runs_two_tasks_and_merges_its_tables(tmp_path):
    out = tmp_path / "sweep"
    p = run(
        EXAMPLES / "sweep.py", "--specs", SPEC, "--jobs", "verify", "train", "--seeds", 3,
        "--iterations", 150, "--num-cpus", 2, "--out", out,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    assert "[2/2]" in p.stdout
    reports = sorted((out / "reports").glob("*.json"))
    assert len(reports) == 2
    rows = list(csv.DictReader(open(out / "table.csv")))
    assert [r["job"] for r in rows] == ["train", "verify"]
    sha = hashlib.sha256(SPEC.read_bytes()).hexdigest()
    version = subprocess.run([str(ROOT / "target/release/topocert"), "--version"],
                             capture_output=True, text=True).stdout.split()[-1]
    for r in rows:
        assert r["spec_sha256"] == sha and r["tool_version"] == version and r["exit_code"] == "0", r
    train, verify = rows
    assert verify["outcome"] == "continuous-infeasible" and "required_modes=2" in verify["detail"]
    assert train["seed"] == "3" and train["outcome"].startswith("return ") and "iteration 150" in train["detail"]
    doc = json.loads(next(f for f in reports if f.name.startswith("train")).read_text())
    assert "--seed 3" in doc["command"] and doc["spec_text"] == SPEC.read_text()
    # the tables are rebuilt from the reports: a merge into another folder
    # gives the same rows
    merged = tmp_path / "merged"
    p = run(EXAMPLES / "sweep.py", "--merge", out, "--out", merged)
    assert p.returncode == 0, p.stdout + p.stderr
    again = list(csv.DictReader(open(merged / "table.csv")))
    assert [(r["job"], r["outcome"]) for r in again] == [(r["job"], r["outcome"]) for r in rows]
    assert (merged / "table.md").read_text().count("\n") == 4


def test_the_ray_sweep_proves_parts_of_x_init_and_joins_them(tmp_path):
    out = tmp_path / "proof"
    policy = ROOT / "proofs" / "experiments" / "pillar-point-default" / "mupo"
    p = run(
        EXAMPLES / "sweep.py", "--specs", SPEC, "--jobs", "prove", "--policy", policy,
        "--parts", 2, "--num-cpus", 2, "--out", out,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    assert "[2/2]" in p.stdout
    rows = list(csv.DictReader(open(out / "table.csv")))
    assert sorted(r["seed"] for r in rows) == ["0", "1"]
    assert all(r["job"] == "prove" and r["outcome"] == "proved 50.0000% of X_init" for r in rows), rows
    folder = out / "proofs" / SPEC.stem
    assert len(list(folder.glob("part-*.cert.json"))) == 2
    merged = folder / "proof.cert.json"
    doc = json.loads(merged.read_text())
    assert doc["verdict"] == "proved" and doc["claims"][0]["fraction"] == 1.0
    c = subprocess.run([str(ROOT / "target/release/topocert"), "check", str(merged)], capture_output=True, text=True)
    assert c.returncode == 0, c.stdout + c.stderr
    assert "valid" in p.stdout
