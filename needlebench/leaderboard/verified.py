"""Verification records, ``<dir>/verifications/<submission name>``: what a replay confirmed.

``needlebench leaderboard verify`` writes them (:mod:`.verify`). Read back, a record must name
a valid submission by its file name and SHA-256, carry that submission's checkpoint digest
(null for a file that names none), for an outside agent the code replayed at the
submission's entry, distribution, version and source digest (:data:`CODE_FIELDS`: what verify
found installed, not what the file says), and list episodes that are the submission's own
(task, seed and outcome at the record's step), every one matched. A record that breaks a
rule is a problem of the leaderboard, as an invalid submission is; a submission without one
is shown as unverified.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

from ..agents.outside import outside_origin
from ..protocols.results import loads

VERIFICATIONS = "verifications"
RETURN_TOLERANCE = 1e-6  # results round returns to 6 decimals
RECORD_SCHEMA = 1
MAX_RECORD_BYTES = 1_000_000
#: What a record says of an outside agent's code, each as installed when it was replayed.
CODE_FIELDS = ("entry", "distribution", "version", "source_sha256")


def _episode_problem(e: Any, own: dict[tuple, dict]) -> str | None:
    if not isinstance(e, dict) or not {"task", "seed", "success", "return", "length"} <= set(e):
        return "an episode is not {task, seed, success, return, length}"
    mine = own.get((e["task"], e["seed"]))
    if mine is None:
        return f"episode {e['task']} seed {e['seed']!r} is not one of the submission's"
    if (mine["success"], mine["length"]) != (e["success"], e["length"]) or not isinstance(
            e["return"], (int, float)) or abs(mine["return"] - e["return"]) > RETURN_TOLERANCE:
        return f"episode {e['task']} seed {e['seed']} differs from the submission's"
    return None


def record_problem(record: Any, name: str, sha256: str, data: dict) -> str | None:
    """Why ``record`` does not verify the submission ``name`` (``sha256``, ``data``); None."""
    if not isinstance(record, dict) or record.get("schema_version") != RECORD_SCHEMA:
        return f"not a verification record (schema_version {RECORD_SCHEMA})"
    if record.get("submission") != name or record.get("results_sha256") != sha256:
        return "made for another file: its submission name or results_sha256 is not this one's"
    if record.get("checkpoint") != data.get("checkpoint"):
        return "its checkpoint digest is not the submission's"
    origin = outside_origin(data["agent"])
    code = record.get("code")
    if origin and (not isinstance(code, dict) or any(
            code.get(key) != origin.get(key) for key in CODE_FIELDS)):
        return ("does not name the agent's code at the distribution, version and source digest "
                "the submission records")
    episodes = record.get("episodes")
    if not isinstance(episodes, list) or not episodes:
        return "lists no episodes"
    if not record.get("replayed") == record.get("matched") == len(episodes):
        return "replayed, matched and the episodes listed are not one count"
    step = record.get("step")
    own = {(ev["task"], e["seed"]): e for ev in data["evaluations"] if ev["step"] == step
           for e in ev["episodes"]}
    if len({(e.get("task"), e.get("seed")) for e in episodes if isinstance(e, dict)}) \
            < len(episodes):
        return "lists an episode twice"
    return next((p for e in episodes if (p := _episode_problem(e, own))), None)


def attach(dir: str | os.PathLike, records: list) -> tuple[list, list[tuple[str, str]]]:
    """``records`` (valid submissions) each with its ``verification`` (None without one),
    and (``verifications/<name>``, problem) for every record that fails a rule."""
    folder = Path(dir) / VERIFICATIONS
    if not folder.exists():
        return records, []
    if not folder.is_dir():
        return records, [(VERIFICATIONS, "not a directory")]
    by_name = {r.file: r for r in records}
    found: dict[str, dict] = {}
    problems = []
    for path in sorted(folder.iterdir()):
        if path.name.startswith("."):
            continue
        where = f"{VERIFICATIONS}/{path.name}"
        if path.is_symlink() or not path.is_file() or path.suffix != ".json":
            problems.append((where, "not a regular .json file"))
            continue
        sub = by_name.get(path.name)
        if sub is None:
            problems.append((where, "names no valid submission"))
            continue
        with path.open("rb") as f:
            raw = f.read(MAX_RECORD_BYTES + 1)
        try:
            if len(raw) > MAX_RECORD_BYTES:
                raise ValueError(f"larger than {MAX_RECORD_BYTES} bytes")
            record = loads(raw.decode("utf-8"), allow_nan=False)
        except (UnicodeDecodeError, ValueError) as exc:
            problems.append((where, str(exc)))
            continue
        problem = record_problem(record, sub.file, sub.sha256, sub.data)
        if problem:
            problems.append((where, problem))
        else:
            found[sub.file] = record
    return [dataclasses.replace(r, verification=found.get(r.file)) for r in records], problems
