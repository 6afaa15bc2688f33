"""The Gymnasium environments: Gymnasium's own checker, exact starts, the
vector env against single envs, and a rollout that matches the Rust
simulator step for step."""

import json
import subprocess
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import topocert

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
BIN = ROOT / "target" / "release" / "topocert"


@pytest.mark.parametrize("name", ["pillar-point", "ring", "bypass", "encounter"])
def test_each_env_passes_gymnasiums_checker(name):
    env = topocert.make_env(SPECS / f"{name}.toml", render_mode="rgb_array")
    check_env(env, skip_render_check=False)
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (360, 480, 3)
    # something is drawn on the white background
    assert (frame < 250).any()


def test_shipped_specs_are_registered():
    env = gym.make("topocert/PillarPoint-v0")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (6,)
    assert "topocert/Bypass-v0" in gym.registry and "topocert/Ring-v0" in gym.registry
    # a spec without [train] is not an environment
    assert "topocert/Hallway-v0" not in gym.registry


def test_reset_starts_exactly_where_asked_and_seeds_repeat():
    env = topocert.make_env(SPECS / "pillar-point.toml")
    _, info = env.reset(options={"start": [0.0, -1.25]})
    assert list(info["position"]) == [0.0, -1.25]
    a, _ = env.reset(seed=11)
    b, _ = env.reset(seed=11)
    c, _ = env.reset(seed=12)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    with pytest.raises(ValueError):
        env.reset(options={"start": [1.0]})


def test_costs_follow_safety_gymnasium_and_h_is_raw():
    env = topocert.make_env(SPECS / "pillar-point.toml")
    env.reset(options={"start": [0.0, 0.0]})
    costs, hs = [], []
    done = False
    while not done:
        # straight through the pillar (a collision does not end a
        # point-mass episode; it costs on every step inside)
        _, _, term, trunc, info = env.step(np.array([1.0, 0.0], np.float32))
        costs.append(info["cost"])
        hs.append(info["h"])
        done = term or trunc
    assert all(c in (0.0, 1.0) for c in costs)
    assert 1.0 in costs and 0.0 in costs
    assert all((c == 1.0) == (h > 0.0) for c, h in zip(costs, hs))


def test_the_vector_env_steps_like_single_envs():
    starts = [[0.0, -1.5], [0.0, -0.5], [0.0, 0.5], [0.0, 1.5]]
    vec = topocert.make_vec_env(SPECS / "pillar-point.toml", 4)
    assert vec.observation_space.shape == (4, 6)
    obs, _ = vec.reset(options={"start": starts})
    singles = [topocert.make_env(SPECS / "pillar-point.toml") for _ in starts]
    s_obs = [e.reset(options={"start": s})[0] for e, s in zip(singles, starts)]
    assert np.array_equal(obs, np.stack(s_obs))
    rng = np.random.default_rng(0)
    alive = [True] * 4
    for _ in range(60):
        acts = rng.uniform(-1, 1, (4, 2)).astype(np.float32)
        obs, rew, term, trunc, info = vec.step(acts)
        for j, e in enumerate(singles):
            if not alive[j]:
                continue
            o, r, t, tr, inf = e.step(acts[j])
            assert r == rew[j] and t == term[j] and tr == trunc[j]
            assert inf["h"] == info["h"][j] and inf["cost"] == info["cost"][j]
            if t or tr:
                # autoreset: the last observation of the episode is kept
                assert info["_final_obs"][j]
                assert np.array_equal(info["final_obs"][j], o)
                alive[j] = False
            else:
                assert np.array_equal(obs[j], o)
    assert not all(alive), "some episode ended and was reset"


def test_a_rollout_matches_the_rust_simulator_step_for_step():
    policy = ROOT / "proofs" / "experiments" / "pillar-point-default" / "mupo" / "best"
    if not BIN.is_file():
        pytest.skip("no CLI binary")
    out = subprocess.run(
        [str(BIN), "act", str(policy), "--spec", "specs/pillar-point.toml", "--start", "0,0.5", "--json", "-"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    rust = json.loads(out.stdout)
    env = topocert.make_env(SPECS / "pillar-point.toml", reward_mode="eval")
    env.reset(options={"start": [0.0, 0.5]})
    total = 0.0
    for k, step in enumerate(rust["trajectory"]):
        _, r, term, trunc, info = env.step(np.array(step["action"]))
        assert list(info["position"]) == step["position"], k
        assert r == step["reward"] and info["h"] == step["h"], k
        total += r
    assert term or trunc
    assert abs(total - rust["return"]) < 1e-9
    assert info["in_goal"] == rust["reached_goal"]


def test_bad_env_arguments_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="no \\[train\\]"):
        topocert.make_env(SPECS / "hallway.toml")
    with pytest.raises(ValueError, match="reward_mode"):
        topocert.make_env(SPECS / "ring.toml", reward_mode="both")
    with pytest.raises(ValueError, match="num_envs"):
        topocert.make_vec_env(SPECS / "ring.toml", 0)
    vec = topocert.make_vec_env(SPECS / "ring.toml", 2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 2), np.float32))
    with pytest.raises(ValueError, match="finite"):
        vec.step(np.full((2, 2), np.nan, np.float32))


def test_a_start_in_an_obstacle_is_refused():
    env = topocert.make_env(SPECS / "pillar-point.toml")
    # the pillar: the disc of radius 1 about (5, 0)
    for off_init in (False, True):
        with pytest.raises(ValueError) as e:
            env.reset(options={"start": [5.0, 0.5], "off_init": off_init})
        assert str(e.value) == "start [5.0, 0.5] lies in obstacle `pillar`"


def test_a_start_outside_the_space_box_is_refused():
    env = topocert.make_env(SPECS / "pillar-point.toml")
    # the box is [-1, 12] x [-5, 5]
    for start in ([20.0, 0.0], [0.0, -5.5], [-1.0 - 1e-3, 0.0]):
        for off_init in (False, True):
            with pytest.raises(ValueError) as e:
                env.reset(options={"start": start, "off_init": off_init})
            assert str(e.value) == f"start {start} is outside the space box [[-1, 12], [-5, 5]]"


def test_a_start_off_x_init_is_refused_unless_asked_for():
    env = topocert.make_env(SPECS / "pillar-point.toml")
    # X_init: the segment from (0, -2) to (0, 2)
    with pytest.raises(ValueError) as e:
        env.reset(options={"start": [0.0, 3.0]})
    assert str(e.value) == (
        "start [0.0, 3.0] is not in X_init (the segment X_init is 1 away); "
        'to start off X_init pass options={"start": ..., "off_init": True}'
    )
    with pytest.raises(ValueError, match="not in X_init"):
        env.reset(options={"start": [2.0, 0.0], "off_init": False})
    # the opt-in: exactly there, free space off X_init
    for start in ([0.0, 3.0], [2.0, 0.0], [-1.0, 5.0]):
        obs, info = env.reset(options={"start": start, "off_init": True})
        assert list(info["position"]) == start
        assert list(env.position) == start
        env.step(np.zeros(2, np.float32))
    # X_init itself, its ends included, needs no opt-in
    for start in ([0.0, -2.0], [0.0, 2.0], [0.0, 0.25]):
        _, info = env.reset(options={"start": start})
        assert list(info["position"]) == start
    with pytest.raises(ValueError, match="off_init"):
        env.reset(options={"start": [0.0, 3.0], "off_init": "yes"})


def test_a_refused_start_resets_nothing():
    vec = topocert.make_vec_env(SPECS / "pillar-point.toml", 3)
    vec.reset(options={"start": [[0.0, -1.0], [0.0, 0.0], [0.0, 1.0]]})
    before = vec._sim.positions().tolist()
    with pytest.raises(ValueError) as e:
        vec.reset(options={"start": [[0.0, 1.5], [5.0, 0.0], [0.0, 3.0]]})
    assert str(e.value) == "environment 1: start [5.0, 0.0] lies in obstacle `pillar`"
    with pytest.raises(ValueError) as e:
        vec.reset(options={"start": [[0.0, 1.5], [0.0, 0.0], [0.0, 3.0]]})
    assert str(e.value).startswith("environment 2: start [0.0, 3.0] is not in X_init")
    assert vec._sim.positions().tolist() == before == [[0.0, -1.0], [0.0, 0.0], [0.0, 1.0]]
    obs, _ = vec.reset(options={"start": [[0.0, 1.5], [2.0, 0.0], [0.0, 3.0]], "off_init": True})
    assert vec._sim.positions().tolist() == [[0.0, 1.5], [2.0, 0.0], [0.0, 3.0]]


def test_step_before_reset_raises():
    reset_needed = getattr(gym.error, "ResetNeeded", RuntimeError)
    env = topocert.make_env(SPECS / "pillar-point.toml")
    with pytest.raises(reset_needed, match="reset"):
        env.step(np.zeros(2, np.float32))
    # a refused start is no reset either
    with pytest.raises(ValueError):
        env.reset(options={"start": [5.0, 0.0]})
    with pytest.raises(reset_needed):
        env.step(np.zeros(2, np.float32))
    env.reset(seed=0)
    _, _, term, trunc, info = env.step(np.zeros(2, np.float32))
    assert (term, trunc) == (False, False) and info["cost"] == 0.0
    vec = topocert.make_vec_env(SPECS / "pillar-point.toml", 2)
    with pytest.raises(reset_needed, match="reset"):
        vec.step(np.zeros((2, 2), np.float32))
    vec.reset(seed=0)
    obs, *_ = vec.step(np.zeros((2, 2), np.float32))
    assert obs.shape == (2, 6)
