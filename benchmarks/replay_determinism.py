"""Does an evaluation replay? The same checkpoint's evaluation episodes, twice per torch
thread count, compared episode by episode (success, length, return).

    python benchmarks/replay_determinism.py CHECKPOINT [CHECKPOINT ...] [--threads 1,2]
        [--episodes 10]

Per checkpoint and thread count: episodes identical to the first thread count's first pass
(``same``), the largest return difference, and whether the second pass at that count is
bit-identical to its first. A thread count changes the order of torch's float reductions, as
another CPU or library build would: it is this machine's stand-in for another machine.
"""

from __future__ import annotations

import argparse

import torch

import needlebench  # noqa: F401
from needlebench.agents.registry import from_checkpoint
from needlebench.agents.run_config import read_run_record
from needlebench.protocols.runner import env_factory, evaluate
from needlebench.protocols.specs import get_protocol


def episodes(checkpoint: str, n: int) -> list[dict]:
    record = read_run_record(checkpoint)
    agent = from_checkpoint(checkpoint, device="cpu")
    env = env_factory(record["task"], agent)()
    try:
        return evaluate(agent, env, get_protocol(record["protocol"]).eval_seeds(record["seed"])[:n])
    finally:
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--threads", default="1,2")
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()
    counts = [int(t) for t in args.threads.split(",")]
    print(f"{'agent':24s} {'threads':>7s} {'same':>6s} {'max |Δreturn|':>14s} {'rerun':>6s}")
    for checkpoint in args.checkpoints:
        name = read_run_record(checkpoint)["agent"]
        base = None
        for t in counts:
            torch.set_num_threads(t)
            first, second = episodes(checkpoint, args.episodes), episodes(checkpoint, args.episodes)
            base = base or first
            same = sum(a == b for a, b in zip(first, base))
            diff = max(abs(a["return"] - b["return"]) for a, b in zip(first, base))
            print(f"{name:24s} {t:7d} {same:3d}/{len(base):<2d} {diff:14.2e} "
                  f"{'same' if first == second else 'DIFF':>6s}")


if __name__ == "__main__":
    main()
