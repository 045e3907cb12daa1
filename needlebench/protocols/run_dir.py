"""A run's folder (:class:`RunDir`: its layout, lock, checkpoint, recovery and resume), the
output folder checked, and how a run runs (:class:`RunOptions`)."""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping

from ..agents.base import Agent, same_config
from ..agents.run_config import RunConfig, read_run_record, write_run_record
from ..atomic import write_json
from ..untrusted import read_json
from .guard import check_saved, raised


def check_out_dir(out: str | os.PathLike) -> Path:
    if not str(out).strip():
        raise ValueError("output directory is empty: give --out a directory")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"output directory {str(out)!r} is a file")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"output directory {str(out)!r} is not writable: {exc.strerror}") from None
    return out


@contextlib.contextmanager
def locked(run_dir: Path) -> Iterator[None]:
    """An exclusive lock on ``run_dir`` for as long as the run lasts (released if it dies);
    its ``lock`` file is removed when the run ends (a file another run removed meanwhile is
    not the lock: taken again)."""
    import fcntl

    path = run_dir / "lock"
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            raise ValueError(f"{str(run_dir)!r} is in use by process {holder}: wait for it to "
                             "finish or use another --out") from None
        if path.exists() and os.stat(path).st_ino == os.fstat(fd).st_ino:
            break
        os.close(fd)  # its holder removed it as we opened it
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        path.unlink(missing_ok=True)  # while held: no other run holds this file
        os.close(fd)  # closing releases the lock


PROGRESS = "progress.json"


@dataclass(frozen=True)
class RunOptions:
    """How a run runs, none of it part of its identity: the torch ``device`` and CPU
    ``threads``, a checkpoint every ``checkpoint_every`` steps between marks (None: at marks
    only), ``eval_workers`` processes for the marks' evaluations (1: in the run's process),
    ``until`` a mark to stop at before the protocol's end (its results file says so), and
    ``continue_from`` a run folder of a shorter protocol this one begins as (:mod:`.continuation`)."""

    device: str | None = None
    threads: int | None = None
    checkpoint_every: int | None = None
    eval_workers: int = 1
    until: int | None = None
    continue_from: str | None = None

    def __post_init__(self) -> None:
        for key in ("threads", "checkpoint_every", "eval_workers", "until"):
            value = getattr(self, key)
            if value is None and key != "eval_workers":
                continue
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{key} must be a positive integer, got {value!r}")


@dataclass(frozen=True)
class Resumed:
    """Where a run folder's last checkpoint leaves the run (step 0: a fresh start)."""

    step: int = 0
    wall_time_s: float = 0.0
    evaluations: tuple = ()
    environment: dict | None = None


class RunDir:
    """A run's folder and everything about its layout: the lock, the checkpoint saved with
    its run record and progress as one unit, the progress copy for watchers (a sweep), the
    recovery of a save killed half-way, resuming, and the TensorBoard log."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.checkpoint = self.path / "checkpoint"
        self.progress_copy = self.path / PROGRESS  # the checkpoint's own copy is the truth
        self.scratch = self.path / ".eval-agent"  # the agent as evaluation workers load it
        self._tmp, self._old = self.path / ".checkpoint.tmp", self.path / ".checkpoint.old"

    def lock(self):
        """An exclusive lock for as long as the run lasts (:func:`locked`)."""
        self.path.mkdir(exist_ok=True)
        return locked(self.path)

    def saved(self) -> dict:
        """The progress saved with the checkpoint ({} before the first one); a checkpoint
        from before progress moved into it has its progress beside it. A save killed between
        its two renames is recovered first."""
        if self._old.exists() and not self.checkpoint.exists():
            os.replace(self._old, self.checkpoint)
        for path in (self.checkpoint / PROGRESS, self.progress_copy):
            if path.is_file():
                return read_json(path)
        return {}

    def resume(self, agent: Agent, run: RunConfig) -> Resumed:
        """Load ``agent`` from the last checkpoint of this run (``run``: its identity, which a
        checkpoint of another config does not share); :class:`Resumed` says where it stands."""
        saved = self.saved()
        if not saved:
            return Resumed()
        start = saved["step"]
        record = read_run_record(self.checkpoint) if start > 0 else None
        # A checkpoint saved before a field was added or removed (at its neutral value) resumes.
        if saved["agent"] != run.config_hash and not (record and same_config(
                agent.config() or run.config_dict(), record["config"], agent.compatible_fields())):
            raise ValueError(f"{str(self.path)!r} holds a run with another config; use a new --out")
        if record:
            if record["step"] != start:
                raise ValueError(f"{str(self.path)!r}: its checkpoint is not of step {start}, "
                                 "the progress file's; use a new --out")
            agent.load(self.checkpoint)
        return Resumed(start, saved["wall_time_s"],
                       tuple(e for e in saved["evaluations"] if e["step"] <= start),
                       saved.get("environment") if start else None)

    def save(self, agent: Agent, run: RunConfig, progress: Mapping[str, Any],
             **extra: Any) -> None:
        """The agent, its run record (``extra``: step, commit) and the run's progress as one
        unit: written beside, then renamed into place (a kill at any point leaves the last
        unit whole). The runner then writes the progress copy (``progress_copy``)."""
        _save_agent(agent, self._tmp)
        write_run_record(self._tmp, run, **extra)
        write_json(self._tmp / PROGRESS, progress)
        if self.checkpoint.exists():
            os.replace(self.checkpoint, self._old)
        os.replace(self._tmp, self.checkpoint)
        shutil.rmtree(self._old, ignore_errors=True)

    def save_scratch(self, agent: Agent, run: RunConfig, step: int) -> Path:
        """The agent as it is now, with its run record, for evaluation workers to load."""
        _save_agent(agent, self.scratch)
        write_run_record(self.scratch, run, step=step)
        return self.scratch

    def tensorboard(self, start: int):
        """A writer for the run's scalars; a resumed run drops what was logged after ``start``."""
        from torch.utils.tensorboard import SummaryWriter

        return SummaryWriter(str(self.path / "tb"), purge_step=start + 1 if start else None)


def _save_agent(agent: Agent, directory: Path) -> None:
    """``agent.save`` into a fresh ``directory``; an outside agent's failure is one line."""
    shutil.rmtree(directory, ignore_errors=True)
    try:
        agent.save(directory)
    except (ValueError, KeyboardInterrupt):
        raise
    except Exception as exc:
        raise raised(agent.name, "save", exc) from None
    check_saved(agent, directory)
