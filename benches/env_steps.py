"""Environment steps per second from Python: topocert's Gymnasium envs at 1
and 4,096 environments (random actions, drawn before the timed loop).

    python benches/env_steps.py [--specs specs/bypass.toml specs/pillar-point.toml] [--seconds 3]

Prints one line per (spec, num_envs): median steps/s over 5 timed runs.
Safety-Gymnasium's SafetyPointGoal1-v0 is measured the same way by
benches/safety_gym_steps.py in its own venv.
"""

import argparse
import statistics
import time

import numpy as np

import topocert


def rate_single(spec, seconds):
    env = topocert.make_env(spec)
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (4096, 2)).astype(np.float32)
    n, k, t0 = 0, 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(1000):
            _, _, term, trunc, _ = env.step(acts[k])
            k = (k + 1) % len(acts)
            if term or trunc:
                env.reset()
        n += 1000
    return n / (time.perf_counter() - t0)


def rate_vector(spec, num_envs, seconds):
    env = topocert.make_vec_env(spec, num_envs)
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (8, num_envs, 2)).astype(np.float32)
    n, k, t0 = 0, 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(acts[k % 8])
        k += 1
        n += num_envs
    return n / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--specs", nargs="+", default=["specs/pillar-point.toml", "specs/bypass.toml"])
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--runs", type=int, default=5)
    a = ap.parse_args()
    for spec in a.specs:
        for n in (1, 4096):
            rates = [
                rate_single(spec, a.seconds) if n == 1 else rate_vector(spec, n, a.seconds)
                for _ in range(a.runs)
            ]
            print(f"{spec}  num_envs {n:5d}: median {statistics.median(rates):,.0f} steps/s "
                  f"(min {min(rates):,.0f}, max {max(rates):,.0f}, {a.runs} runs of {a.seconds} s)")


if __name__ == "__main__":
    main()
