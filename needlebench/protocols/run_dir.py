"""A run's directory: the output folder checked, the run's lock, its checkpoint saved with its
run record and progress as one unit, and its TensorBoard writer."""

from __future__ import annotations

import contextlib
import errno
import os
from pathlib import Path
from typing import Any, Iterator, Mapping

from ..agents.base import Agent
from ..agents.run_config import RunConfig, write_run_record
from ..atomic import write_json
from .guard import AgentError, check_saved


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
    """An exclusive lock on ``run_dir`` for as long as the run lasts (released if it dies)."""
    import fcntl

    path = run_dir / "lock"
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            raise ValueError(f"{str(run_dir)!r} is in use by process {holder}: wait for it to "
                             "finish or use another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        os.close(fd)  # closing releases the lock


PROGRESS = "progress.json"


def save_checkpoint(run_dir: Path, agent: Agent, run: RunConfig, progress: Mapping[str, Any],
                    **extra: Any) -> None:
    """The agent, its run record and the run's progress as one unit: written beside, then
    renamed into place (a kill at any point leaves the last unit whole)."""
    import shutil

    final, tmp, old = (run_dir / n for n in ("checkpoint", ".checkpoint.tmp", ".checkpoint.old"))
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        agent.save(tmp)
    except (ValueError, KeyboardInterrupt):
        raise
    except Exception as exc:  # an outside agent's save: one line
        raise AgentError(f"agent {agent.name!r}: save raised {type(exc).__name__}: "
                         f"{' '.join(str(exc).split())[:200]}") from None
    check_saved(agent, tmp)
    write_run_record(tmp, run, **extra)
    write_json(tmp / PROGRESS, progress)
    if final.exists():
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)


def tensorboard(run_dir: Path, start: int):
    """A writer for the run's scalars; a resumed run drops what was logged after ``start``."""
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(str(run_dir / "tb"), purge_step=start + 1 if start else None)
