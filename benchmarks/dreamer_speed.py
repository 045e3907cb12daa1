"""DreamerfD training speed: gradient updates per second and policy-step latency per preset.

    python benchmarks/dreamer_speed.py [--presets tiny small cpu paper] [--device cpu|cuda]
                                       [--json PATH]
    python benchmarks/dreamer_speed.py --compare [--baseline REV] [--rounds 3]

Batches come from a small synthetic replay of DSA-shaped episodes (speed does not depend on
content); an update includes the policy and demonstration batches, as in DreamerfD.

``--compare`` checks the ``--baseline`` revision (any commit; default ``HEAD``, so a change
in the working tree is timed against the last commit) out in a temporary git worktree and
times it and this checkout alternately, each in a fresh process with the same preset, threads
and update count, then prints the median updates/s of each and their ``ratio``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_UPDATES = {"tiny": 50, "small": 20, "cpu": 10, "cpu-authors": 10, "paper": 3}


def synthetic_replay(steps: int = 400, seed: int = 0):
    import numpy as np

    try:
        from needlebench.agents.replay import Replay
    except ImportError:  # the baseline commit's location
        from needlebench.agents.dreamer.replay import Replay
    rng = np.random.default_rng(seed)
    replay = Replay()
    for _ in range(0, steps, 50):
        n = 50
        replay.add_episode({
            "image": rng.integers(0, 255, (n, 64, 64, 3), dtype=np.uint8),
            "scalars": np.zeros((n, 5), np.float32),
            "action": rng.integers(0, 10, n), "reward": np.full(n, -0.001, np.float32),
            "is_first": np.arange(n) == 0, "is_last": np.arange(n) == n - 1,
            "is_terminal": np.zeros(n, bool),
        }, save=False)
    return replay


def measure(name: str, device: str, updates: int) -> tuple[float, float]:
    import numpy as np
    import torch

    from needlebench.agents.dreamer.agent import Dreamer
    from needlebench.agents.dreamer.config import preset

    agent = Dreamer(preset(name), device=device)
    replay = synthetic_replay()
    agent.update(replay, replay)  # warm-up (allocations, cuDNN autotuning)
    if device == "cuda":
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    for _ in range(updates):
        agent.update(replay, replay)
    if device == "cuda":
        torch.cuda.synchronize()
    ups = updates / (time.perf_counter() - t0)
    obs = np.zeros((64, 64, 3), np.uint8)
    agent.reset()
    agent.act(obs)
    t0 = time.perf_counter()
    for _ in range(50):
        agent.act(obs)
    latency = (time.perf_counter() - t0) / 50 * 1e3
    return ups, latency


def _worker(tree: Path, name: str, device: str, updates: int, threads: int) -> dict:
    """Time one preset in a fresh process that imports needlebench from ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    code = ("import json, sys, torch; torch.set_num_threads(%d); sys.path.insert(0, %r); "
            "import dreamer_speed as b, needlebench; u, a = b.measure(%r, %r, %d); "
            "print(json.dumps({'ups': u, 'act_ms': a, 'module': needlebench.__file__}))"
            % (threads, str(ROOT / "benchmarks"), name, device, updates))
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tree, capture_output=True,
                         text=True, check=True).stdout
    result = json.loads(out.strip().splitlines()[-1])
    assert Path(result["module"]).resolve().is_relative_to(tree.resolve()), result["module"]
    return result


def compare(presets: list[str], baseline: str, rounds: int, updates: int, device: str,
            threads: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "baseline"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(tree), baseline],
                       cwd=ROOT, check=True)
        try:
            print(f"baseline {baseline} (worktree) against this checkout; device {device}, "
                  f"{threads} torch threads, {rounds} alternating rounds per preset")
            for name in presets:
                n = updates or DEFAULT_UPDATES[name]
                probe = subprocess.run([sys.executable, "-c", "from needlebench.agents.dreamer."
                                        f"config import PRESETS; assert {name!r} in PRESETS"],
                                       env={**os.environ, "PYTHONPATH": str(tree)}, cwd=tree,
                                       capture_output=True)
                if probe.returncode:
                    print(f"{name:6s} skipped: the baseline has no such preset")
                    continue
                runs: dict[str, list[dict]] = {"baseline": [], "current": []}
                for _ in range(rounds):
                    runs["baseline"].append(_worker(tree, name, device, n, threads))
                    runs["current"].append(_worker(ROOT, name, device, n, threads))
                med = {side: statistics.median(r["ups"] for r in rs) for side, rs in runs.items()}
                act = {side: statistics.median(r["act_ms"] for r in rs)
                       for side, rs in runs.items()}
                print(f"{name:6s} baseline {med['baseline']:7.2f} updates/s "
                      f"({act['baseline']:.2f} ms/act)  current {med['current']:7.2f} updates/s "
                      f"({act['current']:.2f} ms/act)  ratio {med['current'] / med['baseline']:.2f}")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT,
                           check=False)


def main() -> None:
    import torch

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--presets", nargs="+", default=["tiny", "small", "cpu", "paper"])
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--updates", type=int, default=0, help="per preset (0: by preset)")
    parser.add_argument("--threads", type=int, default=torch.get_num_threads(),
                        help="torch threads (default: torch's own, one per core)")
    parser.add_argument("--compare", action="store_true",
                        help="time --baseline and this checkout alternately; print the ratio")
    parser.add_argument("--baseline", default="HEAD", help="any git revision (default HEAD)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", default=None, help="also write the numbers here (not --compare)")
    args = parser.parse_args()
    if args.compare:
        compare(args.presets, args.baseline, args.rounds, args.updates, args.device, args.threads)
        return
    from report import Record

    record, rows = Record(), []
    torch.set_num_threads(args.threads)
    print(f"device {args.device}, torch {torch.__version__}, threads {torch.get_num_threads()}")
    print(f"{'preset':8s} {'updates/s':>10s} {'act ms':>8s}")
    for name in args.presets:
        n = args.updates or (DEFAULT_UPDATES[name] if args.device == "cpu" else 100)
        ups, latency = measure(name, args.device, n)
        rows.append({"preset": name, "updates": n, "updates_per_s": ups, "act_ms": latency})
        print(f"{name:8s} {ups:10.2f} {latency:8.2f}")
    record.save(args.json, {"device": args.device, "torch": torch.__version__,
                            "threads": torch.get_num_threads(), "rows": rows})


if __name__ == "__main__":
    main()
