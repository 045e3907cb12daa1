"""The env loop shared by training and demonstrations, with the Virtual Clutch's bookkeeping.

A :class:`Collector` steps an environment and records every step in a :class:`Replay` with
the action that was *executed*: idle (``IDLE`` = 9, outside the task's action space) while the
Virtual Clutch held the agent's action back. :func:`executed_action` is the same rule for an
agent that tracks its own previous action while acting.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from ..tasks.actions import IDLE, clutch_engaged
from .replay import Replay, make_step


def executed_action(action: int, step: int, h_clutch: int) -> int:
    """What the Virtual Clutch carries out at episode step ``step`` (0-based), as recorded."""
    return IDLE if clutch_engaged(step, h_clutch) else action


def executed(action: int, info: dict) -> int:
    """What a step carried out, as recorded: idle where the clutch held ``action`` back."""
    return IDLE if info.get("clutch_engaged") else action


class Collector:
    """Runs ``env`` and records its episodes in ``replay`` (``obs_mode`` picks the image)."""

    def __init__(self, env: gym.Env, obs_mode: str, replay: Replay) -> None:
        self.env, self.obs_mode, self.replay = env, obs_mode, replay

    def reset(self, seed: int) -> Any:
        obs, _ = self.env.reset(seed=seed)
        self.replay.add(make_step(obs, self.obs_mode, IDLE, 0.0, first=True))
        return obs

    def step(self, action: int, good: list[int] | None = None
             ) -> tuple[Any, float, bool, bool, dict]:
        """Step ``action``; ``good``: the actions that were as good (a demonstrator's ties)."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.replay.add(make_step(obs, self.obs_mode, executed(action, info), reward,
                                  last=terminated or truncated, terminal=terminated, good=good))
        return obs, float(reward), terminated, truncated, info

    def close(self) -> None:
        self.env.close()
