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

``--success`` measures only the demonstrator's outcome instead: success rate and the median
and longest successful episode, on reset seeds 0, 1, ... (``--tasks heldout`` adds every
held-out needle)::

    python benchmarks/demo_ties.py --success [--episodes 100] [--tasks heldout] [--json PATH]
"""

from __future__ import annotations

import argparse
import subprocess
import types
from pathlib import Path

import gymnasium as gym
import numpy as np
from report import Record

import needlebench  # noqa: F401
from needlebench.agents import scripted
from needlebench.agents.scripted import ScriptedAgent
from needlebench.rollout import rollout
from needlebench.tasks.registry import HELDOUT_TASKS

TASKS = ("Standard", "Small", "Large", "Irregular1", "Irregular2")
SIGMAS_MM = (0.1, 0.25, 0.5)
ROOT = Path(__file__).resolve().parents[1]


def measure(plan, task: str, episodes: int, rng: np.random.Generator) -> dict[str, float]:
    env = gym.make(f"NeedlePick-{task}-v0", obs_mode="state")
    sizes, agree = [], {s: 0 for s in SIGMAS_MM}

    def act(obs) -> int:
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
        return action

    steps = sum(rollout(env, act, 50_000 + episode)[0]["length"] for episode in range(episodes))
    env.close()
    sizes = np.asarray(sizes)
    return {"decisions": steps, "tie_rate": float((sizes >= 2).mean()),
            "mean_set": float(sizes.mean()),
            **{f"agree_{s}": agree[s] / steps for s in SIGMAS_MM}}


def success(task: str, episodes: int) -> dict:
    """The demonstrator's successes, median and longest successful episode on ``task``."""
    env = gym.make(task)
    agent = ScriptedAgent(env)
    runs = [rollout(env, agent.act, seed)[0] for seed in range(episodes)]
    env.close()
    lengths = [r["length"] for r in runs if r["success"]]
    return {"task": task, "episodes": episodes, "successes": len(lengths),
            "median_steps": float(np.median(lengths)) if lengths else None,
            "max_steps": max(lengths, default=0)}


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
    parser.add_argument("--success", action="store_true",
                        help="only the demonstrator's success and episode lengths")
    parser.add_argument("--tasks", nargs="+", default=[f"NeedlePick-{t}-v0" for t in TASKS],
                        help="with --success: task ids, or 'heldout' for every held-out needle")
    parser.add_argument("--json", default=None, help="with --success: also write them here")
    args = parser.parse_args()
    if args.success:
        record, rows = Record(), []
        print(f"{'task':32s} {'success':>8s} {'median steps':>13s} {'max steps':>10s}")
        for name in args.tasks:
            for task in HELDOUT_TASKS if name == "heldout" else [name]:
                rows.append(success(task, args.episodes))
                r = rows[-1]
                print(f"{task:32s} {r['successes'] / r['episodes']:8.2f} "
                      f"{r['median_steps'] or 0:13.0f} {r['max_steps']:10d}", flush=True)
        record.save(args.json, {"rows": rows})
        return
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
