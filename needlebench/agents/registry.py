"""Every agent name, and a run's identity resolved once.

:func:`resolve` turns what a user names (agent, preset, ``--set`` overrides, protocol, task,
seed, device, threads) into a frozen :class:`RunConfig` at the edges (``run``, ``eval``, the
sweep grid, :func:`from_checkpoint`); :func:`build` makes the agent from it, and the runner
names, hashes and records the run from it. An agent's config is a frozen dataclass; presets and
variants are overlays on it, so ``--set`` is typed and compared against the variant's own
values. The default preset is one rule (:func:`resolve`). Nothing heavy (torch, SB3) is
imported until an agent is built.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from .base import Agent, same_config
from .random import RandomAgent
from .run_config import RunConfig, read_run_record
from .scripted import ScriptedAgent

#: Config fields that ``--set`` cannot change: what names the preset or the variant.
FIXED = frozenset({"preset", "policy"})


@dataclass(frozen=True)
class AgentSpec:
    """How to build an agent: ``build(run)``; its presets (``configs(preset)`` is the variant's
    typed config on that preset) and its default preset; ``configs`` None: no hyperparameters."""

    build: Callable[[RunConfig], Agent]
    configs: Callable[[str], Any] | None = None
    presets: tuple[str, ...] = ()
    default: Callable[[], str] | None = None
    family: str = "baseline"

    def fields(self, preset: str) -> dict[str, Any]:
        """The settable hyperparameters on ``preset`` and their values (``--set key=value``)."""
        if self.configs is None:
            return {}
        return {k: v for k, v in self.configs(preset).to_dict().items() if k not in FIXED}


# ---- the agents ---------------------------------------------------------------------------

def _plain(cls) -> AgentSpec:
    return AgentSpec(lambda run: cls(seed=run.seed))


def _dreamer_default() -> str:
    import torch

    return "paper" if torch.cuda.is_available() else "cpu"


# DreamerfD and its variants: overlays on the preset, per name.
DREAMER_VARIANTS: dict[str, dict] = {
    "dreamerfd": {},
    # The authors' DreamerV2 baseline (their Dreamer.yaml): BC weight 0 and the scalar inputs;
    # their demonstrations stay in the replay, with their batch's updates, and the clutch.
    "dreamerv2": {"bc": 0.0, "obs": "mixed"},
    # DreamerV2 with no demonstrations at all (the reward alone), image and scalars.
    "dreamerv2-no-demos": {"demos": False, "bc": 0.0, "obs": "mixed", "h_clutch": 0},
    "dreamerfd-no-bc": {"bc": 0.0},
    "dreamerfd-no-actor-grad": {"reinforce": 0.0},
    "dreamerfd-no-dsa": {"obs": "mixed"},
    "dreamerfd-no-clutch": {"h_clutch": 0},
}


def _dreamer(name: str) -> AgentSpec:
    from .dreamer.config import PRESETS

    def configs(preset: str):
        return PRESETS[preset].replace(**DREAMER_VARIANTS[name])

    def build(run: RunConfig) -> Agent:
        from .dreamer.agent import Dreamer

        return Dreamer(run.config, name=name, seed=run.seed, device=run.device)

    return AgentSpec(build, configs, tuple(PRESETS), _dreamer_default, "DreamerV2 family")


def _ppo(name: str) -> AgentSpec:
    from .ppo import PRESETS, VARIANTS

    def build(run: RunConfig) -> Agent:
        from .ppo import PPOAgent

        return PPOAgent(run.config, name=name, seed=run.seed, preset=run.preset,
                        device=run.device)

    return AgentSpec(build, lambda p: PRESETS[p].replace(**VARIANTS[name]), tuple(PRESETS),
                     lambda: "default")


def _cloner(name: str) -> AgentSpec:
    from .cloning.config import PRESETS, VARIANTS

    def build(run: RunConfig) -> Agent:
        from .cloning.agent import Cloner

        return Cloner(run.config, name=name, seed=run.seed, device=run.device)

    return AgentSpec(build, lambda p: PRESETS[p].replace(**VARIANTS[name]), tuple(PRESETS),
                     lambda: "cpu", "cloning")


#: Every agent, by name.
AGENTS: dict[str, AgentSpec] = {
    "random": _plain(RandomAgent),
    "scripted": _plain(ScriptedAgent),
    **{name: _dreamer(name) for name in DREAMER_VARIANTS},
    "ppo": _ppo("ppo"),
    "ppo-state": _ppo("ppo-state"),
    "bc": _cloner("bc"),
    "dagger": _cloner("dagger"),
}


# ---- resolving a run ----------------------------------------------------------------------

def check_agent(name: str, preset: str | None = None) -> AgentSpec:
    """The spec of agent ``name``; an unknown name, or a preset it does not have, is refused."""
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; choose one of {', '.join(sorted(AGENTS))}")
    spec = AGENTS[name]
    if preset is not None and preset not in spec.presets:
        if not spec.presets:
            raise ValueError(f"agent {name!r} has no presets, got preset {preset!r}")
        raise ValueError(f"unknown preset {preset!r} for agent {name!r}; choose one of "
                         f"{', '.join(spec.presets)}")
    return spec


def resolve(agent: str, preset: str | None = None, overrides: Mapping[str, Any] | None = None,
            *, protocol_preset: str | None = None, **run: Any) -> RunConfig:
    """The :class:`RunConfig` of ``agent``: ``preset``, else the protocol's preset
    (``protocol_preset``) where the agent has it, else the agent's default; ``overrides``
    (values as given or as command-line text) typed against that preset's variant. ``run``:
    seed, task, protocol, device, threads. Unknown names, presets and keys are refused."""
    spec = check_agent(agent, preset)
    if spec.configs is None:
        if overrides:
            raise ValueError(f"agent {agent!r} has no hyperparameters to set, got "
                             f"{', '.join(overrides)}")
        return RunConfig(agent, **run)  # preset "default": the label of agents without presets
    if preset is None:
        preset = protocol_preset if protocol_preset in spec.presets else spec.default()
    config = spec.configs(preset)
    changes = typed_overrides(agent, spec.fields(preset), overrides)
    return RunConfig(agent, config.replace(**changes), preset, changes, **run)


def build(run: RunConfig) -> Agent:
    """The agent of ``run``, untrained."""
    return check_agent(run.agent).build(run)


def make_agent(name: str, seed: int = 0, preset: str | None = None, device: str | None = None,
               overrides: Mapping[str, Any] | None = None) -> Agent:
    """Build agent ``name`` (:func:`resolve`, then :func:`build`)."""
    return build(resolve(name, preset, overrides, seed=seed, device=device))


def from_checkpoint(directory: str | os.PathLike, device: str | None = None,
                    kind: type[Agent] = Agent) -> Agent:
    """The agent a checkpoint holds, rebuilt from its run record alone and loaded."""
    return restore(directory, device, kind)[1]


def restore(directory: str | os.PathLike, device: str | None = None,
            kind: type[Agent] = Agent) -> tuple[RunConfig, Agent]:
    """A checkpoint's run, resolved again from its run record, and its agent loaded."""
    record = read_run_record(directory)
    name = record["agent"]
    if name not in AGENTS:
        raise ValueError(f"checkpoint {str(directory)!r} holds unknown agent {name!r}")
    run = resolve(name, record["preset"] if AGENTS[name].presets else None,
                  record.get("overrides") or None, seed=record["seed"], task=record["task"],
                  protocol=record["protocol"], device=device)
    agent = build(run)
    if not isinstance(agent, kind):
        raise ValueError(f"checkpoint {str(directory)!r} holds a {type(agent).__name__}, "
                         f"not a {kind.__name__}")
    if not same_config(agent.config(), record["config"], agent.compatible_fields()):
        raise ValueError(f"checkpoint {str(directory)!r}: its run record's config does not "
                         f"match agent {name!r} with preset {record['preset']!r} and "
                         f"overrides {record.get('overrides') or {}}")
    agent.load(directory)
    return run, agent


# ---- typed overrides ----------------------------------------------------------------------

def _parse(agent: str, key: str, value: Any, default: Any) -> Any:
    kind = type(default)
    if isinstance(value, str) and kind is not str:
        text = value.strip().lower()
        try:
            if kind is bool:
                if text not in ("true", "false", "1", "0", "yes", "no"):
                    raise ValueError
                return text in ("true", "1", "yes")
            return kind(text)
        except ValueError:
            raise ValueError(f"{agent}: {key}={value!r} is not of type {kind.__name__}") from None
    if kind is float and type(value) is int:
        return float(value)
    if type(value) is not kind:
        raise ValueError(f"{agent}: {key}={value!r} is not of type {kind.__name__}")
    return value


def typed_overrides(agent: str, defaults: Mapping[str, Any],
                    overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    """``overrides`` typed like ``defaults``, without those equal to the default. Unknown keys
    are refused with the list of valid ones."""
    out = {}
    for key, value in (overrides or {}).items():
        if key not in defaults:
            raise ValueError(f"{agent} has no hyperparameter {key!r}; valid: "
                             f"{', '.join(sorted(defaults))}")
        typed = _parse(agent, key, value, defaults[key])
        if typed != defaults[key]:  # the preset's own value changes nothing
            out[key] = typed
    return out


def parse_set(items: list[str]) -> dict[str, str]:
    """``["key=value", ...]`` (the CLI's ``--set``) as a mapping; later keys win."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set expects key=value, got {item!r}")
        out[key.strip()] = value.strip()
    return out
