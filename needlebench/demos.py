"""Demonstrations: scripted-demonstrator episodes for DreamerfD's permanent demo replay.

Episodes are recorded through the same environment factory the agent trains in (same
observations, same Virtual Clutch), as replay steps (see :mod:`needlebench.agents.dreamer.replay`),
and stored losslessly as ``.npz`` episodes.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

import gymnasium as gym

from .agents.dreamer.replay import Replay, make_step
from .agents.scripted import ScriptedAgent
from .tasks.needle_pick import IDLE


def collect_demos(make_env: Callable[[], gym.Env], steps: int, directory: str | os.PathLike,
                  obs_mode: str, seed: int = 10_000) -> Replay:
    """A replay with at least ``steps`` demonstration steps (reused from ``directory``)."""
    replay = Replay(directory)
    if len(replay) >= steps:
        return replay
    env = make_env()
    agent = ScriptedAgent(env)
    episode = replay.n_episodes
    while len(replay) < steps:
        obs, _ = env.reset(seed=seed + episode)
        replay.add(make_step(obs, obs_mode, IDLE, 0.0, first=True))
        done = False
        while not done:
            action = agent.act()
            obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            executed = IDLE if info.get("clutch_engaged") else action
            replay.add(make_step(obs, obs_mode, executed, reward, last=done, terminal=terminated))
        episode += 1
    env.close()
    return replay
