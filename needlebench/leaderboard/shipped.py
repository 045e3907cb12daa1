"""Checkpoints shipped with the leaderboard: ``<dir>/checkpoints/<name>/``.

A results file records the digest of the checkpoint it evaluated (a training run's final
one, with its optimisers and random state: tens of MB). What ships instead is that
checkpoint's acting weights (``Agent.save_acting``: what ``act`` reads, as data) and its run
record, which names the digest it was cut from (``acting_of``), so ``leaderboard verify``
finds the shipped folder of any file by the digest the file records: the training file and
its transfer and robustness files share one. The replay is what ties the weights to the file,
as for files that record no digest. Only needlebench's own agents ship (rebuilding one runs no
outside code), under :data:`SIZE_BUDGET` each.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

from ..agents.registry import restore
from ..agents.run_config import RUN_RECORD, read_run_record, write_run_record
from ..protocols.digest import checkpoint_digest
from ..protocols.results import load, problems

CHECKPOINTS = "checkpoints"
SIZE_BUDGET = 8 * 2**20  # bytes a shipped checkpoint may hold (DreamerfD cpu-authors: 2.2 MB)


def acting_of(checkpoint: Path) -> dict | None:
    """The digest a shipped checkpoint's weights were cut from (None: not a shipped one)."""
    if not (checkpoint / RUN_RECORD).is_file():
        return None
    digest = read_run_record(checkpoint).get("acting_of")
    return digest if isinstance(digest, dict) else None


def find(dir: str | os.PathLike, digest: dict) -> Path | None:
    """The folder under ``dir/checkpoints`` shipped for the checkpoint of ``digest``."""
    root = Path(dir) / CHECKPOINTS
    if not root.is_dir():
        return None
    for folder in sorted(p for p in root.iterdir() if p.is_dir() and not p.is_symlink()):
        try:
            if acting_of(folder) == digest:
                return folder
        except ValueError:
            continue  # a broken folder ships nothing (validate reports it)
    return None


def _size(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def ship(file: str | os.PathLike, checkpoint: str | os.PathLike,
         dir: str | os.PathLike = "leaderboard") -> Path:
    """Cut the acting weights of ``checkpoint``, the one ``file`` evaluated (its recorded
    digest), into ``dir/checkpoints/<agent>--<task>--s<seed>--<digest[:12]>``; returns that
    folder (already there: returned as it is). Written beside, then renamed into place."""
    data, checkpoint = load(file), Path(checkpoint)
    found = problems(data)
    if found:
        raise ValueError(f"{str(file)!r} is not a valid results file: {found[0]}")
    if "checkpoint" not in data:
        raise ValueError(f"{str(file)!r} records no checkpoint digest: nothing to ship it by")
    digest = checkpoint_digest(checkpoint)
    if digest != data["checkpoint"]:
        raise ValueError(f"checkpoint {str(checkpoint)!r} has digest {digest['sha256'][:16]}…, "
                         f"{Path(file).name} names {data['checkpoint']['sha256'][:16]}…: not "
                         "the checkpoint it evaluated")
    shipped = find(dir, digest)
    if shipped is not None:
        return shipped
    record = read_run_record(checkpoint)
    if "entry" in record:
        raise ValueError(f"{str(checkpoint)!r} holds outside agent {record['entry']!r}: only "
                         "needlebench's own agents' checkpoints ship with the leaderboard")
    run, agent = restore(checkpoint)
    stem = re.sub(r"[^A-Za-z0-9.+-]+", "_", f"{run.agent}--{run.task}--s{run.seed}")
    target = Path(dir) / CHECKPOINTS / f"{stem}--{digest['sha256'][:12]}"
    tmp = target.with_name(f".{target.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        agent.save_acting(tmp)
        write_run_record(tmp, run, step=record["step"], acting_of=digest)
        if _size(tmp) > SIZE_BUDGET:
            raise ValueError(f"the acting weights of {str(checkpoint)!r} take {_size(tmp)} "
                             f"bytes, over the {SIZE_BUDGET}-byte budget of a shipped checkpoint")
        os.replace(tmp, target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return target
