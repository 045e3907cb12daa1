"""Agents: one interface (:class:`~needlebench.agents.base.Agent`), built by name."""

from .base import AGENTS, Agent, make_agent

__all__ = ["AGENTS", "Agent", "make_agent"]
