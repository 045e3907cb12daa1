"""An outside agent's installed code, located and hashed without importing it.

A recorded ``origin`` (entry, distribution, version, source digest) is a claim; what is
installed is found by the import system's finders and the installed metadata alone, so nothing
of the agent runs before :func:`check_installed` has compared the two. ``leaderboard verify``
calls it before it rebuilds an outside agent.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any, Mapping

from .outside import ENTRY, digest_of, find_entry_point, is_entry, package_distribution


def top_package(name: str) -> str:
    """The top-level package of ``name``: ``package.module:ClassName``, or an installed entry
    point's name (its value read from metadata, not loaded)."""
    if not is_entry(name):
        point = find_entry_point(name)
        if point is None:
            raise ValueError(f"agent {name!r}: no installed entry point of that name")
        name = point.value
    if not ENTRY.fullmatch(name):
        raise ValueError(f"agent {name!r} is not package.module:ClassName")
    return name.split(":")[0].split(".")[0]


def package_root(top: str) -> Path | None:
    """Where top-level package ``top`` is installed: its directory, or a module's file (found
    by the finders, as ``import`` would; a top-level name imports nothing)."""
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return None
    if spec is None:
        return None
    if spec.submodule_search_locations:
        return Path(list(spec.submodule_search_locations)[0])
    return Path(spec.origin) if spec.origin and spec.has_location else None


def installed(entry: str) -> dict[str, Any]:
    """The distribution, version and source digest of the code installed for ``entry``."""
    top = top_package(entry)
    dist, version = package_distribution(top)
    return {"distribution": dist, "version": version,
            "source_sha256": digest_of(package_root(top))}


def _short(value: Any) -> str:
    return f"{value[:16]}…" if isinstance(value, str) and len(value) > 16 else repr(value)


def check_installed(origin: Mapping[str, Any], label: str) -> dict[str, Any]:
    """The code installed for ``origin['entry']`` (:func:`installed`), or one line naming the
    first of its distribution, version and source digest that is not the one recorded."""
    now = installed(origin["entry"])
    for key, what in (("distribution", "distribution"), ("version", "version"),
                      ("source_sha256", "source digest")):
        if now[key] != origin.get(key):
            raise ValueError(f"agent {label!r}: the code installed for {origin['entry']} has "
                             f"{what} {_short(now[key])}, the file names "
                             f"{_short(origin.get(key))}: not the code that made it (install "
                             "that version)")
    return {"entry": origin["entry"], **now}


def same_package(a: str, b: str) -> bool:
    """Whether names ``a`` and ``b`` (entries or entry points' names) are in one top-level
    package (one source digest covers both)."""
    return top_package(a) == top_package(b)
