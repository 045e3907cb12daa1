"""The table of task ids. ``import needlebench`` registers every one with Gymnasium.

Every id comes in each task version (:mod:`~needlebench.tasks.versions`): ``-v0`` and ``-v1``
differ in what the camera sees only.

The ids add no ``TimeLimit`` (``max_episode_steps=None``): the env truncates itself at its
``horizon`` with the FSM's timeout reward, so ``gym.make(id, horizon=200)`` runs 200 steps.
"""

from __future__ import annotations

import re

import gymnasium as gym

from .heldout import HELDOUT
from .versions import VERSIONS

ENTRY_POINT = "needlebench.tasks.needle_pick:NeedlePickEnv"
#: The task a command runs when none is named: the standard needle, newest version.
DEFAULT_TASK = "NeedlePick-Standard-v1"
NEEDLES = {
    "Standard": "standard",
    "Small": "small",
    "Large": "large",
    "Irregular1": "irregular1",
    "Irregular2": "irregular2",
}
NOISE_LEVELS = {"Noise10": 0.1, "Noise50": 0.5}
#: One evaluation task per held-out needle (:mod:`~needlebench.tasks.heldout`), no noise.
HELDOUT_TASKS: dict[str, str] = {f"NeedlePick-Heldout-{part}-v0": name
                                 for name, part in HELDOUT.items()}


_VERSION = re.compile(r"-v(\d+)$")


def version_of(task_id: str) -> int:
    """The version number a task id ends with (``NeedlePick-Small-v1`` → 1)."""
    m = _VERSION.search(task_id)
    if m is None:
        raise ValueError(f"task id {task_id!r} has no -vN version suffix")
    return int(m.group(1))


def versioned(task_id: str, version: int) -> str:
    """The same task in another version: ``versioned("NeedlePick-Small-v0", 1)`` is
    ``NeedlePick-Small-v1``."""
    version_of(task_id)
    return _VERSION.sub(f"-v{version}", task_id)


def task_id(needle: str, noise: str | None = None) -> str:
    """The ``-v0`` id of a needle of :data:`NEEDLES` (``noise``: a key of :data:`NOISE_LEVELS`)."""
    return f"NeedlePick-{needle}{f'-{noise}' if noise else ''}-v0"


def _table() -> dict[str, dict]:
    base = {"NeedlePick-v0": {"needle": "standard"}}
    for name, needle in NEEDLES.items():
        base[task_id(name)] = {"needle": needle}
        for suffix, eta in NOISE_LEVELS.items():
            base[task_id(name, suffix)] = {"needle": needle, "depth_noise": eta}
    base["NeedlePick-Random-v0"] = {"needle": "random"}
    base.update({task: {"needle": needle} for task, needle in HELDOUT_TASKS.items()})
    tasks = dict(base)  # v0's kwargs carry no version: its ids are as they always were
    for number in VERSIONS:
        if number:
            tasks.update({versioned(task, number): {**kwargs, "version": number}
                          for task, kwargs in base.items()})
    return tasks


TASKS: dict[str, dict] = _table()
"""Every registered task id and the ``gym.make`` kwargs it stands for (``needle``,
``depth_noise``, ``version``): ``gym.make(id)`` builds ``NeedlePickEnv(**TASKS[id])`` (inside
Gymnasium's own checking wrappers)."""


def register_all() -> None:
    for task_id, kwargs in TASKS.items():
        if task_id not in gym.registry:
            gym.register(task_id, entry_point=ENTRY_POINT, kwargs=kwargs, max_episode_steps=None)
