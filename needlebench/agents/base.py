"""The agent interface and the agent registry.

Every agent implements :class:`Agent`, so protocols never special-case one: ``act`` (the
evaluation action), ``reset`` (at every episode start), ``train`` (the agent owns its loop and
calls ``callback(env_steps)`` after every environment step, which is where the runner
evaluates and checkpoints; ``callback(env_steps, scalars)`` also hands over training scalars,
e.g. ``{"train/model_loss": 1.2, "episode/return": -0.1}``, which the runner logs to
TensorBoard at that step), ``save`` / ``load``. ``obs_mode`` and ``h_clutch`` tell the runner
which observations and Virtual Clutch the agent's environments need.

Training writes a run record (``run.json``: agent, preset, full config, overrides, task, seed,
protocol, step, commit) beside every checkpoint; :meth:`Agent.from_checkpoint` rebuilds the
agent from it, as SB3's ``load`` does.
"""

from __future__ import annotations

import json
import os
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Protocol

import gymnasium as gym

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
    "privileged": "the simulator's state",
}


class Agent(ABC):
    name: str = "agent"
    obs_mode: str = "state"
    h_clutch: int = 0
    preset: str = "default"

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed
        self.overrides: dict[str, Any] = {}  # hyperparameters changed from the preset

    @classmethod
    def from_checkpoint(cls, directory: str | os.PathLike, device: str | None = None) -> "Agent":
        """The agent a checkpoint holds, rebuilt from its run record and loaded."""
        record = read_run_record(directory)
        name, specs = record["agent"], agent_specs()
        if name not in specs:
            raise ValueError(f"checkpoint {str(directory)!r} holds unknown agent {name!r}")
        presets = specs[name].presets
        agent = make_agent(name, seed=record["seed"], device=device,
                           preset=record["preset"] if presets else None,
                           overrides=record.get("overrides") or None)
        if not isinstance(agent, cls):
            raise ValueError(f"checkpoint {str(directory)!r} holds a {type(agent).__name__}, "
                             f"not a {cls.__name__}")
        if not same_config(agent.config(), record["config"], agent.added_fields()):
            raise ValueError(f"checkpoint {str(directory)!r}: its run record's config does not "
                             f"match agent {name!r} with preset {record['preset']!r} and "
                             f"overrides {record.get('overrides') or {}}")
        agent.load(directory)
        return agent

    @property
    def supervision(self) -> str:
        """What the agent learns from: a key of :data:`SUPERVISION` (``privileged`` for any
        agent acting on the simulator's state)."""
        return "privileged" if self.obs_mode == "state" else "none"

    def added_fields(self) -> dict:
        """Config fields added after some checkpoints were saved, each with the value that does
        what those checkpoints did (so they still load)."""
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
        """Learn for ``steps`` environment steps; non-learning agents only count them."""
        for t in range(start_step, steps):
            callback(t + 1)

    def config(self) -> dict:
        return {}

    def save(self, directory: str | os.PathLike) -> None:
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        (directory / "agent.json").write_text(json.dumps({"agent": self.name,
                                                         "config": self.config()}))

    def load(self, directory: str | os.PathLike) -> None:
        check_checkpoint(Path(directory), self.name)


def check_checkpoint(directory: Path, name: str) -> dict:
    """The checkpoint's metadata, or a clear error if it is missing or of another agent."""
    meta = Path(directory) / "agent.json"
    if not meta.is_file():
        raise ValueError(f"{str(directory)!r} is not a needlebench checkpoint (no agent.json)")
    info = json.loads(meta.read_text())
    if info.get("agent") != name:
        raise ValueError(f"checkpoint {str(directory)!r} belongs to agent {info.get('agent')!r}, "
                         f"not {name!r}")
    return info


RUN_RECORD = "run.json"


def same_config(current: dict, saved: dict, added: dict) -> bool:
    """Whether a checkpoint's ``saved`` config is ``current``: equal on every saved field, and
    every field it lacks one of ``added`` (fields added since) at its earlier behaviour."""
    missing = set(current) - set(saved)
    return (set(saved) <= set(current) and all(current[k] == saved[k] for k in saved)
            and all(k in added and current[k] == added[k] for k in missing))


def write_run_record(directory: str | os.PathLike, agent: Agent, **run: Any) -> Path:
    """Write ``run.json`` (the agent's identity plus ``run``: task, seed, protocol, ...)."""
    from ..atomic import write_atomic

    record = {"agent": agent.name, "preset": agent.preset, "seed": agent.seed,
              "config": agent.config(), "overrides": agent.overrides, **run}
    return write_atomic(Path(directory) / RUN_RECORD, json.dumps(record, indent=1) + "\n")


def read_run_record(directory: str | os.PathLike) -> dict:
    """A checkpoint's run record, or a clear error when it has none."""
    path = Path(directory) / RUN_RECORD
    if not path.is_file():
        raise ValueError(f"{str(directory)!r} has no {RUN_RECORD}: not a needlebench checkpoint, "
                         "or one written before run records (retrain it)")
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read {str(path)!r}: {exc}") from None
    if not isinstance(record, dict):
        raise ValueError(f"{str(path)!r} is not a run record (a JSON object)")
    missing = {"agent", "preset", "seed", "config", "task", "protocol", "step"} - set(record)
    if missing:
        raise ValueError(f"{str(path)!r} lacks {', '.join(sorted(missing))}")
    kinds = {"agent": str, "preset": str, "task": str, "protocol": str, "seed": int, "step": int,
             "config": dict, "overrides": dict}
    for key, kind in kinds.items():
        value = record.get(key, {} if key == "overrides" else None)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise ValueError(f"{str(path)!r}: {key} must be a {kind.__name__}, got {value!r}")
    if record["seed"] < 0 or record["step"] < 0:
        raise ValueError(f"{str(path)!r}: seed and step must be non-negative")
    return record


@dataclass(frozen=True)
class AgentSpec:
    """How to build an agent: ``factory(seed=, preset=, device=, overrides=)``, its preset names
    (the first is not necessarily the default) and, per preset, its settable hyperparameters
    with their default values (``--set key=value``)."""

    factory: Callable[..., Agent]
    presets: tuple[str, ...] = ()
    fields: Callable[[str], dict[str, Any]] | None = None
    family: str = "baseline"


AGENTS: dict[str, AgentSpec] = {}


def register(name: str, spec: AgentSpec) -> AgentSpec:
    """Register ``spec`` under ``name``."""
    AGENTS[name] = spec
    return spec


def agent_specs() -> dict[str, AgentSpec]:
    from . import _registry  # noqa: F401  (fills AGENTS)

    return AGENTS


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
    """``overrides`` (values as given or as command-line text) typed like ``defaults``,
    without those equal to the default. Unknown keys are refused with the list of valid ones.
    """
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


def check_agent(name: str, preset: str | None = None) -> AgentSpec:
    """The spec of agent ``name``; an unknown name, or a preset it does not have, is refused."""
    specs = agent_specs()
    if name not in specs:
        raise ValueError(f"unknown agent {name!r}; choose one of {', '.join(sorted(specs))}")
    spec = specs[name]
    if preset is not None and preset not in spec.presets:
        if not spec.presets:
            raise ValueError(f"agent {name!r} has no presets, got preset {preset!r}")
        raise ValueError(f"unknown preset {preset!r} for agent {name!r}; choose one of "
                         f"{', '.join(spec.presets)}")
    return spec


def make_agent(name: str, seed: int = 0, preset: str | None = None, device: str | None = None,
               overrides: Mapping[str, Any] | None = None) -> Agent:
    """Build agent ``name``; unknown names, presets and hyperparameters are refused."""
    spec = check_agent(name, preset)
    if overrides and spec.fields is None:
        raise ValueError(f"agent {name!r} has no hyperparameters to set, got "
                         f"{', '.join(overrides)}")
    return spec.factory(seed=seed, preset=preset, device=device, overrides=dict(overrides or {}))
