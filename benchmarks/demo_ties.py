"""How ambiguous are the demonstrator's labels, and how precisely must a cloner see?

For every decision of the demonstrator's episodes on each needle variant:

- **tie rate**: the fraction of decisions with two or more equally good actions
  (:func:`~needlebench.agents.scripted.equally_good`: after such an action, the demonstrator's
  plan closes the jaw on the wire in as few steps as after its own; a kinematic roll-out, so
  any planner with :func:`~needlebench.agents.scripted.plan`'s signature can be measured);
- **agreement at σ**: how often the action stays the same when the planner re-plans with the
  gripper tip read with Gaussian error σ mm per axis (the needle exact).

``--baseline REV`` also measures the planner of a git revision (its ``scripted.py``), on its
own episodes, so before and after come from one command::

    python benchmarks/demo_ties.py [--episodes 40] [--baseline 781b6a6]
"""

from __future__ import annotations

import argparse
import subprocess
import types
from pathlib import Path

import gymnasium as gym
import numpy as np

import needlebench  # noqa: F401
from needlebench.agents import scripted

TASKS = ("Standard", "Small", "Large", "Irregular1", "Irregular2")
SIGMAS_MM = (0.1, 0.25, 0.5)
ROOT = Path(__file__).resolve().parents[1]


def measure(plan, task: str, episodes: int, rng: np.random.Generator) -> dict[str, float]:
    env = gym.make(f"NeedlePick-{task}-v0", obs_mode="state")
    sizes, agree, steps = [], {s: 0 for s in SIGMAS_MM}, 0
    for episode in range(episodes):
        env.reset(seed=50_000 + episode)
        done = False
        while not done:
            scene = env.unwrapped.scene
            points, tangents = scene.needle_world()
            needle = (points, tangents, scene.needle.arc_length, scene.needle.wire_radius)
            tip, yaw = np.array(scene.tip, float), float(scene.yaw)
            action = plan(tip, yaw, scene.jaw_closed, scene.grasped, *needle)
            approaching = not (scene.jaw_closed or scene.grasped)
            sizes.append(len(scripted.equally_good(tip, yaw, needle, plan)) if approaching else 1)
            for sigma in SIGMAS_MM:
                noisy = tip + rng.normal(0.0, sigma, 3)
                agree[sigma] += plan(noisy, yaw, scene.jaw_closed, scene.grasped, *needle) == action
            steps += 1
            _, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
    env.close()
    sizes = np.asarray(sizes)
    return {"decisions": steps, "tie_rate": float((sizes >= 2).mean()),
            "mean_set": float(sizes.mean()),
            **{f"agree_{s}": agree[s] / steps for s in SIGMAS_MM}}


def planner_at(rev: str):
    """``plan`` from ``needlebench/agents/scripted.py`` at git revision ``rev``."""
    source = subprocess.run(["git", "show", f"{rev}:needlebench/agents/scripted.py"], cwd=ROOT,
                            check=True, capture_output=True, text=True).stdout
    source = source.replace("from ..tasks", "from needlebench.tasks").replace(
        "from .base", "from needlebench.agents.base")
    module = types.ModuleType(f"scripted_{rev}")
    exec(compile(source, f"{rev}:scripted.py", "exec"), module.__dict__)
    return module.plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--baseline", default=None, help="also measure this git revision's planner")
    args = parser.parse_args()
    planners = {"current": scripted.plan}
    if args.baseline:
        planners = {args.baseline: planner_at(args.baseline), **planners}
    print(f"{args.episodes} demonstrator episodes per variant; agreement: the action kept when "
          f"the tip is read with error σ (mm)")
    print(f"{'planner':9s} {'needle':11s} {'decisions':>9s} {'tie rate':>9s} {'mean set':>9s} "
          + " ".join(f"{'σ=' + str(s):>7s}" for s in SIGMAS_MM))
    for name, plan in planners.items():
        for task in TASKS:
            m = measure(plan, task, args.episodes, np.random.default_rng(0))
            print(f"{name:9s} {task:11s} {m['decisions']:9d} {m['tie_rate']:9.3f} "
                  f"{m['mean_set']:9.2f} " + " ".join(f"{m[f'agree_{s}']:7.3f}" for s in SIGMAS_MM),
                  flush=True)


if __name__ == "__main__":
    main()
