"""An agent's spec: how to build it, its presets, what it learns from, where it comes from."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

from . import outside
from .base import Agent
from .run_config import RunConfig, as_dict

#: Config fields that ``--set`` cannot change: what names the preset or the variant.
FIXED = frozenset({"preset", "policy"})


@dataclass(frozen=True)
class AgentSpec:
    """How to build an agent: ``build(run)``; its presets (``configs(preset)`` is the variant's
    typed config on that preset) and its default preset; ``configs`` None: no hyperparameters.
    ``supervision(config)`` is what it learns from with that config (a config of a results
    file); an outside agent has its class ``cls`` and how it was found, ``origin`` (its
    ``entry``, the name it was looked up by, its distribution where an entry point says it;
    None: needlebench's own, whose class is ``entry``); :meth:`origin_record` says the rest when
    a file needs it."""

    build: Callable[[RunConfig], Agent]
    configs: Callable[[str], Any] | None = None
    presets: tuple[str, ...] = ()
    default: Callable[[], str] | None = None
    family: str = "baseline"
    supervision: Callable[[Mapping[str, Any]], str] = lambda config: "none"
    name: str = ""
    origin: Mapping[str, Any] | None = None
    cls: type | None = None
    entry: str = ""  # a built-in agent's class, module:ClassName (its files' origin entry)

    def fields(self, preset: str) -> dict[str, Any]:
        """The settable hyperparameters on ``preset`` and their values (``--set key=value``)."""
        if self.configs is None:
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
