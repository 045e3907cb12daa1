"""Needle-picking tasks: geometry, scene, camera, FSM and the Gymnasium environment.

``NeedlePickEnv`` is imported on first use, so that the pure modules (``actions``, ``fsm``,
``dsa``'s encoding) start no PyBullet.
"""

from .registry import TASKS

__all__ = ["NeedlePickEnv", "TASKS"]


def __getattr__(name: str):
    if name == "NeedlePickEnv":
        from .needle_pick import NeedlePickEnv

        return NeedlePickEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
