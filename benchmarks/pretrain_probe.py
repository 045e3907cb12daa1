"""What DreamerfD's demonstration-only pretraining alone achieves: cloning accuracy and
closed-loop success, without any reinforcement learning.

A quick-train run's first evaluation (2k steps) mostly measures this phase, so a change to
the task, the demonstrator or the agent that breaks cloning shows here in minutes instead of a
46-minute run. It builds the agent (``--preset``, ``--set``), collects ``--demo-steps``
demonstrations as a training run does (the seed's own), runs the preset's
``pretrain_updates`` on them and reports cloning accuracy on fresh demonstrations, and greedy
and sampled closed-loop success on the same fresh episodes (seeds no run uses):

    python benchmarks/pretrain_probe.py [--preset small] [--set KEY=VALUE ...] [--episodes 30]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import torch
from checkpoint_probe import cloning_accuracy, greedy_and_sampled

import needlebench  # noqa: F401
from needlebench.agents.base import make_agent, parse_set
from needlebench.agents.demos import collect_demos
from needlebench.agents.replay import Replay
from needlebench.protocols.runner import env_factory
from needlebench.protocols.specs import PROTOCOLS
from needlebench.seeds import PROBE_SEED, demo_seed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="dreamerfd")
    parser.add_argument("--preset", default="small")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--task", default="NeedlePick-Standard-v0")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--demo-steps", type=int, default=PROTOCOLS["quick-train"].demo_steps)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    agent = make_agent(args.agent, args.seed, args.preset, "cpu", parse_set(args.set))
    make_env = env_factory(args.task, agent)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        demos = collect_demos(make_env, args.demo_steps, f"{tmp}/train", agent.obs_mode,
                              demo_seed(args.seed), sets=agent.cfg.bc_set)
        fresh = collect_demos(make_env, 1500, f"{tmp}/fresh", agent.obs_mode, PROBE_SEED,
                              sets=True)
    burst = [agent.update(Replay(), demos) for _ in range(agent.cfg.pretrain_updates)]
    exact, in_set, n = cloning_accuracy(agent, fresh)
    wins = greedy_and_sampled(agent, make_env, args.episodes)
    print(f"{args.preset} {' '.join(args.set)}: {agent.cfg.pretrain_updates} updates on "
          f"{len(demos)} demo steps, bc_loss {burst[-1].get('bc_loss', float('nan')):.3f}; "
          f"{n} fresh decisions: exact {exact:.3f}, in the tie set {in_set:.3f}; closed loop: "
          + ", ".join(f"{k} {v}/{args.episodes}" for k, v in wins.items())
          + f"; {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
