"""Memory growth per reset: resident memory (RSS) added per 1000 resets, for every task id.

    python benchmarks/env_memory.py [--resets 10000] [--warmup 200] [--task ID]

State mode. Each task runs in its own process (a clean heap); after ``--warmup`` resets the
RSS is read, then again after ``--resets`` more (Linux: ``/proc/self/statm``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys


def rss_mb() -> float:
    """The current resident set size of this process, in MiB."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def growth(task: str, resets: int, warmup: int) -> tuple[float, float, float]:
    """(RSS after warm-up, RSS after ``resets`` more, MiB per 1000 resets) for ``task``."""
    import gymnasium as gym

    import needlebench  # noqa: F401

    env = gym.make(task)
    for seed in range(warmup):
        env.reset(seed=seed)
    before = rss_mb()
    for seed in range(resets):
        env.reset(seed=warmup + seed)
    after = rss_mb()
    env.close()
    return before, after, (after - before) / resets * 1000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--resets", type=int, default=10_000)
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--task", default=None, help="one task id, in this process")
    args = parser.parse_args()
    if args.task:
        before, after, per_1000 = growth(args.task, args.resets, args.warmup)
        print(f"{args.task:32s} {before:8.1f} {after:8.1f} {per_1000:10.2f}", flush=True)
        return
    from needlebench.tasks.registry import TASKS

    print(f"{'task':32s} {'RSS MiB':>8s} {'after':>8s} {'MiB/1000':>10s}  ({args.resets} resets)")
    for task in TASKS:
        subprocess.run([sys.executable, __file__, "--task", task, "--resets", str(args.resets),
                        "--warmup", str(args.warmup)], check=True)


if __name__ == "__main__":
    main()
