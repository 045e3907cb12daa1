"""The agent interface, enforced where the runner calls it.

Outside code gets things wrong; each breach ends the command with one line naming the agent
and what it did (:class:`AgentError`, a :class:`ValueError` the CLI prints), before any
results file is written: an ``act`` that raises or returns anything but an action of
``Discrete(9)`` or does not return within its time limit (:mod:`.watchdog`), a ``train``
that reports steps out of order or past its budget or returns
before it, a ``save`` that writes nothing.
"""

from __future__ import annotations

import numbers
from pathlib import Path
from typing import Any

from ..agents.base import Agent
from ..tasks.actions import N_ACTIONS
from .watchdog import limited


class AgentError(ValueError):
    """An agent that broke the interface (one line: the agent and what it did)."""


def check_action(name: str, action: Any) -> int:
    """``action`` as an int of ``Discrete(9)``, or :class:`AgentError` naming what it was."""
    if isinstance(action, bool) or not isinstance(action, numbers.Integral):
        shown = repr(action) if len(repr(action)) <= 60 else repr(action)[:57] + "..."
        raise AgentError(f"agent {name!r}: act returned {shown} ({type(action).__name__}), "
                         f"not an action of Discrete({N_ACTIONS})")
    if not 0 <= int(action) < N_ACTIONS:
        raise AgentError(f"agent {name!r}: act returned {int(action)}, outside "
                         f"Discrete({N_ACTIONS}) (0 to {N_ACTIONS - 1})")
    return int(action)


class CheckedAct:
    """``agent.act`` with its failures and bad actions as :class:`AgentError`, ended at its
    time limit (:mod:`.watchdog`); ``episode`` names the episode being played."""

    def __init__(self, agent: Agent, episode: str = "") -> None:
        self.agent, self.episode = agent, episode
        self._limited = limited(agent, "act", lambda: self.episode or "an episode")

    def __call__(self, obs: Any) -> int:
        try:
            action = self._limited(self.agent.act, obs)
        except AgentError:
            raise
        except Exception as exc:
            raise raised(self.agent.name, "act", exc) from None
        return check_action(self.agent.name, action)


def checked_act(agent: Agent, episode: str = "") -> CheckedAct:
    """``agent.act``, checked (:class:`CheckedAct`)."""
    return CheckedAct(agent, episode)


def checked_reset(agent: Agent, episode: str = "") -> None:
    """``agent.reset()``, its failure as :class:`AgentError`, ended at the act's time limit."""
    try:
        limited(agent, "reset", lambda: episode or "an episode")(agent.reset)
    except Exception as exc:
        raise raised(agent.name, "reset", exc) from None


def raised(name: str, call: str, exc: BaseException) -> AgentError:
    """The one line for agent ``name``'s ``call`` (act, train, save, ...) that raised ``exc``."""
    text = " ".join(str(exc).split())
    text = text if len(text) <= 200 else text[:197] + "..."
    return AgentError(f"agent {name!r}: {call} raised {type(exc).__name__}: {text}")


class StepCount:
    """The steps ``train`` reports through its callback: each one after the last, none past
    ``steps``; :meth:`finished` refuses a ``train`` that returned before them."""

    def __init__(self, name: str, start: int, steps: int) -> None:
        self.name, self.last, self.steps = name, start, steps

    def __call__(self, step: Any) -> int:
        if isinstance(step, bool) or not isinstance(step, numbers.Integral):
            raise AgentError(f"agent {self.name!r}: train reported step {step!r}, not an integer")
        if step > self.steps:
            raise AgentError(f"agent {self.name!r}: train reported step {step}, past its "
                             f"{self.steps} steps")
        if step != self.last + 1:
            raise AgentError(f"agent {self.name!r}: train reported step {step} after step "
                             f"{self.last} (one callback per environment step)")
        self.last = int(step)
        return self.last

    def finished(self) -> None:
        if self.last < self.steps:
            raise AgentError(f"agent {self.name!r}: train returned at step {self.last} of its "
                             f"{self.steps} steps")


def checked_load(agent: Agent, directory: Path) -> Agent:
    """``agent.load(directory)``, an outside agent's failure as one line; returns ``agent``."""
    if not Path(directory).is_dir():
        raise ValueError(f"{str(directory)!r} is not a checkpoint directory")
    try:
        agent.load(directory)
    except ValueError:
        raise
    except Exception as exc:
        raise raised(agent.name, "load", exc) from None
    return agent


def check_saved(agent: Agent, directory: Path) -> None:
    """Refuse a ``save`` that left ``directory`` without a file."""
    if not directory.is_dir() or not any(p.is_file() for p in directory.rglob("*")):
        raise AgentError(f"agent {agent.name!r}: save wrote nothing to {str(directory)!r}")
