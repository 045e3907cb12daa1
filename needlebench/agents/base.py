"""The agent interface.

Every agent implements :class:`Agent`, so protocols never special-case one: ``act`` (the
evaluation action), ``reset`` (at every episode start), ``train`` (the agent owns its loop and
calls ``callback(env_steps)`` after every environment step, which is where the runner
evaluates and checkpoints; ``callback(env_steps, scalars)`` also hands over training scalars,
e.g. ``{"train/model_loss": 1.2, "episode/return": -0.1}``, which the runner logs to
TensorBoard at that step), ``save`` / ``load``. ``obs_mode`` and ``h_clutch`` tell the runner
which observations and Virtual Clutch the agent's environments need.

Agents are built by name from a resolved run (:mod:`.registry`); the runner writes that run's
record beside every checkpoint (:mod:`.run_config`).
"""

from __future__ import annotations

import json
import os
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any, Callable, Mapping, Protocol

import gymnasium as gym

from ..untrusted import read_json

EnvFactory = Callable[[], gym.Env]


class Callback(Protocol):
    """The runner's hook, called after every environment step (see the module docstring)."""

    def __call__(self, env_steps: int, scalars: Mapping[str, float] | None = None) -> object: ...


#: What a row learns from (``Agent.supervision``), as every leaderboard table shows it.
SUPERVISION = {
    "none": "nothing (a floor)",
    "reward": "the task's reward only",
    "reward+demos": "the reward and the protocol's demonstrations",
    "demos": "the protocol's demonstrations only",
    "expert": "demonstrations, then the demonstrator's label at every state it visits",
    "state-target": "the demonstrations or the demonstrator's labels, and the simulator's "
                    "state as a training target (it acts on the image)",
    "privileged": "the simulator's state",
}


class Agent(ABC):
    """An agent needlebench runs: ``act`` is all an evaluation calls; ``train`` owns its loop.

    Class attributes: ``name`` (its rows and files), ``obs_mode`` (``state``, ``rgbd``,
    ``dsa`` or ``mixed``: the observations its environments give), ``h_clutch`` (Virtual
    Clutch steps), ``supervision`` (what it learns from: a key of :data:`SUPERVISION`; an
    outside agent declares it as a class attribute). An outside agent with hyperparameters has
    a frozen dataclass ``Config`` (each field a ``--set`` key), takes ``config=`` in
    ``__init__`` and returns it from :meth:`config`; a ``presets`` dict of names to ``Config``
    instances adds presets beside ``default``.
    """

    name: str = "agent"
    obs_mode: str = "state"
    h_clutch: int = 0
    preset: str = "default"
    #: Whether training for fewer steps is exactly the first steps of a longer run (the step
    #: budget is only the training loop's bound), so a run can be carried on into a longer
    #: protocol that begins as its own (``needlebench run --from``).
    prefix_stable: bool = False

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed

    @property
    def supervision(self) -> str:
        """What the agent learns from: a key of :data:`SUPERVISION` (``privileged`` for any
        agent acting on the simulator's state)."""
        return "privileged" if self.obs_mode == "state" else "none"

    def compatible_fields(self) -> dict:
        """Config fields added or removed since some checkpoints were saved, each at the value
        that behaves as the field's absence (so those checkpoints still load)."""
        return {}

    @abstractmethod
    def act(self, obs: Any) -> int:
        """The action for ``obs`` in an evaluation episode."""

    def reset(self) -> None:
        """Called at every episode start (recurrent agents clear their state)."""

    def bind(self, env: gym.Env) -> None:
        """Called with each environment the agent will act in (the scripted agent reads it)."""

    def train(self, make_env: EnvFactory, steps: int, callback: Callback, run_dir: Path,
              start_step: int = 0, demo_steps: int = 0) -> None:
        """Learn until ``steps`` environment steps, from ``start_step`` (a resumed run's), in
        environments from ``make_env()``; call ``callback(t)`` (or ``callback(t, scalars)``)
        after every step ``t``, in order: the runner evaluates and checkpoints there.
        ``run_dir`` is for the agent's own files; ``demo_steps`` the protocol's demonstrations.
        Non-learning agents only count the steps."""
        for t in range(start_step, steps):
            callback(t + 1)

    def config(self) -> dict:
        """The agent's hyperparameters as plain data (``dataclasses.asdict(self.cfg)``): the
        run records it, and a checkpoint is rebuilt only with the same; {} without any."""
        return {}

    def save(self, directory: str | os.PathLike) -> None:
        """Write what :meth:`load` reads into ``directory`` (created): data, not code. This
        base writes ``agent.json`` (the name and :meth:`config`); an override writes its
        weights after calling ``super().save(directory)``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        (directory / "agent.json").write_text(json.dumps({"agent": self.name,
                                                         "config": self.config()}))

    def save_acting(self, directory: str | os.PathLike) -> None:
        """What ``act`` needs and nothing more (no optimiser, no replay, no critic), as data,
        for a checkpoint shipped with a leaderboard row; ``load`` reads it back for
        evaluation (not for training). Default: everything ``save`` writes."""
        self.save(directory)

    def load(self, directory: str | os.PathLike) -> None:
        """Restore the agent from ``directory``, as :meth:`save` wrote it; a checkpoint of
        another agent or config raises :class:`ValueError` (one line). Open files as data
        only (``torch.load(..., weights_only=True)``)."""
        check_checkpoint(Path(directory), self.name)


def check_checkpoint(directory: Path, name: str) -> dict:
    """The checkpoint's metadata, or a clear error if it is missing or of another agent."""
    meta = Path(directory) / "agent.json"
    if not meta.is_file():
        raise ValueError(f"{str(directory)!r} is not a needlebench checkpoint (no agent.json)")
    info = read_json(meta)
    if not isinstance(info, dict):
        raise ValueError(f"{str(meta)!r} is not an agent record (a JSON object)")
    if info.get("agent") != name:
        raise ValueError(f"checkpoint {str(directory)!r} belongs to agent {info.get('agent')!r}, "
                         f"not {name!r}")
    return info


def same_config(current: dict, saved: dict, compatible: Mapping[str, Any]) -> bool:
    """Whether a checkpoint's ``saved`` config is ``current``: equal on every field both have,
    and every field only one has (added or removed since) at its ``compatible`` value, the one
    that behaves as its absence does."""
    return all(current[k] == saved[k] if k in current and k in saved
               else k in compatible and (current if k in current else saved)[k] == compatible[k]
               for k in set(current) | set(saved))
