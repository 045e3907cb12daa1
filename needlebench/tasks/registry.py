"""The table of task ids. ``import needlebench`` registers every one with Gymnasium.

The ids add no ``TimeLimit`` (``max_episode_steps=None``): the env truncates itself at its
``horizon`` with the FSM's timeout reward, so ``gym.make(id, horizon=200)`` runs 200 steps.
"""

from __future__ import annotations

import gymnasium as gym

from .heldout import HELDOUT

ENTRY_POINT = "needlebench.tasks.needle_pick:NeedlePickEnv"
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


def _table() -> dict[str, dict]:
    tasks = {"NeedlePick-v0": {"needle": "standard"}}
    for name, needle in NEEDLES.items():
        tasks[f"NeedlePick-{name}-v0"] = {"needle": needle}
        for suffix, eta in NOISE_LEVELS.items():
            tasks[f"NeedlePick-{name}-{suffix}-v0"] = {"needle": needle, "depth_noise": eta}
    tasks["NeedlePick-Random-v0"] = {"needle": "random"}
    tasks.update({task: {"needle": needle} for task, needle in HELDOUT_TASKS.items()})
    return tasks


TASKS: dict[str, dict] = _table()


def register_all() -> None:
    for task_id, kwargs in TASKS.items():
        if task_id not in gym.registry:
            gym.register(task_id, entry_point=ENTRY_POINT, kwargs=kwargs, max_episode_steps=None)
