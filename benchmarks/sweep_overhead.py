"""Sweep overhead: one `needlebench sweep` of four smoke runs against the same four
`needlebench run` commands back to back.

    python benchmarks/sweep_overhead.py [--agents random,scripted] [--seeds 0-1] [--num-cpus N]

Both sides are timed as whole commands (Python start-up and imports included; the sweep also
starts and stops a local Ray and its workers), into fresh temporary folders.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

from needlebench.sweep import parse_seeds


def timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--agents", default="random,scripted")
    parser.add_argument("--seeds", default="0-1")
    parser.add_argument("--protocol", default="smoke")
    parser.add_argument("--num-cpus", type=int, default=os.cpu_count())
    args = parser.parse_args()
    cli = [sys.executable, "-m", "needlebench.cli"]
    with tempfile.TemporaryDirectory() as tmp:
        runs = [(a, s) for a in args.agents.split(",") for s in parse_seeds(args.seeds)]
        sequential = sum(timed([*cli, "run", "--agent", a, "--seed", str(s), "--protocol",
                                args.protocol, "--out", f"{tmp}/seq"]) for a, s in runs)
        sweep = timed([*cli, "sweep", "--agents", args.agents, "--seeds", args.seeds,
                       "--protocol", args.protocol, "--num-cpus", str(args.num_cpus),
                       "--out", f"{tmp}/sweep"])
    print(f"{len(runs)} {args.protocol} runs, {os.cpu_count()} cores, sweep on "
          f"{args.num_cpus} CPUs (1 per run)")
    print(f"needlebench run x {len(runs)}, one after another: {sequential:6.1f} s")
    print(f"needlebench sweep:                     {sweep:6.1f} s")
    print(f"sweep / sequential:                    {sweep / sequential:6.2f}")


if __name__ == "__main__":
    main()
