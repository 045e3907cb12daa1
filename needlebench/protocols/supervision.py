"""What a results file's agent learned from: its recorded ``agent.supervision`` or the rule.

Files written before the field existed take the label from the agent's name and config by
:func:`expected`, the same rule every agent's ``supervision`` property follows; a recorded
label that contradicts the rule is a problem (:func:`problem`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..agents.base import SUPERVISION

LABELS: tuple[str, ...] = tuple(SUPERVISION)  # also the leaderboard's row order
UNKNOWN = "unknown"  # an agent the rule does not know, in a file that records no label


def expected(name: str, config: Mapping[str, Any]) -> str | None:
    """The label the rule gives agent ``name`` with ``config``; None for an agent it does not
    know (any label recorded for one is taken as it is)."""
    if name == "random":
        return "none"
    if name == "scripted" or name == "ppo-state":
        return "privileged"
    if name == "ppo":
        return "reward"
    if name.startswith(("dreamerv2", "dreamerfd")):
        # As Dreamer.supervision: demonstrations unless the config turns them off.
        return "reward" if config.get("demos", True) is False else "reward+demos"
    if name in ("bc", "dagger"):
        if config.get("obs") == "state":
            return "privileged"
        return "expert" if config.get("dagger", name == "dagger") else "demos"
    return None


def supervision(agent: Mapping[str, Any]) -> str:
    """The label of a results file's ``agent`` record: recorded, else by :func:`expected`
    (:data:`UNKNOWN` where neither says)."""
    recorded = agent.get("supervision")
    if recorded is not None:
        return recorded
    return expected(agent["name"], agent.get("config") or {}) or UNKNOWN


def problem(agent: Mapping[str, Any]) -> str | None:
    """One line when the recorded label contradicts the rule for the agent, else None."""
    recorded = agent.get("supervision")
    rule = expected(agent["name"], agent.get("config") or {})
    if recorded is None or rule is None or recorded == rule:
        return None
    return (f"agent.supervision {recorded!r} contradicts agent {agent['name']!r}, whose "
            f"supervision is {rule!r}")
