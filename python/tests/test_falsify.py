"""Falsifying a policy given as a Python callable: an analytic continuous
controller on pillar-point, where the certificate says every continuous
policy fails from some start, and a bifurcated one that does not fail."""

from pathlib import Path

import numpy as np
import pytest

import topocert

ROOT = Path(__file__).resolve().parents[2]
SPEC = str(ROOT / "specs" / "pillar-point.toml")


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
