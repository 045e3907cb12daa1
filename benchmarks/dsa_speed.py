"""DSA observation speed on one core: the fast spotlight path against the paper-exact path.

    python benchmarks/dsa_speed.py [--steps N]

Both run in one process, one after the other, so their ratio is meaningful on a noisy machine.
"""

from __future__ import annotations

import argparse
import os

from env_speed import measure  # same folder: run as a script


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=2000, help="fast-path steps (exact: / 40)")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    fast, _ = measure({"obs_mode": "dsa", "dsa_renderer": "fast"}, args.steps)
    exact, _ = measure({"obs_mode": "dsa", "dsa_renderer": "exact"}, max(20, args.steps // 40))
    mixed, _ = measure({"obs_mode": "mixed", "dsa_renderer": "fast"}, args.steps)
    print(f"dsa fast   {fast:8.0f} steps/s")
    print(f"dsa exact  {exact:8.1f} steps/s  (600 x 600 frame)")
    print(f"mixed fast {mixed:8.0f} steps/s")
    print(f"ratio fast / exact: {fast / exact:.1f}x")


if __name__ == "__main__":
    main()
