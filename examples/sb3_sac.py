#!/usr/bin/env python3
"""Train Stable-Baselines3 SAC on a shipped spec's environment, then falsify it.

The paper's experiment with someone else's trainer: SAC's deterministic
policy is a continuous map from states to actions, and the verifier
certifies (continuous-infeasible) that every such policy violates a
constraint or misses the goal from some start of X_init. The evaluation from
random starts can look fine; the dense sweep and bisection find the start.

    pip install ./python stable-baselines3     # once (brings torch)
    python examples/sb3_sac.py                 # about 20,000 steps, a few minutes on one core
    python examples/sb3_sac.py --env topocert/PillarPoint-v0 --steps 50000 --save runs/sac.zip

Exit code 0 when a failing start was found (as the certificate says it must
be), 1 when none was.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import topocert


def evaluate(env_id: str, predict, episodes: int, seed: int) -> tuple[float, float, float]:
    """Mean return, goal rate and safe rate of the deterministic policy from
    random starts (the paper's evaluation: 10 episodes)."""
    env = gym.make(env_id, reward_mode="eval")
    rets, goals, safes = [], 0, 0
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        ret, goal, safe, done = 0.0, False, True, False
        while not done:
            obs, r, term, trunc, info = env.step(predict(obs[None, :])[0])
            ret += r
            goal = goal or info["in_goal"]
            safe = safe and info["h"] <= 0.0
            done = term or trunc
        rets.append(ret)
        goals += goal
        safes += safe
    return float(np.mean(rets)), goals / episodes, safes / episodes


def main(argv=None) -> int:
    from stable_baselines3 import SAC

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", default="topocert/PillarPoint-v0", help="a registered topocert environment")
    ap.add_argument("--steps", type=int, default=20000, help="environment steps of SAC")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--starts", type=int, default=1001, help="starts swept along X_init")
    ap.add_argument("--save", type=Path, default=Path("runs/sb3-sac-pillar-point.zip"))
    a = ap.parse_args(argv)

    env = gym.make(a.env)
    spec = env.unwrapped.spec_args  # {"text": ...} or {"spec": path}
    model = SAC("MlpPolicy", env, seed=a.seed, verbose=0, device="cpu")
    t0 = time.time()
    model.learn(total_timesteps=a.steps, progress_bar=False)
    print(f"trained SAC for {a.steps} steps in {time.time() - t0:.0f} s")
    a.save.parent.mkdir(parents=True, exist_ok=True)
    model.save(a.save)
    print(f"saved {a.save}")

    def predict(obs):
        return model.predict(obs, deterministic=True)[0]

    ret, goal, safe = evaluate(a.env, predict, 10, 1000 + a.seed)
    print(f"evaluation from 10 random starts: return {ret:.2f}, goal {goal:.0%}, safe {safe:.0%}")

    r = topocert.falsify(policy=predict, starts=a.starts, **spec)
    print(f"verdict: {r['verdict']}")
    found = []
    for piece in r["policy"]["pieces"]:
        fails = piece["falsified"]["failures"]
        print(f"swept {piece['starts']} starts: {piece['ok']} safe and at the goal, {len(fails)} failing start(s) found")
        found += fails
    for f in found[:5]:
        what = "violates the constraint" if not f["safe"] else "misses the goal"
        print(f"  from {f['start']}: {what} (worst h {f['worst_h']:+.4f}), found by {f['found_by']}")
    return 0 if found else 1


if __name__ == "__main__":
    sys.exit(main())
