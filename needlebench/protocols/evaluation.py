"""``needlebench eval``'s choice of library path: a checkpoint with a run record (the runner),
weights without one (:func:`~.external.evaluate_weights`), or a training protocol's marks saved
afterwards (:func:`~.external.evaluate_marks`)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

from ..agents.run_config import RUN_RECORD, read_run_record
from ..tasks.registry import DEFAULT_TASK
from . import external
from .runner import evaluate_checkpoint


def run_evaluation(protocol: str, out: str | os.PathLike, *, checkpoint: str | None = None,
                   checkpoints: str | None = None, agent: str | None = None,
                   preset: str | None = None, overrides: Mapping[str, Any] | None = None,
                   seed: int | None = None, task: str | None = None, trained_steps: int = 0,
                   trust_code: bool = False, workers: int | None = None,
                   device: str | None = None, threads: int | None = None) -> Path:
    """Evaluate exactly one of ``checkpoint`` (a directory) and ``checkpoints`` (a template
    ``'DIR/step-{step}'``) under ``protocol``; returns the results file. ``agent``, ``preset``,
    ``overrides``, ``seed``, ``task`` and ``trained_steps`` build an agent for what has no run
    record; a checkpoint with one takes them from it (naming the record's agent trusts it)."""
    if (checkpoint is None) == (checkpoints is None):
        raise ValueError("eval: give one of --checkpoint DIR and --checkpoints 'DIR/step-{step}'")
    common = {"device": device, "threads": threads}
    built = {"preset": preset, "overrides": overrides or {}, "seed": seed or 0,
             "task": task or DEFAULT_TASK, **common}
    if checkpoints is not None:
        if agent is None:
            raise ValueError("eval --checkpoints needs --agent NAME (the class that loads them)")
        return external.evaluate_marks(agent, checkpoints, protocol, out, **built)
    if agent is not None and not (Path(checkpoint) / RUN_RECORD).is_file():
        return external.evaluate_weights(agent, checkpoint, protocol, out,
                                         trained_steps=trained_steps, **built)
    given = [f"--{k.replace('_', '-')}" for k, v in (("preset", preset), ("seed", seed),
                                                   ("task", task), ("trained_steps", trained_steps))
             if v not in (None, 0)] + (["--set"] if overrides else [])
    _record_only(checkpoint, agent, given)
    return evaluate_checkpoint(checkpoint, protocol, out, trust_code=trust_code or agent is not None,
                               workers=workers, **common)


def _record_only(checkpoint: str, agent: str | None, given: list[str]) -> None:
    """Refuse options that a checkpoint with a run record takes from the record (``given``),
    and an ``agent`` other than the record's."""
    if given:
        raise ValueError(f"eval: {', '.join(given)}: {checkpoint!r} has a run record, "
                         "which says how its agent was built")
    if agent is not None:
        record = read_run_record(checkpoint)
        if agent not in (record["agent"], record.get("entry")):
            raise ValueError(f"eval: {checkpoint!r} holds agent "
                             f"{record.get('entry') or record['agent']!r}, not {agent!r}")
