"""What the DSA image shows of the jaws while the demonstrator aligns, for each approach
(:data:`~needlebench.agents.scripted.APPROACHES`): the gripper's pixels in channel 2 (the
gripper-masked depth inside the needle's zoom box) at every x, y and yaw move, and a picture
of the three channels at each episode's first yaw move (rows: seeds; left high, right low).

    python benchmarks/approach_views.py --episodes 30 --png docs/approach-views.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import needlebench  # noqa: F401  (registers the tasks)
from needlebench.agents.scripted import APPROACHES, ScriptedAgent
from needlebench.seeds import PROBE_SEED
from needlebench.tasks.actions import TOGGLE, YAW_MINUS, YAW_PLUS, Z_MINUS, Z_PLUS
from needlebench.tasks.registry import DEFAULT_TASK


def views(task: str, approach: str, seeds: list[int]):
    """Per move kind ("x/y", "yaw"): channel-2 gripper pixels at each such move; and each
    episode's image at its first yaw move (None without one)."""
    env = gym.make(task, obs_mode="dsa")
    agent = ScriptedAgent(env, approach=approach)
    pixels, firsts = {"x/y": [], "yaw": []}, []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        first = None
        for _ in range(100):
            action = agent.act()
            if action not in (Z_MINUS, Z_PLUS, TOGGLE):
                kind = "yaw" if action in (YAW_MINUS, YAW_PLUS) else "x/y"
                pixels[kind].append(int(np.count_nonzero(obs[..., 2])))
                if kind == "yaw" and first is None:
                    first = obs.copy()
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
        firsts.append(first)
    env.close()
    return pixels, firsts


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default=DEFAULT_TASK)
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--png", type=Path, default=None, help="write the picture (6 seeds) here")
    args = p.parse_args()
    seeds = [PROBE_SEED + k for k in range(args.episodes)]
    print(f"{args.task}, {args.episodes} demonstrator episodes; channel-2 gripper pixels "
          "(of 4,096) at its moves: mean, share of moves with none")
    pictures = {}
    for approach in APPROACHES:
        pixels, firsts = views(args.task, approach, seeds)
        pictures[approach] = firsts
        text = ", ".join(f"{kind} {np.mean(v):.0f} px, {np.mean(np.array(v) == 0):.2f} none"
                         f" ({len(v)} moves)" for kind, v in pixels.items() if v)
        print(f"approach={approach}: {text}")
    if args.png is not None:
        from PIL import Image

        blank = np.zeros((64, 64, 3), np.uint8)
        rows = [np.concatenate([np.concatenate(
                    [(pictures[a][k] if pictures[a][k] is not None else blank)[..., c]
                     for c in range(3)], axis=1) for a in APPROACHES], axis=1)
                for k in range(min(6, len(seeds)))]
        image = np.concatenate(rows, axis=0)
        image[:, 3 * 64 - 1] = 255  # a line between the approaches
        Image.fromarray(image).resize((image.shape[1] * 2, image.shape[0] * 2),
                                      Image.NEAREST).save(args.png)
        print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
