"""Save a policy at a training protocol's marks from any training loop.

A run trained outside the runner is evaluated afterwards, mark by mark, from what was saved
(``needlebench eval --agent NAME --checkpoints 'DIR/step-{step}' --protocol quick-train``):

    saver = SaveAtMarks("quick-train", "ckpts/step-{step}", agent.save)
    for step in range(1, steps + 1):
        ...  # one environment step of your loop
        saver(step)

or, with Stable-Baselines3, ``model.learn(..., callback=sb3_callback("quick-train",
"ckpts/step-{step}", save))`` (``save(directory)`` writes what your agent's ``load`` reads).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from .specs import get_protocol


class SaveAtMarks:
    """``saver(env_steps)`` after each environment step: at every evaluation mark of
    ``protocol`` it calls ``save(template.format(step=mark))`` (the directory created first)."""

    def __init__(self, protocol: str, template: str,
                 save: Callable[[Path], Any]) -> None:
        spec = get_protocol(protocol)
        if not spec.trains:
            raise ValueError(f"protocol {spec.id!r} has no training marks")
        if "{step}" not in template:
            raise ValueError(f"template {template!r} must contain {{step}}")
        self.marks, self.template, self.save = spec.eval_steps(), template, save
        self.saved: list[int] = []

    def __call__(self, env_steps: int) -> None:
        """Save every mark reached by ``env_steps`` and not saved yet (a vectorised loop
        that steps past a mark saves it at the first call after it)."""
        for mark in self.marks:
            if mark <= env_steps and mark not in self.saved:
                directory = Path(self.template.replace("{step}", str(mark)))
                directory.mkdir(parents=True, exist_ok=True)
                self.save(directory)
                self.saved.append(mark)


def sb3_callback(protocol: str, template: str, save: Callable[[Path], Any]):
    """A Stable-Baselines3 callback that saves at ``protocol``'s marks (``num_timesteps``)."""
    from stable_baselines3.common.callbacks import BaseCallback

    saver = SaveAtMarks(protocol, template, save)

    class Marks(BaseCallback):
        def _on_step(self) -> bool:
            saver(self.num_timesteps)
            return True

    return Marks()
