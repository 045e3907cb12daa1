"""``import pybullet`` without its "pybullet build time" banner on stderr."""

from __future__ import annotations

import os


def _load():
    try:
        saved, null = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    except OSError:
        import pybullet

        return pybullet
    os.dup2(null, 2)
    try:
        import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)
    return pybullet


p = _load()
