"""Render a scripted-demonstrator episode so a person can look at the scene."""

from __future__ import annotations

import os
from pathlib import Path

import gymnasium as gym
import numpy as np
from PIL import Image

from .agents.scripted import ScriptedAgent


def render_episode(task: str, out: str | os.PathLike, seed: int = 0, size: int = 320) -> str:
    """Write a GIF (every step) or a PNG strip (four key frames) of one scripted episode."""
    env = gym.make(task, render_mode="rgb_array", image_size=size)
    agent = ScriptedAgent(env)
    env.reset(seed=seed)
    frames = [env.render()]
    done, info, steps = False, {}, 0
    while not done:
        _, _, terminated, truncated, info = env.step(agent.act())
        frames.append(env.render())
        steps += 1
        done = terminated or truncated
    env.close()
    out = Path(out)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    if out.suffix.lower() == ".gif":
        images = [Image.fromarray(f) for f in frames] + [Image.fromarray(frames[-1])] * 5
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=100,
                       loop=0, optimize=True)
    else:
        keys = np.linspace(0, len(frames) - 1, 4).round().astype(int)
        Image.fromarray(np.concatenate([frames[k] for k in keys], axis=1)).save(tmp, format="PNG")
    os.replace(tmp, out)
    return f"{task} seed {seed}: {'success' if info.get('is_success') else 'failure'} in {steps} steps -> {out}"
