"""One episode: ``rollout(env, policy, seed)``, the loop every evaluation, render and probe runs.

``policy(obs)`` gives each action; ``on_step(obs, action, info)`` (optional) sees the
observation an action was chosen on, the action, and the step's ``info``, before the next
action is chosen. The episode's record is what a results file keeps of it.
"""

from __future__ import annotations

from typing import Any, Callable

import gymnasium as gym


def rollout(env: gym.Env, policy: Callable[[Any], int], seed: int,
            on_step: Callable[[Any, int, dict], None] | None = None) -> dict:
    """Run one episode from ``env.reset(seed=seed)`` to its end; returns its record: seed,
    success, return (rounded to 1e-6), length, and the last observation (``"last_obs"``)."""
    obs, info = env.reset(seed=seed)
    total, length, done = 0.0, 0, False
    while not done:
        action = policy(obs)
        chosen_on = obs
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        length += 1
        done = terminated or truncated
        if on_step is not None:
            on_step(chosen_on, action, info)
    return {"seed": seed, "success": bool(info["is_success"]), "return": round(total, 6),
            "length": length, "last_obs": obs}


def record(episode: dict) -> dict:
    """An episode's record without its last observation (as results files keep it)."""
    return {k: v for k, v in episode.items() if k != "last_obs"}
