"""Every agent name, and a run's identity resolved once.

Each built-in agent declares itself beside its class (:func:`~.spec.register_agent`); this
module finds the declaring modules by their source, imports them (:data:`DECLARING`) and
looks a name up: a built-in one, ``package.module:ClassName`` or an installed entry point
(:func:`lookup`). :func:`resolve` turns what a user names (agent, preset, ``--set``
overrides, protocol, task, seed, device, threads) into a frozen :class:`RunConfig`
that carries the spec it was resolved from, so a run looks its agent up once; :func:`build`
makes the agent from it, and the runner names, hashes and records the run from it. An agent's
config is a frozen dataclass; presets and variants are overlays on it, so ``--set`` is typed
and compared against the variant's own values. Nothing heavy (torch, SB3) is imported until an
agent is built.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import os
from pathlib import Path
from typing import Any, Mapping

from ..version import __version__
from . import outside
from .base import Agent, same_config
from .overrides import typed_overrides
from .run_config import RunConfig, read_run_record
from .spec import AGENTS, AgentSpec


def declaring(root: Path, package: str) -> tuple[str, ...]:
    """The modules under folder ``root`` (package ``package``) that import ``register_agent``
    (its ``__init__`` files aside), by path: found by reading their source, none imported."""
    found = []
    for path in sorted(root.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        if path.name == "__init__.py" or "register_agent" not in text:
            continue
        if any(isinstance(node, ast.ImportFrom) and any(a.name == "register_agent"
                                                          for a in node.names)
               for node in ast.parse(text).body):
            found.append(".".join((package, *path.relative_to(root).with_suffix("").parts)))
    return tuple(found)


#: The modules that declare the built-in agents, imported in this order (a new agent's module
#: is found here by its declaration alone).
DECLARING = declaring(Path(__file__).parent, __package__)
for _module in DECLARING:
    importlib.import_module(_module)
# Listed by their class's module, in declaration order within one: not by import order.
_SPECS = sorted(AGENTS.values(), key=lambda spec: spec.entry.partition(":")[0])
AGENTS.clear()
AGENTS.update((spec.name, spec) for spec in _SPECS)


def _outside(cls: type, given: str, dist: tuple[str | None, str | None] | None = None) -> AgentSpec:
    """The spec of an outside agent class (checked), named ``given`` by the user."""
    outside.check_class(cls, given)
    name = outside.display_name(cls, given)
    if name in AGENTS:
        raise ValueError(f"agent {given!r}: its name {name!r} is a built-in agent's; a plugin "
                         "may not shadow one")
    entry = given if outside.is_entry(given) else f"{cls.__module__}:{cls.__qualname__}"
    config_class = getattr(cls, "Config", None)
    presets = outside.presets(cls, given)

    def build(run: RunConfig) -> Agent:
        try:
            agent = (cls(seed=run.seed, config=run.config) if config_class is not None
                     else cls(seed=run.seed))
        except Exception as exc:
            raise ValueError(f"agent {name!r}: {cls.__name__}(seed=..."
                             f"{', config=...' if config_class else ''}) raised "
                             f"{type(exc).__name__}: {exc}") from None
        if getattr(agent, "name", "agent") == "agent":
            agent.name = name  # base Agent.save and check_checkpoint write and read it
        return agent

    return AgentSpec(name=name, build=build, preset_configs=presets, default_preset="default",
                     family="outside", rule=lambda config: cls.supervision,
                     origin={"entry": entry, "lookup": given, "dist": dist}, cls=cls)


def lookup(name: str) -> AgentSpec:
    """The spec of agent ``name``: a built-in name, ``package.module:ClassName`` (imported
    now) or an entry point of the group ``needlebench.agents`` (loaded now)."""
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"bad agent name {name!r}")
    if name in AGENTS:
        return AGENTS[name]
    if outside.is_entry(name):
        return _outside(outside.import_class(name), name)
    point = outside.find_entry_point(name)
    if point is None:
        raise ValueError(f"unknown agent {name!r}; choose one of {', '.join(sorted(AGENTS))}, "
                         "an installed plugin's name, or package.module:ClassName")
    try:
        cls = point.load()
    except Exception as exc:
        raise ValueError(f"agent {name!r}: its entry point {point.value!r} failed to load: "
                         f"{type(exc).__name__}: {exc}") from None
    dist = getattr(point, "dist", None)
    return _outside(cls, name, (dist.name, dist.version) if dist is not None else None)


def plugins() -> list[tuple[str, str, str]]:
    """(name, value, distribution) of every installed entry point, none imported."""
    out = []
    for point in outside.entry_points():
        dist = getattr(point, "dist", None)
        out.append((point.name, point.value,
                    f"{dist.name} {dist.version}" if dist is not None else "?"))
    return sorted(out)


def origin_of(run: RunConfig, agent: Agent, commit: str | None = None) -> dict:
    """Where ``run``'s agent comes from (a results file's ``agent.origin``): an outside
    agent's entry, distribution, version and source digest; needlebench's own, with its
    ``commit``."""
    spec = spec_of(run)
    if spec.origin is not None:
        return spec.origin_record()
    cls = type(agent)
    return {**outside.origin(cls, f"{cls.__module__}:{cls.__qualname__}",
                             ("needlebench", __version__)), "commit": commit}


def builtin_supervision(name: str, config: Mapping[str, Any]) -> str | None:
    """What built-in agent ``name`` learns from with ``config``; None for any other name
    (an outside agent's label is taken as declared; its code is never imported for it)."""
    spec = AGENTS.get(name)
    return None if spec is None else spec.supervision(config)


# ---- resolving a run ----------------------------------------------------------------------

def _check_preset(spec: AgentSpec, label: str, preset: str | None) -> AgentSpec:
    if preset is not None and preset not in spec.presets:
        if not spec.presets:
            raise ValueError(f"agent {label!r} has no presets, got preset {preset!r}")
        raise ValueError(f"unknown preset {preset!r} for agent {label!r}; choose one of "
                         f"{', '.join(spec.presets)}")
    return spec


def check_agent(name: str, preset: str | None = None) -> AgentSpec:
    """The spec of agent ``name`` (:func:`lookup`); a preset it does not have is refused."""
    return _check_preset(lookup(name), name, preset)


def resolve(agent: str, preset: str | None = None, overrides: Mapping[str, Any] | None = None,
            *, protocol_preset: str | None = None, **run: Any) -> RunConfig:
    """The :class:`RunConfig` of ``agent`` (looked up once; the run carries its spec):
    ``preset``, else the protocol's preset (``protocol_preset``) where the agent has it, else
    the agent's default; ``overrides`` (values as given or as command-line text) typed against
    that preset's variant. ``run``: seed, task, protocol, device, threads. Unknown names,
    presets and keys are refused."""
    return _resolved(check_agent(agent, preset), agent, preset, overrides, protocol_preset, run)


def _resolved(spec: AgentSpec, label: str, preset: str | None,
              overrides: Mapping[str, Any] | None, protocol_preset: str | None,
              run: Mapping[str, Any]) -> RunConfig:
    """:func:`resolve` on a spec looked up already (``label``: the name it was given)."""
    _check_preset(spec, label, preset)
    entry = None if spec.origin is None else spec.origin["lookup"]
    if not spec.presets:
        if overrides:
            raise ValueError(f"agent {label!r} has no hyperparameters to set, got "
                             f"{', '.join(overrides)}")
        return RunConfig(spec.name, entry=entry, spec=spec, **run)  # preset "default"
    if preset is None:
        preset = protocol_preset if protocol_preset in spec.presets else spec.default()
    config = spec.configs(preset)
    changes = typed_overrides(spec.name, spec.fields(preset), overrides)
    try:
        config = dataclasses.replace(config, **changes)
    except (TypeError, ValueError) as exc:  # the config's own checks of the new values
        raise ValueError(f"{spec.name}: {exc}") from None
    return RunConfig(spec.name, config, preset, changes, entry=entry, spec=spec, **run)


def spec_of(run: RunConfig) -> AgentSpec:
    """The spec ``run`` was resolved from: the one it carries, else looked up (its entry for
    an outside agent)."""
    return run.spec if run.spec is not None else lookup(run.entry or run.agent)


def build(run: RunConfig) -> Agent:
    """The agent of ``run``, untrained."""
    return spec_of(run).build(run)


def make_agent(name: str, seed: int = 0, preset: str | None = None, device: str | None = None,
               overrides: Mapping[str, Any] | None = None) -> Agent:
    """Build agent ``name`` (:func:`resolve`, then :func:`build`)."""
    return build(resolve(name, preset, overrides, seed=seed, device=device))


def from_checkpoint(directory: str | os.PathLike, device: str | None = None,
                    kind: type[Agent] = Agent, trust_code: bool = False) -> Agent:
    """The agent a checkpoint holds, rebuilt from its run record alone and loaded."""
    return restore(directory, device, kind, trust_code)[1]


def restore(directory: str | os.PathLike, device: str | None = None,
            kind: type[Agent] = Agent, trust_code: bool = False) -> tuple[RunConfig, Agent]:
    """A checkpoint's run, resolved again from its run record, and its agent loaded.

    A record naming an outside agent is refused unless ``trust_code``: rebuilding it imports
    and runs that code."""
    record = read_run_record(directory)
    name, entry = record["agent"], record.get("entry")
    if entry is None and name not in AGENTS:
        raise ValueError(f"checkpoint {str(directory)!r} holds unknown agent {name!r}")
    if entry is not None and not trust_code:
        raise ValueError(f"checkpoint {str(directory)!r} holds outside agent {entry!r}: "
                         "rebuilding it imports and runs that code; pass --trust-code if you "
                         "trust it")
    spec = lookup(entry or name)
    run = _resolved(spec, entry or name, record["preset"] if spec.presets else None,
                    record.get("overrides") or None, None,
                    {"seed": record["seed"], "task": record["task"],
                     "protocol": record["protocol"], "device": device})
    agent = build(run)
    if not isinstance(agent, kind):
        raise ValueError(f"checkpoint {str(directory)!r} holds a {type(agent).__name__}, "
                         f"not a {kind.__name__}")
    if not same_config(agent.config() or run.config_dict(), record["config"],
                       agent.compatible_fields()):
        raise ValueError(f"checkpoint {str(directory)!r}: its run record's config does not "
                         f"match agent {name!r} with preset {record['preset']!r} and "
                         f"overrides {record.get('overrides') or {}}")
    agent.load(directory)
    return run, agent
