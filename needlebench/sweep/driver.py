"""The sweep driver: plan (skip finished runs), launch Ray tasks, follow them, summarise.

Ray is imported here only, when a sweep actually runs.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from ..atomic import write_new
from ..protocols.results import load, problems
from ..protocols.run_dir import RunDir
from ..untrusted import read_json
from .grid import Grid, Job
from .status import Status, View, trains
from .worker import run_job

INSTALL = "needlebench sweep needs Ray: pip install 'needlebench[sweep]'"


@dataclass
class SweepResult:
    statuses: list[Status]
    launched: int  # Ray tasks submitted (0: everything was already done)
    submitted: list[Path] = field(default_factory=list)
    rejected: list[str] = field(default_factory=list)

    def of(self, state: str) -> list[Status]:
        return [s for s in self.statuses if s.state == state]

    @property
    def exit_code(self) -> int:
        return 1 if self.of("failed") or self.rejected else 0


def _valid(path: Path) -> dict | None:
    try:
        data = load(path)
    except ValueError:
        return None
    return None if problems(data) else data


def _success(data: dict) -> float:
    evals = data["evaluations"]
    return evals[-1]["success_rate"] if data["protocol"] in trains() else \
        sum(e["success_rate"] for e in evals) / len(evals)


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ImportError(INSTALL) from None
    return ray


def _board(ray):
    @ray.remote(num_cpus=0)
    class Board:
        """Which jobs have started, how often and where (tasks report on start)."""

        def __init__(self) -> None:
            self.seen: dict[str, tuple[int, str]] = {}

        def started(self, name: str, node: str) -> int:
            self.seen[name] = (self.seen.get(name, (0, ""))[0] + 1, node)
            return self.seen[name][0]

        def snapshot(self) -> dict[str, tuple[int, str]]:
            return self.seen

    return Board.remote()


def run_sweep(grid: Grid, out: str | os.PathLike = "runs", *, address: str | None = None,
              num_cpus: int | None = None, cpus_per_run: float = 1, gpus_per_run: float = 0,
              max_retries: int = 2, device: str | None = None, poll_s: float = 2.0,
              stream: TextIO | None = None, live: bool | None = None,
              checkpoint_every: int | None = None) -> SweepResult:
    """Run every job of ``grid`` not already done in ``out`` as a Ray task; see the README.

    Without ``address`` (and no Ray already initialised) a local Ray with ``num_cpus`` (default:
    every core) starts and stops here. ``live``: redraw a table (default: ``stream`` is a TTY);
    otherwise one line per state change. ``checkpoint_every``: each training run's checkpoints
    between marks, so a retried run resumes near where its worker died.
    """
    if cpus_per_run <= 0 or gpus_per_run < 0 or max_retries < 0:
        raise ValueError("--cpus-per-run must be > 0, --gpus-per-run and --max-retries >= 0")
    if checkpoint_every is not None and checkpoint_every < 1:
        raise ValueError(f"--checkpoint-every must be at least 1, got {checkpoint_every}")
    if address and num_cpus:
        raise ValueError("--num-cpus sizes a local Ray; cluster nodes set theirs at `ray start`")
    stream = stream or sys.stdout
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create output directory {str(out)!r}: {exc.strerror}") from None
    statuses: dict[Job, Status] = {}
    for run in grid.train_jobs():
        for job in (run, *grid.eval_jobs(run)):
            statuses[job] = Status(job)
            data = _valid(out / f"{job.name}.json")
            if data is not None and (job.preset is None or data["agent"]["preset"] == job.preset):
                statuses[job] = Status(job, "skipped", success=_success(data),
                                       file=out / f"{job.name}.json")
    width = max(len(job.name) for job in statuses)
    view = View(stream, live if live is not None else stream.isatty(), width)
    todo = [s for s in statuses.values() if s.state == "queued"]
    if not todo:
        view.final(statuses.values())
        return SweepResult(list(statuses.values()), 0)
    ray = _import_ray()
    started_here = not ray.is_initialized()
    if started_here:
        import logging

        if address:
            ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
        else:
            start_local(ray, num_cpus or os.cpu_count())
    try:
        return _follow(ray, grid, statuses, out, view, cpus_per_run, gpus_per_run,
                       max_retries, device, poll_s, checkpoint_every)
    finally:
        if started_here:
            ray.shutdown()


def _keep(path: Path, text: str) -> Path:
    """The job's results file at ``path``: already there where the worker shares this ``out``
    (a local sweep) and wrote these very bytes, else written now; another file of that name is
    refused, never replaced."""
    if path.is_file() and path.read_text() == text:
        return path
    return write_new(path, text)


def _follow(ray, grid, statuses, out, view, cpus, gpus, max_retries, device, poll_s,
            checkpoint_every):
    have = ray.cluster_resources()
    if cpus > have.get("CPU", 0) or gpus > have.get("GPU", 0):
        raise ValueError(f"one run asks for {cpus} CPUs and {gpus} GPUs; the Ray cluster has "
                         f"{have.get('CPU', 0):g} and {have.get('GPU', 0):g}")
    task = ray.remote(run_job).options(num_cpus=cpus, num_gpus=gpus, max_retries=max_retries,
                                       retry_exceptions=False)
    board = _board(ray)
    device = device or (None if gpus else "cpu")
    threads = max(1, int(cpus))
    pending: dict = {}

    def launch(job: Job) -> None:
        pending[task.remote(job, str(out.resolve()), device, threads, board,
                            checkpoint_every)] = job

    launched, by_name = 0, {st.job.name: st for st in statuses.values()}
    for st in statuses.values():
        ready = st.job.evaluation is None or statuses[_train_of(st.job)].state == "skipped"
        if st.state == "queued" and ready:
            launch(st.job)
            launched += 1
    view.table(statuses.values())
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1, timeout=poll_s)
            for ref in done:
                st = statuses[pending.pop(ref)]
                try:
                    got = ray.get(ref)
                    data = json.loads(got["text"])
                    found = problems(data)
                    if found:
                        raise RuntimeError("invalid results file: " + "; ".join(found))
                    st.file = _keep(out / got["file"], got["text"])
                    st.state, st.success, st.node = "done", _success(data), got["node"]
                    st.attempts = got["attempt"]
                except (ray.exceptions.RayError, RuntimeError, ValueError) as exc:  # raised, or
                    cause = getattr(exc, "cause", None) or exc  # its worker died for good
                    text = (str(cause).strip().splitlines() or [""])[0]
                    st.state, st.error = "failed", f"{type(cause).__name__}: {text}"
                view.changed(st)
                evals = grid.eval_jobs(st.job) if st.job.evaluation is None else []
                for ev in (statuses[e] for e in evals if statuses[e].state == "queued"):
                    if st.state == "done":
                        launch(ev.job)
                        launched += 1
                    else:
                        ev.state, ev.error = "failed", "its training run failed"
                        view.changed(ev)
            for name, (attempts, node) in ray.get(board.snapshot.remote()).items():
                st = by_name[name]
                if st.state in ("queued", "running") and attempts != st.attempts:
                    st.state, st.attempts, st.node = "running", attempts, node
                    view.changed(st)
            for st in statuses.values():
                if st.state == "running" and st.job.evaluation is None:
                    st.success = _latest(RunDir(out / st.job.run_name).progress_copy, st.success)
            view.table(statuses.values())
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise SystemExit("\ninterrupted: rerun the same sweep to resume (finished runs are "
                         "skipped, the others resume from their checkpoints)") from None
    view.final(statuses.values())
    return SweepResult(list(statuses.values()), launched)


def submit_new(result: SweepResult, dir: str | os.PathLike = "leaderboard") -> None:
    """Submit every file this sweep wrote (not the skipped ones) to the leaderboard in ``dir``."""
    from ..leaderboard.submissions import submit

    for st in result.of("done"):
        try:
            result.submitted.append(submit(st.file, dir))
        except ValueError as exc:  # Rejected, or a leaderboard folder that cannot be written
            result.rejected.append(str(exc))


def _train_of(job: Job) -> Job:
    return Job(job.agent, job.task, job.seed, job.train_protocol, job.preset)


def _latest(progress: Path, default: float | None) -> float | None:
    try:
        evals = read_json(progress)["evaluations"]
        return evals[-1]["success_rate"] if evals else default
    except (OSError, ValueError, KeyError, IndexError, TypeError):
        return default


def start_local(ray, num_cpus: int) -> None:
    """A local Ray whose workers keep the driver's priority: Ray nices its workers by 15, so
    any other process on the machine starves the runs (measured here: 5 % of a core for each of
    two runs beside one plain process on two cores)."""
    import logging

    ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False,
             logging_level=logging.WARNING, _system_config={"worker_niceness": 0})
