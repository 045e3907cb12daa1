"""Agents from outside needlebench: ``package.module:ClassName`` or an entry point.

An outside agent is a subclass of :class:`~needlebench.agents.base.Agent` that declares
``supervision`` (a key of :data:`~needlebench.agents.base.SUPERVISION`) as a class attribute,
and ``obs_mode`` / ``h_clutch`` where it needs other observations than the state; with
hyperparameters it has a frozen dataclass ``Config`` and is built as
``Class(seed=..., config=Class.Config(...))``, else as ``Class(seed=...)``; its presets are
``default`` (``Config()``) and those of a ``presets`` dict of names to ``Config`` instances.

Entry points of the group :data:`GROUP` are looked up by name on use (one
``importlib.metadata`` query), never imported all at start. Importing outside code runs it:
only names a user gives (``--agent``), or a checkpoint's record with ``--trust-code``, are
imported. :func:`origin` says where a class comes from: its entry, distribution, version and
the SHA-256 of its package's source files.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.metadata as metadata
import inspect
import re
import sys
from pathlib import Path
from typing import Any, Mapping

from ..untrusted import NAME
from .base import SUPERVISION, Agent

GROUP = "needlebench.agents"
ENTRY = re.compile(r"[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*:[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*")


def is_entry(name: str) -> bool:
    """Whether ``name`` is written as ``package.module:ClassName``."""
    return ":" in name


def entry_points() -> list[metadata.EntryPoint]:
    """Every entry point of :data:`GROUP` installed (their code is not imported)."""
    return list(metadata.entry_points(group=GROUP))


def find_entry_point(name: str) -> metadata.EntryPoint | None:
    """The entry point ``name`` of :data:`GROUP`, if one is installed."""
    found = list(metadata.entry_points(group=GROUP, name=name))
    return found[0] if found else None


def import_class(entry: str, label: str | None = None) -> type:
    """The class ``entry`` (``package.module:ClassName``) names, imported; one line for a
    malformed entry, a missing module or attribute."""
    label = label or entry
    if not ENTRY.fullmatch(entry):
        raise ValueError(f"agent {label!r}: {entry!r} is not package.module:ClassName")
    module_name, _, attr = entry.partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"agent {label!r}: cannot import {module_name!r}: {exc}") from None
    except Exception as exc:  # the module itself fails on import
        raise ValueError(f"agent {label!r}: importing {module_name!r} raised "
                         f"{type(exc).__name__}: {exc}") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"agent {label!r}: {module_name!r} has no {attr!r}")
        obj = getattr(obj, part)
    return obj


def check_class(cls: Any, label: str) -> None:
    """Refuse, in one line, a class that is not an outside agent (see the module)."""
    if not (isinstance(cls, type) and issubclass(cls, Agent)):
        raise ValueError(f"agent {label!r}: {cls!r} is not a subclass of needlebench.agents.Agent")
    if inspect.isabstract(cls):
        missing = ", ".join(sorted(cls.__abstractmethods__))
        raise ValueError(f"agent {label!r}: {cls.__name__} does not implement {missing}")
    declared = inspect.getattr_static(cls, "supervision")
    if not isinstance(declared, str):
        raise ValueError(f"agent {label!r}: {cls.__name__} must declare supervision as a class "
                         f"attribute, one of {', '.join(SUPERVISION)}")
    if declared not in SUPERVISION:
        raise ValueError(f"agent {label!r}: unknown supervision {declared!r}; one of "
                         f"{', '.join(SUPERVISION)}")
    from ..tasks.arguments import OBS_MODES

    if cls.obs_mode not in OBS_MODES:
        raise ValueError(f"agent {label!r}: obs_mode {cls.obs_mode!r} is not one of "
                         f"{', '.join(OBS_MODES)}")
    if not isinstance(cls.h_clutch, int) or isinstance(cls.h_clutch, bool) or cls.h_clutch < 0:
        raise ValueError(f"agent {label!r}: h_clutch {cls.h_clutch!r} is not a non-negative int")
    config = getattr(cls, "Config", None)
    if config is not None and not (dataclasses.is_dataclass(config) and isinstance(config, type)
                                   and config.__dataclass_params__.frozen):
        raise ValueError(f"agent {label!r}: {cls.__name__}.Config must be a frozen dataclass")
    if config is not None:
        try:
            config()
        except Exception as exc:
            raise ValueError(f"agent {label!r}: {cls.__name__}.Config() needs a default for "
                             f"every field ({type(exc).__name__}: {exc})") from None
    presets(cls, label)


def presets(cls: type, label: str) -> dict[str, Any]:
    """An outside agent's presets, by name: ``default`` (``Config()`` unless the class names
    one) and those of its ``presets`` class attribute, a dict of names to ``Config``
    instances; {} without a ``Config``. One line for anything else."""
    config, declared = getattr(cls, "Config", None), inspect.getattr_static(cls, "presets", None)
    if declared is None:
        return {"default": config()} if config is not None else {}
    if config is None or not isinstance(declared, dict):
        raise ValueError(f"agent {label!r}: {cls.__name__}.presets must be a dict of preset "
                         "names to Config instances (and the class needs a Config)")
    for name, value in declared.items():
        if not isinstance(name, str) or not NAME.fullmatch(name):
            raise ValueError(f"agent {label!r}: preset name {name!r} must be letters, digits, "
                             "'.', '_' or '-' (at most 64)")
        if type(value) is not config:
            raise ValueError(f"agent {label!r}: preset {name!r} is a {type(value).__name__}, "
                             f"not a {cls.__name__}.Config")
    return {"default": config(), **declared}


def display_name(cls: type, given: str) -> str:
    """The name of an outside agent in results files: the class's own ``name`` where it sets
    one (however it was looked up), else an entry point's name, else the class name."""
    own = cls.__dict__.get("name")
    name = own if isinstance(own, str) else cls.__name__ if is_entry(given) else given
    if not NAME.fullmatch(name):
        raise ValueError(f"agent {given!r}: its name {name!r} must be letters, digits, '.', '_' "
                         "or '-' (at most 64)")
    return name


def _package_root(cls: type) -> Path | None:
    """The directory (or single file) of the top-level package that holds ``cls``."""
    top = sys.modules.get(cls.__module__.split(".")[0])
    paths = getattr(top, "__path__", None)
    if paths:
        return Path(list(paths)[0])
    file = getattr(top, "__file__", None)
    return Path(file) if file else None


def digest_of(root: Path | None) -> str | None:
    """SHA-256 over the ``.py`` files below ``root`` (a package's directory, or one module's
    file): relative path, NUL, contents, for each in path order; None without source."""
    if root is None or not root.exists():
        return None
    files = [root] if root.is_file() else sorted(root.rglob("*.py"))
    h = hashlib.sha256()
    for path in files:
        rel = path.name if root.is_file() else path.relative_to(root).as_posix()
        h.update(rel.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def source_digest(cls: type) -> str | None:
    """:func:`digest_of` the package holding ``cls`` (imported already)."""
    return digest_of(_package_root(cls))


def distribution_of(cls: type) -> tuple[str | None, str | None]:
    """(distribution name, version) that installed the package of ``cls``, where known."""
    return package_distribution(cls.__module__.split(".")[0])


def package_distribution(top: str) -> tuple[str | None, str | None]:
    """(distribution name, version) that installed top-level package ``top``, where known
    (read from the installed metadata: nothing is imported)."""
    names = metadata.packages_distributions().get(top) or []
    for name in names:
        try:
            return name, metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return None, None


def origin(cls: type, entry: str, dist: tuple[str | None, str | None] | None = None) -> dict:
    """Where an agent class comes from, as results files record it (``agent.origin``)."""
    name, version = dist if dist is not None else distribution_of(cls)
    return {"entry": entry, "distribution": name, "version": version,
            "source_sha256": source_digest(cls)}


def outside_origin(agent: Mapping[str, Any]) -> Mapping[str, Any] | None:
    """The ``origin`` of a results file's ``agent`` record when it is outside code; None for
    needlebench's own (and for files from before origins were recorded)."""
    origin = agent.get("origin")
    return origin if origin and origin.get("distribution") != "needlebench" else None
