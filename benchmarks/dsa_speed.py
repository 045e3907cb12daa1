"""DSA observation speed on one core: the fast spotlight path against the paper-exact path.

    python benchmarks/dsa_speed.py [--steps N]

Both run in one process, one after the other, so their ratio is meaningful on a noisy machine.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from needlebench.tasks.needle_pick import NeedlePickEnv


def steps_per_second(renderer: str, steps: int, obs_mode: str = "dsa") -> float:
    env = NeedlePickEnv(obs_mode=obs_mode, dsa_renderer=renderer)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(9)))
        if terminated or truncated:
            env.reset()
    env.close()
    return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=2000, help="fast-path steps (exact: / 40)")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    fast = steps_per_second("fast", args.steps)
    exact = steps_per_second("exact", max(20, args.steps // 40))
    mixed = steps_per_second("fast", args.steps, "mixed")
    print(f"dsa fast   {fast:8.0f} steps/s")
    print(f"dsa exact  {exact:8.1f} steps/s  (600 x 600 frame)")
    print(f"mixed fast {mixed:8.0f} steps/s")
    print(f"ratio fast / exact: {fast / exact:.1f}x")


if __name__ == "__main__":
    main()
