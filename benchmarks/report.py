"""What a benchmark's JSON records besides its numbers: the command, the machine and its load.

A benchmark with ``--json PATH`` writes ``{"command", "machine", "results"}`` there (the
site's speed page is generated from these files, ``docs/data/speed/``).
"""

from __future__ import annotations

import json
import os
import platform
import sys
from pathlib import Path


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return next((line.split(":", 1)[1].strip() for line in f
                         if line.startswith("model name")), platform.processor())
    except OSError:
        return platform.processor()


def _busy() -> list[int]:
    try:
        with open("/proc/stat") as f:
            ticks = [int(x) for x in f.readline().split()[1:]]
        return [sum(ticks) - ticks[3] - ticks[4], sum(ticks)]
    except OSError:
        return [0, 0]


class Record:
    """Open it before measuring, ``save`` after: the machine, and the cores other processes
    kept busy meanwhile (the machine's busy share less this process and its children)."""

    def __init__(self) -> None:
        self.start, self.own = _busy(), self._own()

    @staticmethod
    def _own() -> float:
        times = os.times()
        return times.user + times.system + times.children_user + times.children_system

    def machine(self) -> dict:
        (busy0, all0), (busy1, all1) = self.start, _busy()
        cores = os.cpu_count() or 1
        wall = (all1 - all0) / os.sysconf("SC_CLK_TCK") / cores
        others = ((busy1 - busy0) / os.sysconf("SC_CLK_TCK") - (self._own() - self.own)) / wall \
            if wall > 0 else None
        return {"cpu": _cpu_model(), "cores": cores, "python": platform.python_version(),
                "other_processes_cores": None if others is None else round(max(others, 0.0), 2)}

    def save(self, path: str | os.PathLike | None, results) -> None:
        """Write the results with the command and the machine to ``path`` (if given)."""
        if not path:
            return
        data = {"command": "python " + " ".join([Path(sys.argv[0]).as_posix(), *sys.argv[1:]]),
                "machine": self.machine(), "results": results}
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(data, indent=1) + "\n")
        print(f"-> {path}")
