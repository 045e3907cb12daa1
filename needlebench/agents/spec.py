"""An agent's spec (:class:`AgentSpec`), declared beside the agent with :func:`register_agent`.

Each built-in agent's module (or a light module of its folder: nothing heavy is imported to
declare it) calls :func:`register_agent` once per name, as ManiSkill's ``@register_env`` or
Gymnasium's ``register(id=...)``; :mod:`.registry` imports those modules and looks names up.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from ..untrusted import NAME
from . import outside
from .base import SUPERVISION, Agent
from .run_config import RunConfig, as_dict

#: Config fields that ``--set`` cannot change: what names the preset or the variant.
FIXED = frozenset({"preset", "policy"})


def _no_supervision(config: Mapping[str, Any]) -> str:
    return "none"


@dataclass(frozen=True, kw_only=True)
class AgentSpec:
    """How to build agent ``name``: ``build(run)``; ``preset_configs``, its typed config on each
    preset (its variant applied; empty: no hyperparameters), and ``default_preset`` (a name, a
    callable picking one whose docstring says how, or None: the first); ``rule(config)``, what
    it learns from with a config (:meth:`supervision`); ``description``, its docs paragraph;
    ``entry``, a built-in agent's class as ``module:ClassName``. An outside agent has its class
    ``cls`` and how it was found, ``origin`` (its ``entry``, the name it was looked up by, its
    distribution where an entry point says it); None: needlebench's own."""

    name: str
    build: Callable[[RunConfig], Agent]
    preset_configs: Mapping[str, Any] = field(default_factory=dict)
    default_preset: str | Callable[[], str] | None = None
    family: str = "baseline"
    rule: Callable[[Mapping[str, Any]], str] = _no_supervision
    variant: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    entry: str = ""
    origin: Mapping[str, Any] | None = None
    cls: type | None = None

    @property
    def presets(self) -> tuple[str, ...]:
        """Its preset names, in their declared order."""
        return tuple(self.preset_configs)

    def default(self) -> str:
        """The preset a run gets when it names none (and the protocol's is not one of these)."""
        if callable(self.default_preset):
            return self.default_preset()
        return self.default_preset or next(iter(self.preset_configs), "default")

    def configs(self, preset: str) -> Any:
        """Its typed config on ``preset`` (its variant applied)."""
        if preset not in self.preset_configs:
            raise ValueError(f"unknown preset {preset!r} for agent {self.name!r}; choose one of "
                             f"{', '.join(self.presets) or '(none)'}")
        return self.preset_configs[preset]

    def supervision(self, config: Mapping[str, Any]) -> str:
        """What it learns from with ``config`` (a results file's; fields it lacks take the
        variant's values)."""
        return self.rule({**self.variant, **config})

    def fields(self, preset: str) -> dict[str, Any]:
        """The settable hyperparameters on ``preset`` and their values (``--set key=value``)."""
        if not self.preset_configs:
            return {}
        return {k: v for k, v in as_dict(self.configs(preset)).items() if k not in FIXED}

    @property
    def source(self) -> str:
        """Where it comes from, as ``needlebench list`` shows it."""
        if self.origin is None:
            return "needlebench"
        dist, version = self.origin["dist"] or outside.distribution_of(self.cls)
        return f"{dist} {version}" if dist else f"{self.origin['entry']} (no distribution)"

    def origin_record(self) -> dict:
        """An outside agent's ``agent.origin``: entry, distribution, version and source digest
        (hashed now, from the code installed now)."""
        return outside.origin(self.cls, self.origin["entry"], self.origin["dist"])


#: Every built-in agent's spec, by name (outside ones:
#: :func:`~needlebench.agents.registry.lookup`); :mod:`.registry` orders it by class module.
AGENTS: dict[str, AgentSpec] = {}


def _overlaid(name: str, presets: Mapping[str, Any], variant: Mapping[str, Any]) -> dict:
    """Each preset's config with ``variant`` applied; one line for a bad preset or field."""
    out = {}
    for preset, config in presets.items():
        if not isinstance(preset, str) or not NAME.fullmatch(preset):
            raise ValueError(f"agent {name!r}: bad preset name {preset!r}")
        if not dataclasses.is_dataclass(config) or isinstance(config, type):
            raise ValueError(f"agent {name!r}: preset {preset!r} is {config!r}, not a dataclass "
                             "instance")
        try:
            out[preset] = dataclasses.replace(config, **variant)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"agent {name!r}: variant {dict(variant)!r} on preset {preset!r}: "
                             f"{exc}") from None
    return out


def register_agent(*, name: str, build: Callable[[RunConfig], Agent], entry: str,
                   description: str, presets: Mapping[str, Any] | None = None,
                   variant: Mapping[str, Any] | None = None,
                   default_preset: str | Callable[[], str] | None = None,
                   supervision: str | Callable[[Mapping[str, Any]], str] = "none",
                   family: str = "baseline") -> AgentSpec:
    """Declare built-in agent ``name`` and add it to :data:`AGENTS`; returns its spec.

    ``build(run)`` makes it from a resolved :class:`RunConfig` (import torch inside it, not
    above); ``entry``: its class, ``module:ClassName``; ``description``: its docs paragraph
    (Markdown); ``presets``: preset name -> config (a frozen dataclass instance: its fields are
    the ``--set`` keys), with ``variant`` (field -> value) laid over each; ``default_preset``: a
    preset name or a callable returning one (its docstring says how it picks, for the docs;
    None: the first preset); ``supervision``: a key of
    :data:`~needlebench.agents.base.SUPERVISION`, or a rule from a config to one; ``family``:
    its group in ``needlebench list``."""
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise ValueError(f"bad agent name {name!r}: letters, digits, '.', '_' or '-' (at most 64)")
    if name in AGENTS:
        raise ValueError(f"agent {name!r} is declared twice")
    if not callable(build):
        raise ValueError(f"agent {name!r}: build must be callable, got {build!r}")
    if not isinstance(entry, str) or not outside.ENTRY.fullmatch(entry):
        raise ValueError(f"agent {name!r}: entry {entry!r} is not module:ClassName")
    if not isinstance(description, str) or not description.strip():
        raise ValueError(f"agent {name!r}: description must be a non-empty paragraph, got "
                         f"{description!r}")
    if not isinstance(family, str) or not family.strip():
        raise ValueError(f"agent {name!r}: bad family {family!r}")
    variant = dict(variant or {})
    if variant and not presets:
        raise ValueError(f"agent {name!r}: variant {variant!r} needs presets to lie over")
    configs = _overlaid(name, presets or {}, variant)
    if isinstance(default_preset, str) and default_preset not in configs:
        raise ValueError(f"agent {name!r}: default_preset {default_preset!r} is not one of its "
                         f"presets ({', '.join(configs) or 'none'})")
    if default_preset is not None and not (isinstance(default_preset, str)
                                           or callable(default_preset)):
        raise ValueError(f"agent {name!r}: bad default_preset {default_preset!r}")
    rule = supervision if callable(supervision) else (lambda config: supervision)
    spec = AgentSpec(name=name, build=build, preset_configs=configs,
                     default_preset=default_preset, family=family, rule=rule, variant=variant,
                     description=description.strip(), entry=entry)
    label = spec.supervision({})
    if label not in SUPERVISION:
        raise ValueError(f"agent {name!r}: unknown supervision {label!r}; one of "
                         f"{', '.join(SUPERVISION)}")
    AGENTS[name] = spec
    return spec
