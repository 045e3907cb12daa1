"""Wrappers: the Virtual Clutch, and DSA / mixed images computed from an ``rgbd`` env."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import dsa
from .actions import TOGGLE, clutch_engaged

H_CLUTCH = 6


def make_env(task: str, obs_mode: str = "state", h_clutch: int = 0, **kwargs: Any) -> gym.Env:
    """``gym.make(task, obs_mode=obs_mode, **kwargs)``, in a :class:`VirtualClutch` when
    ``h_clutch`` > 0: the one way an agent's environment is made."""
    env = gym.make(task, obs_mode=obs_mode, **kwargs)
    return VirtualClutch(env, h_clutch) if h_clutch else env


class VirtualClutch(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """For the first ``h_clutch`` steps of an episode the agent's action is not carried out.

    (Paper, "Virtual Clutch": the world model's first posteriors are poor, so the first
    actions are not executed.) While the clutch is engaged a closed jaw is opened first, else
    the gripper idles (:meth:`NeedlePickEnv.idle_next_step`); the agent's action is still
    checked. ``info["clutch_engaged"]`` says whether the step's action was replaced.
    ``h_clutch=0`` disables the clutch. The wrapper is recorded in ``env.spec``, so
    ``gym.make(env.spec)`` rebuilds the clutched env.
    """

    def __init__(self, env: gym.Env, h_clutch: int = H_CLUTCH) -> None:
        if not (isinstance(h_clutch, (int, np.integer)) and not isinstance(h_clutch, bool)
                and h_clutch >= 0):
            raise ValueError(f"h_clutch must be a non-negative integer, got {h_clutch!r}")
        gym.utils.RecordConstructorArgs.__init__(self, h_clutch=int(h_clutch))
        gym.Wrapper.__init__(self, env)
        self.h_clutch = int(h_clutch)
        self._t = 0

    def reset(self, **kwargs):
        self._t = 0
        obs, info = self.env.reset(**kwargs)
        info["clutch_engaged"] = self.h_clutch > 0
        return obs, info

    def step(self, action):
        engaged = clutch_engaged(self._t, self.h_clutch)
        if engaged:
            base = self.env.unwrapped
            if base.scene.jaw_closed:
                base.check_action(action)  # a bad action is still an error
                action = TOGGLE
            else:
                base.idle_next_step()
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._t += 1  # a refused action takes no clutch step
        info["clutch_engaged"] = engaged
        return obs, reward, terminated, truncated, info


def _rgbd_keys(env: gym.Env, wrapper: str) -> None:
    need = {"rgb", "depth", "gripper_state", "fsm_state"}
    space = env.observation_space
    if not isinstance(space, spaces.Dict) or not need <= set(space.spaces):
        raise ValueError(f"{wrapper} needs an rgbd observation (keys {sorted(need)}), "
                         f"got {space}")


class DSAObservation(gym.ObservationWrapper):
    """The paper-exact DSA image computed from any ``rgbd`` observation."""

    def __init__(self, env: gym.Env, margin: float = dsa.ZOOM_MARGIN,
                 mask_source: str = "color") -> None:
        _rgbd_keys(env, "DSAObservation")
        if mask_source not in dsa.MASK_SOURCES:
            raise ValueError(f"unknown mask_source {mask_source!r}; choose 'color' or 'sim'")
        if mask_source == "sim" and "segmentation" not in env.observation_space.spaces:
            raise ValueError("mask_source='sim' needs a 'segmentation' entry in the observation")
        super().__init__(env)
        self.margin, self.mask_source = margin, mask_source
        self.observation_space = spaces.Box(0, 255, (dsa.OUT, dsa.OUT, 3), np.uint8)

    def observation(self, obs: dict[str, Any]) -> np.ndarray:
        return dsa.dsa_exact(obs["rgb"], obs["depth"], obs.get("segmentation"),
                             bool(obs["gripper_state"]), int(obs["fsm_state"]),
                             self.margin, self.mask_source)


class MixedObservation(gym.ObservationWrapper):
    """The DreamerV2 baseline's mixed image (plus the two scalars) from an ``rgbd`` env."""

    def __init__(self, env: gym.Env) -> None:
        _rgbd_keys(env, "MixedObservation")
        super().__init__(env)
        space = env.observation_space
        self.observation_space = spaces.Dict({
            "image": spaces.Box(0, 255, (dsa.OUT, dsa.OUT, 3), np.uint8),
            "gripper_state": space["gripper_state"], "fsm_state": space["fsm_state"],
        })

    def observation(self, obs: dict[str, Any]) -> dict[str, Any]:
        return {"image": dsa.mixed_image(obs["rgb"], obs["depth"]),
                "gripper_state": obs["gripper_state"], "fsm_state": obs["fsm_state"]}
