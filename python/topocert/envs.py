"""Gymnasium environments from any spec with a ``[train]`` section, stepped
by topocert's own simulator (the one its trainer, evaluation and falsifier
use), so what a policy learns here is what ``topocert`` judges.

Observation: the simulator's (``float32``, ``obs_dim`` numbers; DESIGN.md
and the README give the layout per ``[train] env``). Action: ``act_dim``
numbers in [-1, 1]. Reward: the simulator's, with the constraint penalty
from h > -0.1 (``reward_mode="train"``, as topocert trains) or from h > 0
(``"eval"``). ``info["cost"]`` is Safety-Gymnasium's non-negative per-step
cost (1.0 where the constraint is violated, h > 0, else 0.0) and
``info["h"]`` the raw constraint value. ``terminated``: the episode ended by
failure or by reaching a goal that ends it (nothing to bootstrap past);
``truncated``: it ran out of steps.

``reset(options={"start": [x, y]})`` starts exactly at a point of X_init; a
start outside the space box, in an obstacle or off X_init is a
``ValueError`` that says which. ``options={"start": p, "off_init": True}``
allows a start off X_init (still inside the box and outside the obstacles).
``step()`` before the first ``reset()`` raises ``gymnasium.error.ResetNeeded``.
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from . import _native, _source, load_spec


def _spaces(sim) -> Tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(-np.inf, np.inf, (sim.obs_dim,), np.float32)
    act = spaces.Box(-1.0, 1.0, (sim.act_dim,), np.float32)
    return obs, act


# gymnasium's error for a step before reset (its OrderEnforcing wrapper's)
ResetNeeded = getattr(gym.error, "ResetNeeded", RuntimeError)


def _off_init(options: Optional[Dict[str, Any]]) -> bool:
    """``options["off_init"]``: True allows a start off X_init."""
    off = False if not options else options.get("off_init", False)
    if not isinstance(off, (bool, np.bool_)):
        raise ValueError(f"options['off_init'] must be True or False, got {off!r}")
    return bool(off)


def _start(options: Optional[Dict[str, Any]]):
    """(start, off_init) of reset's options; start None: drawn from X_init."""
    off_init = _off_init(options)
    if not options or options.get("start") is None:
        return None, off_init
    s = [float(v) for v in options["start"]]
    if len(s) != 2:
        raise ValueError(f"options['start'] must be a point [x, y], got {options['start']!r}")
    return s, off_init


class TopocertEnv(gym.Env):
    """One environment of a spec. ``reset(seed=..., options={"start": [x, y]})``
    starts exactly at a point of X_init (``"off_init": True`` too: anywhere
    in the space box outside the obstacles); without a start, one is drawn
    from X_init. A start it refuses is a ``ValueError`` naming why."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        spec=None,
        render_mode: Optional[str] = None,
        reward_mode: str = "train",
        *,
        text: Optional[str] = None,
    ):
        path, text = _source(spec, text)
        if text is not None:
            path = None
        # raises SpecError with every problem
        self.spec_summary = load_spec(path, text=text)
        if not self.spec_summary["train"]:
            raise ValueError(f"{self.spec_summary['path']}: the spec has no [train] section")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        path, text = _source(path, text)
        self._path, self._text = path, text
        self._sim = _native.VecSim(path, text, 1, reward_mode)
        self.observation_space, self.action_space = _spaces(self._sim)
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=max(1, round(1.0 / self._sim.dt)))
        self._trail = []
        self._needs_reset = True

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        start, off_init = _start(options)
        # refuses a bad start before anything is reset
        obs = self._sim.reset(0, seed, start, off_init)[0]
        super().reset(seed=seed)
        self._needs_reset = False
        position = self.position
        self._trail = [position]
        return obs, {"position": position}

    def step(self, action):
        if self._needs_reset:
            raise ResetNeeded("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(1, self._sim.act_dim)
        obs, reward, term, trunc, h, goal, _ = self._sim.step(a, False)
        position = self.position
        self._trail.append(position)
        info = {
            "cost": float(h[0] > 0.0),
            "h": float(h[0]),
            "in_goal": bool(goal[0]),
            "position": position,
        }
        return obs[0], float(reward[0]), bool(term[0]), bool(trunc[0]), info

    @property
    def position(self) -> np.ndarray:
        """Where the robot is, in the spec's plane."""
        return self._sim.positions()[0]

    @property
    def spec_source(self) -> str:
        """The spec this environment was made from: its TOML text, or its
        path (see :attr:`spec_args`)."""
        return self._text if self._text is not None else self._path

    @property
    def spec_args(self) -> Dict[str, Any]:
        """The spec as keyword arguments of :func:`topocert.falsify` and
        :func:`topocert.verify`: ``topocert.falsify(policy=p,
        **env.unwrapped.spec_args)``."""
        return {"text": self._text} if self._text is not None else {"spec": self._path}

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        trail = np.asarray(self._trail, dtype=np.float64).reshape(-1, 2)
        return _native.scene_rgb(self._path, self._text, trail, 480, 360)


class TopocertVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` environments of a spec, stepped together in Rust (in
    parallel from 256 on). An environment whose episode ends starts a new
    one in the same step (``AutoresetMode.SAME_STEP``): its last
    observation is in ``info["final_obs"]`` where ``info["_final_obs"]``."""

    def __init__(self, spec=None, num_envs: int = 1, reward_mode: str = "train", *, text: Optional[str] = None):
        path, text = _source(spec, text)
        if text is not None:
            path = None
        summary = load_spec(path, text=text)
        if not summary["train"]:
            raise ValueError(f"{summary['path']}: the spec has no [train] section")
        path, text = _source(path, text)
        self._sim = _native.VecSim(path, text, int(num_envs), reward_mode)
        self.num_envs = int(num_envs)
        self.single_observation_space, self.single_action_space = _spaces(self._sim)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}
        self.spec_summary = summary
        self._needs_reset = True

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        """``seed``: environment j takes stream j of it. ``options["start"]``:
        one point for every environment, or one per environment, each on
        X_init (``options["off_init"]``: anywhere in the box outside the
        obstacles); one refused start resets none."""
        off_init = _off_init(options)
        starts = None if not options else options.get("start")
        if starts is None:
            obs = self._sim.reset(None, seed, None)
        else:
            pts = np.asarray(starts, dtype=np.float64)
            if pts.shape == (2,):
                pts = np.tile(pts, (self.num_envs, 1))
            if pts.shape != (self.num_envs, 2):
                raise ValueError(f"options['start'] must be [x, y] or {self.num_envs} of them, got shape {pts.shape}")
            for j in range(self.num_envs):
                why = self._sim.start_refusal(list(pts[j]), off_init)
                if why is not None:
                    raise ValueError(f"environment {j}: {why}")
            obs = np.concatenate([self._sim.reset(j, seed, list(pts[j]), off_init) for j in range(self.num_envs)])
        if seed is not None:
            self._np_random, _ = gym.utils.seeding.np_random(seed)
        self._needs_reset = False
        return obs, {}

    def step(self, actions):
        if self._needs_reset:
            raise ResetNeeded("call reset() before step()")
        a = np.ascontiguousarray(actions, dtype=np.float64).reshape(self.num_envs, self._sim.act_dim)
        obs, reward, term, trunc, h, goal, final = self._sim.step(a, True)
        info: Dict[str, Any] = {"cost": (h > 0.0).astype(np.float64), "h": h, "in_goal": goal}
        done = term | trunc
        if done.any():
            fo = np.empty(self.num_envs, dtype=object)
            for j in np.flatnonzero(done):
                fo[j] = final[j]
            info["final_obs"] = fo
            info["_final_obs"] = done
        return obs, reward, term, trunc, info


def make_env(
    spec=None, render_mode: Optional[str] = None, reward_mode: str = "train", *, text: Optional[str] = None
) -> TopocertEnv:
    """A ``gymnasium.Env`` for a spec with a ``[train]`` section."""
    return TopocertEnv(spec, render_mode=render_mode, reward_mode=reward_mode, text=text)


def make_vec_env(
    spec=None, num_envs: int = 1, reward_mode: str = "train", *, text: Optional[str] = None
) -> TopocertVectorEnv:
    """A ``gymnasium.vector.VectorEnv`` of ``num_envs`` environments."""
    return TopocertVectorEnv(spec, num_envs, reward_mode=reward_mode, text=text)
