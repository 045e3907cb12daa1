"""Agents: one interface (:class:`~needlebench.agents.base.Agent`); every built-in one declared
beside its class (:func:`register_agent`) into :data:`AGENTS`, a run resolved once
(:func:`resolve`, :class:`RunConfig`) and built (:func:`build`, :func:`make_agent`), or rebuilt
from a checkpoint (:func:`from_checkpoint`)."""

from .base import Agent
from .registry import AGENTS, AgentSpec, build, from_checkpoint, make_agent, resolve
from .run_config import RunConfig
from .spec import register_agent

__all__ = ["AGENTS", "Agent", "AgentSpec", "RunConfig", "build", "from_checkpoint",
           "make_agent", "register_agent", "resolve"]
