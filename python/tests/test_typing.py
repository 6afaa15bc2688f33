"""The package is typed: mypy accepts code that reads the documents by
their keys and rejects code that reads a key the documents do not have;
a spec is a path or ``text=``, and text given as the path still works with
a DeprecationWarning."""

import pathlib
import subprocess
import sys
import warnings

import pytest

import topocert

ROOT = pathlib.Path(__file__).resolve().parents[2]
RING = ROOT / "specs" / "ring.toml"

GOOD = """
import topocert
r: topocert.Report = topocert.verify("specs/ring.toml")
v: str = r["verdict"]
modes = r["required_modes"]
kinds = [x["kind"] for x in r["reasons"]]
c: topocert.CheckDocument = topocert.check("ring.cert.json")
ok: bool = c["verdict_verified"]
outcomes = [x["outcome"] for x in c["claims"]]
"""

BAD = """
import topocert
r = topocert.verify("specs/ring.toml")
print(r["verdcit"])
"""


def mypy(code, tmp_path, name):
    f = tmp_path / f"{name}.py"
    f.write_text(code)
    return subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental", str(f)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )


def test_mypy_accepts_reading_the_documents_and_rejects_a_wrong_key(tmp_path):
    good = mypy(GOOD, tmp_path, "good")
    assert good.returncode == 0, good.stdout + good.stderr
    bad = mypy(BAD, tmp_path, "bad")
    assert bad.returncode == 1, bad.stdout
    assert '"verdcit"' in bad.stdout and "TypedDict" in bad.stdout


def test_the_package_ships_its_types():
    pkg = pathlib.Path(topocert.__file__).parent
    assert (pkg / "py.typed").is_file()
    assert (pkg / "_native.pyi").is_file()


def test_a_spec_is_a_path_or_text_and_text_as_a_path_is_deprecated():
    text = RING.read_text()
    by_path = topocert.verify(RING)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        by_text = topocert.verify(text=text)
    for key in ("verdict", "reasons", "required_modes", "critical_states"):
        assert by_text[key] == by_path[key]
    with pytest.warns(DeprecationWarning, match="text="):
        old = topocert.verify(text)
    assert old["verdict"] == by_path["verdict"] == "continuous-infeasible"
    with pytest.raises(TypeError, match="not both"):
        topocert.verify(RING, text=text)
    with pytest.raises(TypeError, match="text="):
        topocert.verify()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert topocert.load_spec(text=text)["init"] == "annulus"
        env = topocert.make_env(text=(ROOT / "specs" / "pillar-point.toml").read_text())
    assert env.unwrapped.spec_args == {"text": (ROOT / "specs" / "pillar-point.toml").read_text()}
