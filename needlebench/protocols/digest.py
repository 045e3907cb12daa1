"""The digest of a checkpoint directory, as a results file records it (``checkpoint``).

SHA-256 over every regular file under the directory (its ``run.json`` included), in the
order of their relative POSIX paths: for each, the path in UTF-8, a NUL byte, the size in
decimal ASCII, a NUL byte, then the contents. A renamed, added, removed or changed file
changes the digest; nothing else (times, permissions) does.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_CHUNK = 1 << 20


def checkpoint_digest(directory: str | os.PathLike) -> dict:
    """``{"sha256": <64 hex digits>, "files": <count>}`` of the checkpoint ``directory``.

    A :class:`ValueError` when it is no directory or holds no file.
    """
    root = Path(directory)
    if not root.is_dir():
        raise ValueError(f"{str(root)!r} is not a checkpoint directory")
    files = sorted((p.relative_to(root).as_posix(), p) for p in root.rglob("*") if p.is_file())
    if not files:
        raise ValueError(f"{str(root)!r} holds no files")
    h = hashlib.sha256()
    for rel, path in files:
        h.update(rel.encode() + b"\0" + str(path.stat().st_size).encode() + b"\0")
        with path.open("rb") as f:
            while chunk := f.read(_CHUNK):
                h.update(chunk)
    return {"sha256": h.hexdigest(), "files": len(files)}
