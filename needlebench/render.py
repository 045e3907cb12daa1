"""Render an episode so a person can look at it: the scripted demonstrator's, or an evaluation
episode of any trained agent from its checkpoint."""

from __future__ import annotations

import os
from pathlib import Path

import gymnasium as gym
import numpy as np
from PIL import Image, ImageDraw

from .agents.scripted import ScriptedAgent
from .atomic import atomic_path
from .rollout import rollout
from .tasks import dsa
from .tasks.actions import ACTION_NAMES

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
    agent, frames = ScriptedAgent(env), []

    def act(obs) -> int:
        frames.append(frame(obs))
        return agent.act()

    episode, last = rollout(env, act, seed)
    frames.append(frame(last))
    env.close()
    # DSA panels are wide: key frames stack down; camera frames side by side.
    _save(frames, Path(out), stack=0 if obs_mode == "dsa" else 1)
    result = "success" if episode["success"] else "failure"
    return f"{task} seed {seed}: {result} in {episode['length']} steps -> {out}"


def _label(frame: np.ndarray, text: str) -> np.ndarray:
    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    draw.rectangle((0, 0, 8 + 7 * len(text), 16), fill=(0, 0, 0))
    draw.text((4, 2), text, fill=(255, 255, 255))
    return np.asarray(image)


def _save(frames: list[np.ndarray], out: Path, stack: int = 0) -> None:
    """Every frame as a GIF, or four key frames stacked along ``stack`` as a PNG."""
    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".gif":
            images = [Image.fromarray(f) for f in frames] + [Image.fromarray(frames[-1])] * 5
            images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                           duration=100, loop=0, optimize=True)
        else:
            keys = np.linspace(0, len(frames) - 1, 4).round().astype(int)
            Image.fromarray(np.concatenate([frames[k] for k in keys], axis=stack)).save(
                tmp, format="PNG")


def render_checkpoint(checkpoint: str | os.PathLike, out: str | os.PathLike,
                      seed: int | None = None, size: int = 320, task: str | None = None,
                      trust_code: bool = False) -> str:
    """A GIF (every step) or PNG (four key frames) of one greedy episode of a trained agent:
    the camera frame beside the agent's image input (the three DSA channels), the action taken
    on each frame. ``seed``: the first evaluation episode of its run by default; ``task``: its
    training task by default. An outside agent is rebuilt only with ``trust_code`` (that runs
    its code)."""
    from .agents.registry import restore
    from .protocols.episodes import env_factory
    from .protocols.guard import checked_act
    from .protocols.specs import get_protocol

    run, agent = restore(checkpoint, trust_code=trust_code)
    task = task or run.task
    seed = get_protocol(run.protocol).eval_seeds(run.seed)[0] if seed is None else seed
    env = env_factory(task, agent, render_mode="rgb_array")()
    agent.bind(env)
    agent.reset()
    act_checked = checked_act(agent)
    frames = []

    def frame(obs, text: str) -> np.ndarray:
        camera = np.asarray(Image.fromarray(env.render()).resize((size, size), Image.BILINEAR))
        image = obs.get("image") if isinstance(obs, dict) else obs
        parts = [camera]
        if isinstance(image, np.ndarray) and image.shape == (dsa.OUT, dsa.OUT, 3):
            parts += [_gray(image[..., c], size) for c in range(3)]
        return _label(np.concatenate(parts, axis=1), text)

    def act(obs) -> int:
        action = act_checked(obs)
        frames.append(frame(obs, f"step {len(frames)}: {ACTION_NAMES[action]}"))
        return action

    episode, last = rollout(env, act, seed)
    t, result = episode["length"], "success" if episode["success"] else "failure"
    frames.append(frame(last, f"step {t}: {result}"))
    env.close()
    _save(frames, Path(out))
    return f"{agent.name} on {task} seed {seed}: {result} in {t} steps -> {out}"
