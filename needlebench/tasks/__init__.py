"""Needle-picking tasks: geometry, scene, camera, FSM and the Gymnasium environment."""

from .needle_pick import NeedlePickEnv
from .registry import TASKS

__all__ = ["NeedlePickEnv", "TASKS"]
