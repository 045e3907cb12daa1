"""Submissions: checked results files in ``<dir>/submissions``, under names from their content.

:func:`submit` adds one, :func:`load_submissions` reads them all back with every problem.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from ..agents.outside import outside_origin
from ..atomic import write_atomic
from ..protocols.specs import PROTOCOLS
from ..protocols.supervision import LABELS, supervision
from ..tasks.registry import version_of
from .checks import check_bytes, episodes_key, read_capped
from .origins import origin_problems
from .verified import attach

SUBMISSIONS = "submissions"


class Rejected(ValueError):
    """A submission refused; ``problems`` holds one line per reason."""

    def __init__(self, file: str, found: list[str]):
        super().__init__(f"{file}: " + "; ".join(found))
        self.problems = found


def overrides_text(data: dict) -> str:
    """``key=value; ...`` of a run's ``agent.overrides`` (sorted; "" when none)."""
    items = sorted(data["agent"].get("overrides", {}).items())
    return "; ".join(f"{k}={v if isinstance(v, str) else json.dumps(v)}" for k, v in items)


class RowKey(NamedTuple):
    """What the runs of one table row share; rows are listed in :meth:`order`."""

    protocol: str
    task: str
    agent: str
    preset: str
    overrides: str  # overrides_text
    supervision: str  # protocols.supervision: recorded, else by the agent's name and config
    origin: str = ""  # an outside agent's distribution and version (origin_text); ours: ""
    stopped: str = ""  # stopped_text: a run stopped before its protocol's end; else ""

    @property
    def variant(self) -> str:
        """The preset, overrides and early stop as the row's label shows them:
        ``small; batch=16; stopped at 20k of 140k``."""
        return "; ".join(p for p in (self.preset, self.overrides, self.stopped) if p)

    def order(self) -> tuple[int, int, str, str, str, str, str, str, str]:
        """Newest task version first (v1's rows, then v0's, never mixed), then supervision in
        :data:`~needlebench.protocols.supervision.LABELS` order (unknown last), protocol, task,
        agent, preset and overrides."""
        rank = LABELS.index(self.supervision) if self.supervision in LABELS else len(LABELS)
        return (-version_of(self.task), rank, self.protocol, self.task, self.agent,
                self.preset, self.overrides, self.origin, self.stopped)


@dataclass(frozen=True)
class Record:
    """One valid submission: its file name, parsed results, SHA-256 and verification record
    (:mod:`.verified`; None: unverified)."""

    file: str
    data: dict
    sha256: str = ""
    verification: dict | None = None

    @property
    def group(self) -> RowKey:
        """The key of this run's table row."""
        d = self.data
        return RowKey(d["protocol"], d["task"]["id"], d["agent"]["name"], d["agent"]["preset"],
                      overrides_text(d), supervision(d["agent"]), origin_text(d), stopped_text(d))

    @property
    def seed(self) -> int:
        return self.data["seeds"]["train"]


def stopped_text(data: dict) -> str:
    """``stopped at 20k of 140k`` for a run stopped before its protocol's end; else ""."""
    if "stopped_at" not in data:
        return ""
    return f"stopped at {_k(data['stopped_at'])} of {_k(PROTOCOLS[data['protocol']].train_steps)}"


def _k(steps: int) -> str:
    return f"{steps // 1000}k" if steps % 1000 == 0 else str(steps)


def origin_text(data: dict) -> str:
    """Where an outside agent comes from, as its row shows it: its distribution and version,
    else its entry, then its source digest (short); "" for needlebench's own (and files from
    before origins were recorded)."""
    origin = outside_origin(data["agent"])
    if origin is None:
        return ""
    dist = origin.get("distribution")
    where = f"{dist} {origin.get('version') or ''}".strip() if dist else origin["entry"]
    digest = origin.get("source_sha256")
    return f"{where}, source {digest[:10]}" if digest else f"{where}, no source digest"


def run_id(data: dict) -> tuple[str, str, str, str, str, int, str]:
    """What identifies a run: protocol, task, agent, preset, overrides, training seed and
    (outside agents) origin."""
    return (data["protocol"], data["task"]["id"], data["agent"]["name"], data["agent"]["preset"],
            overrides_text(data), data["seeds"]["train"], origin_text(data))


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", text).strip("._")[:64] or "_"


def canonical_name(data: dict, sha256: str) -> str:
    """``{agent}--{protocol}--{task}--s{seed}--{sha256[:10]}.json``, sanitised."""
    parts = (data["agent"]["name"], data["protocol"], data["task"]["id"])
    return "--".join(map(_slug, parts)) + f"--s{data['seeds']['train']}--{sha256[:10]}.json"


class _Seen:
    """The runs and episodes of the submissions read so far, each with its file."""

    def __init__(self, records: Iterable[Record] = ()) -> None:
        self.runs: dict[tuple, str] = {}
        self.episodes: dict[tuple, str] = {}
        for record in records:
            self.add(record)

    def repeats(self, data: dict) -> tuple[str | None, str | None]:
        """(file with the same run as ``data``, file with the same episodes), or None."""
        key = episodes_key(data)
        return self.runs.get(run_id(data)), None if key is None else self.episodes.get(key)

    def add(self, record: Record) -> None:
        self.runs.setdefault(run_id(record.data), record.file)
        key = episodes_key(record.data)
        if key is not None:
            self.episodes.setdefault(key, record.file)


def _episodes_line(file: str) -> str:
    return f"the same episodes as {file} (a run re-posted under another name or seed)"


def load_submissions(dir: str | os.PathLike = "leaderboard"
                     ) -> tuple[list[Record], list[tuple[str, str]]]:
    """Valid submissions in ``dir/submissions`` and (file, problem) for every invalid one.

    Hidden files are ignored; a second file for the same run (agent, preset, overrides,
    protocol, task, seed) or with the same episodes is invalid, as is a file whose name is
    not its canonical name. Each valid one carries its verification record; a record that
    fails a rule (:mod:`.verified`) is a problem too.
    """
    sub = Path(dir) / SUBMISSIONS
    if not sub.is_dir():
        return [], [(str(sub), "no such directory")]
    records: list[Record] = []
    invalid: list[tuple[str, str]] = []
    seen = _Seen()
    for path in sorted(sub.iterdir()):
        if path.name.startswith("."):
            continue
        if path.is_symlink() or not path.is_file() or path.suffix != ".json":
            invalid.append((path.name, "not a regular .json file"))
            continue
        raw = read_capped(path)
        data, found = check_bytes(raw)
        if data is not None:
            found += origin_problems(data, required=False)
            sha = hashlib.sha256(raw).hexdigest()
            if path.name != canonical_name(data, sha):
                found.append(f"named {path.name!r}, its canonical name is "
                             f"{canonical_name(data, sha)!r}")
            run, episodes = seen.repeats(data)
            if run:
                found.append(f"the same run as {run} (agent, preset, overrides, protocol, task, "
                             "seed)")
            if episodes:
                found.append(_episodes_line(episodes))
            if not found:
                records.append(Record(path.name, data, sha))
                seen.add(records[-1])
        invalid += [(path.name, p) for p in found]
    records, bad = attach(dir, records)
    return records, invalid + bad


def validate(dir: str | os.PathLike = "leaderboard") -> list[str]:
    """Every problem of every submission file, one line each (empty: all valid)."""
    return [f"{file}: {problem}" for file, problem in load_submissions(dir)[1]]


def _check_folder(dir: Path) -> None:
    """A one-line :class:`ValueError` when ``dir`` or ``dir/submissions`` is no folder."""
    for folder in (dir, dir / SUBMISSIONS):
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"{str(folder)!r} is not a directory")


def _writable_folder(dir: Path) -> Path:
    """``dir/submissions``, created; a one-line :class:`ValueError` when that cannot be."""
    sub = dir / SUBMISSIONS
    try:
        sub.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create {str(sub)!r}: {exc.strerror or exc}") from None
    if not os.access(sub, os.W_OK):
        raise ValueError(f"{str(sub)!r} is not writable")
    return sub


def submit(file: str | os.PathLike, dir: str | os.PathLike = "leaderboard") -> Path:
    """Check a results file and copy it, byte for byte, into ``dir/submissions``.

    Raises :class:`Rejected` (and writes nothing) for an oversize, unreadable or invalid file,
    one without an origin or whose origin, preset or config contradicts its agent
    (:mod:`.origins`), one that repeats an existing submission's content or episodes, or a
    run already submitted; :class:`ValueError` when ``dir`` is no writable folder.
    """
    file, dir = Path(file), Path(dir)
    _check_folder(dir)
    try:
        raw = read_capped(file) if file.is_file() else None
    except OSError as exc:
        raise Rejected(str(file), [f"cannot read: {exc.strerror or exc}"]) from None
    if raw is None:
        raise Rejected(str(file), ["not a regular file"])
    data, found = check_bytes(raw)
    if found:
        raise Rejected(str(file), found)
    sha = hashlib.sha256(raw).hexdigest()
    sub = dir / SUBMISSIONS
    others = [p for p in sorted(sub.iterdir()) if p.is_file()] if sub.is_dir() else []
    found = origin_problems(data) + [f"the same content as {p.name}" for p in others
                                     if hashlib.sha256(read_capped(p)).hexdigest() == sha]
    if not any(line.startswith("the same content") for line in found):
        run, episodes = _Seen(load_submissions(dir)[0]).repeats(data)
        if run:
            found.append(f"this run (agent, preset, overrides, protocol, task, seed) is already "
                         f"{run}; remove that file to replace it")
        if episodes:
            found.append(_episodes_line(episodes))
    if found:
        raise Rejected(str(file), found)
    target = _writable_folder(dir) / canonical_name(data, sha)
    try:
        write_atomic(target, raw)
    except OSError as exc:
        raise ValueError(f"cannot write {str(target)!r}: {exc.strerror or exc}") from None
    return target
