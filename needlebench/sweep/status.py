"""Where each job of a sweep stands, and how the sweep shows it: a live table on a terminal,
else one line per change, then a summary with honest statistics."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from .grid import Job


@dataclass
class Status:
    """Where one job stands: queued, running, done, skipped (already valid) or failed."""

    job: Job
    state: str = "queued"
    attempts: int = 0
    node: str = ""
    success: float | None = None  # latest evaluation success rate (mean over eval tasks)
    error: str = ""
    file: Path | None = None


def trains() -> set[str]:
    from ..protocols.specs import PROTOCOLS

    return {p.id for p in PROTOCOLS.values() if p.trains}


class View:
    """A redrawn table on a terminal, else one line per state change; then the summary."""

    def __init__(self, stream: TextIO, live: bool, width: int) -> None:
        self.stream, self.live, self.width, self.lines = stream, live, width, 0

    def changed(self, st: Status) -> None:
        if not self.live:
            print(_line(st, self.width), file=self.stream, flush=True)

    def table(self, statuses) -> None:
        if not self.live:
            return
        rows = [_line(st, self.width) for st in statuses]
        counts = {k: sum(st.state == k for st in statuses) for k in
                  ("queued", "running", "done", "skipped", "failed")}
        rows.append("  ".join(f"{k} {v}" for k, v in counts.items()))
        up = f"\x1b[{self.lines}F\x1b[J" if self.lines else ""
        self.stream.write(up + "\n".join(rows) + "\n")
        self.stream.flush()
        self.lines = len(rows)

    def final(self, statuses) -> None:
        statuses = list(statuses)
        self.lines = 0  # keep the last table on screen
        for st in statuses:
            if st.state == "failed":
                print(f"failed {st.job.name}: {st.error}", file=self.stream)
        print(summary(statuses), file=self.stream, flush=True)


def _line(st: Status, width: int) -> str:
    extra = [f"success {st.success:.2f}"] if st.success is not None else []
    if st.attempts > 1:
        extra.append(f"(attempt {st.attempts})")
    if st.node and st.state == "running":
        extra.append(f"on {st.node}")
    return f"{st.state:8s} {st.job.name:{width}s}  {st.error or ' '.join(extra)}".rstrip()


def summary(statuses: list[Status]) -> str:
    """Counts, then IQM [95% bootstrap interval] of each group's success over seeds."""
    from ..leaderboard.stats import bootstrap_ci, iqm

    lines = ["  ".join(f"{k} {sum(s.state == k for s in statuses)}"
                       for k in ("done", "skipped", "failed"))]
    groups: dict[tuple, list[float]] = {}
    for st in statuses:
        if st.success is not None and st.state in ("done", "skipped"):
            key = (st.job.agent, st.job.task, st.job.protocol)
            groups.setdefault(key, []).append(st.success)
    for (agent, task, protocol), values in groups.items():
        low, high = bootstrap_ci(values)
        what = "final success" if protocol in trains() else "mean success over its tasks"
        lines.append(f"  {agent:24s} {task:30s} {protocol:16s} {len(values)} seeds, {what} "
                     f"IQM {iqm(values):.2f} [{low:.2f}, {high:.2f}]")
    return "\n".join(lines)
