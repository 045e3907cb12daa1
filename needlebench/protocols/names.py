"""Run names: a run's directory and its results files."""

from __future__ import annotations

from ..agents.run_config import RunConfig
from .specs import Protocol


def run_name(agent: str, task: str, protocol: str, seed: int, config_hash: str | None = None,
             evaluation: str | None = None) -> str:
    """A run's directory and results-file stem: ``<agent>-<task>-<protocol>-s<seed>``, then
    ``-<config hash>`` for a run with overrides, then ``-<evaluation protocol>`` for an
    evaluation of its checkpoint."""
    parts = [f"{agent}-{task}-{protocol}-s{seed}", config_hash, evaluation]
    return "-".join(p for p in parts if p)


def run_dir_name(run: RunConfig, evaluation: str | None = None) -> str:
    """:func:`run_name` of ``run`` (its config hash when it has overrides)."""
    return run_name(run.agent, run.task, run.protocol, run.seed,
                    run.config_hash if run.overrides else None, evaluation)


def results_name(run: RunConfig, spec: Protocol, until: int | None = None) -> str:
    """A training run's results file: ``<run dir>.json``, ``<run dir>-at<until>.json`` when
    it stops at mark ``until`` before its protocol's end."""
    stopped = f"-at{until}" if until and until < spec.train_steps else ""
    return f"{run_dir_name(run)}{stopped}.json"
