"""Evaluation episodes: the agent's environments and one episode per seed, by ``act`` alone."""

from __future__ import annotations

from typing import Any, Callable

import gymnasium as gym

from ..agents.base import Agent
from ..rollout import rollout
from ..tasks.wrappers import make_env
from .guard import AgentError, checked_act, checked_reset


def env_factory(task: str, agent: Agent, **kwargs: Any) -> Callable[[], gym.Env]:
    """Environments with the agent's observations and Virtual Clutch (``kwargs``: more
    arguments of the env, e.g. ``render_mode``)."""
    return lambda: make_env(task, agent.obs_mode, agent.h_clutch, **kwargs)


def evaluate(agent: Agent, env: gym.Env, seeds: list[int]) -> list[dict]:
    """One episode per seed, actions from ``agent.act``; returns the per-episode records.
    An agent that breaks the interface ends it (:class:`~.guard.AgentError`, naming the
    episode)."""
    agent.bind(env)
    act, episodes = checked_act(agent), []
    task = env.spec.id if env.spec is not None else "its task"
    for seed in seeds:
        act.episode = f"episode seed {seed} on {task}"
        try:
            checked_reset(agent, act.episode)
            episodes.append(rollout(env, act, seed)[0])
        except AgentError as exc:
            raise AgentError(f"{exc} ({act.episode})") from None
    return episodes
