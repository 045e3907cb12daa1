"""Evaluation episodes/s in one process against N worker processes, and whether the two
results files agree (every field but ``created_utc`` and ``wall_time_s``).

Trains a checkpoint per agent into a temporary folder first (``smoke`` protocol: bc and
dagger on their ``smoke`` preset, scripted, DreamerfD on ``tiny``), then times
``evaluate_checkpoint`` (what ``needlebench eval`` runs: agent restore and worker start-up
included) with ``workers=1`` (this process, ``--threads`` torch threads, default 1: what each
worker uses) and ``workers=N`` side by side, and prints the ratios. ``--episodes`` cuts the
protocol's episodes per task, except for the agents named in ``--full``. Each timing also
prints the cores that other processes used meanwhile (``/proc/stat`` less this process and
its workers): on a shared machine, a ratio is only as good as that figure is near 0.

    python benchmarks/eval_speed.py --episodes 20 --full bc     # bc: all of paper-transfer
    python benchmarks/eval_speed.py --agents scripted --episodes 10 --workers 2 [--json PATH]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import tempfile
import time
from pathlib import Path

from report import Record

import needlebench  # noqa: F401  (registers the tasks)
from needlebench.protocols.parallel import cores
from needlebench.protocols.run_dir import RunOptions
from needlebench.protocols.runner import evaluate_checkpoint, train
from needlebench.protocols.specs import PROTOCOLS
from needlebench.tasks.registry import DEFAULT_TASK

PRESETS = {"bc": "smoke", "dagger": "smoke", "scripted": None, "dreamerfd": "tiny"}
TIMES = ("created_utc", "wall_time_s")


def _cpu() -> tuple[float, float]:
    """CPU seconds: the machine's busy time, and this process's and its reaped workers'."""
    with open("/proc/stat") as f:
        ticks = [int(x) for x in f.readline().split()[1:]]
    busy = (sum(ticks) - ticks[3] - ticks[4]) / os.sysconf("SC_CLK_TCK")  # less idle, iowait
    own = sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))
    return busy, own


def _untimed(path: Path) -> dict:
    return {k: v for k, v in json.loads(path.read_text()).items() if k not in TIMES}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agents", nargs="+", default=list(PRESETS), choices=list(PRESETS))
    parser.add_argument("--protocol", default="paper-transfer",
                        choices=[p.id for p in PROTOCOLS.values() if not p.trains])
    parser.add_argument("--episodes", type=int, default=None,
                        help="episodes per task (default: the protocol's)")
    parser.add_argument("--full", nargs="*", default=[],
                        help="agents that play the protocol's full episodes whatever --episodes")
    parser.add_argument("--workers", type=int, default=cores())
    parser.add_argument("--threads", type=int, default=1,
                        help="torch threads of the one-process run (default 1, as each worker)")
    parser.add_argument("--json", default=None, help="also write the numbers here")
    args = parser.parse_args()
    record = Record()
    full = PROTOCOLS[args.protocol]
    with tempfile.TemporaryDirectory(prefix="eval-speed-") as tmp:
        tmp = Path(tmp)
        rows = []
        for agent in args.agents:
            t0 = time.perf_counter()
            path = train(agent, DEFAULT_TASK, "smoke", 0, tmp / "runs",
                         preset=PRESETS[agent], progress=False,
                         options=RunOptions(threads=args.threads))
            print(f"{agent}: smoke checkpoint in {time.perf_counter() - t0:.0f} s", flush=True)
            cut = args.episodes if args.episodes and agent not in args.full else full.eval_episodes
            PROTOCOLS[full.id] = dataclasses.replace(full, eval_episodes=cut)
            n = cut * len(full.eval_tasks)
            timed, files, busy_others = {}, {}, {}
            for workers in (1, args.workers):
                t0, (busy, own) = time.perf_counter(), _cpu()
                files[workers] = evaluate_checkpoint(path.with_suffix("") / "checkpoint", full.id,
                                                     tmp / f"w{workers}", threads=args.threads,
                                                     workers=workers)
                timed[workers] = time.perf_counter() - t0
                others = ((_cpu()[0] - busy) - (_cpu()[1] - own)) / timed[workers]
                busy_others[workers] = round(others, 2)
                print(f"  {workers} worker(s): {n} episodes in {timed[workers]:.1f} s "
                      f"({n / timed[workers]:.2f}/s); other processes used {others:.2f} cores",
                      flush=True)
            same = _untimed(files[1]) == _untimed(files[args.workers])
            rows.append((agent, n, n / timed[1], n / timed[args.workers], same, busy_others))
        PROTOCOLS[full.id] = full
    print(f"\n{full.id}, 1 process against {args.workers} workers:")
    print(f"  {'agent':10s} {'episodes':>8s} {'1: eps/s':>9s} {f'{args.workers}: eps/s':>9s} "
          f"{'ratio':>6s}  files agree")
    for agent, n, one, many, same, _ in rows:
        print(f"  {agent:10s} {n:8d} {one:9.2f} {many:9.2f} {many / one:6.2f}  "
              f"{'yes' if same else 'NO'}")
    record.save(args.json, {"protocol": full.id, "workers": args.workers, "rows": [
        {"agent": a, "episodes": n, "one_per_s": one, "workers_per_s": many, "files_agree": same,
         "other_processes_cores": {str(k): v for k, v in others.items()}}
        for a, n, one, many, same, others in rows]})


if __name__ == "__main__":
    main()
