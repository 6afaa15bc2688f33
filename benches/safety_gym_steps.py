"""Safety-Gymnasium's SafetyPointGoal1-v0 steps per second, measured as
benches/env_steps.py measures topocert's environments: one env stepped
with random actions drawn before the timed loop, and 4,096 copies in
Gymnasium's SyncVectorEnv (Safety-Gymnasium has no batched stepper).

    bash benches/setup_safety_venv.sh
    benches/.venv-safety/bin/python benches/safety_gym_steps.py [--seconds 2] [--vector 4096]
"""

import argparse
import statistics
import time

import numpy as np
import safety_gymnasium


def rate_single(seconds):
    env = safety_gymnasium.make("SafetyPointGoal1-v0")
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (4096, 2)).astype(np.float32)
    n, k, t0 = 0, 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(200):
            _, _, _, term, trunc, _ = env.step(acts[k])
            k = (k + 1) % len(acts)
            if term or trunc:
                env.reset()
        n += 200
    return n / (time.perf_counter() - t0)


def rate_vector(num_envs, seconds):
    env = safety_gymnasium.vector.make("SafetyPointGoal1-v0", num_envs=num_envs, asynchronous=False)
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (num_envs, 2)).astype(np.float32)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(acts)
        n += num_envs
    return n / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--vector", type=int, default=4096)
    a = ap.parse_args()
    for n in (1, a.vector):
        rates = [rate_single(a.seconds) if n == 1 else rate_vector(n, a.seconds) for _ in range(a.runs)]
        print(f"SafetyPointGoal1-v0  num_envs {n:5d}: median {statistics.median(rates):,.0f} steps/s "
              f"(min {min(rates):,.0f}, max {max(rates):,.0f}, {a.runs} runs of {a.seconds} s)")


if __name__ == "__main__":
    main()
