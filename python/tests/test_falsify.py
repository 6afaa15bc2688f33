"""Falsifying a policy given as a Python callable: an analytic continuous
controller on pillar-point, where the certificate says every continuous
policy fails from some start, and a bifurcated one that does not fail."""

import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

import topocert

ROOT = Path(__file__).resolve().parents[2]
SPEC = str(ROOT / "specs" / "pillar-point.toml")
CLI = ROOT / "target" / "release" / "topocert"


def lane_policy(side):
    """Proportional steering to the lane y* = 2 side(y) before the pillar
    (x < 6.5), then to the goal's centre line. With `[dynamics]` the point
    mass moves along x at the progress rate and action[0] is the
    acceleration along the control axis y (action[1] is unused). The
    observation is the position over the half extents of the box
    [-1, 12] x [-5, 5] and the velocity over the speed limit."""

    def policy(obs):
        x = 5.5 + 6.5 * obs[:, 0]
        y = 5.0 * obs[:, 1]
        vy = obs[:, 3]
        target = np.where(x < 6.5, 2.0 * side(y), 0.0)
        ay = np.clip(2.0 * (target - y) - 3.0 * vy, -1.0, 1.0)
        return np.stack([ay, np.zeros_like(ay)], axis=1)

    return policy


def smooth(y):
    return np.tanh(y / 0.2)


def test_an_analytic_continuous_controller_fails_where_the_certificate_says():
    policy = lane_policy(smooth)
    r = topocert.falsify(SPEC, policy, starts=201)
    assert r["verdict"] == "continuous-infeasible"
    piece = r["policy"]["pieces"][0]
    assert piece["starts"] >= 201
    fails = piece["falsified"]["failures"]
    assert fails, piece["falsified"]
    # most starts succeed: the failure is found, not everywhere
    assert piece["ok"] > piece["starts"] // 2
    # the failing start fails the same way when rolled out in the env
    f = fails[0]
    env = topocert.make_env(SPEC, reward_mode="eval")
    obs, _ = env.reset(options={"start": f["start"]})
    worst, goal, done = -np.inf, False, False
    while not done:
        obs, _, term, trunc, info = env.step(policy(obs[None, :].astype(np.float32))[0])
        worst = max(worst, info["h"])
        goal = goal or info["in_goal"]
        done = term or trunc
    assert (worst > 0.0) == (not f["safe"]) and goal == f["reached_goal"], (worst, goal, f)
    assert worst > 0.0 or not goal


def test_a_bifurcated_callable_reports_its_mode_switch():
    sign = lane_policy(lambda y: np.where(y >= 0.0, 1.0, -1.0))

    def policy(obs):
        y = 5.0 * obs[:, 1]
        return sign(obs), (y < 0.0).astype(np.int64)

    r = topocert.falsify(SPEC, policy, starts=101, modes=2)
    piece = r["policy"]["pieces"][0]
    switches = piece["switches"]
    assert len(switches) == 1
    w = switches[0]
    assert w["left"]["first_mode"] != w["right"]["first_mode"]
    assert abs(w["left"]["start"][1]) < 1e-6


def test_a_policy_that_answers_wrongly_is_a_clear_error():
    with pytest.raises(ValueError, match="shape"):
        topocert.falsify(SPEC, lambda obs: np.zeros((len(obs), 3)), starts=11)
    with pytest.raises(ValueError, match="non-finite"):
        topocert.falsify(SPEC, lambda obs: np.full((len(obs), 2), np.nan), starts=11)
    with pytest.raises(ValueError, match="boom"):
        topocert.falsify(SPEC, lambda obs: (_ for _ in ()).throw(RuntimeError("boom")), starts=11)


def still(obs):
    """Actions 0 for every row."""
    return np.zeros((len(obs), 2))


def raising(exc, calls):
    """A policy that raises `exc` on its first call, counting calls."""

    def policy(obs):
        calls.append(len(obs))
        raise exc

    return policy


@pytest.mark.parametrize("exc", [KeyboardInterrupt(), SystemExit(3), GeneratorExit()], ids=repr)
def test_a_base_exception_of_the_policy_propagates_unchanged(exc):
    calls = []
    with pytest.raises(type(exc)) as e:
        topocert.falsify(SPEC, raising(exc, calls), starts=11)
    # the very exception the policy raised, not a ValueError of it
    assert e.value is exc and type(e.value) is type(exc)
    if isinstance(exc, SystemExit):
        assert e.value.code == 3
    # the sweep stopped at the first call (11 starts in one batch)
    assert calls == [11]


def test_a_real_ctrl_c_during_the_sweep_is_a_keyboard_interrupt():
    calls = []

    def policy(obs):
        calls.append(len(obs))
        if len(calls) == 3:
            # what Ctrl-C does: SIGINT to this process
            signal.raise_signal(signal.SIGINT)
        return still(obs)

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            topocert.falsify(SPEC, policy, starts=11)
    finally:
        signal.signal(signal.SIGINT, old)
    assert calls == [11, 11, 11]


def test_an_ordinary_exception_of_the_policy_stays_a_value_error_caused_by_it():
    exc = RuntimeError("boom")
    calls = []
    with pytest.raises(ValueError) as e:
        topocert.falsify(SPEC, raising(exc, calls), starts=11)
    # topocert's ValueError, not the policy's exception re-raised
    assert type(e.value) is topocert.InputError
    assert str(e.value) == "the policy failed: RuntimeError: boom"
    assert e.value.__cause__ is exc
    assert calls == [11]


@pytest.mark.parametrize("modes", [0, -1, 65, 2**62, 2**64])
def test_modes_outside_the_clis_limits_are_refused(modes):
    with pytest.raises(ValueError) as e:
        topocert.falsify(SPEC, still, starts=11, modes=modes)
    assert str(e.value) == f"modes must be in 1..=64 (the CLI's limit, topocert falsify --modes), got {modes}"


def test_the_modes_limits_are_the_clis():
    assert CLI.is_file(), f"{CLI} is missing: run `cargo build --release` first"

    def cli(k):
        # the argument is parsed before the (absent) policy is read
        return subprocess.run(
            [str(CLI), "falsify", SPEC, "--policy", "absent.onnx", "--modes", str(k)],
            capture_output=True,
            text=True,
        )

    for k in (0, 65, 2**62):
        p = cli(k)
        assert p.returncode == 2 and f"{k} is outside 1..=64" in p.stderr, (k, p.returncode, p.stderr)
    for k in (1, 64):
        p = cli(k)
        assert "is outside" not in p.stderr, (k, p.stderr)
    # and Python takes the same two ends
    for k in (1, 64):
        r = topocert.falsify(SPEC, still, starts=11, modes=k)
        assert r["policy"]["pieces"][0]["starts"] >= 11


@pytest.mark.parametrize("modes, bad", [(1, 1), (2, 2), (2, 2**62), (64, 64), (2, -1)])
def test_a_policy_mode_outside_0_to_modes_is_refused(modes, bad):
    def policy(obs):
        m = np.zeros(len(obs), np.int64)
        m[-1] = bad
        return still(obs), m

    with pytest.raises(ValueError) as e:
        topocert.falsify(SPEC, policy, starts=11, modes=modes)
    # the check of what the policy returned raised topocert's InputError
    assert str(e.value) == (
        f"the policy failed: InputError: the policy returned the mode {bad}; "
        f"with modes={modes} a mode is an integer from 0 to {modes - 1}"
    )


def test_a_policy_mode_inside_0_to_modes_is_taken():
    def policy(obs):
        return still(obs), np.full(len(obs), 63, np.int64)

    r = topocert.falsify(SPEC, policy, starts=11, modes=64)
    piece = r["policy"]["pieces"][0]
    assert piece["starts"] >= 11
    # one mode everywhere: no switch
    assert piece["switches"] == []
