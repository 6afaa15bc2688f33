"""Three-axis specs from Python: the verdicts of the CLI, certificates that
check, and located errors."""
import json
import os
import pathlib

import pytest

import topocert

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    "name, verdict, witness",
    [
        ("walker", "continuous-infeasible", "linking"),
        ("park-any-heading", "continuous-infeasible", "heading-degree"),
        ("barrier-removed", "no-obstruction", None),
    ],
)
def test_three_axis_specs_verify_and_check(tmp_path, name, verdict, witness):
    cert = tmp_path / f"{name}.cert.json"
    r = topocert.verify(ROOT / "specs" / f"{name}.toml", cert=cert)
    assert r["verdict"] == verdict
    assert len(r["topology"]["cells"]) == 3
    if witness:
        assert r["init"]["witness"]["kind"] == witness
        assert r["required_modes"] == 2
    else:
        assert r["init"]["contractible"] is True and r["init"]["lift_time"] > 5.0
    ok = topocert.check(cert)
    assert ok["valid"] is True and len(ok["claims"]) == 4
    assert [c["outcome"] for c in ok["claims"]] == ["verified"] * 4
    # a no-obstruction certificate re-verifies its claims, not its verdict
    assert ok["verdict_verified"] is (verdict == "continuous-infeasible")
    # a tampered witness does not check
    data = json.loads(cert.read_text())
    data["claims"][2]["id"] = "tampered"
    if witness == "linking":
        data["claims"][2]["sigma"] = data["claims"][2]["sigma"][:-1]
    elif witness == "heading-degree":
        data["claims"][2]["degree"] = 2
    else:
        data["claims"][2]["lift_time"] = 1.0
    bad = tmp_path / "bad.cert.json"
    bad.write_text(json.dumps(data))
    out = topocert.check(bad)
    assert out["valid"] is False and out["failure"]["claim"] == "tampered"
    assert [c["outcome"] for c in out["claims"]] == ["verified", "verified", "failed", "not-checked"]


def test_a_bad_three_axis_key_is_a_located_spec_error():
    text = (ROOT / "specs" / "walker.toml").read_text().replace('time_axis = "t"', 'time_axis = "x"')
    with pytest.raises(topocert.SpecError) as e:
        topocert.verify(text)
    assert any(p["key"] == "space.time_axis" and p["line"] for p in e.value.problems)
