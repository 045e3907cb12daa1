"""Outside code that does not return: a time limit on ``act``, and stop signals that hold.

An ``act`` (or ``reset``) that has not returned within its limit ends the process with one line
naming the agent, the episode and the limit, exit 2: a results file is written only after
every episode, so none is. The limit is :data:`DEFAULT_ACT_TIMEOUT` seconds for an outside
agent and none for needlebench's own, unless :func:`act_limit` sets one for every agent
(``--act-timeout``; 0: none). A watchdog thread enforces it, so an agent that catches every
exception cannot hold the run; an evaluation worker hands the line to its parent first
(:func:`on_timeout`).

:func:`stop_signals`: Ctrl-C and SIGTERM raise :class:`KeyboardInterrupt` as usual (a run
says where it stands and writes nothing more); a process still running :data:`GRACE_S`
seconds later (an agent swallowed it), or signalled again, ends at once.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from typing import Any, Callable, Iterator

DEFAULT_ACT_TIMEOUT = 60.0  # seconds an outside agent's act may take, unless told otherwise
GRACE_S = 10.0  # seconds a process may take to end after Ctrl-C or SIGTERM
_POLL_S = 0.1

_limit: float | None = None  # set by act_limit: every agent's (0: none); None: the default
_report: Callable[[str], None] | None = None  # a worker's: hands the line to its parent


def is_outside(agent: Any) -> bool:
    """Whether ``agent`` runs outside code: a class from another package, or a wrapper of
    outside code (``outside_code = True``)."""
    return (type(agent).__module__.split(".")[0] != "needlebench"
            or bool(getattr(agent, "outside_code", False)))


def limit_for(agent: Any) -> float | None:
    """Seconds ``agent``'s act may take (None: no limit); see the module."""
    if _limit is not None:
        return _limit or None
    return DEFAULT_ACT_TIMEOUT if is_outside(agent) else None


def explicit_limit() -> float | None:
    """What :func:`act_limit` set (None: the default), for evaluation workers to set again."""
    return _limit


def set_limit(seconds: float | None) -> None:
    """Every agent's act limited to ``seconds`` from now on (0: no limit; None: the default,
    :func:`limit_for`)."""
    global _limit
    if seconds is not None and (isinstance(seconds, bool) or not 0 <= seconds < float("inf")):
        raise ValueError(f"--act-timeout must be a number of seconds >= 0, got {seconds!r}")
    _limit = None if seconds is None else float(seconds)


@contextlib.contextmanager
def act_limit(seconds: float | None) -> Iterator[None]:
    """:func:`set_limit` within the block (None: as it was)."""
    before = _limit
    if seconds is not None:
        set_limit(seconds)
    try:
        yield
    finally:
        set_limit(before)


def on_timeout(report: Callable[[str], None] | None) -> None:
    """Call ``report(line)`` before the process ends at a timeout (an evaluation worker's)."""
    global _report
    _report = report


def end_now(line: str, code: int) -> None:
    """Say ``line`` (stderr, or the worker's report), end child processes, exit ``code``."""
    try:
        if _report is not None:
            _report(line)
        else:
            sys.stderr.write(f"\nneedlebench: {line}\n")
            sys.stderr.flush()
        for child in multiprocessing.active_children():
            child.terminate()
    finally:
        os._exit(code)


class _Watchdog:
    """One daemon thread per process that ends it when an armed deadline passes."""

    def __init__(self) -> None:
        self.armed: tuple[float, Callable[[], str]] | None = None
        self.thread: threading.Thread | None = None

    def arm(self, seconds: float, line: Callable[[], str]) -> None:
        if self.thread is None or not self.thread.is_alive():
            self.thread = threading.Thread(target=self._run, name="needlebench-act-limit",
                                           daemon=True)
            self.thread.start()
        self.armed = (time.monotonic() + seconds, line)

    def disarm(self) -> None:
        self.armed = None

    def _run(self) -> None:
        while True:
            armed = self.armed
            if armed is not None and time.monotonic() >= armed[0] and self.armed is armed:
                end_now(armed[1](), 2)
            time.sleep(_POLL_S)


_watchdog = _Watchdog()


def limited(agent: Any, call: str, where: Callable[[], str]) -> Callable[[Callable], Any]:
    """A runner of ``fn(*args)`` that ends the process (see the module) when it has not
    returned within ``agent``'s limit; ``where`` names the episode."""
    seconds = limit_for(agent)

    def run(fn: Callable, *args: Any) -> Any:
        if seconds is None:
            return fn(*args)
        _watchdog.arm(seconds, lambda: f"agent {agent.name!r}: {call} did not return within "
                                       f"{seconds:g} s ({where()}); ended, no results file "
                                       "written (--act-timeout)")
        try:
            return fn(*args)
        finally:
            _watchdog.disarm()
    return run


@contextlib.contextmanager
def stop_signals() -> Iterator[None]:
    """Ctrl-C and SIGTERM that end the process even when an agent swallows
    :class:`KeyboardInterrupt` (see the module); the handlers before are restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    done, stopping = threading.Event(), []

    def grace(name: str) -> None:
        if not done.wait(GRACE_S):
            end_now(f"stopped by {name}: the agent did not end within {GRACE_S:g} s; no "
                    "results file written", 130)

    def handler(signum: int, frame: Any) -> None:
        name = signal.Signals(signum).name
        if stopping:
            end_now(f"stopped by a second {name}; no results file written", 130)
        stopping.append(name)
        threading.Thread(target=grace, args=(name,), daemon=True).start()
        raise KeyboardInterrupt

    before = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        done.set()
        for s, h in before.items():
            signal.signal(s, h)


def timeout_argument(parser: argparse.ArgumentParser) -> None:
    """``--act-timeout SECONDS``, for the commands that run an agent's act."""
    def seconds(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
        if not value >= 0 or value == float("inf"):
            raise argparse.ArgumentTypeError(f"must be a number of seconds >= 0, got {text!r}")
        return value

    parser.add_argument("--act-timeout", type=seconds, default=None, metavar="SECONDS",
                        help="end the command (exit 2, no results file) when one act does not "
                             f"return within SECONDS (default: {DEFAULT_ACT_TIMEOUT:g} for "
                             "outside agents, none for needlebench's own; 0: no limit)")
