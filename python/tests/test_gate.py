"""`topocert verify` as a CI gate, read as a CI system reads it: the JUnit
XML report (`--format junit` on stdout, `--junit FILE`) parsed by
junitparser, with one testsuite and a testcase per spec."""

import os
import subprocess
from pathlib import Path

import pytest
from junitparser import Failure, JUnitXml, Skipped

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("TOPOCERT_BIN", ROOT / "target" / "release" / "topocert"))

BAD = """version = 1
name = "bad"

[space]
axes = ["x", "y"]
bounds = [[0.0, 10.0], [0.0, 10.0]]
cell = 0.1

[[obstacles]]
name = "block"
kind = "rect"
center = [5.0, 5.0]
size = [0.0, 1.0]

[init]
kind = "point"
at = [1.0, 1.0]

[goal]
kind = "nope"
at = [9.0, 9.0]
"""


def cli(*args, cwd):
    if not BIN.is_file():
        pytest.skip(f"no CLI binary at {BIN} (build it with cargo build --release)")
    return subprocess.run([str(BIN), *map(str, args)], cwd=cwd, capture_output=True, text=True)


@pytest.fixture
def gate(tmp_path):
    """A folder of four specs: ruled out for a continuous policy (ring),
    no obstruction (two-rings), inconclusive (the ring on a 1 m grid) and
    one that does not load (two located problems)."""
    specs = tmp_path / "specs"
    specs.mkdir()
    ring = (ROOT / "specs" / "ring.toml").read_text()
    (specs / "ring.toml").write_text(ring)
    (specs / "two-rings.toml").write_text((ROOT / "specs" / "two-rings.toml").read_text())
    coarse = ring.replace("cell = 0.05", "cell = 1.0", 1)
    assert coarse != ring
    (specs / "coarse.toml").write_text(coarse)
    (specs / "bad.toml").write_text(BAD)
    return tmp_path


def only_suite(xml):
    suites = list(xml)
    assert len(suites) == 1
    return suites[0]


def cases_by_name(suite):
    return {case.name: case for case in suite}


def line_of(text, needle):
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


def test_junit_on_stdout_has_a_case_per_spec_with_failures_and_skips(gate):
    r = cli("verify", "specs", "--format", "junit", "--policy", "continuous", cwd=gate)
    assert r.returncode == 2, r.stderr
    xml = JUnitXml.fromstring(r.stdout)
    assert isinstance(xml, JUnitXml), "a <testsuites> root"
    assert (xml.tests, xml.failures, xml.errors, xml.skipped) == (4, 2, 0, 1)
    suite = only_suite(xml)
    assert suite.name == "topocert verify"
    assert (suite.tests, suite.failures, suite.errors, suite.skipped) == (4, 2, 0, 1)
    assert {p.name: p.value for p in suite.properties()} == {"policy": "continuous"}
    # the folder's specs, sorted by name
    assert [c.name for c in suite] == [
        "specs/bad.toml", "specs/coarse.toml", "specs/ring.toml", "specs/two-rings.toml"]
    cases = cases_by_name(suite)

    ring = cases["specs/ring.toml"]
    assert [type(x) for x in ring.result] == [Failure]
    assert ring.result[0].type == "ruled-out"
    assert ring.result[0].message == "continuous-infeasible rules out --policy continuous"
    assert ring.system_out.splitlines()[0] == "ring: continuous-infeasible (policy modes needed: 2)"
    assert "theorem-2 - " in ring.system_out

    bad = cases["specs/bad.toml"]
    assert [type(x) for x in bad.result] == [Failure]
    assert bad.result[0].type == "invalid-spec"
    assert bad.result[0].message == "invalid-spec: 2 problems"
    size_line = line_of(BAD, "size = [0.0, 1.0]")
    kind_line = line_of(BAD, 'kind = "nope"')
    assert bad.result[0].text.splitlines() == [
        f"specs/bad.toml:{size_line}: `obstacles[0].size`: size must be finite and > 0, got [0, 1]",
        f'specs/bad.toml:{kind_line}: `goal.kind`: unknown shape kind "nope"',
    ]
    assert bad.system_out.splitlines()[0] == "specs/bad.toml: invalid-spec"

    coarse = cases["specs/coarse.toml"]
    assert coarse.is_skipped and not coarse.is_passed
    assert [type(x) for x in coarse.result] == [Skipped]
    assert coarse.result[0].message.startswith("inconclusive: ")
    assert coarse.system_out.splitlines()[0] == "ring: inconclusive"

    two = cases["specs/two-rings.toml"]
    assert two.is_passed and two.result == []
    assert two.system_out.splitlines()[0] == "two-rings: no-obstruction (policy modes needed: 1)"

    for case in suite:
        assert case.classname == "topocert.verify"
        assert case.time >= 0.0
    assert suite.time == pytest.approx(sum(c.time for c in suite), abs=0.01)


def test_junit_file_beside_the_table_and_without_a_policy(gate):
    # the folder of --junit must exist: refused before any work
    r = cli("verify", "specs", "--junit", "out/report.xml", cwd=gate)
    assert r.returncode == 2
    assert "--junit out/report.xml: folder out does not exist" in r.stderr, r.stderr
    assert r.stdout == ""
    (gate / "out").mkdir()
    r = cli("verify", "specs", "--junit", "out/report.xml", cwd=gate)
    assert r.returncode == 2
    assert r.stdout.splitlines()[0].split() == ["spec", "verdict", "modes", "reason", "exit", "time"]
    suite = only_suite(JUnitXml.fromfile(str(gate / "out" / "report.xml")))
    # without --policy nothing is ruled out: only bad.toml fails
    assert (suite.tests, suite.failures, suite.skipped) == (4, 1, 1)
    assert list(suite.properties()) == []
    cases = cases_by_name(suite)
    assert cases["specs/ring.toml"].is_passed
    assert cases["specs/bad.toml"].result[0].type == "invalid-spec"


def test_one_spec_file_in_junit(gate):
    r = cli("verify", "specs/ring.toml", "--format", "junit", "--policy", "mixture:2", cwd=gate)
    assert r.returncode == 0, r.stderr
    suite = only_suite(JUnitXml.fromstring(r.stdout))
    assert (suite.tests, suite.failures, suite.skipped) == (1, 0, 0)
    assert [c.name for c in suite] == ["specs/ring.toml"]
    r = cli("verify", "specs/ring.toml", "--format", "junit", "--policy", "mixture:1", cwd=gate)
    assert r.returncode == 1
    suite = only_suite(JUnitXml.fromstring(r.stdout))
    assert suite.failures == 1
    assert next(iter(suite)).result[0].message == "continuous-infeasible rules out --policy mixture:1"
