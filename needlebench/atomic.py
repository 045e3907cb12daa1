"""Atomic file writes: a temporary file beside the target, then a rename (never half-written);
:func:`write_new` never replaces a file that is there."""

from __future__ import annotations

import json
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix) that replaces it when the block succeeds.

    On an error the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_atomic(path: str | os.PathLike, content: bytes | str) -> Path:
    """Write ``content`` (text is UTF-8 encoded) to ``path`` atomically; returns ``path``."""
    data = content.encode() if isinstance(content, str) else content
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write JSON to ``path`` atomically (no NaN or infinity); returns ``path``."""
    return write_atomic(path, json.dumps(data, indent=1, allow_nan=False) + "\n")


def check_new(path: str | os.PathLike) -> Path:
    """``path``, or a one-line :class:`ValueError` when a file already has that name."""
    path = Path(path)
    if path.exists() or path.is_symlink():
        raise ValueError(f"{str(path)!r} already exists: remove it, or write to another --out")
    return path


def write_new(path: str | os.PathLike, content: bytes | str) -> Path:
    """:func:`write_atomic` to a name not yet taken: the temporary file is linked into place,
    so a file that is there (or comes there meanwhile) is refused (:func:`check_new`), never
    replaced."""
    path = check_new(path)
    data = content.encode() if isinstance(content, str) else content
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        tmp.write_bytes(data)
        os.link(tmp, path)
    except FileExistsError:
        raise ValueError(f"{str(path)!r} already exists: remove it, or write to another --out") \
            from None
    finally:
        tmp.unlink(missing_ok=True)
    return path
