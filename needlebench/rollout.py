"""One episode: ``rollout(env, policy, seed)``, the loop every evaluation, render and probe runs.

``policy(obs)`` gives each action; a caller that needs more of each step (a frame, the
demonstrator's action) records it inside its policy.
"""

from __future__ import annotations

from typing import Any, Callable

import gymnasium as gym


def rollout(env: gym.Env, policy: Callable[[Any], int], seed: int) -> tuple[dict, Any]:
    """Run one episode from ``env.reset(seed=seed)`` to its end. Returns its record as a
    results file keeps it (seed, success, return rounded to 1e-6, length) and its last
    observation."""
    obs, info = env.reset(seed=seed)
    total, length, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += float(reward)
        length += 1
        done = terminated or truncated
    return ({"seed": seed, "success": bool(info["is_success"]), "return": round(total, 6),
             "length": length}, obs)
