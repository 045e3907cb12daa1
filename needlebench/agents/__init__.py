"""Agents: one interface (:class:`~needlebench.agents.base.Agent`), built by name
(:func:`~needlebench.agents.base.make_agent`); :func:`~needlebench.agents.base.agent_specs`
lists every name with its presets and settable hyperparameters."""

from .base import AGENTS, Agent, AgentSpec, agent_specs, make_agent

__all__ = ["AGENTS", "Agent", "AgentSpec", "agent_specs", "make_agent"]
