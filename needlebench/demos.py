"""Demonstrations: scripted-demonstrator episodes for DreamerfD's permanent demo replay.

Episodes are recorded through the same environment factory the agent trains in (same
observations, same Virtual Clutch), as replay steps (see :mod:`needlebench.agents.dreamer.replay`),
and stored losslessly as ``.npz`` episodes; :func:`export_minari` also writes them as a Minari
dataset for other offline-RL tools (``pip install 'needlebench[minari]'``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

import gymnasium as gym
import numpy as np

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


def export_minari(replay: Replay, dataset_id: str, root: str | os.PathLike, task: str) -> Path:
    """Write the demonstrations as a Minari dataset under ``root`` (images stored losslessly).

    Observations are the 64 × 64 × 3 images; actions are the executed ones, ``Discrete(10)``
    with 9 = idle (the Virtual Clutch). Returns the dataset's directory.
    """
    import minari
    from gymnasium import spaces
    from minari.data_collector import EpisodeBuffer

    os.environ["MINARI_DATASETS_PATH"] = str(Path(root).resolve())
    buffers = []
    for i, ep in enumerate(replay.episodes):
        last = ep["is_last"][1:] & ~ep["is_terminal"][1:]
        buffers.append(EpisodeBuffer(
            id=i, observations=list(ep["image"]), actions=[int(a) for a in ep["action"][1:]],
            rewards=[float(r) for r in ep["reward"][1:]],
            terminations=[bool(t) for t in ep["is_terminal"][1:]],
            truncations=[bool(t) for t in last]))
    minari.create_dataset_from_buffers(
        dataset_id, buffers, env=None, algorithm_name="needlebench scripted demonstrator",
        action_space=spaces.Discrete(IDLE + 1),
        observation_space=spaces.Box(0, 255, (64, 64, 3), np.uint8),
        description=f"Scripted demonstrations on {task}; action 9 is idle (Virtual Clutch).",
        jpeg_encoding=False,
    )
    return Path(root) / dataset_id
