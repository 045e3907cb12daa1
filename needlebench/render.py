"""Render a scripted-demonstrator episode so a person can look at the scene."""

from __future__ import annotations

import os
from pathlib import Path

import gymnasium as gym
import numpy as np
from PIL import Image

from .agents.scripted import ScriptedAgent
from .atomic import atomic_path
from .tasks import dsa

PANELS = {"rgb": "camera RGB", "dsa": "RGB | depth | DSA channels 0, 1, 2"}


def _gray(channel: np.ndarray, size: int) -> np.ndarray:
    img = Image.fromarray(channel).resize((size, size), Image.NEAREST)
    return np.repeat(np.asarray(img)[..., None], 3, axis=2)


def _dsa_panel(obs: dict, size: int) -> np.ndarray:
    """RGB, depth and the three DSA channels side by side, each ``size`` pixels tall."""
    rgb = np.asarray(Image.fromarray(obs["rgb"]).resize((size, size), Image.BILINEAR))
    image = dsa.dsa_exact(obs["rgb"], obs["depth"], obs["segmentation"],
                          bool(obs["gripper_state"]), int(obs["fsm_state"]))
    parts = [rgb, _gray(obs["depth"][..., 0], size)] + [_gray(image[..., c], size) for c in range(3)]
    return np.concatenate(parts, axis=1)


def render_episode(task: str, out: str | os.PathLike, seed: int = 0, size: int = 320,
                   obs_mode: str = "rgb") -> str:
    """Write a GIF (every step) or a PNG strip (four key frames) of one scripted episode.

    ``obs_mode="rgb"`` shows the camera; ``"dsa"`` shows RGB, depth and the three DSA channels
    (paper-exact path, 600 × 600 camera) side by side.
    """
    if obs_mode not in PANELS:
        raise ValueError(f"unknown render obs_mode {obs_mode!r}; choose one of {sorted(PANELS)}")
    if obs_mode == "dsa":
        env = gym.make(task, obs_mode="rgbd")

        def frame(obs):
            return _dsa_panel(obs, size)
    else:
        env = gym.make(task, render_mode="rgb_array", image_size=size)

        def frame(obs):
            return env.render()
    agent = ScriptedAgent(env)
    obs, _ = env.reset(seed=seed)
    frames = [frame(obs)]
    done, info, steps = False, {}, 0
    while not done:
        obs, _, terminated, truncated, info = env.step(agent.act())
        frames.append(frame(obs))
        steps += 1
        done = terminated or truncated
    env.close()
    out = Path(out)
    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".gif":
            images = [Image.fromarray(f) for f in frames] + [Image.fromarray(frames[-1])] * 5
            images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                           duration=100, loop=0, optimize=True)
        else:
            keys = np.linspace(0, len(frames) - 1, 4).round().astype(int)
            stack = 0 if obs_mode == "dsa" else 1  # DSA panels are wide: stack key frames down
            Image.fromarray(np.concatenate([frames[k] for k in keys], axis=stack)).save(
                tmp, format="PNG")
    result = "success" if info.get("is_success") else "failure"
    return f"{task} seed {seed}: {result} in {steps} steps -> {out}"
