"""How precisely must a cloner see the scene to match the demonstrator's actions?

Replays demonstrator episodes and, at every step, re-plans with the gripper tip read with
Gaussian error (σ mm on each axis; needle pose exact). Prints how often the action stays the
same. The planner rounds offsets to the 2 mm action lattice and picks among grasp points, so
its action jumps at boundaries; the agreement at σ is the best action accuracy a cloner can
reach if it localises the tip relative to the needle only to σ.

    python benchmarks/demo_sensitivity.py [--episodes 40] [--task NeedlePick-Standard-v0]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import needlebench  # noqa: F401
from needlebench.agents.scripted import plan

SIGMAS_MM = (0.1, 0.25, 0.5, 1.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--draws", type=int, default=10, help="perturbed re-plans per step")
    parser.add_argument("--task", default="NeedlePick-Standard-v0")
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    env = gym.make(args.task, obs_mode="state")
    agree = {s: 0 for s in SIGMAS_MM}
    steps = 0
    for episode in range(args.episodes):
        env.reset(seed=50_000 + episode)
        done = False
        while not done:
            scene = env.unwrapped.scene
            points, tangents = scene.needle_world()
            needle = scene.needle

            def act(tip: np.ndarray, scene=scene, points=points, tangents=tangents,
                    needle=needle) -> int:
                return plan(tip, scene.yaw, scene.jaw_closed, scene.grasped, points, tangents,
                            needle.arc_length, needle.wire_radius)

            action = act(scene.tip)
            for sigma in SIGMAS_MM:
                agree[sigma] += sum(act(scene.tip + rng.normal(0.0, sigma, 3)) == action
                                    for _ in range(args.draws))
            steps += 1
            _, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
    env.close()
    print(f"{args.task}: {steps} demonstrator steps, {args.draws} draws each")
    for sigma in SIGMAS_MM:
        share = agree[sigma] / (steps * args.draws)
        print(f"tip error σ = {sigma:4.2f} mm: action agreement {share:.3f}")


if __name__ == "__main__":
    main()
