"""What a submission must pass besides :func:`needlebench.protocols.results.problems`.

Its size, strict JSON (no NaN, no duplicate keys, bounded nesting), no reserved word in its
labels, and (across files, see :mod:`.submissions`) episodes of its own.
"""

from __future__ import annotations

from pathlib import Path

from ..protocols.results import loads, problems
from .reported import MARKER, RESERVED

MAX_BYTES = 5_000_000


def labels(data: dict) -> list[tuple[str, str]]:
    """(field, text) of every string of a valid submission that a page shows as its label."""
    agent = data["agent"]
    out = [("agent.name", agent["name"]), ("agent.preset", agent["preset"])]
    for key, value in agent.get("overrides", {}).items():
        out.append(("agent.overrides key", key))
        if isinstance(value, str):
            out.append((f"agent.overrides.{key}", value))
    return out


def reserved_problems(data: dict) -> list[str]:
    """Labels that could pass for the paper's reported rows."""
    return [f"{field} {text!r} contains {word!r}: rows {MARKER} come only from the paper"
            for field, text in labels(data) for word in RESERVED if word in text.lower()]


def read_capped(path: Path) -> bytes:
    """A file's bytes, at most :data:`MAX_BYTES` + 1 of them (so an oversize file is seen)."""
    with path.open("rb") as f:
        return f.read(MAX_BYTES + 1)


def check_bytes(raw: bytes) -> tuple[dict | None, list[str]]:
    """Parse and check a submission's bytes: (results or None, problems)."""
    if len(raw) > MAX_BYTES:
        return None, [f"file is larger than {MAX_BYTES} bytes"]
    try:
        data = loads(raw.decode("utf-8"), allow_nan=False)
    except UnicodeDecodeError as exc:
        return None, [f"not UTF-8 text: {exc}"]
    except ValueError as exc:
        return None, [str(exc)]
    found = problems(data)
    found = found or reserved_problems(data)
    return (None if found else data), found


def episodes_key(data: dict) -> tuple | None:
    """What two submissions share when one repeats the other's episodes; None: too little.

    Per evaluation, its task and the (success, return, length) of its episodes in seed order.
    Evaluation seeds differ per training seed, so an episode-dependent outcome that repeats
    exactly is a re-post; a file whose episodes are all alike (an agent whose outcome does not
    depend on the episode) says nothing and gives None.
    """
    evals = [(ev["task"], tuple((e["success"], e["return"], e["length"])
                                for e in sorted(ev["episodes"], key=lambda e: e["seed"])))
             for ev in data["evaluations"]]
    if len({episode for _, episodes in evals for episode in episodes}) < 2:
        return None
    return tuple(sorted(evals))
