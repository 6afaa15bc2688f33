"""The Python API against the CLI: same reports on every shipped spec, the
same certificate checks, the same located spec errors."""

import json
import os
import stat
import subprocess
import threading
import time
from pathlib import Path

import pytest

import topocert

ROOT = Path(__file__).resolve().parents[2]
SPECS = sorted((ROOT / "specs").glob("*.toml"))
BIN = Path(os.environ.get("TOPOCERT_BIN", ROOT / "target" / "release" / "topocert"))


def cli(*args, cwd=ROOT):
    if not BIN.is_file():
        pytest.skip(f"no CLI binary at {BIN} (build it with cargo build --release)")
    return subprocess.run([str(BIN), *map(str, args)], cwd=cwd, capture_output=True, text=True)


def comparable(report):
    """A report without what differs between two runs (timings, rates) or
    between the two callers (where the certificate went)."""
    r = dict(report)
    r.pop("timings_ms", None)
    r.pop("certificate", None)
    stats = r.get("class_stats")
    if stats:
        stats = dict(stats)
        stats.pop("solves_per_s", None)
        if stats.get("graph"):
            stats["graph"] = {k: v for k, v in stats["graph"].items() if k != "ms"}
        r["class_stats"] = stats
    return r


@pytest.mark.parametrize("spec", SPECS, ids=[s.stem for s in SPECS])
def test_verify_gives_the_cli_report_on_every_shipped_spec(spec):
    out = cli("verify", spec.relative_to(ROOT), "--json", "-")
    assert out.returncode in (0, 3), out.stderr
    want = json.loads(out.stdout)
    os.chdir(ROOT)
    got = topocert.verify(spec.relative_to(ROOT))
    assert comparable(got) == comparable(want)
    assert got["verdict"] in {
        "infeasible",
        "continuous-infeasible",
        "continuous-suboptimal",
        "no-obstruction",
        "inconclusive",
    }


def test_the_certificate_written_from_python_checks_and_a_lie_is_caught(tmp_path):
    cert = tmp_path / "ring.cert.json"
    report = topocert.verify(ROOT / "specs" / "ring.toml", cert=cert)
    assert report["certificate"] == str(cert)
    assert report["verdict"] == "continuous-infeasible"
    ok = topocert.check(cert)
    assert ok["valid"] and len(ok["claims"]) >= 2 and ok["failure"] is None
    assert ok["verdict"] == "continuous-infeasible" and ok["verdict_verified"] is True
    assert {c["outcome"] for c in ok["claims"]} == {"verified"}
    # the same document as `check --json -`
    doc = json.loads(cli("check", cert, "--json", "-").stdout)
    assert doc == ok
    # the CLI agrees
    out = cli("check", cert)
    assert out.returncode == 0 and "valid" in out.stdout
    # a certificate that claims more than its claims prove is invalid
    data = json.loads(cert.read_text())
    data["verdict"] = "infeasible"
    lie = tmp_path / "lie.cert.json"
    lie.write_text(json.dumps(data))
    bad = topocert.check(lie)
    assert not bad["valid"] and bad["failure"]["claim"] == "verdict", bad
    assert bad["verdict_verified"] is False
    assert cli("check", lie).returncode == 1
    # topocert's own exceptions, under the built-in ones the contract names
    with pytest.raises(topocert.FileError) as missing:
        topocert.check(tmp_path / "missing.cert.json")
    assert isinstance(missing.value, OSError)
    assert "missing.cert.json" in str(missing.value)
    (tmp_path / "junk.cert.json").write_text("{}")
    with pytest.raises(topocert.InputError) as junk:
        topocert.check(tmp_path / "junk.cert.json")
    assert isinstance(junk.value, ValueError)
    assert not isinstance(junk.value, OSError)
    assert topocert.InputError.__module__ == "topocert"
    assert issubclass(topocert.SpecError, topocert.InputError)


BAD = """version = 1
name = "bad"

[space]
axes = ["x", "y"]
bounds = [[0.0, 10.0], [0.0, 10.0]]
cell = -0.1

[init]
kind = "point"
at = [1.0, 1.0]

[goal]
kind = "disc"
center = [8.0, 8.0]
radius = -1.0
"""


def test_a_spec_error_carries_every_problem_located_as_the_cli_reports_it(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BAD)
    with pytest.raises(topocert.SpecError) as e:
        topocert.verify(path)
    problems = e.value.problems
    keys = {p["key"] for p in problems}
    assert {"space.cell", "goal.radius"} <= keys, problems
    lines = {p["key"]: p["line"] for p in problems}
    assert lines["space.cell"] == 7 and lines["goal.radius"] == 16
    assert all(p["file"] == str(path) for p in problems)
    # the same problems, in the same words, as the CLI's JSON report
    out = cli("verify", path, "--json", "-")
    assert out.returncode == 2
    cli_reasons = json.loads(out.stdout)["reasons"]
    assert [(r["line"], r["key"], r["detail"]) for r in cli_reasons] == [
        (p["line"], p["key"], p["text"]) for p in problems
    ]
    # TOML text gives the same problems
    with pytest.raises(topocert.SpecError) as t:
        topocert.load_spec(BAD)
    assert [(p["line"], p["key"]) for p in t.value.problems] == [
        (p["line"], p["key"]) for p in problems
    ]
    assert isinstance(e.value, ValueError)


def test_a_goal_on_an_obstacle_is_a_located_spec_error():
    text = (ROOT / "specs" / "ring.toml").read_text()
    assert topocert.load_spec(text)["init"] == "annulus"
    # X_goal on the pillar: it loads, but verify says invalid-spec
    on_pillar = text.replace("center = [4.0, 0.0]\nsize = [0.6, 0.6]", "center = [0.0, 0.0]\nsize = [0.6, 0.6]")
    assert on_pillar != text
    with pytest.raises(topocert.SpecError) as e:
        topocert.verify(on_pillar)
    assert any(p["key"].startswith("goal") for p in e.value.problems), e.value.problems


def test_load_spec_summarizes_a_shipped_spec():
    s = topocert.load_spec(ROOT / "specs" / "bypass.toml")
    assert s["name"] == "bypass"
    assert s["axes"] == ["x", "y"]
    assert s["init"] == "segment" and s["dynamics"] and s["train"]
    assert len(s["sha256"]) == 64
    assert [o["name"] for o in s["obstacles"]]


def test_bad_options_are_value_errors():
    with pytest.raises(ValueError):
        topocert.verify(ROOT / "specs" / "ring.toml", starts=1)
    with pytest.raises(ValueError):
        topocert.verify(ROOT / "specs" / "ring.toml", max_classes=0)
    with pytest.raises(topocert.SpecError):
        topocert.verify(ROOT / "specs" / "ring.toml", max_cells=10)


def test_verify_releases_the_gil():
    ticks = []
    done = threading.Event()

    def ticker():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    th = threading.Thread(target=ticker)
    th.start()
    time.sleep(0.05)
    start = time.perf_counter()
    topocert.verify(ROOT / "specs" / "bypass.toml")
    end = time.perf_counter()
    done.set()
    th.join()
    during = [t for t in ticks if start < t < end]
    # holding the GIL, the ticker could not run at all during the call
    assert end - start > 0.05
    assert len(during) >= 10, (len(during), end - start)


def test_verify_refuses_a_certificate_path_that_is_not_a_regular_file(tmp_path):
    # G1: the CLI's output checks, before any work: a device, a FIFO, a
    # symlink or a folder at the certificate's path is not replaced
    ring = ROOT / "specs" / "ring.toml"
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    target = tmp_path / "target.json"
    target.write_text("keep me")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    folder = tmp_path / "dir"
    folder.mkdir()
    for bad in ["/dev/full", fifo, link, folder]:
        with pytest.raises(ValueError, match="not a regular file"):
            topocert.verify(ring, cert=bad)
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert os.path.islink(link) and target.read_text() == "keep me"
    with pytest.raises(ValueError, match="does not exist"):
        topocert.verify(ring, cert=tmp_path / "missing" / "c.json")
    # a regular file is replaced atomically, nothing left beside it
    out = tmp_path / "ok.cert.json"
    topocert.verify(ring, cert=out)
    assert topocert.check(out)["valid"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["dir", "fifo", "link.json", "ok.cert.json", "target.json"])


@pytest.mark.parametrize(
    "kwargs, name, limit",
    [
        ({"cell": 1e-5, "max_cells": 2**40}, "max_cells", 2**31),
        ({"max_vertices": 10**9}, "max_vertices", 1_000_000),
        ({"max_steps": 10**6}, "max_steps", 100_000),
        ({"max_cells": 0}, "max_cells", 2**31),
    ],
)
def test_the_python_budgets_have_the_clis_limits(kwargs, name, limit):
    # G2: a ValueError naming the limit, not an allocation that aborts
    with pytest.raises(ValueError, match=f"{name} must be in 1..={limit}"):
        topocert.verify(ROOT / "specs" / "ring.toml", **kwargs)
    with pytest.raises(ValueError, match=f"{name} must be in 1..={limit}"):
        topocert.load_spec(ROOT / "specs" / "ring.toml", **kwargs)
    # the limit itself is accepted
    topocert.verify(ROOT / "specs" / "ring.toml", **{name: limit})
