"""Scripted demonstrator success rate and episode length per needle variant.

    python benchmarks/scripted_success.py [--episodes 100] [--tasks heldout | TASK ...]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import needlebench  # noqa: F401
from needlebench.agents.scripted import ScriptedAgent
from needlebench.tasks.registry import HELDOUT_TASKS

TASKS = ["NeedlePick-Standard-v0", "NeedlePick-Small-v0", "NeedlePick-Large-v0",
         "NeedlePick-Irregular1-v0", "NeedlePick-Irregular2-v0", "NeedlePick-Random-v0"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--tasks", nargs="+", default=TASKS,
                        help="task ids, or 'heldout' for every held-out needle's task")
    args = parser.parse_args()
    tasks = [t for name in args.tasks for t in (HELDOUT_TASKS if name == "heldout" else [name])]
    print(f"{'task':32s} {'success':>8s} {'median steps':>13s} {'max steps':>10s}")
    for task in tasks:
        env = gym.make(task)
        agent = ScriptedAgent(env)
        wins, lengths = 0, []
        for seed in range(args.episodes):
            env.reset(seed=seed)
            steps, done, info = 0, False, {}
            while not done:
                _, _, terminated, truncated, info = env.step(agent.act())
                steps += 1
                done = terminated or truncated
            if info["is_success"]:
                wins += 1
                lengths.append(steps)
        env.close()
        print(f"{task:32s} {wins / args.episodes:8.2f} {np.median(lengths):13.0f} "
              f"{max(lengths, default=0):10d}")


if __name__ == "__main__":
    main()
