"""The task's arguments and reset options, checked (a bad value is one clear ``ValueError``),
and the observation space each ``obs_mode`` declares."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from . import dsa, fsm
from .actions import STATE_FIELDS, WORKSPACE_MM
from .camera import MAX_DEPTH_MM

OBS_MODES = ("state", "rgbd", "dsa", "mixed")
DSA_RENDERERS = ("fast", "exact")
RENDER_MODES = ("rgb_array",)
STATE_LOW, STATE_HIGH = np.array(list(STATE_FIELDS.values()), dtype=np.float32).T


def _real(value: Any) -> bool:
    """A finite real number (bools are not numbers here)."""
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)) and math.isfinite(value))


def check_arguments(obs_mode: str, depth_noise: float, image_size: int, render_mode: str | None,
                    horizon: int, dsa_renderer: str, zoom_margin: float,
                    mask_source: str) -> None:
    """Refuse any argument of :class:`~needlebench.tasks.needle_pick.NeedlePickEnv` outside
    its documented range, naming it."""
    if obs_mode not in OBS_MODES:
        raise ValueError(f"unknown obs_mode {obs_mode!r}; choose one of {', '.join(OBS_MODES)}")
    if dsa_renderer not in DSA_RENDERERS:
        raise ValueError(f"unknown dsa_renderer {dsa_renderer!r}; choose 'fast' or 'exact'")
    if mask_source not in dsa.MASK_SOURCES:
        raise ValueError(f"unknown mask_source {mask_source!r}; choose 'color' or 'sim'")
    if not (_real(zoom_margin) and 0.0 <= zoom_margin <= 5.0):
        raise ValueError(f"zoom_margin must be a number in [0, 5], got {zoom_margin!r}")
    if render_mode not in (None, *RENDER_MODES):
        raise ValueError(f"unsupported render_mode {render_mode!r}; use 'rgb_array' or None")
    if not (_real(depth_noise) and 0.0 <= depth_noise <= 1.0):
        raise ValueError(f"depth_noise must be a number in [0, 1], got {depth_noise!r}")
    if not (_real(image_size) and isinstance(image_size, (int, np.integer))
            and 16 <= image_size <= 2048):
        raise ValueError(f"image_size must be an integer in [16, 2048], got {image_size!r}")
    if not (_real(horizon) and isinstance(horizon, (int, np.integer)) and horizon >= 1):
        raise ValueError(f"horizon must be a positive integer, got {horizon!r}")


def reset_poses(options: Any) -> dict[str, list[float]]:
    """``reset``'s ``options`` (None or a mapping of ``needle_pose``, ``gripper_pose``),
    checked: the poses it gives."""
    if options is not None and not isinstance(options, Mapping):
        raise ValueError(f"reset options must be a dict or None, got {options!r}")
    options = dict(options or {})
    unknown = sorted(set(options) - {"needle_pose", "gripper_pose"}, key=repr)
    if unknown:
        raise ValueError(f"unknown reset options {unknown}; known: needle_pose, gripper_pose")
    return {k: pose_option(v, k) for k, v in options.items()}


def pose_option(value: Any, name: str) -> list[float]:
    """``needle_pose`` (x, y, yaw) or ``gripper_pose`` (x, y, z, yaw), checked."""
    n = 3 if name == "needle_pose" else 4
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"reset option {name} must be {n} finite numbers, got {value!r}")
    box = WORKSPACE_MM
    if n == 4 and (np.any(arr[:3] < box[:, 0]) or np.any(arr[:3] > box[:, 1])):
        ranges = ", ".join(f"{a}: {lo:g}..{hi:g}" for a, (lo, hi) in zip("xyz", box))
        raise ValueError(f"reset option {name}={value!r} puts the tip outside the workspace "
                         f"({ranges} mm)")
    if abs(arr[-1]) > 2 * np.pi:
        raise ValueError(f"reset option {name}={value!r}: yaw {arr[-1]:g} rad is outside "
                         "±2π")
    return arr.tolist()


def observation_space(obs_mode: str, image_size: int) -> spaces.Space:
    """The observation space of ``obs_mode`` (the env's docstring describes each)."""
    scalars = {"gripper_state": spaces.Discrete(2),
               "fsm_state": spaces.Discrete(len(fsm.FSMState))}
    if obs_mode == "state":
        return spaces.Box(STATE_LOW, STATE_HIGH, dtype=np.float32)
    if obs_mode == "dsa":
        return spaces.Box(0, 255, (dsa.OUT, dsa.OUT, 3), np.uint8)
    if obs_mode == "mixed":
        return spaces.Dict(
            {"image": spaces.Box(0, 255, (dsa.OUT, dsa.OUT, 3), np.uint8), **scalars})
    s = image_size
    return spaces.Dict({
        "rgb": spaces.Box(0, 255, (s, s, 3), np.uint8),
        "depth": spaces.Box(0, 255, (s, s, 1), np.uint8),
        "depth_mm": spaces.Box(0.0, MAX_DEPTH_MM, (s, s), np.float32),
        "segmentation": spaces.Box(0, 3, (s, s), np.uint8),
        **scalars,
    })
