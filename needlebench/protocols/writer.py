"""A results file's agent record, and the checked write of a file the library built."""

from __future__ import annotations

import json
from pathlib import Path

from ..agents.base import Agent
from ..agents.registry import origin_of
from ..agents.run_config import RunConfig
from ..atomic import write_new
from . import results


def agent_record(run: RunConfig, agent: Agent, trained_steps: int | None = None,
                 commit: str | None = None) -> dict:
    """A results file's ``agent``: the run's identity, what it learns from, where its code is
    from (``origin``; needlebench's own with ``commit``)."""
    record = {"name": run.agent, "preset": run.preset, "config_hash": run.config_hash,
              "config": run.config_dict(), "overrides": dict(run.overrides),
              "supervision": agent.supervision, "origin": origin_of(run, agent, commit)}
    if trained_steps is not None:
        record["trained_steps"] = trained_steps
    return record


def write_results(path: Path, data: dict) -> Path:
    """Write a results file the library built, after checking it (a failure is a bug here),
    under a name not yet taken (:func:`~needlebench.atomic.write_new`)."""
    found = results.problems(data)
    if found:
        raise RuntimeError(f"the run produced an invalid results file {path.name}: "
                           + "; ".join(found))
    return write_new(path, json.dumps(data, indent=1, allow_nan=False) + "\n")
