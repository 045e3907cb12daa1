"""The table of task ids. ``import needlebench`` registers every one with Gymnasium.

A task kind (:data:`KINDS`) is an environment class; each kind has an id per named needle
(:data:`~needlebench.tasks.needles.NAMED`) and depth-noise level, ``Random`` and every held-out
needle, and every id comes in each task version (:mod:`~needlebench.tasks.versions`): ``-v0``
and ``-v1`` differ in what the camera sees only.

The ids add no ``TimeLimit`` (``max_episode_steps=None``): the env truncates itself at its
``horizon`` with the FSM's timeout reward, so ``gym.make(id, horizon=200)`` runs 200 steps.
"""

from __future__ import annotations

import re

import gymnasium as gym

from .heldout import HELDOUT
from .needles import NAMED
from .versions import VERSIONS

#: The task kinds: the first word of their ids -> their environment class (``module:Class``,
#: taking the ids' ``needle``, ``depth_noise`` and ``version`` keywords).
KINDS: dict[str, str] = {
    "NeedlePick": "needlebench.tasks.needle_pick:NeedlePickEnv",
}
#: The task a command runs when none is named: the standard needle, newest version.
DEFAULT_TASK = "NeedlePick-Standard-v1"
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


def task_id(needle: str, noise: str | None = None, kind: str = "NeedlePick") -> str:
    """The ``-v0`` id of a needle's part of an id (``Standard``: a named needle capitalised;
    ``noise``: a key of :data:`NOISE_LEVELS`) in task ``kind``."""
    return f"{kind}-{needle}{f'-{noise}' if noise else ''}-v0"


def kind_of(task: str) -> str:
    """The kind of a task id (its first word): ``NeedlePick-Small-v1`` -> ``NeedlePick``."""
    return task.split("-")[0]


def task_table() -> dict[str, dict]:
    """Every task id and its environment's keywords, from :data:`KINDS`, the named needles,
    :data:`NOISE_LEVELS`, the held-out needles and the versions (read now)."""
    base = {"NeedlePick-v0": {"needle": "standard"}}  # the first id, as it always was
    for kind in KINDS:
        for needle in NAMED:
            base[task_id(needle.capitalize(), kind=kind)] = {"needle": needle}
            for suffix, eta in NOISE_LEVELS.items():
                base[task_id(needle.capitalize(), suffix, kind)] = {"needle": needle,
                                                                     "depth_noise": eta}
        base[task_id("Random", kind=kind)] = {"needle": "random"}
        base.update({task_id(f"Heldout-{part}", kind=kind): {"needle": needle}
                     for needle, part in HELDOUT.items()})
    tasks = dict(base)  # v0's kwargs carry no version: its ids are as they always were
    for number in VERSIONS:
        if number:
            tasks.update({versioned(task, number): {**kwargs, "version": number}
                          for task, kwargs in base.items()})
    return tasks


TASKS: dict[str, dict] = task_table()
"""Every registered task id and the ``gym.make`` kwargs it stands for (``needle``,
``depth_noise``, ``version``): ``gym.make(id)`` builds ``NeedlePickEnv(**TASKS[id])`` (inside
Gymnasium's own checking wrappers)."""


def register_all() -> None:
    """Register every id of :data:`TASKS` not registered yet, with its kind's class."""
    for task, kwargs in TASKS.items():
        if task not in gym.registry:
            gym.register(task, entry_point=KINDS[kind_of(task)], kwargs=kwargs,
                         max_episode_steps=None)
