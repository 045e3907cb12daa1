"""Evaluation episodes spread over worker processes, records as a serial run gives them.

Every episode is a pure function of the checkpoint and its reset seed (what ``leaderboard
verify`` relies on), so a :class:`Pool` of workers plays them in any order and hands the
records back in the order asked: a results file built from them equals the serial one in
every field but its time stamps and wall times. Each worker builds the agent from a
checkpoint once per :meth:`Pool.load`, keeps one environment per task, and is handed one
episode at a time (the next goes to whichever worker is free).

Workers start with ``spawn``: a fresh interpreter each, with the parent's environment and
``sys.path`` and none of its state (torch's thread pool, a CUDA context, simulator clients).
Each uses one torch thread unless ``threads`` says otherwise, so N workers use N cores.
They ignore SIGINT: on Ctrl-C (or any error) the parent terminates them all. A worker that
raises or dies ends the evaluation with :class:`WorkerError`, one line naming the episode.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
from multiprocessing.connection import wait
from typing import Any, Sequence

from ..agents.base import Agent
from .episodes import env_factory, evaluate
from .guard import AgentError
from .watchdog import explicit_limit

log = logging.getLogger(__name__)

#: One evaluation episode: (task id, reset seed).
Episode = tuple[str, int]
START_METHOD = "spawn"


class WorkerError(RuntimeError):
    """A worker raised or died; the message is one line naming the episode."""


def cores() -> int:
    """The CPU cores this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def check_workers(workers: int | None, n_episodes: int) -> int:
    """``workers`` (None: the machine's cores), capped by ``n_episodes``; a bad value is refused."""
    if workers is None:
        workers = cores()
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    return max(1, min(workers, n_episodes))


def play_serial(agent: Agent, episodes: Sequence[Episode]) -> list[dict]:
    """The episodes in this process, one environment per run of consecutive tasks."""
    records: list[dict] = []
    i = 0
    while i < len(episodes):
        task = episodes[i][0]
        j = i
        while j < len(episodes) and episodes[j][0] == task:
            j += 1
        env = env_factory(task, agent)()
        try:
            records += evaluate(agent, env, [seed for _, seed in episodes[i:j]])
        finally:
            env.close()
        i = j
    return records


def play(agent: Agent, checkpoint: str | os.PathLike, episodes: Sequence[Episode], workers: int,
         device: str | None = None, threads: int | None = None) -> list[dict]:
    """The records of ``episodes``: with one worker, ``agent``'s in this process; else a
    :class:`Pool`'s, each worker building the agent from ``checkpoint`` (``agent``'s own)."""
    if workers == 1:
        return play_serial(agent, episodes)
    with Pool(workers, device, threads) as pool:
        pool.load(checkpoint)
        return pool.play(episodes)


def by_task(episodes: Sequence[Episode], records: Sequence[dict]) -> dict[str, list[dict]]:
    """The records grouped by their episode's task, in order."""
    out: dict[str, list[dict]] = {}
    for (task, _), record in zip(episodes, records):
        out.setdefault(task, []).append(record)
    return out


class Pool:
    """``workers`` processes that build an agent from a checkpoint and play episodes; use as a
    context manager (leaving it stops them; leaving on an exception terminates them)."""

    def __init__(self, workers: int, device: str | None = None, threads: int | None = None):
        ctx = mp.get_context(START_METHOD)
        self._conns, self._procs = [], []
        try:
            for i in range(workers):
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_work, args=(child, device, threads or 1,
                                                       explicit_limit()),
                                   name=f"needlebench-eval-{i}", daemon=True)
                proc.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(proc)
        except BaseException:
            self._terminate()
            raise

    def __enter__(self) -> Pool:
        return self

    def __exit__(self, kind, *_) -> None:
        if kind is None:
            for conn in self._conns:
                try:
                    conn.send(("stop",))
                except OSError:  # already gone
                    pass
            for proc in self._procs:
                proc.join(10)
        self._terminate()

    def _terminate(self) -> None:
        for proc in self._procs:
            if proc.is_alive():
                proc.terminate()
        for proc in self._procs:
            proc.join()
        for conn in self._conns:
            conn.close()

    def load(self, checkpoint: str | os.PathLike) -> None:
        """Every worker builds the agent from ``checkpoint`` (before the next :meth:`play`)."""
        doing = f"loading {str(checkpoint)!r}"
        for w in range(len(self._conns)):
            self._send(w, ("load", str(checkpoint)), doing)
        for w in range(len(self._conns)):
            self._reply(w, doing)

    def play(self, episodes: Sequence[Episode]) -> list[dict]:
        """The records of ``episodes``, in their order, played by whichever worker is free."""
        records: list[Any] = [None] * len(episodes)
        todo = iter(range(len(episodes)))
        busy: dict[int, int] = {}  # worker -> the episode it plays

        def hand(w: int) -> None:
            i = next(todo, None)
            if i is not None:
                self._send(w, ("play", *episodes[i]), "episode {} seed {}".format(*episodes[i]))
                busy[w] = i

        for w in range(len(self._conns)):
            hand(w)
        while busy:
            ready = set(wait([self._conns[w] for w in busy] + [self._procs[w].sentinel
                                                               for w in busy]))
            for w in [w for w in busy if self._conns[w] in ready or self._procs[w].sentinel in ready]:
                task, seed = episodes[busy[w]]
                records[busy.pop(w)] = self._reply(w, f"episode {task} seed {seed}")
                hand(w)
        return records

    def _send(self, w: int, message: tuple, doing: str) -> None:
        try:
            self._conns[w].send(message)
        except OSError:  # a broken pipe: the worker is gone
            self._died(w, doing)

    def _died(self, w: int, doing: str) -> None:
        self._procs[w].join(5)
        raise WorkerError(f"{doing}: its worker died (exit code {self._procs[w].exitcode})")

    def _reply(self, w: int, doing: str) -> Any:
        """Worker ``w``'s answer; :class:`WorkerError` when it raised or died ``doing``."""
        try:
            status, value, *trace = self._conns[w].recv()
        except (EOFError, OSError):
            self._died(w, doing)
        if status == "timeout":  # its act did not return: the worker has ended
            raise AgentError(value)
        if status == "error":
            log.debug("worker %d, %s:\n%s", w, doing, trace[0])
            raise WorkerError(f"{doing}: {value}")
        return value


def _work(conn, device: str | None, threads: int, act_timeout: float | None = None) -> None:
    """A worker's loop: ``("load", checkpoint)``, ``("play", task, seed)``, ``("stop",)``;
    an act past its limit sends ``("timeout", line)`` and ends the worker (:mod:`.watchdog`)."""
    import signal
    import traceback

    from . import watchdog

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and ends workers
    watchdog.on_timeout(lambda line: conn.send(("timeout", line)))
    watchdog.set_limit(act_timeout)
    import torch

    torch.set_num_threads(threads)
    from ..agents.registry import from_checkpoint
    from ..rollout import rollout
    from ..tasks.registry import register_all
    from .guard import checked_act, checked_reset

    register_all()

    agent, envs, bound = None, {}, None
    try:
        while True:
            try:
                message = conn.recv()
            except EOFError:  # the parent is gone
                return
            try:
                if message[0] == "stop":
                    return
                if message[0] == "load":
                    for env in envs.values():
                        env.close()
                    envs, bound = {}, None
                    # The parent has rebuilt it first, with its own trust in outside code.
                    agent = from_checkpoint(message[1], device=device, trust_code=True)
                    conn.send(("ok", None))
                    continue
                _, task, seed = message
                if task not in envs:
                    envs[task] = env_factory(task, agent)()
                if bound != task:
                    agent.bind(envs[task])
                    bound = task
                episode = f"episode seed {seed} on {task}"
                checked_reset(agent, episode)
                conn.send(("ok", rollout(envs[task], checked_act(agent, episode), seed)[0]))
            except Exception as exc:
                line = (str(exc).strip().splitlines() or [""])[0]
                conn.send(("error", f"{type(exc).__name__}: {line}", traceback.format_exc()))
    finally:
        for env in envs.values():
            env.close()
