"""What a results file's agent learned from: its recorded ``agent.supervision`` or the agent's.

Each built-in agent states its own rule (:func:`~needlebench.agents.registry.builtin_supervision`,
from its config); files written before the field existed take the label from it, and a recorded
label that contradicts it is a problem (:func:`problem`). An outside agent's label is taken as
declared: its code is never imported to check it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..agents.base import SUPERVISION
from ..agents.registry import builtin_supervision

LABELS: tuple[str, ...] = tuple(SUPERVISION)  # also the leaderboard's row order
UNKNOWN = "unknown"  # an agent the rule does not know, in a file that records no label


def expected(name: str, config: Mapping[str, Any]) -> str | None:
    """The label built-in agent ``name`` has with ``config``; None for any other agent (any
    label recorded for one is taken as declared)."""
    return builtin_supervision(name, config)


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
