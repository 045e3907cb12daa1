"""Environment speed on one core: steps/s and reset time per observation mode, DSA's fast
spotlight beside its paper-exact path (one process, one after the other: their ratio holds on
a noisy machine).

    python benchmarks/env_speed.py [--steps N] [--versions 0,1] [--json PATH]

With several task versions, each case runs in each version in turn and the last column is
the newest version's steps/s over the oldest's.

Random actions; an episode that ends is reset (its reset time is counted in the steps/s).
Pinned to one CPU core so the numbers compare across machines with more cores.
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np
from report import Record

import needlebench  # noqa: F401

CASES = [
    ("state", {"obs_mode": "state"}, 1.0),
    ("rgbd 128x128", {"obs_mode": "rgbd", "image_size": 128}, 0.2),
    ("rgbd 600x600", {"obs_mode": "rgbd", "image_size": 600}, 0.02),
    ("dsa", {"obs_mode": "dsa"}, 0.4),  # the fast spotlight: an off-axis 64 x 64 render
    ("dsa exact", {"obs_mode": "dsa", "dsa_renderer": "exact"}, 0.02),  # a 600 x 600 frame
    ("mixed", {"obs_mode": "mixed"}, 0.4),
]


def measure(kwargs: dict, steps: int, task: str) -> tuple[float, float]:
    env = gym.make(task, **kwargs)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(9)))
        if terminated or truncated:
            env.reset()
    steps_per_s = steps / (time.perf_counter() - t0)
    n_resets = max(10, steps // 50)
    t0 = time.perf_counter()
    for i in range(n_resets):
        env.reset(seed=i)
    reset_ms = (time.perf_counter() - t0) / n_resets * 1e3
    env.close()
    return steps_per_s, reset_ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=5000, help="state-mode steps (others scaled)")
    parser.add_argument("--versions", default="1", help="task versions, comma-separated")
    parser.add_argument("--json", default=None, help="also write the numbers here")
    args = parser.parse_args()
    record = Record()
    versions = [int(v) for v in args.versions.split(",")]
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    head = "".join(f" {'steps/s v' + str(v):>12s} {'reset ms':>9s}" for v in versions)
    print(f"{'obs_mode':14s}{head}" + (f" {'ratio':>6s}" if len(versions) > 1 else ""))
    results, rows = {}, []
    for name, kwargs, frac in CASES:
        cells, speeds = "", []
        for v in versions:
            steps = max(20, int(args.steps * frac))
            sps, reset = measure(kwargs, steps, f"NeedlePick-Standard-v{v}")
            speeds.append(sps)
            cells += f" {sps:12.0f} {reset:9.2f}"
            rows.append({"case": name, "version": v, "steps": steps, "steps_per_s": sps,
                         "reset_ms": reset})
        results[name] = speeds[-1]
        ratio = f" {speeds[-1] / speeds[0]:6.2f}" if len(versions) > 1 else ""
        print(f"{name:14s}{cells}{ratio}", flush=True)
    print(f"ratio state / rgbd 600x600: {results['state'] / results['rgbd 600x600']:.0f}x")
    print(f"ratio dsa / dsa exact: {results['dsa'] / results['dsa exact']:.1f}x")
    record.save(args.json, {"steps": args.steps, "versions": versions, "rows": rows})


if __name__ == "__main__":
    main()
